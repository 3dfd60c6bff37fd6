"""A joint trajectory played in meshcat (instrument or robot), and its plot.

The plot shows the pointing error and the joint velocities against time.

:func:`draw_trajectory` draws the scene of the first sample with the existing
drawings (:func:`ntheo_pin.viz.draw.draw_aimed` for an instrument,
:func:`ntheo_pin.viz.robot.draw_robot_aimed` for a URDF chain), replaces their
beam and target marks by the target path (a polyline, when given) and a
meshcat animation in real time (:data:`FPS` frames per second of the
trajectory's own clock; at most :data:`MAX_FRAMES` frames, a longer motion is
played faster and noted): the moving parts posed at ``theta(t)`` (interpolated
linearly between samples), the ray carried by them.

Scene additions (meshcat paths)::

    <prefix>/track/path          the target path (line)
    ntheo/instrument/alidade/telescope/track_beam   the beam to the path's distance (instrument)

:func:`plot_trajectory` returns PNG bytes (matplotlib's Agg canvas, no pyplot).
Units: radians and seconds; the aimer's lengths (metres in meshcat).
"""

from __future__ import annotations

import io
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, cast

import meshcat.geometry as g
import numpy as np
import pinocchio as pin
from meshcat.animation import Animation

from ..errors import ViewerError
from ..solve.result import AimResult
from .draw import draw_aimed
from .robot import draw_robot_aimed
from .scene import COLOURS, pose_transforms
from .server import LocalMeshcatServer

if TYPE_CHECKING:
    import meshcat

    from ..core.instrument import Instrument
    from ..core.types import ArrayLike
    from ..robot.chain import ChainAimer
    from ..theodolite import Theodolite

__all__ = [
    "TrajectoryScene",
    "draw_trajectory",
    "trajectory_html",
    "serve_trajectory",
    "plot_trajectory",
    "FPS",
    "MAX_FRAMES",
]

#: Animation frames per second of the trajectory's clock.
FPS = 30
#: Most frames sent (a longer motion is played faster).
MAX_FRAMES = 900


@dataclass
class TrajectoryScene:
    """What :func:`draw_trajectory` drew: frame times [s] of the trajectory, the speed-up, notes."""

    frame_times: np.ndarray
    speedup: float
    notes: list[str] = field(default_factory=list)


def _frames(t: np.ndarray, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Frame times and angles (linear between samples) at FPS, at most MAX_FRAMES."""
    span = float(t[-1] - t[0])
    n = int(span * FPS) + 1
    speedup = 1.0
    if n > MAX_FRAMES:
        speedup, n = n / MAX_FRAMES, MAX_FRAMES
    ft = np.linspace(t[0], t[-1], max(n, 2))
    th = np.stack([np.interp(ft, t, theta[:, j]) for j in range(2)], axis=1)
    return ft, th, speedup


def _first(theta: np.ndarray, target: np.ndarray) -> AimResult:
    """A one-row result posing the scene at the first sample."""
    one = np.zeros(1)
    return AimResult(
        theta=theta[:1].copy(),
        residual=one,
        range=one + 1.0,
        iterations=np.zeros(1, np.int64),
        status=np.array(["ok"]),
        face=np.ones(1, np.int64),
        index=np.zeros(1, np.int64),
        axis_distance=one,
        targets=target.reshape(1, 3),
        method="exact",
    )


def draw_trajectory(
    vis: meshcat.Visualizer,
    aimer: Instrument | ChainAimer,
    t: ArrayLike,
    theta: ArrayLike,
    path_points: ArrayLike | None = None,
    *,
    gmodel: pin.GeometryModel | None = None,
) -> TrajectoryScene:
    # long: two scene kinds (instrument, robot) with their animation tracks
    """Draw ``aimer`` moving along ``theta (K, 2)`` at times ``t (K,)`` [s] (module docstring).

    Args:
        vis: the root ``meshcat.Visualizer``.
        aimer: a Theodolite or a ChainAimer (then ``gmodel``, its visual GeometryModel, is required).
        t: ``(K,)`` sample times [s], increasing.
        theta: ``(K, 2)`` joint angles [rad] at the samples.
        path_points: ``(P, 3)`` the target path [aimer unit], or None.
        gmodel: Visual GeometryModel of a chain (:func:`ntheo_pin.viz.robot.visual_model`).

    Raises:
        ViewerError: fewer than two samples, times not increasing, a chain without ``gmodel``.
    """
    t = np.asarray(t, dtype=float).reshape(-1)
    theta = np.asarray(theta, dtype=float).reshape(-1, 2)
    if len(t) < 2 or len(theta) != len(t) or np.any(np.diff(t) <= 0):
        raise ViewerError("a trajectory needs at least two samples at increasing times")
    ft, fth, speedup = _frames(t, theta)
    notes = (
        []
        if speedup == 1.0
        else [f"the animation plays {speedup:.3g} times faster than real time (at most {MAX_FRAMES} frames)"]
    )
    chain = hasattr(aimer, "joint_ids")
    path = None if path_points is None else np.asarray(path_points, dtype=float).reshape(-1, 3)
    anim = Animation(default_framerate=FPS)
    if chain:
        robot = cast("ChainAimer", aimer)
        if gmodel is None:
            raise ViewerError("a URDF chain's trajectory needs its visual model")
        # where the ray points at the first sample, for the framing (no target needed)
        P0, V0 = robot.forward(theta[:1])
        end = path[0] if path is not None else P0[0] + 2.0 * V0[0]
        res = _first(theta, end)
        res.q = robot.with_head(robot.q_home, theta[0])[None]
        scene = draw_robot_aimed(vis, robot, res, gmodel, prefix="ntheo_robot", animate=False)
        root = vis["ntheo_robot"]
        root["beams"].delete()
        root["targets"].delete()
        if path is not None:  # the ray as long as the farthest target: it sweeps the path
            reach = float(np.max(np.linalg.norm(path - P0[0], axis=1)))
            root["ray"]["line"].set_object(
                g.Line(
                    g.PointsGeometry(np.array([[0, 0, 0], reach * robot.beam], dtype=np.float32).T),
                    g.LineBasicMaterial(color=COLOURS["laser"]),
                )
            )
        data, gdata = robot.model.createData(), pin.GeometryData(gmodel)
        moved = set()
        for j in robot.joint_ids:
            moved.update(robot.model.subtrees[j])
        names = {gmodel.geometryObjects[i].name: i for i in range(gmodel.ngeoms)}
        tracks = [
            (p, names[n]) for n, p in scene.paths.items() if gmodel.geometryObjects[names[n]].parentJoint in moved
        ]
        for k, th in enumerate(fth):
            q = robot.with_head(robot.q_home, th)
            pin.forwardKinematics(robot.model, data, q)
            pin.updateGeometryPlacements(robot.model, data, gmodel, gdata)
            M = pin.updateFramePlacement(robot.model, data, robot.frame_id)
            with anim.at_frame(vis, k) as fr:
                for p, i in tracks:
                    fr[p].set_transform(gdata.oMg[i].homogeneous)
                fr["ntheo_robot"]["ray"].set_transform(M.homogeneous)
        scale = 1.0
    else:
        theo = cast("Theodolite", aimer)
        end = path[0] if path is not None else theo.forward(theta[:1])[0][0] * 2.0
        info = draw_aimed(vis, theo, _first(theta, end), animate=False)
        root = vis["ntheo"]
        root["beams"].delete()
        root["targets"].delete()
        display = info.display
        if path is not None:  # the beam carried by the telescope, as long as the path is far
            pl, vl = display.laser.point, display.laser.direction
            reach = float(np.max(np.linalg.norm(path * theo.metres_per_unit - pl, axis=1)))
            root["instrument"]["alidade"]["telescope"]["track_beam"].set_object(
                g.Line(
                    g.PointsGeometry(np.array([pl, pl + reach * vl], dtype=np.float32).T),
                    g.LineBasicMaterial(color=COLOURS["beam"]),
                )
            )
        G1, G2 = pose_transforms(display, fth)
        for k in range(len(fth)):
            with anim.at_frame(vis, k) as fr:
                fr["ntheo"]["instrument"]["alidade"].set_transform(G1[k])
                fr["ntheo"]["instrument"]["alidade"]["telescope"].set_transform(G2[k])
        scale = theo.metres_per_unit
    if path is not None and len(path) >= 2:
        root["track"]["path"].set_object(
            g.Line(g.PointsGeometry((path * scale).astype(np.float32).T), g.LineBasicMaterial(color=COLOURS["reached"]))
        )
    vis.set_animation(anim, play=True, repetitions=1000)
    return TrajectoryScene(frame_times=ft, speedup=speedup, notes=notes)


def trajectory_html(
    aimer: Instrument | ChainAimer,
    t: ArrayLike,
    theta: ArrayLike,
    path_points: ArrayLike | None = None,
    *,
    gmodel: pin.GeometryModel | None = None,
) -> tuple[str, TrajectoryScene]:
    """Self-contained page of :func:`draw_trajectory` (meshcat's ``static_html()``; nothing fetched)."""
    with LocalMeshcatServer() as server:
        vis = server.visualizer()
        info = draw_trajectory(vis, aimer, t, theta, path_points, gmodel=gmodel)
        html = vis.static_html()
    return html, info


def serve_trajectory(
    aimer: Instrument | ChainAimer,
    t: ArrayLike,
    theta: ArrayLike,
    path_points: ArrayLike | None = None,
    *,
    gmodel: pin.GeometryModel | None = None,
    announce: Callable[[str], None] = print,
    stop: threading.Event | None = None,
) -> TrajectoryScene:
    """:func:`draw_trajectory` in a live meshcat server on 127.0.0.1, served until Ctrl-C (or ``stop``)."""
    server = LocalMeshcatServer().start()
    try:
        info = draw_trajectory(server.visualizer(), aimer, t, theta, path_points, gmodel=gmodel)
        announce(str(server.web_url))
        ev = stop or threading.Event()
        try:
            while not ev.wait(0.5):
                pass
        except KeyboardInterrupt:
            pass
        return info
    finally:
        server.stop()


def plot_trajectory(
    t: ArrayLike,
    dtheta: ArrayLike,
    pointing_error: ArrayLike,
    *,
    v_max: float | ArrayLike | None = None,
    title: str = "",
) -> bytes:
    """PNG of the pointing error [rad, log scale] and the joint velocities [rad/s] against time [s].

    ``v_max`` (one or two numbers) draws the velocity limits as dashed lines.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    t = np.asarray(t, dtype=float)
    dtheta = np.asarray(dtheta, dtype=float).reshape(-1, 2)
    err = np.asarray(pointing_error, dtype=float)
    fig = Figure(figsize=(8, 5.5), dpi=100)
    FigureCanvasAgg(fig)
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    floor = 1e-17
    ax1.semilogy(t, np.maximum(err, floor), color="#c0392b", lw=1.2)
    ax1.axhline(1e-9, color="0.4", ls=":", lw=1, label="tracking (1e-9 rad)")
    ax1.set_ylabel("pointing error [rad]")
    ax1.legend(loc="upper right", fontsize=8)
    ax1.grid(True, which="major", alpha=0.3)
    for j, c in enumerate(("#2471a3", "#229954")):
        ax2.plot(t, dtheta[:, j], color=c, lw=1.2, label=f"dtheta{j + 1}")
    if v_max is not None:
        vm = np.broadcast_to(np.asarray(v_max, dtype=float), (2,))
        for j, c in enumerate(("#2471a3", "#229954")):
            ax2.axhline(vm[j], color=c, ls="--", lw=0.8)
            ax2.axhline(-vm[j], color=c, ls="--", lw=0.8)
    ax2.set_xlabel("t [s]")
    ax2.set_ylabel("joint velocity [rad/s]")
    ax2.legend(loc="upper right", fontsize=8)
    ax2.grid(True, alpha=0.3)
    if title:
        ax1.set_title(title, fontsize=10)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()
