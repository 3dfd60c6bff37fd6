"""Scene geometry of the meshcat view: colours and sizes, the display instrument, poses, camera.

Everything here is arrays in, arrays out (no meshcat calls): the exaggerated
display copy of an instrument (:func:`exaggerated_instrument`) and the angles
that pose it at the targets (:func:`display_angles`), the rigid motions of the
moving parts (eq. 9), the animation's angle sequence and the camera distance.
Lengths in metres, angles in radians.
"""

from __future__ import annotations

import math

import numpy as np

from ..core.geometry import instrument_centre, point_foot
from ..core.kinematics import face_of
from ..core.lie import exp_twist, rotation
from ..errors import NTheoError, ViewerError
from ..solve.linear import aim_linear
from ..solve.result import AimResult
from ..theodolite import Theodolite

__all__ = [
    "COLOURS",
    "DEMO_EXAGGERATE",
    "MAX_TARGETS",
    "nearest_orthogonal",
    "exaggerated_instrument",
    "display_angles",
    "pose_transforms",
    "animation_angles",
    "fit_distance",
    "rotation_to",
    "transform",
    "unit",
    "y_to",
    "frame",
]

#: Display colours (0xRRGGBB).
COLOURS = {
    "vertical": 0x1F4FFF,  # vertical axis line (blue)
    "horizontal": 0xFF8C00,  # horizontal axis line (orange)
    "laser": 0xFF00FF,  # laser axis line carried by the telescope (magenta)
    "beam": 0xFF0000,  # beam from the moved laser point to a reached target (red)
    "beam_missed": 0x7F7F7F,  # beam of a target not reached (grey)
    "reached": 0x00C800,  # target sphere, status ok (green)
    "not_reached": 0x8A2BE2,  # target sphere, any other status (violet)
    "body": 0xB8BCC4,  # pedestal and alidade
    "telescope": 0x3A3F4A,  # telescope tube
}

#: Background gradient of the page (RGB in [0, 1]).
BACKGROUND_TOP = (1.0, 1.0, 1.0)
BACKGROUND_BOTTOM = (0.80, 0.82, 0.86)

#: Exaggeration used by :func:`write_demo_page`: the paper's ~20 mm laser offset
#: becomes ~0.5 m and its 0.23 deg non-perpendicularity ~6 deg.
DEMO_EXAGGERATE = 25.0

#: Largest exaggerated angular deviation of an axis from its orthogonal ideal [rad];
#: beyond it the display instrument degenerates (axes near parallel).
MAX_DISPLAY_DEVIATION = math.radians(45.0)

#: meshcat's default camera: vertical field of view [deg] (``create_camera`` in
#: meshcat's main.js), used to frame the scene.
CAMERA_FOV_DEG = 75.0

#: Most targets :func:`draw_aimed` accepts (each is a meshcat object), and most
#: visited by the animation (the first ones).
MAX_TARGETS = 2000
MAX_ANIMATED = 40

#: Animation timing: frames per second, frames to turn to a target, frames to hold.
ANIMATION_FPS = 30
MOVE_FRAMES = 36
HOLD_FRAMES = 18

#: Rotation taking three.js's cylinder axis (local +y) to the URDF's (local +z): Rx(+90 deg).
Y_TO_Z = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def unit(v: np.ndarray) -> np.ndarray:
    """``v / |v|`` for a vector ``(3,)``."""
    return v / np.linalg.norm(v)


def nearest_orthogonal(theo: Theodolite) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The orthogonal, intersecting instrument nearest to ``theo``.

    All three ideal lines pass through the centre C (the point of the
    horizontal axis nearest to the vertical axis line, as in eq. 14); the
    vertical direction is kept, the horizontal one is made perpendicular to it
    (``w2 - (w2.w1) w1``, normalised) and the laser one perpendicular to the
    ideal horizontal one (``vl - (vl.w2o) w2o``, normalised).  The laser's
    direction within that plane is only the zero of theta2, not a deviation.

    Returns:
        ``(C, w1, w2o, vlo)``, each (3,): C in the instrument unit, unit directions.
    """
    w1 = theo.vertical.direction
    w2 = theo.horizontal.direction
    vl = theo.laser.direction
    w2o = unit(w2 - w1 * float(w2 @ w1))
    vlo = unit(vl - w2o * float(vl @ w2o))
    return instrument_centre(theo), w1, w2o, vlo


def exaggerate_direction(ideal: np.ndarray, actual: np.ndarray, factor: float, name: str) -> np.ndarray:
    """Rotate ``ideal`` towards ``actual`` by ``factor`` times the angle between them."""
    axis = np.cross(ideal, actual)
    s = float(np.linalg.norm(axis))
    angle = math.atan2(s, float(ideal @ actual))
    if s < 1e-15:
        return actual.copy()
    big = factor * angle
    if big > MAX_DISPLAY_DEVIATION:
        raise ViewerError(
            f"--exaggerate {factor:g} turns the {name} axis {math.degrees(big):.1f} deg away "
            f"from its orthogonal ideal (true deviation {math.degrees(angle):.4g} deg); the "
            f"limit is {math.degrees(MAX_DISPLAY_DEVIATION):.0f} deg: use a smaller factor"
        )
    R = rotation(axis / s, big)
    return R @ ideal


def exaggerated_instrument(theo: Theodolite, factor: float) -> Theodolite:
    """Display copy of ``theo`` (in metres) with deviations from the ideal scaled by ``factor``.

    With (C, w1, w2o, vlo) from :func:`nearest_orthogonal`, each axis line
    (d, p) becomes the line with direction ``exp(factor * phi) d0`` (phi the
    rotation vector taking the ideal direction d0 to d) through
    ``C + factor * (f - C)``, f the point of the true line nearest C.  So
    ``factor = 1`` gives the true lines and ``factor = 0`` the orthogonal,
    intersecting instrument.

    Args:
        theo: Instrument (any unit).
        factor: Exaggeration, finite and >= 0.

    Returns:
        A :class:`Theodolite` in unit ``"m"``, name ``"<name> x<factor>"``.

    Raises:
        ViewerError: factor negative or not finite, or an exaggerated angle beyond
            :data:`MAX_DISPLAY_DEVIATION`.
    """
    if not (isinstance(factor, (int, float)) and math.isfinite(factor) and factor >= 0):
        raise ViewerError(f"--exaggerate must be a finite number >= 0, got {factor!r}")
    t = theo.in_unit("m")
    C, w1, w2o, vlo = nearest_orthogonal(t)
    axes = []
    for name, ax, ideal in (("vertical", t.vertical, w1), ("horizontal", t.horizontal, w2o), ("laser", t.laser, vlo)):
        d = exaggerate_direction(ideal, ax.direction, float(factor), name)
        f = point_foot(ax.direction, ax.point, C)
        axes += [d, C + factor * (f - C)]
    return Theodolite.from_axes(*axes, unit="m", name=f"{theo.name} x{factor:g}", horizontal_limits=t.horizontal_limits)


def rotation_to(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Smallest rotation (3, 3) taking unit a to unit b."""
    axis = np.cross(a, b)
    s = float(np.linalg.norm(axis))
    c = float(a @ b)
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        perp = np.cross(a, [1.0, 0.0, 0.0])
        if np.linalg.norm(perp) < 1e-6:
            perp = np.cross(a, [0.0, 1.0, 0.0])
        return rotation(unit(perp), math.pi)
    return rotation(axis / s, math.atan2(s, c))


def transform(R: np.ndarray | None = None, p: np.ndarray | None = None) -> np.ndarray:
    """Homogeneous transform ``(4, 4)`` of rotation ``R (3, 3)`` and translation ``p (3,)`` (None: identity, 0)."""
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if p is not None:
        T[:3, 3] = p
    return T


def y_to(d: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """Pose (4, 4) of a three.js cylinder (axis along its local y) along unit d at centre."""
    return transform(rotation_to(np.array([0.0, 1.0, 0.0]), unit(d)), centre)


def frame(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Rotation (3, 3) with columns x, y' (y made perpendicular to x), x cross y'."""
    x = unit(x)
    y = unit(y - x * float(y @ x))
    return np.stack([x, y, np.cross(x, y)], axis=1)


def display_angles(
    display: Theodolite, targets_m: np.ndarray, result: AimResult, exaggerate: float
) -> tuple[np.ndarray, np.ndarray]:
    """Angles posing the display instrument, and where its beam passes through the target.

    With ``exaggerate == 1`` these are the result's angles.  Otherwise the
    display instrument is re-aimed by the linear model (eq. 24) started from
    the true angles, on the face of the true solution, so it takes the nearby
    pose.  A row the true instrument reaches but the linear re-aim does not is
    re-aimed by the exact solver (every front solution on that face; the one
    nearest the true angles is kept).  Rows still not aimed keep the true
    angles (their beam is drawn along the laser axis, or straight to the target
    when the true instrument reaches it: see :func:`draw_aimed`).

    Args:
        display: Display instrument [m].
        targets_m: (M, 3) targets [m].
        result: The true :class:`~ntheo_pin.solve.result.AimResult` (rows = targets).
        exaggerate: Display factor (1 = the true instrument).

    Returns:
        ``(theta (M, 2) [rad], hit (M,) bool)``.
    """
    theta = np.asarray(result.theta, dtype=float).copy()
    reached = np.asarray(result.status == "ok")
    if exaggerate == 1.0:
        return theta, reached.copy()
    hit = np.zeros(len(theta), dtype=bool)
    faces = face_of(display, theta)
    for face in (1, 2):
        rows = np.flatnonzero(faces == face)
        if rows.size == 0:
            continue
        res = aim_linear(display, targets_m[rows], face=face, theta0=theta[rows])
        ok = res.status == "ok"
        theta[rows[ok]] = res.theta[ok]
        hit[rows[ok]] = True
        exact_fallback(display, targets_m, rows[~ok & reached[rows]], face, theta, hit)
    return theta, hit


def exact_fallback(
    display: Theodolite, targets_m: np.ndarray, rows: np.ndarray, face: int, theta: np.ndarray, hit: np.ndarray
) -> None:
    """Re-aim ``rows`` of the display instrument exactly on ``face``; update theta, hit in place.

    Of the exact solver's front solutions on ``face`` the one nearest (theta1
    difference wrapped) to the current angles is taken.  Without the exact
    solver nothing changes.
    """
    if rows.size == 0:
        return
    try:
        res = display.aim(targets_m[rows], face="all", method="exact")
    except (ImportError, NTheoError):
        return
    for k, i in enumerate(rows):
        cand = np.flatnonzero((res.index == k) & (res.status == "ok") & (res.face == face))
        if cand.size == 0:
            continue
        d = res.theta[cand] - theta[i]
        d[:, 0] = (d[:, 0] + math.pi) % (2 * math.pi) - math.pi
        theta[i] = res.theta[cand[int(np.argmin(np.linalg.norm(d, axis=1)))]]
        hit[i] = True


def pose_transforms(display: Theodolite, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(g1, g2), each (..., 4, 4): exp(xi1^ theta1), exp(xi2^ theta2), home-frame twists (eq. 9)."""
    xi = display.twists()
    return exp_twist(xi[0], theta[..., 0]), exp_twist(xi[1], theta[..., 1])


def animation_angles(theta: np.ndarray) -> np.ndarray:
    """(F, 2) angles per frame: home, then each target in turn (smoothstep), holding at each."""
    stops = [np.zeros(2)] + [t for t in theta]
    frames = [stops[0]] * HOLD_FRAMES
    for a, b in zip(stops[:-1], stops[1:]):
        d = b - a
        d[0] = (d[0] + math.pi) % (2 * math.pi) - math.pi  # shortest turn in theta1
        for k in range(1, MOVE_FRAMES + 1):
            s = k / MOVE_FRAMES
            frames.append(a + d * (3 * s * s - 2 * s * s * s))
        frames += [a + d] * HOLD_FRAMES
    return np.array(frames)


def fit_distance(
    points: np.ndarray, view_dir: np.ndarray, *, pad: float, aspect: float = 4.0 / 3.0, fill: float = 0.9
) -> float:
    """Smallest camera distance along ``view_dir`` framing ``points`` (N, 3) [m].

    The camera sits at ``d * view_dir`` looking at the origin, +z up, with
    meshcat's vertical field of view :data:`CAMERA_FOV_DEG`; every point, grown
    by ``pad``, must project within ``fill`` of the half-width and half-height
    of a viewport of the given ``aspect`` (width / height).  Found by bisection.
    """
    f = -unit(view_dir)
    r = unit(np.cross(f, [0.0, 0.0, 1.0]))
    u = np.cross(r, f)
    tv = math.tan(math.radians(CAMERA_FOV_DEG) / 2) * fill
    th = tv * aspect

    def fits(d: float) -> bool:
        rel = points - d * view_dir
        z = rel @ f - pad
        if np.any(z <= 0):
            return False
        return bool(np.all(np.abs(rel @ r) + pad <= th * z) and np.all(np.abs(rel @ u) + pad <= tv * z))

    lo, hi = 0.0, 1.0
    while not fits(hi):
        lo, hi = hi, hi * 2.0
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if fits(mid) else (mid, hi)
    return hi
