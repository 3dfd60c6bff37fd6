"""Fuzz test: every input reader of ``ntheo``, through the CLI entry point only.

Property, for each reader: arbitrary bytes and mutated valid files give either a
valid result (exit 0 or 3) or our own error (exit 2, one ``ntheo: error:`` line,
the output file untouched, no ``.tmp-*`` left) -- never another exception.

Readers (the command used to reach each):

    csv-targets     ntheo aim F.csv -o out.csv
    csv-angles      ntheo forward F.csv -o out.csv
    npy             ntheo aim F.npy -o out.npy          (+ crafted .npy headers)
    instrument      ntheo urdf --instrument F.json -o out.urdf
    error-model     ntheo experiment --targets 1 --error-model F.json
    q0              ntheo aim T.csv --urdf pan_tilt.urdf ... --q0 F.json
    q0-npy          ntheo aim T.csv --urdf pan_tilt.urdf ... --q0 F.npy
    urdf            ntheo aim T.csv --urdf F.urdf --joints head_pan head_tilt --frame camera_link
    mesh-stl/obj/dae  ntheo view T.csv --urdf R.urdf ... --html out.html  (R's one mesh is F)

and the live viewer's request handling: random ``Host``/``Origin`` headers and
paths give 403 exactly when the headers are not the loopback's, otherwise a
page, a 404 or another 4xx, never a 5xx (an exception in the server).

For the JSON readers (instrument, error-model, q0) the message of exit 2 must
also name the input file.

Budget: NTHEO_FUZZ_EXAMPLES examples per strategy and reader (default 20, so 40
per reader, 60 for npy with its crafted headers, 300 in all; a few seconds);
the default run is derandomized (the same examples every time).  E.g.
``NTHEO_FUZZ_EXAMPLES=2000`` for a long run: fresh random examples each time
(NTHEO_FUZZ_RANDOM=0/1 to force), shrinking on (NTHEO_FUZZ_SHRINK=0/1 to
force).  A JSON summary (examples and exit codes per reader) is written to
NTHEO_FUZZ_REPORT (default ``<tmp>/ntheo-fuzz-report.json``).
"""

from __future__ import annotations

import collections
import contextlib
import io
import json
import os
import shutil
import tempfile
import urllib.parse
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from ntheo_pin import ErrorModel
from ntheo_pin.cli import main

EXAMPLES = int(os.environ.get("NTHEO_FUZZ_EXAMPLES", "20"))
#: Shrinking makes failures readable but slow; on by default only for long runs.
SHRINK = os.environ.get("NTHEO_FUZZ_SHRINK", "1" if EXAMPLES > 100 else "0") == "1"
REPORT = Path(os.environ.get("NTHEO_FUZZ_REPORT", os.path.join(tempfile.gettempdir(), "ntheo-fuzz-report.json")))
ROOT = Path(__file__).resolve().parents[1]
PAN_TILT = ROOT / "tests" / "data" / "pan_tilt.urdf"
HORIZONTAL_LASER = ROOT / "docs" / "example" / "instruments" / "horizontal-laser.json"
CHAIN = ["--joints", "head_pan", "head_tilt", "--frame", "camera_link", "--axis", "x"]
OLD = b"OLD CONTENT\n"

#: Default runs are reproducible (hypothesis derandomized); long runs draw afresh.
DERANDOMIZE = os.environ.get("NTHEO_FUZZ_RANDOM", "0" if EXAMPLES <= 100 else "1") != "1"
FUZZ = settings(
    max_examples=EXAMPLES,
    deadline=None,
    database=None,
    derandomize=DERANDOMIZE,
    report_multiple_bugs=False,
    phases=[Phase.explicit, Phase.reuse, Phase.generate] + ([Phase.shrink] if SHRINK else []),
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much, HealthCheck.data_too_large],
)

WORK = Path(tempfile.mkdtemp(prefix="ntheo-fuzz-"))
STATS: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)


@pytest.fixture(scope="module", autouse=True)
def _report():
    yield
    REPORT.write_text(json.dumps({k: dict(v) for k, v in sorted(STATS.items())}, indent=2))
    shutil.rmtree(WORK, ignore_errors=True)


# ----------------------------------------------------------------------------- seeds
def _npy_bytes(arr) -> bytes:
    b = io.BytesIO()
    np.save(b, arr, allow_pickle=False)
    return b.getvalue()


SEEDS = {
    "csv-targets": b"x,y,z\n1000,2000,500\n-3000,1500,800\n",
    "csv-angles": b"theta1,theta2\n0.1,1.2\n2.0,0.5\n",
    "npy": _npy_bytes(np.array([[1000.0, 2000.0, 500.0], [-3000.0, 1500.0, 800.0]])),
    "npy-structured": _npy_bytes(np.array([(1000.0, 2000.0, 500.0)], dtype=[("x", "<f8"), ("y", "<f8"), ("z", "<f8")])),
    "instrument": HORIZONTAL_LASER.read_bytes(),
    "error-model": json.dumps(ErrorModel.paper().to_dict(), indent=2).encode(),
    "q0": b'{\n  "torso_lift": 0.1,\n  "arm_joint": 0.2\n}\n',
    "urdf": PAN_TILT.read_bytes(),
    "q0-npy": _npy_bytes(np.array([0.1, 0.2, 0.0, 0.0])),
    "mesh-stl": b"solid s\nfacet normal 0 0 1\n outer loop\n  vertex 0 0 0\n  vertex 0.1 0 0\n"
    b"  vertex 0 0.1 0\n endloop\nendfacet\nendsolid s\n",
    "mesh-obj": b"v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nf 1 2 3\n",
    "mesh-dae": b"",  # filled below: trimesh's COLLADA of the same triangle
}


def _dae_triangle() -> bytes:
    import trimesh

    tri = trimesh.Trimesh(
        vertices=np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.1, 0.0]]), faces=np.array([[0, 1, 2]])
    )
    return tri.export(file_type="dae")


SEEDS["mesh-dae"] = _dae_triangle()

TOKENS = {
    "csv": [
        b"\r",
        b"\r\n",
        b"\x00",
        b",",
        b'"',
        b'""',
        b"\n",
        b"\n\n",
        b" ",
        b"\t",
        b"-",
        b"nan",
        b"inf",
        b"1e999",
        b"1e-999",
        b"\xef\xbb\xbf",
        b"\xff",
        "\u0661".encode(),
        "\uff11".encode(),
        b"1" * 400,
        b"5" * 140000,
        b"x",
        b"y,z",
        b"\x1a",
    ],
    "json": [
        b"1" * 400,
        b"1" * 5000,
        b"[" * 5000,
        b"\\u0000",
        b"\\ud800",
        b'"',
        b"{",
        b"}",
        b"[",
        b"]",
        b",",
        b":",
        b"null",
        b"true",
        b"1e400",
        b"-0",
        b"NaN",
        b"Infinity",
        b"\x00",
        b"\xff",
        b'"name"',
        b'"unit"',
        b'"direction"',
        b"\n",
    ],
    "xml": [
        b"<",
        b">",
        b"/>",
        b"&amp;",
        b"&#0;",
        b"&x;",
        b"<!DOCTYPE r>",
        b'"',
        b"\x00",
        b'xyz="0 0 0"',
        b'xyz="nan 0 1"',
        b'xyz="1 0"',
        b'rpy="1e400 0 0"',
        b"<joint",
        b"</joint>",
        b'<link name="l"/>',
        b'<?xml version="1.0" encoding="ISO-8859-1"?>',
        b"\xe9",
        b"</robot>",
        b"<robot>",
        b'type="floating"',
        b'link="camera_link"',
    ],
    "npy": [
        b"\x93NUMPY",
        b"\x01\x00",
        b"\x02\x00",
        b"\x03\x00",
        b"'shape': (1000000000, 3)",
        b"'descr': '|O'",
        b"'descr': '<c16'",
        b"'descr': '|b1'",
        b"'fortran_order': True",
        b"(",
        b")",
        b"\x00",
        b"\n",
    ],
}
FAMILY = {
    "csv-targets": "csv",
    "csv-angles": "csv",
    "npy": "npy",
    "npy-structured": "npy",
    "instrument": "json",
    "error-model": "json",
    "q0": "json",
    "urdf": "xml",
    "q0-npy": "npy",
    "mesh-stl": "csv",
    "mesh-obj": "csv",
    "mesh-dae": "xml",
}
#: A pan-tilt head whose camera link's one visual is the fuzzed mesh file.
MESH_ROBOT = """<robot name="m"><link name="base"/><link name="pan_link"/>
<link name="cam"><visual><geometry><mesh filename="{mesh}"/></geometry></visual></link>
<joint name="pan" type="revolute"><parent link="base"/><child link="pan_link"/><axis xyz="0 0 1"/>
<limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
<joint name="tilt" type="revolute"><parent link="pan_link"/><child link="cam"/><origin xyz="0.02 0 0.1"/>
<axis xyz="0 1 0"/><limit lower="-1.5" upper="1.5" effort="1" velocity="1"/></joint></robot>
"""


@st.composite
def mutated(draw, seed: bytes, tokens: list[bytes]) -> bytes:
    """Up to 6 mutations of a valid file: flip, insert a token, delete, duplicate, truncate."""
    data = bytearray(seed)
    for _ in range(draw(st.integers(1, 6))):
        op = draw(st.sampled_from(["flip", "insert", "delete", "dup", "truncate", "replace"]))
        i = draw(st.integers(0, max(len(data) - 1, 0)))
        if op == "flip" and data:
            data[i] ^= 1 << draw(st.integers(0, 7))
        elif op == "insert":
            data[i:i] = draw(st.sampled_from(tokens))
        elif op == "replace":
            j = min(len(data), i + draw(st.integers(1, 8)))
            data[i:j] = draw(st.sampled_from(tokens))
        elif op == "delete":
            del data[i : i + draw(st.integers(1, 16))]
        elif op == "dup":
            data[i:i] = data[i : i + draw(st.integers(1, 64))] * draw(st.integers(1, 4))
        elif op == "truncate":
            del data[i:]
    return bytes(data)


@st.composite
def crafted_npy(draw) -> bytes:
    """A .npy header written by hand (any descr/shape/order, even lies) and random data."""
    descr = draw(
        st.sampled_from(
            [
                "'<f8'",
                "'>f8'",
                "'<f4'",
                "'<i8'",
                "'|b1'",
                "'<c16'",
                "'|O'",
                "'<U4'",
                "'|V8'",
                "'<M8[s]'",
                "[('x', '<f8'), ('y', '<f8'), ('z', '<f8')]",
                "[('x', '<f8')]",
                "[('x', '|O')]",
                "'<f2'",
            ]
        )
    )
    dims = draw(st.lists(st.sampled_from([0, 1, 2, 3, 4, 7, 10**9, 2**62]), max_size=3))
    shape = "(" + "".join(f"{d}, " for d in dims) + ")"
    fortran = draw(st.booleans())
    header = f"{{'descr': {descr}, 'fortran_order': {fortran}, 'shape': {shape}, }}"
    header = header.encode("latin-1")
    pad = 64 - (10 + len(header) + 1) % 64
    header = header + b" " * pad + b"\n"
    head = b"\x93NUMPY\x01\x00" + len(header).to_bytes(2, "little") + header
    return head + draw(st.binary(max_size=256))


# ----------------------------------------------------------------------------- runner
def _run(reader: str, data: bytes, suffix: str) -> None:
    d = Path(tempfile.mkdtemp(dir=WORK))
    f = d / ("input" + suffix)
    f.write_bytes(data)
    out_csv, out_npy, out_urdf, out_html = d / "out.csv", d / "out.npy", d / "out.urdf", d / "out.html"
    (d / "r.urdf").write_text(MESH_ROBOT.format(mesh=f.name))
    for o in (out_csv, out_npy, out_urdf, out_html):
        o.write_bytes(OLD)
    targets = d / "t.csv"
    targets.write_text("x,y,z\n1.5,0.3,1.2\n")
    argv = {
        "csv-targets": ["aim", f, "-o", out_csv],
        "csv-angles": ["forward", f, "-o", out_csv],
        "npy": ["aim", f, "-o", out_npy],
        "instrument": ["urdf", "--instrument", f, "-o", out_urdf],
        "error-model": ["experiment", "--targets", "1", "--error-model", f],
        "q0": ["aim", targets, "--urdf", PAN_TILT, *CHAIN, "--q0", f, "-o", out_csv],
        "q0-npy": ["aim", targets, "--urdf", PAN_TILT, *CHAIN, "--q0", f, "-o", out_csv],
        "urdf": ["aim", targets, "--urdf", f, *CHAIN, "-o", out_csv],
    }.get(reader) or ["view", targets, "--urdf", d / "r.urdf", *MESH_CHAIN, "--html", out_html]
    stdout = io.TextIOWrapper(io.BytesIO(), encoding="utf-8")
    stderr = io.StringIO()
    try:
        with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
            rc = main([str(a) for a in argv])
    except BaseException as exc:  # noqa: BLE001 - this is what we are looking for
        STATS[reader][f"escaped {type(exc).__name__}"] += 1
        raise AssertionError(f"{reader}: {type(exc).__name__}: {str(exc)[:300]} on input {data[:200]!r}...") from exc
    STATS[reader][f"exit {rc}"] += 1
    err = stderr.getvalue()
    assert rc in (0, 2, 3), f"{reader}: exit {rc}: {err[-500:]}"
    assert "Traceback" not in err
    if rc == 2:
        assert err.startswith("ntheo: error: "), err[:300]
        if reader in ("instrument", "error-model", "q0", "q0-npy"):
            assert str(f) in err, f"{reader}: the message does not name the file: {err[:300]}"
        for o in (out_csv, out_npy, out_urdf, out_html):
            assert o.read_bytes() == OLD, f"{reader}: {o.name} modified by a failed run"
    leftovers = [n for n in os.listdir(d) if n.startswith(".tmp-")]
    assert not leftovers, leftovers
    shutil.rmtree(d, ignore_errors=True)


SUFFIX = {
    "csv-targets": ".csv",
    "csv-angles": ".csv",
    "npy": ".npy",
    "instrument": ".json",
    "error-model": ".json",
    "q0": ".json",
    "urdf": ".urdf",
    "q0-npy": ".npy",
}
MESHES = {"mesh-stl": ".stl", "mesh-obj": ".obj", "mesh-dae": ".dae"}
MESH_CHAIN = ["--joints", "pan", "tilt", "--frame", "cam", "--axis", "x"]
#: A view with a mesh costs about ten readers' runs: a quarter of the budget.
MESH_FUZZ = settings(FUZZ, max_examples=max(3, EXAMPLES // 4))


def _readers(strategy: str) -> list:
    """Every reader, for one strategy (``strategy`` names the test's draws)."""
    return list(SUFFIX)


# ----------------------------------------------------------------------------- tests
@pytest.mark.parametrize("reader", _readers("arbitrary"))
@FUZZ
@given(data=st.binary(max_size=512))
def test_fuzz_arbitrary_bytes(reader, data):
    STATS[reader]["examples: arbitrary bytes"] += 1
    _run(reader, data, SUFFIX[reader])


@pytest.mark.parametrize("reader", _readers("mutated"))
@FUZZ
@given(data=st.data())
def test_fuzz_mutated_valid_file(reader, data):
    seed_name = reader
    if reader == "npy":
        seed_name = data.draw(st.sampled_from(["npy", "npy-structured"]))
    blob = data.draw(mutated(SEEDS[seed_name], TOKENS[FAMILY[seed_name]]))
    STATS[reader]["examples: mutated"] += 1
    _run(reader, blob, SUFFIX[reader])


@FUZZ
@given(blob=crafted_npy())
def test_fuzz_crafted_npy_header(blob):
    STATS["npy"]["examples: crafted header"] += 1
    _run("npy", blob, ".npy")


@pytest.mark.parametrize("reader", sorted(MESHES))
@MESH_FUZZ
@given(data=st.data())
def test_fuzz_mesh_file_through_view(reader, data):
    """Arbitrary bytes or a mutated small mesh as the robot's STL/OBJ/DAE, through ``ntheo view --urdf``."""
    if data.draw(st.booleans()):
        blob = data.draw(st.binary(max_size=512))
        STATS[reader]["examples: arbitrary bytes"] += 1
    else:
        blob = data.draw(mutated(SEEDS[reader], TOKENS[FAMILY[reader]]))
        STATS[reader]["examples: mutated"] += 1
    _run(reader, blob, MESHES[reader])


# ----------------------------------------------------------------------------- the live viewer
@pytest.fixture(scope="module")
def live_server():
    from ntheo_pin.viz.server import LocalMeshcatServer

    server = LocalMeshcatServer().start()
    assert server.web_url is not None
    yield int(server.web_url.rsplit(":", 1)[1].split("/")[0])
    server.stop()


_HOSTS = st.one_of(
    st.sampled_from(
        [
            "127.0.0.1",
            "localhost",
            "[::1]",
            "LocalHost",
            "evil.example.com",
            "127.0.0.1.evil.com",
            "0.0.0.0",
            "10.0.0.1",
            "[::2]",
            "",
        ]
    ),
    st.text(st.characters(min_codepoint=33, max_codepoint=126), max_size=30),
)
_PORTS = st.one_of(st.just(""), st.integers(0, 99999).map(lambda p: f":{p}"), st.just(":"))
_PATHS = st.one_of(
    st.sampled_from(
        [
            "/",
            "/static/",
            "/static/main.min.js",
            "/static/../../etc/passwd",
            "/static/%2e%2e/%2e%2e/etc/passwd",
            "/nothing",
            "//",
        ]
    ),
    st.text(st.characters(min_codepoint=33, max_codepoint=126), max_size=40).map(
        lambda t: "/" + t.replace("#", "").replace("?", "")
    ),
)


@FUZZ
@given(
    host=_HOSTS,
    port=_PORTS,
    origin=st.one_of(
        st.none(),
        st.sampled_from(
            ["http://127.0.0.1:7000", "http://localhost", "http://evil.example.com", "null", "https://127.0.0.1"]
        ),
    ),
    path=_PATHS,
    websocket=st.booleans(),
)
def test_fuzz_viewer_requests(live_server, host, port, origin, path, websocket):
    """403 exactly for a foreign Host or Origin; else a page, 101, 404 or another 4xx; never a 5xx."""
    import http.client

    from ntheo_pin.viz.server import host_allowed, origin_allowed

    hdrs = [("Host", host + port)] + ([("Origin", origin)] if origin is not None else [])
    if websocket:
        hdrs += [
            ("Upgrade", "websocket"),
            ("Connection", "Upgrade"),
            ("Sec-WebSocket-Key", "dGhlIHNhbXBsZSBub25jZQ=="),
            ("Sec-WebSocket-Version", "13"),
        ]
    c = http.client.HTTPConnection("127.0.0.1", live_server, timeout=10)
    try:
        c.putrequest("GET", path, skip_host=True, skip_accept_encoding=True)
        for k, v in hdrs:
            c.putheader(k, v)
        c.endheaders()
        status = c.getresponse().status
    finally:
        c.close()
    STATS["viewer-http"][f"HTTP {status}"] += 1
    assert status < 500, (host + port, origin, path, status)
    if status == 400:  # tornado refuses a malformed request line or Host before routing
        return
    allowed = host_allowed(host + port) and origin_allowed(origin)
    if allowed and ".." in urllib.parse.unquote(path):
        # tornado's static handler refuses a path out of its folder with 403 itself
        assert status in (403, 404), (host + port, origin, path, status)
        return
    assert (status == 403) == (not allowed), (host + port, origin, path, status)
