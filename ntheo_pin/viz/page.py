"""The aimed scene as a self-contained HTML page, or served live on 127.0.0.1."""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from typing import TYPE_CHECKING

from ..errors import ViewerError
from ..files.atomic import atomic_write_text
from ..solve.result import AimResult
from ..theodolite import Theodolite
from .draw import SceneInfo, draw_aimed
from .robot import PosedRobot, RobotScene, draw_robot_aimed
from .server import LocalMeshcatServer
from .urdf_visuals import UrdfVisual

if TYPE_CHECKING:
    import numpy as np
    import pinocchio as pin

    from ..robot.chain import ChainAimer

__all__ = ["scene_html", "write_page", "serve", "robot_html", "serve_robot"]


def scene_html(
    theo: Theodolite,
    result: AimResult,
    *,
    face: int = 1,
    exaggerate: float = 1.0,
    visuals: list[UrdfVisual] | None = None,
) -> tuple[str, SceneInfo]:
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


def write_page(
    path: str | os.PathLike,
    theo: Theodolite,
    result: AimResult,
    *,
    face: int = 1,
    exaggerate: float = 1.0,
    visuals: list[UrdfVisual] | None = None,
) -> SceneInfo:
    """Write the self-contained page of :func:`scene_html` to ``path`` atomically.

    Raises:
        ViewerError: as :func:`draw_aimed`, or the file cannot be written (nothing is left behind).
    """
    html, info = scene_html(theo, result, face=face, exaggerate=exaggerate, visuals=visuals)
    try:
        atomic_write_text(path, html)
    except OSError as exc:
        raise ViewerError(f"cannot write {os.fspath(path)}: {exc.strerror or exc}") from exc
    return info


def serve(
    theo: Theodolite,
    result: AimResult,
    *,
    face: int = 1,
    exaggerate: float = 1.0,
    visuals: list[UrdfVisual] | None = None,
    announce: Callable[[str], None] = print,
    stop: threading.Event | None = None,
) -> SceneInfo:
    """Draw the scene in a live meshcat server on 127.0.0.1 and serve until interrupted.

    Args:
        theo: Instrument.
        result: Its :class:`~ntheo_pin.solve.result.AimResult`.
        face: Face of the drawn rows.
        exaggerate: Factor on the axis offsets and tilts drawn (1: the true instrument,
            :func:`ntheo_pin.viz.scene.exaggerated_instrument`).
        visuals: URDF visuals to draw (:func:`ntheo_pin.viz.urdf_visuals.urdf_visuals`), or None.
        announce: Called once with the page URL when the scene is ready.
        stop: Optional event that ends serving when set (Ctrl-C always does).

    Returns:
        The :class:`SceneInfo` of the drawn scene, after the server stopped.
    """
    return _serve(
        lambda vis: draw_aimed(vis, theo, result, face=face, exaggerate=exaggerate, visuals=visuals), announce, stop
    )


def robot_html(
    chain: ChainAimer | PosedRobot, result: AimResult, gmodel: pin.GeometryModel, *, poses: np.ndarray | None = None
) -> tuple[str, RobotScene]:
    """Self-contained page of a robot aiming its head (:func:`ntheo_pin.viz.robot.draw_robot_aimed`).

    ``poses``: its whole-body animation frames (or None: the head turning).
    """
    with LocalMeshcatServer() as server:
        vis = server.visualizer()
        info = draw_robot_aimed(vis, chain, result, gmodel, poses=poses)
        html = vis.static_html()
    return html, info


def serve_robot(
    chain: ChainAimer,
    result: AimResult,
    gmodel: pin.GeometryModel,
    *,
    announce: Callable[[str], None] = print,
    stop: threading.Event | None = None,
) -> RobotScene:
    """The robot scene in a live meshcat server on 127.0.0.1, served until interrupted."""
    return _serve(lambda vis: draw_robot_aimed(vis, chain, result, gmodel), announce, stop)


def _serve(draw: Callable, announce: Callable[[str], None], stop: threading.Event | None):
    """Start a 127.0.0.1 meshcat server, ``draw(vis)``, announce the URL, serve until stopped.

    ``stop`` ends serving (and returns what ``draw`` returned); Ctrl-C (or
    SIGTERM/SIGHUP, raised as KeyboardInterrupt by the CLI) ends it too and goes
    on up, so that the command exits 130 (143, 129) as for any interrupted
    command.  The server is stopped in any case.
    """
    server = LocalMeshcatServer().start()
    try:
        info = draw(server.visualizer())
        announce(str(server.web_url))
        ev = stop or threading.Event()
        while not ev.wait(0.5):
            pass
        return info
    finally:
        server.stop()
