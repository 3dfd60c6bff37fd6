"""A robot's own visual geometry in meshcat, aiming its head: the ``ntheo view --urdf`` scene.

Everything is drawn in the model's world frame (the URDF root, or the
free-flyer's world; ROS's z up), with no re-centring or rotation, so the
scene can be layered with a ``pinocchio.visualize.MeshcatVisualizer`` one.

Loading (:func:`visual_model`): Pinocchio's visual ``GeometryModel``
(``pin.buildGeomFromUrdfString(model, text, VISUAL, package_dirs=...)``) of
the chain's own model.  Every ``<visual>`` mesh is first resolved
(:func:`ntheo_pin.robot.urdf_read.resolve_mesh_filename`: ``package://``
through the given folders, the URDF's folder, the share folder of an
installed example-robot-data and ``ROS_PACKAGE_PATH``; relative names against
the URDF's folder); a mesh that cannot be found is a
:class:`MeshNotFoundWarning` naming file, line, link and file name, and its
visual is left out (Pinocchio would refuse the whole robot).

Which mesh files are read (their bytes go into the page): a
``package://NAME/...`` mesh only inside NAME's folder, and a relative one only
inside the URDF's folder tree, both after resolving ``..`` and symbolic links;
an absolute name (``/abs/x.stl``, ``file:///abs/x.stl``) as written.  Any other
mesh, and a mesh file larger than :data:`MAX_MESH_BYTES`, is a
:class:`MeshRefusedWarning` and not drawn (``allow_outside=True``, the command
line's ``--allow-mesh-outside``, lifts the folder rule, not the size limit).

Scene layout (meshcat paths)::

    ntheo_robot/robot/<geom>          placement oMg of geometry object <geom> (animated)
    ntheo_robot/robot/<geom>/shape    the mesh or primitive, with its static scale / turn
    ntheo_robot/ray                   the camera frame (animated), a line along the ray
    ntheo_robot/beams/<i>             the beam at the aimed q_i: ray origin to target i
                                      (any other row: along the ray, as far as its target)
    ntheo_robot/targets/<i>           sphere, coloured by status (reached = ``ok``)

Two levels per geometry because meshcat animation tracks keep position and
quaternion only: a scale on the animated node would be lost.
"""

from __future__ import annotations

import math
import os
import re
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol, cast

import meshcat.geometry as g
import numpy as np
import pinocchio as pin
from lxml import etree
from meshcat.animation import Animation

from ..errors import ViewerError
from ..robot.packages import missing_package_hint, package_roots
from ..robot.urdf_read import example_robot_data_share, parse_root, read_robot_file, resolve_mesh_filename
from ..solve.result import AimResult
from .scene import (
    ANIMATION_FPS,
    BACKGROUND_BOTTOM,
    BACKGROUND_TOP,
    COLOURS,
    MAX_ANIMATED,
    MAX_TARGETS,
    Y_TO_Z,
    animation_angles,
    fit_distance,
    transform,
    unit,
)

if TYPE_CHECKING:
    import meshcat

    from ..robot.chain import ChainAimer

__all__ = [
    "MeshNotFoundWarning",
    "MeshRefusedWarning",
    "MAX_MESH_BYTES",
    "RobotScene",
    "visual_model",
    "draw_robot_aimed",
    "example_robot_data_share",
    "mesh_search_dirs",
    "mesh_refusal",
    "pose_frames",
    "beam_segments",
    "framed_points",
]


class MeshNotFoundWarning(UserWarning):
    """A ``<visual>`` mesh of the URDF could not be found; that visual is not drawn."""


class MeshRefusedWarning(MeshNotFoundWarning):
    """A ``<visual>`` mesh outside its package (or the URDF's folder), or too large: not drawn."""


#: Largest mesh file read [bytes] (the meshes of example-robot-data are under 10 MB).
MAX_MESH_BYTES = 128 << 20


def _inside(path: str, folder: str) -> bool:
    """True when ``path`` is ``folder`` or below it (both already real paths)."""
    try:
        return os.path.commonpath([path, folder]) == folder
    except ValueError:  # different drives
        return False


def mesh_refusal(name: str, found: str, urdf: str, dirs: Sequence[str], allow_outside: bool = False) -> str | None:
    """Why the resolved mesh ``found`` (written ``name`` in ``urdf``) is not read, or None.

    ``package://NAME/...`` must lie in a folder that is package NAME's
    (:func:`ntheo_pin.robot.packages.package_roots` of ``dirs``: ``NAME=DIR``,
    ``DIR/NAME``, ``ROS_PACKAGE_PATH``, a ``package.xml`` naming it), a relative name in the URDF's folder,
    after ``..`` and symbolic links are resolved; absolute names are allowed.
    """
    real = os.path.realpath(found)
    try:
        size = os.stat(real).st_size
    except OSError as exc:
        return f"cannot read it: {exc.strerror or exc}"
    if size > MAX_MESH_BYTES:
        return f"{size} bytes, larger than the limit of {MAX_MESH_BYTES} bytes for mesh files"
    if allow_outside:
        return None
    if name.startswith("package://"):
        pkg = name[len("package://") :].lstrip("/").split("/", 1)[0]
        roots = [os.path.realpath(d) for d in package_roots(pkg, dirs)] if pkg else []
        if pkg and any(_inside(real, r) for r in roots):
            return None
        return (
            f"resolves to {real!r}, outside the folder of package '{pkg}' (after '..' and "
            f"symbolic links; {_ALLOW} reads it)"
        )
    bare = name[len("file://") :] if name.startswith("file://") else name
    if os.path.isabs(bare):
        return None
    base = os.path.realpath(os.path.dirname(os.path.abspath(urdf)))
    if _inside(real, base):
        return None
    return (
        f"resolves to {real!r}, outside the URDF's folder {base!r} (after '..' and symbolic links; {_ALLOW} reads it)"
    )


_ALLOW = "--allow-mesh-outside"


@dataclass
class RobotScene:
    """What :func:`draw_robot_aimed` drew, in the model's world frame [m].

    Attributes:
        paths: geometry name -> meshcat path of its placement node.
        skipped: names of visuals not drawn, with the reason.
        ray_origin: (M, 3) ray origin at each aimed configuration; beam_end: (M, 3)
            where its drawn beam ends (:func:`beam_segments`).
        targets: (M, 3); reached: (M,) bool.
        camera: (3,) camera position (it looks at the origin).
        duration: animation length [s].
        notes: what was drawn other than asked.
    """

    paths: dict
    skipped: list
    ray_origin: np.ndarray
    beam_end: np.ndarray
    targets: np.ndarray
    reached: np.ndarray
    camera: np.ndarray
    duration: float
    notes: list[str] = field(default_factory=list)


def mesh_search_dirs(urdf: str, package_dirs: Iterable[str] = ()) -> list[str]:
    """Folders searched for ``package://`` meshes.

    The given ones, the URDF's folder and its parents (a package's ``robots/x.urdf`` sits two levels
    below the share folder), then example-robot-data's share folder.
    """
    out = [os.fspath(d) for d in package_dirs]
    d = os.path.dirname(os.path.abspath(urdf))
    for _ in range(4):
        out.append(d)
        d = os.path.dirname(d)
    share = example_robot_data_share()
    if share:
        out.append(share)
    return out


def visual_model(
    chain: ChainAimer | PosedRobot, urdf: str, package_dirs: Iterable[str] = (), *, allow_outside: bool = False
) -> tuple[pin.GeometryModel, list[str]]:
    """Pinocchio's visual GeometryModel of ``chain.model`` from ``urdf``; missing meshes warned.

    Args:
        chain: :class:`~ntheo_pin.robot.chain.ChainAimer` whose model is drawn.
        urdf: Path of its URDF (or xacro) file.
        package_dirs: Extra folders searched for ``package://`` meshes.
        allow_outside: Read meshes outside their package or the URDF's folder too.

    Returns:
        ``(geometry_model, notes)``; each missing mesh also issues a
        :class:`MeshNotFoundWarning`, each refused one a :class:`MeshRefusedWarning`.
    """
    urdf = os.fspath(urdf)
    dirs = mesh_search_dirs(urdf, package_dirs)
    data, label = read_robot_file(urdf, package_dirs)  # a xacro expanded again
    root, _ = parse_root(data, label)
    notes = []
    share = example_robot_data_share()
    for link in root.findall("link"):
        for vis in link.findall("visual"):
            mesh = vis.find("geometry/mesh")
            if mesh is None:
                continue
            name = mesh.get("filename", "")
            found = resolve_mesh_filename(name, urdf, dirs)
            why = None if found is None else mesh_refusal(name, found, urdf, dirs, allow_outside)
            if found is None or why is not None:
                where = f"{label}:{mesh.sourceline}: link '{link.get('name')}': mesh '{name}'"
                if found is None:
                    warning: MeshNotFoundWarning = MeshNotFoundWarning(
                        f"{where} not found (searched: --package-dir, the URDF's folder, "
                        "example-robot-data); visual not drawn"
                        + (missing_package_hint(name, share is not None) if name.startswith("package://") else "")
                    )
                else:
                    warning = MeshRefusedWarning(f"{where} {why}; visual not drawn")
                warnings.warn(warning, stacklevel=2)
                notes.append(str(warning))
                link.remove(vis)
            else:
                mesh.set("filename", found)
    text = etree.tostring(root, encoding="unicode")
    try:
        geom = pin.buildGeomFromUrdfString(chain.model, text, pin.GeometryType.VISUAL, package_dirs=dirs)
    except (ValueError, RuntimeError) as exc:
        raise ViewerError(f"{urdf}: Pinocchio cannot load the visual geometry: {exc}") from exc
    return geom, notes


def _colour(rgba) -> tuple[int, float]:
    r, gr, b = (int(round(255 * min(max(float(c), 0.0), 1.0))) for c in rgba[:3])
    return (r << 16) | (gr << 8) | b, float(rgba[3])


def _shape(obj):
    """(meshcat geometry, static 4x4 transform) of a GeometryObject, or (None, reason)."""
    path = obj.meshPath or ""
    ext = os.path.splitext(path)[1].lower()
    S = np.diag(np.r_[np.asarray(obj.meshScale, dtype=float), 1.0])
    loaders = {".stl": g.StlMeshGeometry, ".dae": g.DaeMeshGeometry, ".obj": g.ObjMeshGeometry}
    if ext in loaders and os.path.isfile(path):
        return loaders[ext].from_file(path), S
    geo, kind = obj.geometry, type(obj.geometry).__name__
    if kind == "Box":
        return g.Box((2.0 * np.asarray(geo.halfSide)).tolist()), S
    if kind == "Sphere":
        return g.Sphere(float(geo.radius)), S
    if kind in ("Cylinder", "Capsule"):
        return g.Cylinder(2.0 * float(geo.halfLength), float(geo.radius)), S @ transform(Y_TO_Z)
    return None, f"cannot draw {kind} {path}".strip()


def _draw_geometries(vis, gmodel, prefix: str) -> tuple[dict, list]:
    paths, skipped = {}, []
    for i, obj in enumerate(gmodel.geometryObjects):
        try:
            geo, extra = _shape(obj)
        except (OSError, ValueError, UnicodeDecodeError) as exc:
            geo, extra = None, f"cannot read {obj.meshPath}: {exc}"
        if geo is None:
            skipped.append((obj.name, extra))
            continue
        colour, alpha = _colour(obj.meshColor)
        mat = g.MeshPhongMaterial(
            color=colour, reflectivity=0.3, **({"transparent": True, "opacity": alpha} if alpha < 1 else {})
        )
        path = f"{prefix}/robot/{re.sub(r'[^A-Za-z0-9_.-]', '_', obj.name)}"
        vis[path]["shape"].set_object(geo, mat)
        vis[path]["shape"].set_transform(extra)
        paths[i] = path
    return paths, skipped


class PosedRobot(Protocol):
    """What the viewer reads of a robot drawn at given poses (``draw_robot_aimed(poses=...)``).

    A :class:`~ntheo_pin.robot.chain.ChainAimer` is one; so is any object with
    these members (the whole-body gaze page draws its full model this way).
    """

    @property
    def model(self) -> pin.Model:
        """Pinocchio model (metres)."""

    @property
    def data(self) -> pin.Data:
        """Its data."""

    @property
    def frame_id(self) -> int:
        """Frame of the ray."""

    @property
    def beam(self) -> np.ndarray:
        """``(3,)`` unit beam direction in that frame."""


def _placements(chain, gmodel, q) -> tuple[list, np.ndarray]:
    data = chain.data  # created once per chain (its size grows as nv**3)
    gdata = pin.GeometryData(gmodel)
    pin.forwardKinematics(chain.model, data, q)
    pin.updateGeometryPlacements(chain.model, data, gmodel, gdata)
    M = pin.updateFramePlacement(chain.model, data, chain.frame_id)
    return [gdata.oMg[i].homogeneous.copy() for i in range(gmodel.ngeoms)], M.homogeneous.copy()


def draw_robot_aimed(
    vis: meshcat.Visualizer,
    chain: ChainAimer | PosedRobot,
    result: AimResult,
    gmodel: pin.GeometryModel,
    *,
    prefix: str = "ntheo_robot",
    animate: bool = True,
    poses: np.ndarray | None = None,
) -> RobotScene:
    # long: robot, ray, beams, targets, animation and camera in one scene
    """Draw the robot posed at the first aimed configuration, beams, targets and the head turning.

    Args:
        vis: A ``meshcat.Visualizer`` (the root one: camera paths are absolute).
        chain: :class:`~ntheo_pin.robot.chain.ChainAimer`.
        result: Its :class:`~ntheo_pin.solve.result.AimResult` (with ``q``).
        gmodel: Visual GeometryModel of ``chain.model`` (:func:`visual_model`).
        prefix: meshcat path under which the scene is drawn.
        animate: Add the animation of the head turning (or of ``poses``).
        poses: ``(F, nq)`` configurations to animate, one per frame (a whole-body
            motion, :func:`pose_frames`); default the head turning from its angles
            in q to each target.  With poses, only ``chain.model``, ``frame_id``
            and ``beam`` are read (any posed robot), and ``result`` needs ``q``,
            ``targets`` and ``status``.

    Raises:
        ViewerError: empty result, too many rows, a result without configurations.
    """
    if len(result) == 0:
        raise ViewerError("nothing to show: no targets")
    if len(result) > MAX_TARGETS:
        raise ViewerError(f"{len(result)} targets: the viewer draws at most {MAX_TARGETS}")
    if result.q is None:
        raise ViewerError("the result has no configurations (aim with a ChainAimer)")
    root = vis[prefix]
    root.delete()
    paths, skipped = _draw_geometries(vis, gmodel, prefix)
    Q = np.asarray(result.q, dtype=float)
    oMg, oMf = _placements(chain, gmodel, Q[0])
    for i, path in paths.items():
        vis[path].set_transform(oMg[i])
    targets = np.asarray(result.targets, dtype=float)
    reached = np.asarray(result.status == "ok")
    origins, ends = beam_segments(chain, gmodel, Q, targets)
    body = np.concatenate([np.array([M[:3, 3] for M in oMg]).reshape(-1, 3), origins[:1], np.zeros((1, 3))])
    size = max(float(np.max(np.linalg.norm(body, axis=1))), 0.3)  # the robot's reach [m]
    span_i = np.linalg.norm(ends - origins, axis=1)
    span = min(float(np.max(span_i)), 4.0 * size)
    root["ray"].set_transform(oMf)
    root["ray"]["line"].set_object(
        g.Line(
            g.PointsGeometry(np.array([[0, 0, 0], 0.25 * span * chain.beam], dtype=np.float32).T),
            g.LineBasicMaterial(color=COLOURS["laser"]),
        )
    )
    r_t = max(0.015 * span, 0.02)
    for i in range(len(result)):
        colour = COLOURS["beam"] if reached[i] else COLOURS["beam_missed"]
        # a strip through a point near the robot: a far end behind the first camera would
        # hide the whole line (three.js), the part near the robot stays drawn
        near = origins[i] + min(1.0, 3.0 * size / max(span_i[i], 1e-9)) * (ends[i] - origins[i])
        root["beams"][str(i)].set_object(
            g.Line(
                g.PointsGeometry(np.array([origins[i], near, ends[i]], dtype=np.float32).T),
                g.LineBasicMaterial(color=colour),
            )
        )
        sph = root["targets"][str(i)]
        sph.set_object(
            g.Sphere(r_t),
            g.MeshPhongMaterial(color=COLOURS["reached" if reached[i] else "not_reached"], reflectivity=0.3),
        )
        sph.set_transform(transform(p=targets[i]))
    if poses is None:  # animation: the head turning from its angles in q to each target in turn
        chain = cast("ChainAimer", chain)  # without poses the caller passes a chain (docstring)
        head0 = chain.head_angles(Q[0])
        stops = np.asarray(result.theta[:MAX_ANIMATED], dtype=float)
        frames = animation_angles(stops - head0) + head0 if len(stops) else np.zeros((0, 2))
        moved = set()
        for j in chain.joint_ids:
            moved.update(chain.model.subtrees[j])
        tracks = [i for i in paths if gmodel.geometryObjects[i].parentJoint in moved]
        qs = [chain.with_head(Q[0], th) for th in frames]
    else:
        qs, tracks = list(np.asarray(poses, dtype=float)), list(paths)
    duration = len(qs) / ANIMATION_FPS
    if animate and len(qs):
        anim = Animation(default_framerate=ANIMATION_FPS)
        for k, qk in enumerate(qs):
            oMg_k, oMf_k = _placements(chain, gmodel, qk)
            with anim.at_frame(vis, k) as fr:
                for i in tracks:
                    fr[paths[i]].set_transform(oMg_k[i])
                fr[prefix]["ray"].set_transform(oMf_k)
        vis.set_animation(anim, play=True, repetitions=1000)
    cam = _camera(vis, framed_points(body, origins, ends, targets, size), r_t)
    notes = [f"visual '{n}' not drawn: {why}" for n, why in skipped]
    return RobotScene(
        paths={gmodel.geometryObjects[i].name: p for i, p in paths.items()},
        skipped=skipped,
        ray_origin=origins,
        beam_end=ends,
        targets=targets,
        reached=reached,
        camera=cam,
        duration=duration,
        notes=notes,
    )


def pose_frames(model: pin.Model, q_start: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """``(F, nq)`` animation frames.

    From ``q_start`` to each configuration of ``Q (M, nq)`` in turn (the first ``MAX_ANIMATED`` of
    the scene module), holding at each.

    The timing of :func:`~ntheo_pin.viz.scene.animation_angles` (smoothstep moves, holds),
    along Pinocchio's ``interpolate`` (free-flyer and continuous joints included).
    """
    Q = np.asarray(Q, dtype=float)[:MAX_ANIMATED]
    stops = [np.asarray(q_start, dtype=float)] + list(Q)
    # the smoothstep parameter of each frame: animation_angles of a 0 -> 1 ramp per move
    ramp = animation_angles(np.array([[float(k + 1), 0.0] for k in range(len(Q))]))[:, 0]
    out = []
    for s in ramp:
        k = min(int(math.floor(s)), len(Q) - 1) if len(Q) else 0
        a, b = stops[k], stops[min(k + 1, len(stops) - 1)]
        out.append(pin.interpolate(model, a, b, float(min(max(s - k, 0.0), 1.0))))
    return np.array(out)


def beam_segments(
    chain: ChainAimer | PosedRobot, gmodel: pin.GeometryModel, Q: np.ndarray, targets: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``(origins (M, 3), ends (M, 3))`` of the beam drawn for each row [m], world frame.

    The beam of the returned configuration ``Q[i]``: from the ray origin ``P``
    along the ray ``V`` (Pinocchio's forward kinematics) for the distance to the
    target, ``P + |T - P| V``.  On an ``ok`` row it ends at the target; on any
    other row it shows where the head really points (the best in-limit pointing).
    """
    origins, ends = np.empty((len(Q), 3)), np.empty((len(Q), 3))
    for i, q in enumerate(Q):
        M = _placements(chain, gmodel, q)[1]
        P, V = M[:3, 3], M[:3, :3] @ chain.beam
        origins[i], ends[i] = P, P + float(np.linalg.norm(targets[i] - P)) * V
    return origins, ends


def framed_points(
    body: np.ndarray, origins: np.ndarray, ends: np.ndarray, targets: np.ndarray, size: float, reach: float = 3.0
) -> np.ndarray:
    """Points the first camera frames: the robot and the targets within ``reach * size`` [m].

    A farther target (or beam end) is framed at ``reach * size`` from the origin
    along its direction, so the robot stays large in the page and the beams leave
    it towards the far targets (orbit or zoom out to see them).
    """
    pts = np.concatenate([targets, ends])
    n = np.linalg.norm(pts, axis=1)
    far = n > reach * size
    pts[far] *= (reach * size / n[far])[:, None]
    return np.concatenate([body, origins, pts])


def _camera(vis, pts: np.ndarray, pad: float) -> np.ndarray:
    """Background, grid on z = 0 (the URDF root's ground), camera framing ``pts``; position (3,)."""
    vis["/Background"].set_property("top_color", list(BACKGROUND_TOP))
    vis["/Background"].set_property("bottom_color", list(BACKGROUND_BOTTOM))
    vis["/Axes"].set_property("visible", True)
    view_dir = unit(np.array([1.3, -1.0, 0.55]))
    dist = fit_distance(pts, view_dir, pad=pad + 0.05)
    cam = view_dir * dist
    vis["/Cameras/default"].set_transform(np.eye(4))
    obj = vis["/Cameras/default/rotated/<object>"]
    obj.set_property("position", [float(cam[0]), float(cam[2]), float(-cam[1])])
    obj.set_property("far", float(max(100.0, 4.0 * dist)))
    return cam if math.isfinite(dist) else np.zeros(3)
