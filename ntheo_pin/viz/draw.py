"""Drawing an aimed N-theodolite into a meshcat ``Visualizer``.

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
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import meshcat.geometry as g
import numpy as np
from meshcat.animation import Animation

from ..core.geometry import point_foot
from ..errors import SolverError, ViewerError
from ..solve.options import check_face
from ..solve.result import AimResult
from ..theodolite import Theodolite
from .scene import (
    ANIMATION_FPS,
    BACKGROUND_BOTTOM,
    BACKGROUND_TOP,
    COLOURS,
    MAX_ANIMATED,
    MAX_TARGETS,
    Y_TO_Z,
    animation_angles,
    display_angles,
    exaggerated_instrument,
    fit_distance,
    frame,
    nearest_orthogonal,
    pose_transforms,
    rotation_to,
    transform,
    unit,
    y_to,
)
from .urdf_visuals import UrdfVisual, visual_extent, visual_geometry

if TYPE_CHECKING:
    import meshcat

    from ..core.types import ArrayLike

__all__ = ["SceneInfo", "draw_aimed"]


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


def line(points: ArrayLike, colour: int) -> g.Line:
    """A meshcat line through ``points`` (sequence of (3,) points [m]) in one colour (0xRRGGBB)."""
    return g.Line(g.PointsGeometry(np.asarray(points, dtype=np.float32).T), g.LineBasicMaterial(color=colour))


def phong(colour: int) -> g.MeshPhongMaterial:
    return g.MeshPhongMaterial(color=colour, reflectivity=0.3)


def draw_generic_body(
    base: meshcat.Visualizer,
    alidade: meshcat.Visualizer,
    tele: meshcat.Visualizer,
    L: float,
    body: np.ndarray,
    d1: np.ndarray,
    d2: np.ndarray,
    dl: np.ndarray,
    p1: np.ndarray,
    p2: np.ndarray,
    pl: np.ndarray,
) -> None:
    """Pedestal (fixed), alidade plate and arms, trunnion, strut and tube, home pose, size L [m]."""
    base["pedestal"].set_object(g.Cylinder(0.35 * L, radius=0.42 * L), phong(COLOURS["body"]))
    base["pedestal"].set_transform(y_to(d1, p1 - d1 * 1.35 * L))
    alidade["plate"].set_object(g.Box([1.3 * L, 0.16 * L, 0.55 * L]), phong(COLOURS["body"]))
    alidade["plate"].set_transform(transform(body, p1 - d1 * 1.08 * L))
    for side, sgn in (("arm_left", -1.0), ("arm_right", 1.0)):
        alidade[side].set_object(g.Box([0.14 * L, 1.12 * L, 0.42 * L]), phong(COLOURS["body"]))
        alidade[side].set_transform(transform(body, p2 + sgn * d2 * 0.58 * L - d1 * 0.5 * L))
    tele["trunnion"].set_object(g.Cylinder(1.05 * L, radius=0.07 * L), phong(COLOURS["telescope"]))
    tele["trunnion"].set_transform(y_to(d2, p2))
    strut = pl - p2
    if np.linalg.norm(strut) > 0.05 * L:  # the laser's offset from the trunnion
        tele["strut"].set_object(g.Cylinder(float(np.linalg.norm(strut)), radius=0.05 * L), phong(COLOURS["telescope"]))
        tele["strut"].set_transform(y_to(strut, 0.5 * (p2 + pl)))
    tele["tube"].set_object(g.Cylinder(0.95 * L, radius=0.13 * L), phong(COLOURS["telescope"]))
    tele["tube"].set_transform(y_to(dl, pl))


def _draw_instrument(root, display: Theodolite, C: np.ndarray, L: float, visuals: list[UrdfVisual] | None):
    """Axis lines and body (URDF visuals or the generic one) at home, under ``root/instrument``.

    Returns ``(alidade node, telescope node, visual name -> meshcat path)``.
    """
    p1 = point_foot(display.vertical.direction, display.vertical.point, C)
    p2 = point_foot(display.horizontal.direction, display.horizontal.point, C)
    pl = point_foot(display.laser.direction, display.laser.point, C)
    d1, d2, dl = display.vertical.direction, display.horizontal.direction, display.laser.direction
    body = frame(d2, d1)  # x along the horizontal axis, y along the vertical one
    inst = root["instrument"]
    base = inst["base"]
    alidade, tele = inst["alidade"], inst["alidade"]["telescope"]
    base["vertical_axis"].set_object(line([p1 - d1 * 1.9 * L, p1 + d1 * 1.9 * L], COLOURS["vertical"]))
    alidade["horizontal_axis"].set_object(line([p2 - d2 * 1.5 * L, p2 + d2 * 1.5 * L], COLOURS["horizontal"]))
    tele["laser_axis"].set_object(line([pl - dl * 0.9 * L, pl + dl * 2.4 * L], COLOURS["laser"]))
    visual_paths: dict[str, str] = {}
    if visuals:
        nodes = {"base": base, "alidade": alidade, "telescope": tele}
        for k, v in enumerate(visuals):
            node = nodes[v.part]["urdf"][str(k)]
            node.set_object(visual_geometry(v), phong(v.colour))
            node.set_transform(v.home @ transform(Y_TO_Z) if v.kind == "cylinder" else v.home)
            visual_paths[v.name] = node.path.lower()
    else:
        draw_generic_body(base, alidade, tele, L, body, d1, d2, dl, p1, p2, pl)

    return alidade, tele, visual_paths


def _animate(vis, prefix: str, display: Theodolite, frames: np.ndarray) -> None:
    """Meshcat animation: the moving parts posed at each row of ``frames`` (F, 2) [rad] (eq. 9)."""
    anim = Animation(default_framerate=ANIMATION_FPS)
    G1, G2 = pose_transforms(display, frames)
    for k in range(len(frames)):
        with anim.at_frame(vis, k) as fr:
            fr[prefix]["instrument"]["alidade"].set_transform(G1[k])
            fr[prefix]["instrument"]["alidade"]["telescope"].set_transform(G2[k])
    vis.set_animation(anim, play=True, repetitions=1000)


def _world_and_camera(
    vis, pts: np.ndarray, R_root: np.ndarray, c_scene: np.ndarray, L: float, span: float, r_t: float
) -> np.ndarray:
    """Hide the axes, set the background, lay the grid under the scene, frame it; camera (3,)."""
    vis["/Axes"].set_property("visible", False)
    vis["/Background"].set_property("top_color", list(BACKGROUND_TOP))
    vis["/Background"].set_property("bottom_color", list(BACKGROUND_BOTTOM))
    ground = float(min(((R_root @ (pts - c_scene).T)[2]).min(), -1.6 * L)) - 0.05 * span
    world_pts = (R_root @ (pts - c_scene).T).T
    extent = float(np.max(np.linalg.norm(world_pts, axis=1)))
    grid_scale = max(1.0, extent / 8.0)  # meshcat's grid is 20 m x 20 m
    vis["/Grid"].set_transform(transform(np.eye(3) * grid_scale, np.array([0.0, 0.0, ground])))
    view_dir = unit(np.array([1.0, -1.7, 0.7]))
    dist = fit_distance(world_pts, view_dir, pad=r_t + 0.3 * L)
    cam = view_dir * dist
    vis["/Cameras/default"].set_transform(np.eye(4))
    cam_obj = vis["/Cameras/default/rotated/<object>"]
    # the camera's parent "rotated" is Rx(+90 deg): world (x, y, z) is local (x, z, -y)
    cam_obj.set_property("position", [float(cam[0]), float(cam[2]), float(-cam[1])])
    cam_obj.set_property("far", float(max(100.0, 4.0 * (dist + extent))))  # default 100 m

    return cam


def draw_aimed(
    vis: meshcat.Visualizer,
    theo: Theodolite,
    result: AimResult,
    *,
    face: int = 1,
    exaggerate: float = 1.0,
    animate: bool = True,
    prefix: str = "ntheo",
    visuals: list[UrdfVisual] | None = None,
) -> SceneInfo:
    # long: body, beams, targets, animation and camera of one scene, in drawing order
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
        result: :class:`~ntheo_pin.solve.result.AimResult` of ``theo`` (rows = targets,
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
        ViewerError: empty result or more than :data:`MAX_TARGETS` rows, face not
            1 or 2, bad exaggeration factor.
    """
    if len(result) == 0:
        raise ViewerError("nothing to show: no targets")
    if len(result) > MAX_TARGETS:
        raise ViewerError(
            f"{len(result)} targets: the viewer draws at most {MAX_TARGETS} (one meshcat object each); select a subset"
        )
    try:
        check_face(face, (1, 2))  # the solvers' check and message (True, 1.0 refused)
    except SolverError as exc:
        raise ViewerError(str(exc)) from None
    exaggerate = float(exaggerate)
    mpu = theo.metres_per_unit
    true_m = theo.in_unit("m")
    display = true_m if exaggerate == 1.0 else exaggerated_instrument(theo, exaggerate)
    targets = np.asarray(result.targets, dtype=float) * mpu  # [m]
    reached = np.asarray(result.status == "ok")
    theta, hit = display_angles(display, targets, result, exaggerate)
    P, V = display.forward(theta)  # (M, 3) [m]
    dist = np.linalg.norm(targets - P, axis=1)
    ends = np.where(reached[:, None], targets, P + V * dist[:, None])
    notes: list[str] = []
    if np.any(reached & ~hit):
        notes.append(
            f"{int(np.count_nonzero(reached & ~hit))} target(s) reached by the true "
            "instrument could not be aimed by the exaggerated copy: their beams run "
            "straight from the drawn laser point to the target"
        )
    if visuals and exaggerate != 1.0:
        notes.append("URDF visuals are drawn at true size, moved by the exaggerated axes")

    C, w1, w2, vl = nearest_orthogonal(display)
    pts = np.concatenate([targets, P, C[None]])
    span = float(np.max(np.linalg.norm(pts - C, axis=1)))
    offsets = max(
        float(np.linalg.norm(point_foot(a.direction, a.point, C) - C))
        for a in (display.vertical, display.horizontal, display.laser)
    )
    L = max(0.06 * span, 2.2 * offsets, 0.05)  # body size [m]

    R_root = rotation_to(w1, np.array([0.0, 0.0, 1.0]))
    body_pts = C + L * np.array([1.9 * w1, -1.9 * w1, 1.5 * w2, -1.5 * w2])
    pts = np.concatenate([pts, body_pts] + [visual_extent(v) for v in visuals or []])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    c_scene = 0.5 * (lo + hi)
    T_root = transform(R_root, -R_root @ c_scene)
    root = vis[prefix]
    root.delete()
    root.set_transform(T_root)

    # ---- instrument (home pose geometry; parents carry the motion)
    alidade, tele, visual_paths = _draw_instrument(root, display, C, L, visuals)
    g1, g2 = pose_transforms(display, theta[:1])
    alidade.set_transform(g1[0])
    tele.set_transform(g2[0])

    # ---- beams and targets
    r_t = max(0.022 * span, 0.02)
    for i in range(len(result)):
        colour = COLOURS["beam"] if reached[i] else COLOURS["beam_missed"]
        root["beams"][str(i)].set_object(line([P[i], ends[i]], colour))
        sph = root["targets"][str(i)]
        sph.set_object(g.Sphere(r_t), phong(COLOURS["reached" if reached[i] else "not_reached"]))
        sph.set_transform(transform(p=targets[i]))

    # ---- animation
    frames = animation_angles(theta[:MAX_ANIMATED])
    duration = len(frames) / ANIMATION_FPS
    if animate:
        _animate(vis, prefix, display, frames)

    # ---- world, camera
    cam = _world_and_camera(vis, pts, R_root, c_scene, L, span, r_t)

    def to_world(x: np.ndarray) -> np.ndarray:
        return (R_root @ (np.asarray(x) - c_scene).T).T

    return SceneInfo(
        T_world_instrument=T_root,
        targets_world=to_world(targets),
        reached=reached,
        beam_start_world=to_world(P),
        beam_end_world=to_world(ends),
        target_radius=r_t,
        camera_world=cam,
        body_size=L,
        display=display,
        display_theta=theta,
        duration=duration,
        notes=notes,
        visual_paths=visual_paths,
    )
