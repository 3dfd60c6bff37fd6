"""meshcat view of an aimed N-theodolite: instrument, axis lines, beams, targets.

The viewer only draws what was computed elsewhere (:meth:`Theodolite.aim` or a
URDF chain); the one computation it does is for display: with
``exaggerate != 1`` the instrument is replaced by an exaggerated copy
(:func:`exaggerated_instrument`) and re-aimed at the same targets so that the
drawn beams still run along the drawn laser axis (linear model from the true
angles, then the exact solver; a target the true instrument reaches is always
drawn reached, its beam straight to it if the copy cannot aim there).  Reported
angles are always the true ones.

Scene layout (meshcat paths under ``/meshcat/ntheo``)::

    ntheo                       world <- instrument frame: R_root (x - c_scene)
    ntheo/instrument/base       pedestal and the vertical axis line (fixed)
    ntheo/instrument/alidade    turned by g1 = exp(xi1^ theta1) (eqs. 6-9)
    .../alidade/telescope       turned by g2 = exp(xi2^ theta2), twists at home (eq. 9)
    .../<part>/urdf/<k>         URDF visual k (``visuals=``, :func:`urdf_visuals`) under
                                base, alidade or telescope, replacing the generic body
    ntheo/beams/<i>             moved laser point P_i (eq. 10) to target i
    ntheo/targets/<i>           sphere, coloured by status (reached = ``ok``)

``R_root`` turns the instrument's vertical axis to meshcat's +z (up on screen)
and ``c_scene`` (the centre of the scene's bounding box) goes to the origin,
where meshcat's orbit camera looks.  Lengths in meshcat are metres: an
instrument in mm is converted with :attr:`Theodolite.metres_per_unit`.

Colours (0xRRGGBB, unlit line colours are exact in the rendered image):
:data:`COLOURS`.

The live server (:class:`LocalMeshcatServer`) is meshcat's own
``ZMQWebSocketBridge`` run in a thread with both its web (tornado) port and its
zmq port bound to 127.0.0.1.  meshcat's ``meshcat-server`` binds zmq to
127.0.0.1 but calls tornado's ``Application.listen(port)`` without an address,
which listens on every interface (anyone on the network could watch and drive
the scene); :class:`_LoopbackApplication` forces the address.
"""

from __future__ import annotations

import asyncio
import math
import os
import threading
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .errors import NTheoError
from .instrument import Theodolite
from .lie import exp_twist, rotation

__all__ = [
    "COLOURS",
    "DEMO_EXAGGERATE",
    "SceneInfo",
    "LocalMeshcatServer",
    "nearest_orthogonal",
    "exaggerated_instrument",
    "UrdfVisual",
    "urdf_visuals",
    "draw_aimed",
    "scene_html",
    "write_page",
    "write_demo_page",
    "serve",
]

#: Display colours (0xRRGGBB).
COLOURS = {
    "vertical": 0x1f4fff,      # vertical axis line (blue)
    "horizontal": 0xff8c00,    # horizontal axis line (orange)
    "laser": 0xff00ff,         # laser axis line carried by the telescope (magenta)
    "beam": 0xff0000,          # beam from the moved laser point to a reached target (red)
    "beam_missed": 0x7f7f7f,   # beam of a target not reached (grey)
    "reached": 0x00c800,       # target sphere, status ok (green)
    "not_reached": 0x8a2be2,   # target sphere, any other status (violet)
    "body": 0xb8bcc4,          # pedestal and alidade
    "telescope": 0x3a3f4a,     # telescope tube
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


# ----------------------------------------------------------------------------- geometry
def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _line_foot(direction: np.ndarray, point: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Point of the line (direction unit, point) nearest to x, shape (3,)."""
    return point + direction * float((x - point) @ direction)


def _centre(theo: Theodolite) -> np.ndarray:
    """Point of the horizontal axis nearest to the vertical axis line (3,) [instrument unit]."""
    from .geometry import instrument_centre
    return instrument_centre(theo)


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
    w2o = _unit(w2 - w1 * float(w2 @ w1))
    vlo = _unit(vl - w2o * float(vl @ w2o))
    return _centre(theo), w1, w2o, vlo


def _exaggerate_direction(ideal: np.ndarray, actual: np.ndarray, factor: float,
                          name: str) -> np.ndarray:
    """Rotate ``ideal`` towards ``actual`` by ``factor`` times the angle between them."""
    axis = np.cross(ideal, actual)
    s = float(np.linalg.norm(axis))
    angle = math.atan2(s, float(ideal @ actual))
    if s < 1e-15:
        return actual.copy()
    big = factor * angle
    if big > MAX_DISPLAY_DEVIATION:
        raise NTheoError(
            f"--exaggerate {factor:g} turns the {name} axis {math.degrees(big):.1f} deg away "
            f"from its orthogonal ideal (true deviation {math.degrees(angle):.4g} deg); the "
            f"limit is {math.degrees(MAX_DISPLAY_DEVIATION):.0f} deg: use a smaller factor")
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
        NTheoError: factor negative or not finite, or an exaggerated angle beyond
            :data:`MAX_DISPLAY_DEVIATION`.
    """
    if not (isinstance(factor, (int, float)) and math.isfinite(factor) and factor >= 0):
        raise NTheoError(f"--exaggerate must be a finite number >= 0, got {factor!r}")
    t = theo.in_unit("m")
    C, w1, w2o, vlo = nearest_orthogonal(t)
    axes = []
    for name, ax, ideal in (("vertical", t.vertical, w1), ("horizontal", t.horizontal, w2o),
                            ("laser", t.laser, vlo)):
        d = _exaggerate_direction(ideal, ax.direction, float(factor), name)
        f = _line_foot(ax.direction, ax.point, C)
        axes += [d, C + factor * (f - C)]
    return Theodolite.from_axes(*axes, unit="m", name=f"{theo.name} x{factor:g}",
                                horizontal_limits=t.horizontal_limits)


def _rotation_to(a: np.ndarray, b: np.ndarray) -> np.ndarray:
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
        return rotation(_unit(perp), math.pi)
    return rotation(axis / s, math.atan2(s, c))


def _transform(R: np.ndarray | None = None, p: np.ndarray | None = None) -> np.ndarray:
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if p is not None:
        T[:3, 3] = p
    return T


def _y_to(d: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """Pose (4, 4) of a three.js cylinder (axis along its local y) along unit d at centre."""
    return _transform(_rotation_to(np.array([0.0, 1.0, 0.0]), _unit(d)), centre)


def _frame(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Rotation (3, 3) with columns x, y' (y made perpendicular to x), x cross y'."""
    x = _unit(x)
    y = _unit(y - x * float(y @ x))
    return np.stack([x, y, np.cross(x, y)], axis=1)


# ----------------------------------------------------------------------------- URDF visuals
#: Rotation taking three.js's cylinder axis (local +y) to the URDF's (local +z): Rx(+90 deg).
Y_TO_Z = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


@dataclass(frozen=True)
class UrdfVisual:
    """One visual primitive of a URDF at the chain's home configuration.

    Attributes:
        name: ``"<link>/<visual name or index>"``.
        kind: ``"box"``, ``"cylinder"`` or ``"sphere"``.
        size: box ``(x, y, z)`` edge lengths, cylinder ``(length, radius)``,
            sphere ``(radius,)`` [m].
        part: ``"base"`` (fixed), ``"alidade"`` (moved by the pan joint only) or
            ``"telescope"`` (moved by pan and tilt).
        home: (4, 4) placement of the visual (URDF convention: cylinder along
            its local z) in the URDF root frame at ``q_home`` [m].
        colour: 0xRRGGBB (the URDF material's rgba, else ``COLOURS["body"]``).
    """

    name: str
    kind: str
    size: tuple
    part: str
    home: np.ndarray
    colour: int


def _rgba_colour(material, named: dict) -> int:
    """0xRRGGBB of a yourdfpy material (inline colour, else the robot's named one)."""
    for m in (material, named.get(getattr(material, "name", None))):
        rgba = getattr(getattr(m, "color", None), "rgba", None)
        if rgba is not None and len(rgba) >= 3 and np.all(np.isfinite(rgba[:3])):
            r, gr, b = (int(round(255 * min(max(float(c), 0.0), 1.0))) for c in rgba[:3])
            return (r << 16) | (gr << 8) | b
    return COLOURS["body"]


def urdf_visuals(chain, path: str | os.PathLike) -> tuple[list[UrdfVisual], list[str]]:
    """The box, cylinder and sphere visuals of a URDF, placed at the chain's home configuration.

    The URDF is parsed by the secure parser (:func:`ntheo_pin.urdf.parse_urdf_file`:
    no entities, no network, no DOCTYPE) for the ``<visual>`` elements; each
    visual's placement is Pinocchio's frame placement of its link at
    ``chain.q_home`` times the visual's ``<origin>``.  A link moved by the tilt
    joint is carried by ``g1 g2``, one moved by the pan joint only by ``g1``
    (eqs. 6-9, twists of ``chain.lines``), any other is fixed, so that at
    angles theta the world placement is ``g1(theta1) [g2(theta2)] home``.

    Args:
        chain: :class:`ntheo_pin.chain.ChainAimer` built from ``path``.
        path: The URDF file.

    Returns:
        ``(visuals, notes)``; notes name the skipped mesh visuals.

    Raises:
        InputFileError: unreadable or unsafe URDF; a visual's link missing from
            the Pinocchio model.
    """
    import pinocchio as pin

    from .errors import InputFileError
    from .urdf import parse_urdf_file

    path = os.fspath(path)
    robot = parse_urdf_file(path)
    model, data = chain.model, chain.model.createData()
    pin.framesForwardKinematics(model, data, chain.q_home)
    pan, tilt = chain.joint_ids
    named = {m.name: m for m in (robot.materials or [])}
    out: list[UrdfVisual] = []
    notes: list[str] = []
    for link in robot.links:
        for k, vis in enumerate(link.visuals or []):
            label = f"{link.name}/{vis.name or k}"
            geo = vis.geometry
            if geo is None:
                continue
            if geo.box is not None:
                kind, size = "box", tuple(float(x) for x in geo.box.size)
            elif geo.cylinder is not None:
                kind, size = "cylinder", (float(geo.cylinder.length), float(geo.cylinder.radius))
            elif geo.sphere is not None:
                kind, size = "sphere", (float(geo.sphere.radius),)
            else:
                notes.append(f"visual {label}: mesh not drawn (boxes, cylinders and spheres only)")
                continue
            if not (all(math.isfinite(x) and x > 0 for x in size)):
                raise InputFileError(f"visual {label}: {kind} size {size} must be positive",
                                     file=path)
            if not model.existFrame(link.name, pin.FrameType.BODY):
                raise InputFileError(f"visual {label}: link not in the Pinocchio model", file=path)
            fid = model.getFrameId(link.name, pin.FrameType.BODY)
            fr = model.frames[fid]
            joint = fr.parentJoint if hasattr(fr, "parentJoint") else fr.parent
            supports = list(model.supports[joint])
            part = "telescope" if tilt in supports else "alidade" if pan in supports else "base"
            origin = np.eye(4) if vis.origin is None else np.asarray(vis.origin, dtype=float)
            home = np.asarray(data.oMf[fid].homogeneous) @ origin
            out.append(UrdfVisual(label, kind, size, part, home,
                                  _rgba_colour(vis.material, named)))
    return out, notes


# ----------------------------------------------------------------------------- drawing
@dataclass
class SceneInfo:
    """What :func:`draw_aimed` drew, in meshcat world coordinates [m].

    Attributes:
        T_world_instrument: (4, 4) pose of the instrument frame (metres) in meshcat's world.
        targets_world: (M, 3) target centres.
        reached: (M,) bool, True where the true aim status is ``ok``.
        beam_start_world: (M, 3) moved laser point of each drawn beam (display instrument).
        beam_end_world: (M, 3) end of each drawn beam.
        target_radius: sphere radius [m].
        camera_world: (3,) camera position; it looks at the world origin, +z up.
        body_size: characteristic size L of the drawn instrument body [m].
        display: the display instrument (metres; exaggerated when factor != 1).
        display_theta: (M, 2) angles used to pose the display instrument [rad].
        duration: length of the animation [s].
        notes: what was drawn other than asked (skipped meshes, fallbacks).
        visual_paths: URDF visual name -> meshcat path of its object (lower case).
    """

    T_world_instrument: np.ndarray
    targets_world: np.ndarray
    reached: np.ndarray
    beam_start_world: np.ndarray
    beam_end_world: np.ndarray
    target_radius: float
    camera_world: np.ndarray
    body_size: float
    display: Theodolite
    display_theta: np.ndarray
    duration: float
    notes: list[str] = field(default_factory=list)
    visual_paths: dict[str, str] = field(default_factory=dict)


def _line(points: np.ndarray, colour: int):
    import meshcat.geometry as g
    return g.Line(g.PointsGeometry(np.asarray(points, dtype=np.float32).T),
                  g.LineBasicMaterial(color=colour))


def _phong(colour: int):
    import meshcat.geometry as g
    return g.MeshPhongMaterial(color=colour, reflectivity=0.3)


def _display_angles(display: Theodolite, targets_m: np.ndarray, result,
                    exaggerate: float) -> tuple[np.ndarray, np.ndarray]:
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
        result: The true :class:`~ntheo_pin.aiming.AimResult` (rows = targets).
        exaggerate: Display factor (1 = the true instrument).

    Returns:
        ``(theta (M, 2) [rad], hit (M,) bool)``.
    """
    from .aiming import aim_linear, face_of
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
        _exact_fallback(display, targets_m, rows[~ok & reached[rows]], face, theta, hit)
    return theta, hit


def _exact_fallback(display: Theodolite, targets_m: np.ndarray, rows: np.ndarray, face: int,
                    theta: np.ndarray, hit: np.ndarray) -> None:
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


def _pose_transforms(display: Theodolite, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(g1, g2), each (..., 4, 4): exp(xi1^ theta1), exp(xi2^ theta2), home-frame twists (eq. 9)."""
    xi = display.twists()
    return exp_twist(xi[0], theta[..., 0]), exp_twist(xi[1], theta[..., 1])


def _animation_angles(theta: np.ndarray) -> np.ndarray:
    """(F, 2) angles per frame: home, then each target in turn (smoothstep), holding at each."""
    stops = [np.zeros(2)] + [t for t in theta]
    frames = [stops[0]] * HOLD_FRAMES
    for a, b in zip(stops[:-1], stops[1:]):
        d = b - a
        d[0] = (d[0] + math.pi) % (2 * math.pi) - math.pi    # shortest turn in theta1
        for k in range(1, MOVE_FRAMES + 1):
            s = k / MOVE_FRAMES
            frames.append(a + d * (3 * s * s - 2 * s * s * s))
        frames += [a + d] * HOLD_FRAMES
    return np.array(frames)


def _visual_geometry(v: UrdfVisual):
    """meshcat geometry of a URDF visual primitive (sizes in metres)."""
    import meshcat.geometry as g
    if v.kind == "box":
        return g.Box(list(v.size))
    if v.kind == "cylinder":
        return g.Cylinder(v.size[0], radius=v.size[1])
    return g.Sphere(v.size[0])


def _visual_extent(v: UrdfVisual) -> np.ndarray:
    """(6, 3) points bounding a visual at home: its centre +- its bounding radius along x, y, z."""
    if v.kind == "box":
        r = 0.5 * float(np.linalg.norm(v.size))
    elif v.kind == "cylinder":
        r = math.hypot(0.5 * v.size[0], v.size[1])
    else:
        r = v.size[0]
    return v.home[:3, 3] + r * np.concatenate([np.eye(3), -np.eye(3)])


def _draw_generic_body(base, alidade, tele, L: float, body: np.ndarray, d1: np.ndarray,
                       d2: np.ndarray, dl: np.ndarray, p1: np.ndarray, p2: np.ndarray,
                       pl: np.ndarray) -> None:
    """Pedestal (fixed), alidade plate and arms, trunnion, strut and tube, home pose, size L [m]."""
    import meshcat.geometry as g
    base["pedestal"].set_object(g.Cylinder(0.35 * L, radius=0.42 * L), _phong(COLOURS["body"]))
    base["pedestal"].set_transform(_y_to(d1, p1 - d1 * 1.35 * L))
    alidade["plate"].set_object(g.Box([1.3 * L, 0.16 * L, 0.55 * L]), _phong(COLOURS["body"]))
    alidade["plate"].set_transform(_transform(body, p1 - d1 * 1.08 * L))
    for side, sgn in (("arm_left", -1.0), ("arm_right", 1.0)):
        alidade[side].set_object(g.Box([0.14 * L, 1.12 * L, 0.42 * L]), _phong(COLOURS["body"]))
        alidade[side].set_transform(_transform(body, p2 + sgn * d2 * 0.58 * L - d1 * 0.5 * L))
    tele["trunnion"].set_object(g.Cylinder(1.05 * L, radius=0.07 * L), _phong(COLOURS["telescope"]))
    tele["trunnion"].set_transform(_y_to(d2, p2))
    strut = pl - p2
    if np.linalg.norm(strut) > 0.05 * L:        # the laser's offset from the trunnion
        tele["strut"].set_object(g.Cylinder(float(np.linalg.norm(strut)), radius=0.05 * L),
                                 _phong(COLOURS["telescope"]))
        tele["strut"].set_transform(_y_to(strut, 0.5 * (p2 + pl)))
    tele["tube"].set_object(g.Cylinder(0.95 * L, radius=0.13 * L), _phong(COLOURS["telescope"]))
    tele["tube"].set_transform(_y_to(dl, pl))


def draw_aimed(vis, theo: Theodolite, result, *, face: int = 1, exaggerate: float = 1.0,
               animate: bool = True, prefix: str = "ntheo",
               visuals: list[UrdfVisual] | None = None) -> SceneInfo:
    """Draw the instrument aimed at targets into a ``meshcat.Visualizer``.

    Draws (see the module docstring for paths and colours) the display
    instrument (``theo`` or its exaggerated copy, in metres) posed at the first
    target, the vertical, horizontal and laser axis lines (the last two carried
    by the moving parts), one beam per target from the moved laser point
    P = g(PL) (eq. 10) to the target, target spheres coloured by status, and a
    meshcat animation turning the instrument from home to each target in turn.
    With ``visuals`` (:func:`urdf_visuals`) the body is the URDF's own visual
    geometry instead of the generic pedestal, alidade and telescope: each
    visual is drawn under the node of its part at its home placement (a
    cylinder turned by :data:`Y_TO_Z`, three.js cylinders running along y), so
    with ``exaggerate == 1`` its world placement at theta is Pinocchio's.
    It also hides meshcat's axes, lays the grid under the scene, sets the
    background and places the camera so the whole scene is framed.

    Args:
        vis: A ``meshcat.Visualizer`` (the root one: camera and background paths are absolute).
        theo: The true instrument (any unit).
        result: :class:`~ntheo_pin.aiming.AimResult` of ``theo`` (rows = targets,
            ``targets`` and angles in ``theo``'s unit and radians).
        face: Face asked for when aiming, 1 or 2 (checked; the display copy is
            re-aimed on each row's own face).
        exaggerate: Display factor for deviations from the orthogonal ideal
            (:func:`exaggerated_instrument`); 1 draws the true instrument.
        animate: Send the animation.
        prefix: meshcat path of the scene root.
        visuals: URDF visual primitives in ``theo``'s frame [m] (``theo`` then is
            the chain's ``lines``); with ``exaggerate != 1`` they are carried by
            the exaggerated motion (display only, noted in ``notes``).

    Returns:
        :class:`SceneInfo` with the world coordinates of what was drawn.

    Raises:
        NTheoError: empty result or more than :data:`MAX_TARGETS` rows, face not
            1 or 2, bad exaggeration factor.
    """
    import meshcat.geometry as g
    from meshcat.animation import Animation

    if len(result) == 0:
        raise NTheoError("nothing to show: no targets")
    if len(result) > MAX_TARGETS:
        raise NTheoError(f"{len(result)} targets: the viewer draws at most {MAX_TARGETS} "
                         "(one meshcat object each); select a subset")
    if face not in (1, 2):
        raise NTheoError(f"face must be 1 or 2, got {face!r}")
    exaggerate = float(exaggerate)
    mpu = theo.metres_per_unit
    true_m = theo.in_unit("m")
    display = true_m if exaggerate == 1.0 else exaggerated_instrument(theo, exaggerate)
    targets = np.asarray(result.targets, dtype=float) * mpu                 # [m]
    reached = np.asarray(result.status == "ok")
    theta, hit = _display_angles(display, targets, result, exaggerate)
    P, V = display.forward(theta)                                           # (M, 3) [m]
    dist = np.linalg.norm(targets - P, axis=1)
    ends = np.where(reached[:, None], targets, P + V * dist[:, None])
    notes: list[str] = []
    if np.any(reached & ~hit):
        notes.append(f"{int(np.count_nonzero(reached & ~hit))} target(s) reached by the true "
                     "instrument could not be aimed by the exaggerated copy: their beams run "
                     "straight from the drawn laser point to the target")
    if visuals and exaggerate != 1.0:
        notes.append("URDF visuals are drawn at true size, moved by the exaggerated axes")

    C, w1, w2, vl = nearest_orthogonal(display)
    pts = np.concatenate([targets, P, C[None]])
    span = float(np.max(np.linalg.norm(pts - C, axis=1)))
    offsets = max(float(np.linalg.norm(_line_foot(a.direction, a.point, C) - C))
                  for a in (display.vertical, display.horizontal, display.laser))
    L = max(0.06 * span, 2.2 * offsets, 0.05)       # body size [m]

    R_root = _rotation_to(w1, np.array([0.0, 0.0, 1.0]))
    body_pts = C + L * np.array([1.9 * w1, -1.9 * w1, 1.5 * w2, -1.5 * w2])
    pts = np.concatenate([pts, body_pts] + [_visual_extent(v) for v in visuals or []])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    c_scene = 0.5 * (lo + hi)
    T_root = _transform(R_root, -R_root @ c_scene)
    root = vis[prefix]
    root.delete()
    root.set_transform(T_root)

    # ---- instrument (home pose geometry; parents carry the motion)
    p1 = _line_foot(display.vertical.direction, display.vertical.point, C)
    p2 = _line_foot(display.horizontal.direction, display.horizontal.point, C)
    pl = _line_foot(display.laser.direction, display.laser.point, C)
    d1, d2, dl = display.vertical.direction, display.horizontal.direction, display.laser.direction
    body = _frame(d2, d1)       # x along the horizontal axis, y along the vertical one
    inst = root["instrument"]
    base = inst["base"]
    alidade, tele = inst["alidade"], inst["alidade"]["telescope"]
    base["vertical_axis"].set_object(_line([p1 - d1 * 1.9 * L, p1 + d1 * 1.9 * L],
                                           COLOURS["vertical"]))
    alidade["horizontal_axis"].set_object(_line([p2 - d2 * 1.5 * L, p2 + d2 * 1.5 * L],
                                                COLOURS["horizontal"]))
    tele["laser_axis"].set_object(_line([pl - dl * 0.9 * L, pl + dl * 2.4 * L], COLOURS["laser"]))
    visual_paths: dict[str, str] = {}
    if visuals:
        nodes = {"base": base, "alidade": alidade, "telescope": tele}
        for k, v in enumerate(visuals):
            node = nodes[v.part]["urdf"][str(k)]
            node.set_object(_visual_geometry(v), _phong(v.colour))
            node.set_transform(v.home @ _transform(Y_TO_Z) if v.kind == "cylinder" else v.home)
            visual_paths[v.name] = node.path.lower()
    else:
        _draw_generic_body(base, alidade, tele, L, body, d1, d2, dl, p1, p2, pl)

    g1, g2 = _pose_transforms(display, theta[:1])
    alidade.set_transform(g1[0])
    tele.set_transform(g2[0])

    # ---- beams and targets
    r_t = max(0.022 * span, 0.02)
    for i in range(len(result)):
        colour = COLOURS["beam"] if reached[i] else COLOURS["beam_missed"]
        root["beams"][str(i)].set_object(_line([P[i], ends[i]], colour))
        sph = root["targets"][str(i)]
        sph.set_object(g.Sphere(r_t), _phong(COLOURS["reached" if reached[i] else "not_reached"]))
        sph.set_transform(_transform(p=targets[i]))

    # ---- animation
    frames = _animation_angles(theta[:MAX_ANIMATED])
    duration = len(frames) / ANIMATION_FPS
    if animate:
        anim = Animation(default_framerate=ANIMATION_FPS)
        G1, G2 = _pose_transforms(display, frames)
        for k in range(len(frames)):
            with anim.at_frame(vis, k) as fr:
                fr[prefix]["instrument"]["alidade"].set_transform(G1[k])
                fr[prefix]["instrument"]["alidade"]["telescope"].set_transform(G2[k])
        vis.set_animation(anim, play=True, repetitions=1000)

    # ---- world, camera
    vis["/Axes"].set_property("visible", False)
    vis["/Background"].set_property("top_color", list(BACKGROUND_TOP))
    vis["/Background"].set_property("bottom_color", list(BACKGROUND_BOTTOM))
    ground = float(min(((R_root @ (pts - c_scene).T)[2]).min(), -1.6 * L)) - 0.05 * span
    world_pts = (R_root @ (pts - c_scene).T).T
    extent = float(np.max(np.linalg.norm(world_pts, axis=1)))
    grid_scale = max(1.0, extent / 8.0)             # meshcat's grid is 20 m x 20 m
    vis["/Grid"].set_transform(_transform(np.eye(3) * grid_scale, np.array([0.0, 0.0, ground])))
    view_dir = _unit(np.array([1.0, -1.7, 0.7]))
    dist = _fit_distance(world_pts, view_dir, pad=r_t + 0.3 * L)
    cam = view_dir * dist
    vis["/Cameras/default"].set_transform(np.eye(4))
    cam_obj = vis["/Cameras/default/rotated/<object>"]
    # the camera's parent "rotated" is Rx(+90 deg): world (x, y, z) is local (x, z, -y)
    cam_obj.set_property("position", [float(cam[0]), float(cam[2]), float(-cam[1])])
    cam_obj.set_property("far", float(max(100.0, 4.0 * (dist + extent))))   # default 100 m

    def to_world(x: np.ndarray) -> np.ndarray:
        return (R_root @ (np.asarray(x) - c_scene).T).T

    return SceneInfo(T_world_instrument=T_root, targets_world=to_world(targets), reached=reached,
                     beam_start_world=to_world(P), beam_end_world=to_world(ends),
                     target_radius=r_t, camera_world=cam, body_size=L, display=display,
                     display_theta=theta, duration=duration, notes=notes,
                     visual_paths=visual_paths)


def _fit_distance(points: np.ndarray, view_dir: np.ndarray, *, pad: float,
                  aspect: float = 4.0 / 3.0, fill: float = 0.9) -> float:
    """Smallest camera distance along ``view_dir`` framing ``points`` (N, 3) [m].

    The camera sits at ``d * view_dir`` looking at the origin, +z up, with
    meshcat's vertical field of view :data:`CAMERA_FOV_DEG`; every point, grown
    by ``pad``, must project within ``fill`` of the half-width and half-height
    of a viewport of the given ``aspect`` (width / height).  Found by bisection.
    """
    f = -_unit(view_dir)
    r = _unit(np.cross(f, [0.0, 0.0, 1.0]))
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


# ----------------------------------------------------------------------------- server
def _loopback_application_class():
    import tornado.web

    class _LoopbackApplication(tornado.web.Application):
        """tornado Application whose ``listen`` binds 127.0.0.1 only and remembers its servers."""

        def listen(self, port, address=None, **kwargs):  # noqa: D401
            if address not in (None, "127.0.0.1"):
                raise NTheoError(f"refusing to listen on {address!r}: 127.0.0.1 only")
            server = super().listen(port, address="127.0.0.1", **kwargs)
            self.__dict__.setdefault("_ntheo_servers", []).append(server)
            return server

    return _LoopbackApplication


class LocalMeshcatServer:
    """meshcat's websocket/zmq bridge in a background thread, on 127.0.0.1 only.

    Use as a context manager::

        with LocalMeshcatServer() as server:
            vis = server.visualizer()
            ...
            html = vis.static_html()

    Attributes (after :meth:`start`):
        web_url: ``http://127.0.0.1:<port>/static/`` page to open in a browser.
        zmq_url: ``tcp://127.0.0.1:<port>`` of the command socket.
    """

    def __init__(self) -> None:
        self.web_url: str | None = None
        self.zmq_url: str | None = None
        self._thread: threading.Thread | None = None
        self._bridge = None
        self._error: BaseException | None = None
        self._ready = threading.Event()
        self._windows: list = []

    def start(self) -> "LocalMeshcatServer":
        """Start the bridge thread; return when both ports are listening.

        Raises:
            NTheoError: the bridge could not start (e.g. no free port).
        """
        self._thread = threading.Thread(target=self._run, name="ntheo-meshcat", daemon=True)
        self._thread.start()
        self._ready.wait(30.0)
        if self._error is not None or self.web_url is None:
            raise NTheoError(f"cannot start the meshcat server: {self._error}")
        return self

    def _run(self) -> None:
        loop = asyncio.new_event_loop()
        asyncio.set_event_loop(loop)
        try:
            from meshcat.servers.zmqserver import ZMQWebSocketBridge
            app_cls = _loopback_application_class()

            class _Bridge(ZMQWebSocketBridge):
                def make_app(self):
                    app = super().make_app()
                    app.__class__ = app_cls
                    return app

            bridge = _Bridge(host="127.0.0.1")
            self._bridge = bridge
            self.zmq_url = bridge.zmq_url
            self.web_url = bridge.web_url
        except BaseException as exc:  # reported by start()
            self._error = exc
            self._ready.set()
            loop.close()
            return
        self._ready.set()
        try:
            bridge.ioloop.start()
        finally:
            for server in bridge.app.__dict__.get("_ntheo_servers", []):
                server.stop()
            try:
                bridge.zmq_stream.close()
            except Exception:
                pass
            try:
                bridge.zmq_socket.unbind(bridge.zmq_url)
            except Exception:
                pass
            bridge.zmq_socket.close(linger=0)     # zmq's I/O thread releases the port shortly
            for ws in list(bridge.websocket_pool):
                ws.close()
            loop.run_until_complete(asyncio.sleep(0))
            loop.close()

    def visualizer(self):
        """A ``meshcat.Visualizer`` connected to this server (prints nothing)."""
        import meshcat
        from meshcat.visualizer import ViewerWindow

        class _QuietWindow(ViewerWindow):
            def __init__(self, zmq_url: str, web_url: str) -> None:
                self.server_proc = None
                self.zmq_url = zmq_url
                self.web_url = web_url
                self.connect_zmq()

            def close(self) -> None:
                self.zmq_socket.close(linger=0)

        window = _QuietWindow(self.zmq_url, self.web_url)
        self._windows.append(window)
        return meshcat.Visualizer(window=window)

    def stop(self) -> None:
        """Close client sockets, stop the loop, join the thread (idempotent)."""
        for w in self._windows:
            try:
                w.close()
            except Exception:
                pass
        self._windows.clear()
        if self._bridge is not None and self._thread is not None and self._thread.is_alive():
            self._bridge.ioloop.add_callback(self._bridge.ioloop.stop)
            self._thread.join(10.0)
        self._bridge = None

    def __enter__(self) -> "LocalMeshcatServer":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


# ----------------------------------------------------------------------------- pages
def scene_html(theo: Theodolite, result, *, face: int = 1, exaggerate: float = 1.0,
               visuals: list[UrdfVisual] | None = None) -> tuple[str, SceneInfo]:
    """Self-contained HTML page of the aimed scene (meshcat's ``static_html()``).

    The page inlines meshcat's viewer script and the scene commands (as
    ``data:`` URIs), so it loads nothing from the network.

    Returns:
        ``(html, info)``; see :func:`draw_aimed`.
    """
    with LocalMeshcatServer() as server:
        vis = server.visualizer()
        info = draw_aimed(vis, theo, result, face=face, exaggerate=exaggerate, visuals=visuals)
        html = vis.static_html()
    return html, info


def write_page(path: str | os.PathLike, theo: Theodolite, result, *, face: int = 1,
               exaggerate: float = 1.0, visuals: list[UrdfVisual] | None = None) -> SceneInfo:
    """Write the self-contained page of :func:`scene_html` to ``path`` atomically.

    Raises:
        NTheoError: as :func:`draw_aimed`, or the file cannot be written (nothing is left behind).
    """
    from .io import atomic_write_text
    html, info = scene_html(theo, result, face=face, exaggerate=exaggerate, visuals=visuals)
    try:
        atomic_write_text(path, html)
    except OSError as exc:
        raise NTheoError(f"cannot write {os.fspath(path)}: {exc.strerror or exc}") from exc
    return info


def write_demo_page(path: str | os.PathLike | None = None) -> str:
    """Page of the paper's instrument aimed (face 1) at ``ntheo_pin.cli.DEMO_TARGETS_MM``.

    Drawn with :data:`DEMO_EXAGGERATE` so the deviations are visible.

    Args:
        path: Output file (default ``ntheo-demo.html`` in the current directory).

    Returns:
        The path written.
    """
    from .cli import DEMO_TARGETS_MM
    theo = Theodolite.paper()
    res = theo.aim(DEMO_TARGETS_MM, face=1)
    out = os.fspath(path) if path is not None else "ntheo-demo.html"
    write_page(out, theo, res, face=1, exaggerate=DEMO_EXAGGERATE)
    return out


def serve(theo: Theodolite, result, *, face: int = 1, exaggerate: float = 1.0,
          visuals: list[UrdfVisual] | None = None, announce: Callable[[str], None] = print,
          stop: threading.Event | None = None) -> SceneInfo:
    """Draw the scene in a live meshcat server on 127.0.0.1 and serve until interrupted.

    Args:
        announce: Called once with the page URL when the scene is ready.
        stop: Optional event that ends serving when set (Ctrl-C always does).

    Returns:
        The :class:`SceneInfo` of the drawn scene, after the server stopped.
    """
    server = LocalMeshcatServer().start()
    try:
        vis = server.visualizer()
        info = draw_aimed(vis, theo, result, face=face, exaggerate=exaggerate, visuals=visuals)
        announce(server.web_url)
        ev = stop or threading.Event()
        try:
            while not ev.wait(0.5):
                pass
        except KeyboardInterrupt:
            pass
        return info
    finally:
        server.stop()
