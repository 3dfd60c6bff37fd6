"""A meshcat server on 127.0.0.1 only: meshcat's websocket/zmq bridge in a background thread.

meshcat's ``meshcat-server`` binds zmq to 127.0.0.1 but calls tornado's
``Application.listen(port)`` without an address, which listens on every
interface (anyone on the network could watch and drive the scene);
:class:`LocalMeshcatServer` runs meshcat's own ``ZMQWebSocketBridge`` with
both its web (tornado) port and its zmq port bound to 127.0.0.1.

Binding to 127.0.0.1 does not stop a web page elsewhere from reaching it: a
DNS-rebinding page (``evil.example.com`` resolving to 127.0.0.1) sends its own
name as ``Host``, and any page may open a websocket to 127.0.0.1 with its own
``Origin``.  Every request (page, static files, websocket) whose ``Host`` is
not ``127.0.0.1``, ``localhost`` or ``[::1]`` (with any port), or that carries
an ``Origin`` other than ``http://`` one of those, gets 403 (:func:`host_allowed`).
"""

from __future__ import annotations

import asyncio
import contextlib
import re
import threading
from typing import Any

import meshcat
import tornado.web
import zmq
from meshcat.servers.zmqserver import ZMQWebSocketBridge
from meshcat.visualizer import ViewerWindow

from ..errors import ViewerError

__all__ = ["LocalMeshcatServer", "host_allowed", "origin_allowed"]

_LOOPBACK = r"(?:127\.0\.0\.1|localhost|\[::1\])(?::[0-9]{1,5})?"


def host_allowed(host: str | None) -> bool:
    """True for a ``Host`` header ``127.0.0.1``, ``localhost`` or ``[::1]``, each with an optional port."""
    return host is not None and re.fullmatch(_LOOPBACK, host.strip(), re.IGNORECASE) is not None


def origin_allowed(origin: str | None) -> bool:
    """True without an ``Origin`` header, or for ``http://`` + an allowed host (the served page's)."""
    return origin is None or re.fullmatch("http://" + _LOOPBACK, origin.strip(), re.IGNORECASE) is not None


class _Forbidden(tornado.web.RequestHandler):
    """403 for every method: the request's Host or Origin is not the loopback's."""

    def prepare(self) -> None:
        self.set_status(403)
        self.finish("403 Forbidden: this meshcat server answers http://127.0.0.1 only\n")


def _loopback_application_class():
    class _LoopbackApplication(tornado.web.Application):
        """tornado Application bound to 127.0.0.1 only, answering loopback Host/Origin only."""

        def find_handler(self, request, **kwargs):
            if not (
                host_allowed(request.headers.get("Host", "127.0.0.1")) and origin_allowed(request.headers.get("Origin"))
            ):
                return self.get_handler_delegate(request, _Forbidden)
            return super().find_handler(request, **kwargs)

        def listen(self, port, address=None, **kwargs):  # noqa: D401
            if address not in (None, "127.0.0.1"):
                raise ViewerError(f"refusing to listen on {address!r}: 127.0.0.1 only")
            server = super().listen(port, address="127.0.0.1", **kwargs)
            self.__dict__.setdefault("_ntheo_servers", []).append(server)
            return server

    return _LoopbackApplication


class LocalMeshcatServer:
    """meshcat's websocket/zmq bridge in a background thread, on 127.0.0.1 only.

    Use as a context manager:

    ```python
    with LocalMeshcatServer() as server:
        vis = server.visualizer()
        ...
        html = vis.static_html()
    ```

    Attributes (after :meth:`start`):
        web_url: ``http://127.0.0.1:<port>/static/`` page to open in a browser.
        zmq_url: ``tcp://127.0.0.1:<port>`` of the command socket.
    """

    def __init__(self) -> None:
        self.web_url: str | None = None
        self.zmq_url: str | None = None
        self._thread: threading.Thread | None = None
        self._bridge: Any = None
        self._error: BaseException | None = None
        self._ready = threading.Event()
        self._windows: list = []

    def start(self) -> LocalMeshcatServer:
        """Start the bridge thread; return when both ports are listening.

        Raises:
            ViewerError: the bridge could not start (e.g. no free port).
        """
        self._thread = threading.Thread(target=self._run, name="ntheo-meshcat", daemon=True)
        self._thread.start()
        self._ready.wait(30.0)
        if self._error is not None or self.web_url is None:
            raise ViewerError(f"cannot start the meshcat server: {self._error}")
        return self

    def _run(self) -> None:
        loop = asyncio.new_event_loop()
        asyncio.set_event_loop(loop)
        try:
            app_cls = _loopback_application_class()

            class _Bridge(ZMQWebSocketBridge):
                def __init__(self, **kw) -> None:
                    # a context of our own (meshcat shares one per class): destroying it at the
                    # end joins zmq's I/O thread, so the port is released when stop() returns
                    self.context = zmq.Context()
                    super().__init__(**kw)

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
            with contextlib.suppress(Exception):
                bridge.zmq_stream.close()
            with contextlib.suppress(Exception):
                bridge.zmq_socket.unbind(bridge.zmq_url)
            bridge.zmq_socket.close(linger=0)
            bridge.context.destroy(linger=0)  # joins zmq's I/O thread: the port is free now
            for ws in list(bridge.websocket_pool):
                ws.close()
            loop.run_until_complete(asyncio.sleep(0))
            loop.close()

    def visualizer(self) -> meshcat.Visualizer:
        """A ``meshcat.Visualizer`` connected to this server (prints nothing)."""

        class _QuietWindow(ViewerWindow):
            def __init__(self, zmq_url: str, web_url: str) -> None:
                self.server_proc = None
                self.zmq_url = zmq_url
                self.web_url = web_url
                self.connect_zmq()

            def close(self) -> None:
                self.zmq_socket.close(linger=0)

        if self.zmq_url is None or self.web_url is None:
            raise ViewerError("the viewer server is not running (start() it first)")
        window = _QuietWindow(self.zmq_url, self.web_url)
        self._windows.append(window)
        return meshcat.Visualizer(window=window)

    def stop(self) -> None:
        """Close client sockets, stop the loop, join the thread (idempotent)."""
        for w in self._windows:
            with contextlib.suppress(Exception):
                w.close()
        self._windows.clear()
        if self._bridge is not None and self._thread is not None and self._thread.is_alive():
            self._bridge.ioloop.add_callback(self._bridge.ioloop.stop)
            self._thread.join(10.0)
        self._bridge = None

    def __enter__(self) -> LocalMeshcatServer:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
