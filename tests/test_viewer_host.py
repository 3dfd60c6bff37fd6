"""The live viewer: only loopback Host and Origin headers answered; SIGINT/SIGHUP exit codes.

A DNS-rebinding page must not read the scene: 403 for a foreign ``Host``, for
the page, the static files and the websocket; ``ntheo view`` stopped by
SIGINT/SIGHUP exits 130/129.  Requests are raw ``http.client`` requests
with the headers set by hand; the child viewer is waited for on its announced
URL (a blocking read), not by sleeping.
"""

from __future__ import annotations

import http.client
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from ntheo_pin.viz import server as viz_server

ROOT = Path(__file__).resolve().parents[1]
WS_HEADERS = [
    ("Upgrade", "websocket"),
    ("Connection", "Upgrade"),
    ("Sec-WebSocket-Key", "dGhlIHNhbXBsZSBub25jZQ=="),
    ("Sec-WebSocket-Version", "13"),
]


def request(port: int, path: str, headers) -> int:
    """Status of ``GET path`` with exactly ``headers`` (Host included by hand)."""
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    try:
        c.putrequest("GET", path, skip_host=True, skip_accept_encoding=True)
        for k, v in headers:
            c.putheader(k, v)
        c.endheaders()
        return c.getresponse().status
    finally:
        c.close()


@pytest.fixture(scope="module")
def live():
    server = viz_server.LocalMeshcatServer().start()
    assert server.web_url is not None
    yield server, int(server.web_url.rsplit(":", 1)[1].split("/")[0])
    server.stop()


@pytest.mark.parametrize(
    "host", ["127.0.0.1", "127.0.0.1:{port}", "localhost", "LOCALHOST:{port}", "[::1]", "[::1]:{port}"]
)
def test_loopback_hosts_answered(live, host):
    _, port = live
    assert request(port, "/static/", [("Host", host.format(port=port))]) == 200


@pytest.mark.parametrize(
    "host",
    [
        "evil.example.com",
        "evil.example.com:{port}",
        "127.0.0.1.evil.com",
        "localhost.evil.com:{port}",
        "127.0.0.2:{port}",
        "0.0.0.0:{port}",
        "[::2]:{port}",
        "127.0.0.1:{port}:1",
        "",
    ],
)
@pytest.mark.parametrize("path", ["/static/", "/static/main.min.js", "/", "/nothing"])
def test_foreign_hosts_get_403(live, host, path):
    _, port = live
    assert request(port, path, [("Host", host.format(port=port))]) == 403


def test_malformed_host_refused(live):
    _, port = live
    assert request(port, "/static/", [("Host", "127.0.0.1 evil")]) in (400, 403)  # tornado: 400


def test_websocket_with_a_foreign_host_gets_403_not_the_scene(live):
    _, port = live
    evil = f"evil.example.com:{port}"
    assert request(port, "/", [("Host", evil), ("Origin", f"http://{evil}")] + WS_HEADERS) == 403


def test_websocket_from_a_foreign_origin_gets_403(live):
    _, port = live
    assert (
        request(port, "/", [("Host", f"127.0.0.1:{port}"), ("Origin", "http://evil.example.com")] + WS_HEADERS) == 403
    )


def test_websocket_from_the_served_page_is_accepted(live):
    _, port = live
    assert (
        request(port, "/", [("Host", f"127.0.0.1:{port}"), ("Origin", f"http://127.0.0.1:{port}")] + WS_HEADERS) == 101
    )


@pytest.mark.parametrize(
    ("value", "ok"),
    [
        ("127.0.0.1", True),
        ("localhost:1", True),
        ("[::1]:65535", True),
        (None, False),
        ("127.0.0.1:", False),
        ("localhost:123456", False),
        ("example.com", False),
        ("127.0.0.1\r\nX: y", False),
    ],
)
def test_host_header_allowed_only_for_a_loopback_name_and_valid_port(value, ok):
    assert viz_server.host_allowed(value) is ok


@pytest.mark.parametrize(
    ("value", "ok"),
    [
        (None, True),
        ("http://127.0.0.1:7000", True),
        ("http://localhost", True),
        ("https://127.0.0.1", False),
        ("null", False),
        ("http://evil.example.com", False),
        ("http://127.0.0.1.evil.com", False),
    ],
)
def test_websocket_origin_allowed_only_when_absent_or_loopback_http(value, ok):
    assert viz_server.origin_allowed(value) is ok


# ========================================== the live viewer stopped by a signal
@pytest.mark.parametrize(("sig", "code"), [(signal.SIGINT, 130), (signal.SIGHUP, 129)])
def test_live_viewer_stopped_by_a_signal_exits_128_plus_it(tmp_path, sig, code):
    t = tmp_path / "t.csv"
    t.write_text("x,y,z\n1000,2000,500\n")
    env = dict(
        os.environ,
        PYTHONPATH=os.pathsep.join([str(ROOT)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]),
    )
    p = subprocess.Popen(
        [sys.executable, "-c", "import sys; from ntheo_pin.cli import main; sys.exit(main())", "view", str(t)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=env,
    )
    try:
        assert p.stdout is not None
        assert p.stderr is not None
        url = p.stdout.readline().decode()  # announced once the scene is served
        assert url.startswith("http://127.0.0.1:"), url
        p.send_signal(sig)
        rc = p.wait(60)
        err = p.stderr.read().decode()
    finally:
        if p.poll() is None:
            p.kill()
    assert rc == code, err
    assert "Traceback" not in err
