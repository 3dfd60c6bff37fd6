"""meshcat viewer: display instrument, drawn scene, static page in Chromium, live server on 127.0.0.1.

Independent checks used here:

* exaggeration: angles and line distances recomputed with plain vector formulas;
* drawn poses: the animation keyframes (meshcat's position + quaternion, composed
  here with our own quaternion-to-matrix code) must put the home laser point on
  the beam start computed by :func:`ntheo_pin.core.kinematics.forward` and the laser
  direction through the target;
* browser: the page is rendered by headless Chromium with networking disabled,
  and the colours are looked for where this file's own pinhole projection
  (three.js ``PerspectiveCamera`` conventions) puts the targets and beams;
* live server: the listening sockets of a real ``ntheo view`` process, from psutil.
"""

from __future__ import annotations

import math
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import urllib.request
from html.parser import HTMLParser

import numpy as np
import pytest
from helpers import random_instrument

from ntheo_pin import Theodolite
from ntheo_pin.cli import main
from ntheo_pin.cli.demo import DEMO_TARGETS_MM, write_demo_page
from ntheo_pin.errors import NTheoError, SolverError, ViewerError
from ntheo_pin.viz import draw as viz_draw
from ntheo_pin.viz import page as viz_page
from ntheo_pin.viz import scene
from ntheo_pin.viz import server as viz_server
from ntheo_pin.viz import urdf_visuals as viz_urdf

#: Demo targets plus one on the vertical axis (status "singular": not reached) [mm].
SINGULAR_TARGET_MM = np.array([[0.0, 5000.0, 0.0]])


# ----------------------------------------------------------------------------- helpers
def _line_distance(d1, p1, d2, p2) -> float:
    """Distance between two lines (unit directions), by the common perpendicular."""
    n = np.cross(d1, d2)
    return abs(float((p2 - p1) @ n)) / float(np.linalg.norm(n))


def _point_line_distance(x, d, p) -> float:
    return float(np.linalg.norm(np.cross(x - p, d)))


def _deviation_from_perpendicular(a, b) -> float:
    """|90 deg - angle(a, b)| [rad] for unit a, b."""
    return abs(math.asin(max(-1.0, min(1.0, float(a @ b)))))


class _RecordingWindow:
    """Stand-in for meshcat's ViewerWindow that keeps every command (lowered)."""

    def __init__(self) -> None:
        self.commands: list[dict] = []

    def send(self, command) -> None:
        self.commands.append(command.lower())


def _recording_visualizer():
    import meshcat

    window = _RecordingWindow()
    return meshcat.Visualizer(window=window), window


def _quat_xyzw_to_matrix(q) -> np.ndarray:
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def _track_pose(clip: dict, frame: int) -> np.ndarray:
    """4x4 pose at an exact keyframe of a lowered meshcat clip."""
    tracks = {t["name"]: t for t in clip["tracks"]}
    pos = next(k["value"] for k in tracks[".position"]["keys"] if k["time"] == frame)
    quat = next(k["value"] for k in tracks[".quaternion"]["keys"] if k["time"] == frame)
    T = np.eye(4)
    T[:3, :3] = _quat_xyzw_to_matrix(quat)
    T[:3, 3] = pos
    return T


def _project(
    X: np.ndarray, cam: np.ndarray, width: int, height: int, fov_deg: float = 75.0
) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates (N, 2) and depth (N,) of world points seen by a three.js
    PerspectiveCamera (vertical fov) at ``cam`` looking at the origin, +z up."""
    f = -cam / np.linalg.norm(cam)
    r = np.cross(f, [0.0, 0.0, 1.0])
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    d = np.atleast_2d(X) - cam
    x, y, z = d @ r, d @ u, d @ f
    t = math.tan(math.radians(fov_deg) / 2)
    px = width / 2 + (x / z) / (t * width / height) * width / 2
    py = height / 2 - (y / z) / t * height / 2
    return np.stack([px, py], axis=1), z


def _demo_result_with_miss(theo: Theodolite, face: int = 1):
    T = np.concatenate([DEMO_TARGETS_MM, SINGULAR_TARGET_MM])
    return theo.aim(T, face=face, method="linear")


# ----------------------------------------------------------------------------- exaggeration
def test_exaggerate_one_keeps_the_true_lines() -> None:
    rng = np.random.default_rng(4)
    theo = random_instrument(rng)
    disp = scene.exaggerated_instrument(theo, 1.0)
    t = theo.in_unit("m")
    for a, b in ((t.vertical, disp.vertical), (t.horizontal, disp.horizontal), (t.laser, disp.laser)):
        # same direction and the new point on the old line (exact algebra, 1e-12)
        np.testing.assert_allclose(b.direction, a.direction, atol=1e-12)
        assert _point_line_distance(b.point, a.direction, a.point) < 1e-12


def test_exaggerate_zero_gives_orthogonal_intersecting_axes() -> None:
    rng = np.random.default_rng(5)
    theo = random_instrument(rng)
    d = scene.exaggerated_instrument(theo, 0.0)
    w1, w2, vl = d.vertical.direction, d.horizontal.direction, d.laser.direction
    assert abs(w1 @ w2) < 1e-12
    assert abs(vl @ w2) < 1e-12
    # all three lines pass through one point: pairwise line distances vanish
    assert _line_distance(w1, d.vertical.point, w2, d.horizontal.point) < 1e-12
    assert _line_distance(vl, d.laser.point, w2, d.horizontal.point) < 1e-12
    assert _line_distance(vl, d.laser.point, w1, d.vertical.point) < 1e-12


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_exaggerate_scales_deviations_and_offsets(seed: int) -> None:
    rng = np.random.default_rng(seed)
    theo = random_instrument(rng, max_tilt_deg=1.0, max_offset_mm=30.0).in_unit("m")
    F = 7.0
    d = scene.exaggerated_instrument(theo, F)
    w1, w2 = theo.vertical.direction, theo.horizontal.direction
    # horizontal vs vertical non-perpendicularity scales by F (rotation in their plane)
    dev = _deviation_from_perpendicular(w1, w2)
    dev_f = _deviation_from_perpendicular(d.vertical.direction, d.horizontal.direction)
    assert dev_f == pytest.approx(F * dev, rel=1e-9)
    # laser vs the ideal (orthogonalised) horizontal direction
    w2o = (w2 - w1 * (w2 @ w1)) / np.linalg.norm(w2 - w1 * (w2 @ w1))
    assert _deviation_from_perpendicular(d.laser.direction, w2o) == pytest.approx(
        F * _deviation_from_perpendicular(theo.laser.direction, w2o), rel=1e-9
    )
    # vertical-horizontal common-perpendicular length scales by F
    dist = _line_distance(w1, theo.vertical.point, w2, theo.horizontal.point)
    dist_f = _line_distance(d.vertical.direction, d.vertical.point, d.horizontal.direction, d.horizontal.point)
    assert dist_f == pytest.approx(F * dist, rel=1e-9)


def test_exaggerate_paper_is_visible_and_bounded() -> None:
    paper = Theodolite.paper()
    d = scene.exaggerated_instrument(paper, scene.DEMO_EXAGGERATE)
    C = np.zeros(3)  # paper: horizontal axis through the origin, vertical axis meets it there
    off = _point_line_distance(C, d.laser.direction, d.laser.point)
    true_off = _point_line_distance(C, paper.laser.direction, paper.laser.point * 1e-3)
    # laser offset ~19.5 mm -> about 25 x; a few tens of cm on screen
    assert true_off == pytest.approx(0.01948, abs=1e-4)
    assert 0.3 < off < 0.7
    dev = math.degrees(_deviation_from_perpendicular(d.laser.direction, d.horizontal.direction))
    assert 4.0 < dev < 8.0  # 25 x 0.2347 deg, minus the horizontal's own tilt (none here)


@pytest.mark.parametrize("factor", [-1.0, float("nan"), float("inf"), 1000.0])
def test_exaggerate_rejects_bad_factors(factor: float) -> None:
    with pytest.raises(NTheoError, match="exaggerate"):
        scene.exaggerated_instrument(Theodolite.paper(), factor)


# ----------------------------------------------------------------------------- drawn scene
@pytest.mark.parametrize(("exaggerate", "face"), [(1.0, 1), (25.0, 1), (25.0, 2)])
def test_drawn_animation_turns_onto_each_target(exaggerate: float, face: int) -> None:
    theo = Theodolite.paper()
    res = _demo_result_with_miss(theo, face)
    vis, window = _recording_visualizer()
    info = viz_draw.draw_aimed(vis, theo, res, face=face, exaggerate=exaggerate)
    anim = [c for c in window.commands if c["type"] == "set_animation"]
    assert len(anim) == 1
    clips = {a["path"]: a["clip"] for a in anim[0]["animations"]}
    ali = clips["/meshcat/ntheo/instrument/alidade"]
    tel = clips["/meshcat/ntheo/instrument/alidade/telescope"]
    disp = info.display
    T_m = res.targets * theo.metres_per_unit
    hold, move = scene.HOLD_FRAMES, scene.MOVE_FRAMES
    for i in range(len(res)):
        frame = hold + (i + 1) * move + i * hold  # last frame of the turn onto target i
        g = _track_pose(ali, frame) @ _track_pose(tel, frame)
        P = g[:3, :3] @ disp.laser.point + g[:3, 3]
        V = g[:3, :3] @ disp.laser.direction
        P_ref, V_ref = disp.forward(info.display_theta[i])
        # keyframes are float64 positions/quaternions: 1e-9 m / 1e-9 rad
        np.testing.assert_allclose(P, P_ref, atol=1e-9)
        np.testing.assert_allclose(V, V_ref, atol=1e-9)
        D = T_m[i] - P
        miss = np.linalg.norm(np.cross(D, V))
        if res.status[i] == "ok":
            # the displayed beam passes through the target (aim tolerance, 1e-7 m at 10 m)
            assert miss < 1e-7
            assert D @ V > 0
            assert (info.display_theta[i, 1] > 0) == (face == 1)
    assert info.reached.tolist() == [True] * len(DEMO_TARGETS_MM) + [False]


def test_drawn_beams_and_targets_are_where_computed() -> None:
    theo = Theodolite.paper()
    res = _demo_result_with_miss(theo)
    vis, window = _recording_visualizer()
    info = viz_draw.draw_aimed(vis, theo, res, face=1, exaggerate=25.0)
    objs = {c["path"]: c for c in window.commands if c["type"] == "set_object"}
    tfs = {c["path"]: c for c in window.commands if c["type"] == "set_transform"}
    T_root = np.array(tfs["/meshcat/ntheo"]["matrix"]).reshape(4, 4).T  # column-major
    R = T_root[:3, :3]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    # the instrument's vertical axis is drawn upright (meshcat +z)
    np.testing.assert_allclose(R @ theo.vertical.direction, [0, 0, 1], atol=1e-12)
    T_m = res.targets * theo.metres_per_unit
    for i in range(len(res)):
        sph = objs[f"/meshcat/ntheo/targets/{i}"]["object"]
        colour = sph["materials"][0]["color"]
        want = scene.COLOURS["reached" if res.status[i] == "ok" else "not_reached"]
        assert colour == want
        pos = np.array(tfs[f"/meshcat/ntheo/targets/{i}"]["matrix"]).reshape(4, 4).T[:3, 3]
        np.testing.assert_allclose(pos, T_m[i], atol=1e-12)
        np.testing.assert_allclose(T_root[:3, :3] @ T_m[i] + T_root[:3, 3], info.targets_world[i], atol=1e-12)
        beam = objs[f"/meshcat/ntheo/beams/{i}"]["object"]
        assert beam["object"]["type"] == "Line"
        xyz = _beam_vertices(beam)
        P_ref, _ = info.display.forward(info.display_theta[i])
        np.testing.assert_allclose(xyz[0], P_ref, atol=1e-5)  # float32 positions: 1e-5 m
        if res.status[i] == "ok":
            np.testing.assert_allclose(xyz[1], T_m[i], atol=1e-5)
            assert beam["materials"][0]["color"] == scene.COLOURS["beam"]
        else:
            assert beam["materials"][0]["color"] == scene.COLOURS["beam_missed"]
    # the camera frames every target (this file's own projection)
    px, depth = _project(info.targets_world, info.camera_world, 1024, 768)
    assert np.all(depth > 0)
    assert np.all((px[:, 0] > 0) & (px[:, 0] < 1024) & (px[:, 1] > 0) & (px[:, 1] < 768))


def test_draw_rejects_empty_result_and_bad_face() -> None:
    theo = Theodolite.paper()
    vis, _ = _recording_visualizer()
    empty = theo.aim(np.zeros((0, 3)), face=1)
    with pytest.raises(NTheoError, match="no targets"):
        viz_draw.draw_aimed(vis, theo, empty)
    with pytest.raises(NTheoError, match="face"):
        viz_draw.draw_aimed(vis, theo, theo.aim(DEMO_TARGETS_MM, face=1), face=3)
    # the viewer's error class is a SolverError with the solvers' message (1.0 is no face)
    with pytest.raises(ViewerError) as exc:
        viz_draw.draw_aimed(vis, theo, theo.aim(DEMO_TARGETS_MM, face=1), face=1.0)
    assert isinstance(exc.value, SolverError)
    assert str(exc.value) == "face must be 1 or 2, got 1.0"


# ----------------------------------------------------------------------------- static page
class _ResourceScanner(HTMLParser):
    """Collects every attribute of the page that could make the browser load something."""

    def __init__(self) -> None:
        super().__init__()
        self.loads: list[str] = []
        self.tags: set[str] = set()

    def handle_starttag(self, tag, attrs):
        self.tags.add(tag)
        for k, v in attrs:
            if k in ("src", "href", "data", "poster", "srcset", "action") and v:
                self.loads.append(f"{tag}.{k}={v}")


def test_static_page_is_self_contained(tmp_path) -> None:
    theo = Theodolite.paper()
    out = tmp_path / "page.html"
    viz_page.write_page(out, theo, _demo_result_with_miss(theo), exaggerate=25.0)
    html = out.read_text(encoding="utf-8")
    scanner = _ResourceScanner()
    scanner.feed(html)
    assert scanner.loads == []
    assert "script" in scanner.tags
    assert "MeshCat.Viewer" in html
    # scene commands are fetched from data: URIs only; one per drawn command at least
    fetched = re.findall(r'fetch\("([^"]*)"\)', html)
    assert len(fetched) > 20
    assert all(u.startswith("data:") for u in fetched)
    # no URL to fetch anywhere; the only http text is the XHTML namespace name
    urls = set(re.findall(r"https?://[^\s\"'`)]+", html))
    assert urls <= {"http://www.w3.org/1999/xhtml"}
    assert "ws://" not in html.replace("ws://${", "")  # the live viewer's websocket template only


def test_write_demo_page_default_name(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    path = write_demo_page()
    assert path == "ntheo-demo.html"
    assert (tmp_path / "ntheo-demo.html").stat().st_size > 100_000
    assert [p.name for p in tmp_path.iterdir()] == ["ntheo-demo.html"]  # no temp file left


def test_cli_view_html_exit_codes(tmp_path, capsys) -> None:
    csv = tmp_path / "t.csv"
    csv.write_text("x,y,z\n2000,1500,3000\n-4000,2500,1000\n")
    out = tmp_path / "v.html"
    assert main(["view", str(csv), "--html", str(out), "--exaggerate", "10"]) == 0
    assert out.exists()
    assert capsys.readouterr().out.strip() == str(out)
    csv.write_text("x,y,z\n2000,1500,3000\n0,5000,0\n")  # second one singular
    assert main(["view", str(csv), "--html", str(out), "--face", "2"]) == 3


def test_cli_view_bad_input_writes_nothing(tmp_path, capsys) -> None:
    csv = tmp_path / "t.csv"
    csv.write_text("x,y,z\n2000,1500,3000\n")
    out = tmp_path / "v.html"
    assert main(["view", str(csv), "--html", str(out), "--exaggerate", "1000"]) == 2
    assert "exaggerate" in capsys.readouterr().err
    csv.write_text("x,y,z\n2000,oops,3000\n")
    assert main(["view", str(csv), "--html", str(out)]) == 2
    err = capsys.readouterr().err
    assert "t.csv" in err
    assert ":2" in err
    assert main(["view", str(csv), "--html", str(out), "--joints", "a", "b"]) == 2
    csv.write_text("x,y,z\n2000,1500,3000\n")
    assert main(["view", str(csv), "--html", str(tmp_path / "no" / "v.html")]) == 2
    assert "cannot write" in capsys.readouterr().err
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir()] == ["t.csv"]


def _beam_vertices(obj: dict) -> np.ndarray:
    arr = obj["geometries"][0]["data"]["attributes"]["position"]["array"]
    return np.frombuffer(getattr(arr, "data", arr), dtype=np.float32).reshape(-1, 3)


def test_urdf_chain_view_draws_pinocchio_poses(tmp_path) -> None:
    chain_mod = pytest.importorskip("ntheo_pin.robot.chain")
    pytest.importorskip("ntheo_pin.robot.urdf")
    theo = Theodolite.paper()
    urdf = tmp_path / "paper.urdf"
    theo.to_urdf(urdf)
    chain = chain_mod.ChainAimer.from_urdf(urdf, joints=("vertical", "horizontal"), frame="laser", axis="x")
    T = np.array([[2.0, 1.5, 3.0], [-4.0, 2.5, 1.0]])
    res = chain.aim(T, face=1)
    assert list(res.status) == ["ok", "ok"]
    vis, window = _recording_visualizer()
    viz_draw.draw_aimed(vis, chain.lines, res, face=1)
    objs = {c["path"]: c for c in window.commands if c["type"] == "set_object"}
    P_pin, _ = chain.forward(res.theta)  # Pinocchio's forward kinematics
    for i in range(2):
        xyz = _beam_vertices(objs[f"/meshcat/ntheo/beams/{i}"]["object"])
        np.testing.assert_allclose(xyz[0], P_pin[i], atol=1e-5)  # float32 vertices
        np.testing.assert_allclose(xyz[1], T[i], atol=1e-5)
    # the command line form
    csv = tmp_path / "t.csv"
    csv.write_text("x,y,z\n2.0,1.5,3.0\n-4.0,2.5,1.0\n")
    out = tmp_path / "u.html"
    rc = main(
        [
            "view",
            str(csv),
            "--urdf",
            str(urdf),
            "--joints",
            "vertical",
            "horizontal",
            "--frame",
            "laser",
            "--axis",
            "x",
            "--html",
            str(out),
            "--exaggerate",
            "10",
        ]
    )
    assert rc == 0
    assert out.stat().st_size > 100_000


# ----------------------------------------------------------------------------- browser
def _chromium() -> str | None:
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None and os.environ.get("CI") == "true":
        pytest.fail("chromium is required in CI (scripts/install_sysdeps.sh installs it)")
    return exe


def _screenshot(exe: str, page: str, png: str, width: int = 1024, height: int = 768) -> None:
    with tempfile.TemporaryDirectory(prefix="ntheo-chromium-") as profile:
        cmd = [
            exe,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--enable-unsafe-swiftshader",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            f"--user-data-dir={profile}",
            # offline: every host name fails to resolve and any proxy use hits a closed port
            "--host-resolver-rules=MAP * ~NOTFOUND",
            "--proxy-server=http://127.0.0.1:9",
            f"--screenshot={png}",
            f"--window-size={width},{height}",
            "--virtual-time-budget=3000",
            "--run-all-compositor-stages-before-draw",
            "file://" + os.path.abspath(page),
        ]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, proc.stderr[-2000:]
        assert os.path.exists(png), proc.stderr[-2000:]


def _is_beam(px: np.ndarray) -> np.ndarray:
    r, g, b = (px[..., k].astype(int) for k in range(3))
    return (r > 200) & (g < 70) & (b < 70)


def _is_reached(px: np.ndarray) -> np.ndarray:
    r, g, b = (px[..., k].astype(int) for k in range(3))
    return (g > 60) & (g > 2 * r) & (g > 2 * b)


def _is_not_reached(px: np.ndarray) -> np.ndarray:  # violet 0x8a2be2, shaded
    r, g, b = (px[..., k].astype(int) for k in range(3))
    return (b > 60) & (r > 0.35 * b) & (g < 0.55 * r) & (b > g + 40)


def test_static_page_renders_in_headless_chromium(tmp_path) -> None:
    exe = _chromium()
    if exe is None:
        pytest.skip("chromium not installed")
    from PIL import Image

    theo = Theodolite.paper()
    res = _demo_result_with_miss(theo)
    page = tmp_path / "page.html"
    info = viz_page.write_page(page, theo, res, exaggerate=scene.DEMO_EXAGGERATE)
    png = str(tmp_path / "shot.png")
    W, H = 1024, 768
    _screenshot(exe, str(page), png, W, H)
    img = np.asarray(Image.open(png).convert("RGB"))
    assert img.shape == (H, W, 3)

    # background: the top-left area is the page's gradient top colour (white), nothing drawn
    corner = img[30:120, 10:150].reshape(-1, 3).astype(int)
    assert np.all(np.abs(corner - 255) <= 12)

    # target spheres: status colour fills the disc around the projected centre
    px, depth = _project(info.targets_world, info.camera_world, W, H)
    focal = H / 2 / math.tan(math.radians(75.0) / 2)
    for i in range(len(res)):
        rad = info.target_radius * focal / depth[i]  # projected radius [px]
        assert rad > 3, "targets too small to check"
        x, y = px[i]
        yy, xx = np.mgrid[0:H, 0:W]
        disc = (xx - x) ** 2 + (yy - y) ** 2 <= (0.6 * rad) ** 2
        test = _is_reached if info.reached[i] else _is_not_reached
        frac = float(np.mean(test(img[disc])))
        assert frac > 0.5, f"target {i} at ({x:.0f}, {y:.0f}): {frac:.2f} of the disc in colour"
        # and the colour does not appear far from any target (e.g. the top-left area)
    assert not np.any(_is_reached(img[30:120, 10:150]))
    assert not np.any(_is_beam(img[30:120, 10:150]))

    # beams: red pixels along the projected segment of each reached target's beam
    a, _ = _project(info.beam_start_world, info.camera_world, W, H)
    b, _ = _project(info.beam_end_world, info.camera_world, W, H)
    red = _is_beam(img)
    for i in np.flatnonzero(info.reached):
        hits = 0
        samples = np.linspace(0.25, 0.75, 21)
        for s in samples:
            x, y = (a[i] + s * (b[i] - a[i])).round().astype(int)
            win = red[max(y - 2, 0) : y + 3, max(x - 2, 0) : x + 3]
            hits += bool(win.any())
        assert hits >= 0.8 * len(samples), f"beam {i}: red at {hits}/{len(samples)} samples"
    # the red does not fill the picture: beams are thin lines
    assert 100 < int(red.sum()) < 0.02 * W * H


# ----------------------------------------------------------------------------- live server
def _listening(proc_pid: int) -> list:
    import psutil

    p = psutil.Process(proc_pid)
    conns = p.net_connections(kind="inet") if hasattr(p, "net_connections") else p.connections("inet")
    return [c for c in conns if c.status == psutil.CONN_LISTEN]


def test_live_server_thread_binds_loopback_and_stops() -> None:
    server = viz_server.LocalMeshcatServer().start()
    try:
        mine = _listening(os.getpid())
        ports = {int(server.web_url.rsplit(":", 1)[1].split("/")[0]), int(server.zmq_url.rsplit(":", 1)[1])}
        ours = [c for c in mine if c.laddr.port in ports]
        assert len(ours) == 2
        assert all(c.laddr.ip == "127.0.0.1" for c in ours)
        with urllib.request.urlopen(server.web_url, timeout=10) as r:
            assert r.status == 200
            assert b"meshcat" in r.read().lower()
    finally:
        server.stop()
    # stop() returns after zmq's I/O thread let go of the port (the bridge's own context)
    left = [c for c in _listening(os.getpid()) if c.laddr.port in ports]
    assert left == []


def test_live_view_command_listens_on_loopback_only(tmp_path) -> None:
    csv = tmp_path / "t.csv"
    csv.write_text("x,y,z\n2000,1500,3000\n-4000,2500,1000\n")
    proc = subprocess.Popen(
        [sys.executable, "-m", "ntheo_pin.cli", "view", str(csv), "--exaggerate", "20"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        url = proc.stdout.readline().strip()
        assert url.startswith("http://127.0.0.1:"), (url, proc.stderr.read() if proc.poll() else "")
        listening = _listening(proc.pid)
        assert len(listening) >= 2  # web (tornado) and zmq
        assert all(c.laddr.ip == "127.0.0.1" for c in listening), listening
        with urllib.request.urlopen(url, timeout=10) as r:
            assert r.status == 200
        proc.send_signal(signal.SIGINT)  # Ctrl-C
        assert proc.wait(timeout=15) == 130  # as any command stopped by SIGINT
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
        proc.stdout.close()
        proc.stderr.close()


# ----------------------------------------------------------------------------- QA round 2
#: QA round 2 instrument (metres) whose three face-2 targets the exact solver
#: reaches and the linear model does not (a strongly skewed instrument).
QA_INSTRUMENT = {
    "name": "qa-random",
    "unit": "m",
    "vertical_axis": {
        "direction": [-0.9644153507888067, 0.05558517282640518, 0.25848272616320367],
        "point": [-0.0064606475274676676, -0.007300354791668617, -0.005043827473463791],
    },
    "horizontal_axis": {
        "direction": [-0.15130527367676846, -0.9858498517879746, 0.07215804797267421],
        "point": [0.039802202641571735, 0.037486859607944734, 0.051660362446881804],
    },
    "laser_axis": {
        "direction": [0.3102343755889871, 0.02400511355524828, 0.9503569785749515],
        "point": [0.004033735512908132, -0.008503564230072433, -0.016920498042280532],
    },
}
QA_TARGETS_M = np.array(
    [
        [-2.622616488155625, -0.09926851355179812, 0.9227143727356553],
        [-1.6842517733264009, 0.006887291327520673, 0.6552825205215026],
        [-1.5363617247663746, -0.027996732369831457, 0.5784672442496966],
    ]
)
PAN_TILT_URDF = os.path.join(os.path.dirname(__file__), "data", "pan_tilt.urdf")
PAN_TILT_ARGS = ["--urdf", PAN_TILT_URDF, "--joints", "head_pan", "head_tilt", "--frame", "camera_link", "--axis", "x"]
PAN_TILT_TARGETS_M = np.array([[2.0, 0.5, 1.2], [1.5, -1.0, 0.8], [0.4, 1.8, 1.6]])


def _write_csv(path, T: np.ndarray) -> str:
    path.write_text("x,y,z\n" + "".join(f"{a!r},{b!r},{c!r}\n" for a, b, c in T.tolist()))
    return str(path)


def _qa_files(tmp_path) -> tuple[str, str]:
    import json

    inst = tmp_path / "qa.json"
    inst.write_text(json.dumps(QA_INSTRUMENT))
    return str(inst), _write_csv(tmp_path / "qa.csv", QA_TARGETS_M)


def _record_draws(monkeypatch) -> list:
    """Make viz_draw.draw_aimed record (theo, result, kwargs) of every call, then draw as before."""
    calls = []
    original = viz_draw.draw_aimed

    def spy(vis, theo, result, **kw):
        calls.append((theo, result, kw))
        return original(vis, theo, result, **kw)

    monkeypatch.setattr(viz_page, "draw_aimed", spy)
    return calls


def test_cli_view_aims_like_ntheo_aim(tmp_path, capsys, monkeypatch) -> None:
    inst, csv = _qa_files(tmp_path)
    out = tmp_path / "v.html"
    for method, want_rc in ((None, 0), ("linear", 3), ("exact", 0)):
        extra = [] if method is None else ["--method", method]
        aim_out = tmp_path / "aim.csv"
        rc_aim = main(["aim", csv, "--instrument", inst, "--face", "2", "-o", str(aim_out)] + extra)
        aimed = np.genfromtxt(aim_out, delimiter=",", names=True, dtype=None, encoding="utf-8")
        calls = _record_draws(monkeypatch)
        rc_view = main(["view", csv, "--instrument", inst, "--face", "2", "--html", str(out)] + extra)
        assert (rc_aim, rc_view) == (want_rc, want_rc), method
        # the view draws the angles and statuses `ntheo aim` printed (repr floats: exact)
        ((_, res, _),) = calls
        assert list(res.status) == list(aimed["status"])
        np.testing.assert_array_equal(res.theta[:, 0], aimed["theta1"])
        np.testing.assert_array_equal(res.theta[:, 1], aimed["theta2"])
        monkeypatch.undo()
    # --method applies to URDF chains too (exact all-branch or the linear model)
    pt = _write_csv(tmp_path / "pt.csv", PAN_TILT_TARGETS_M)
    for method in ("exact", "linear"):
        assert main(["view", pt, "--html", str(out), "--method", method] + PAN_TILT_ARGS) == 0


def test_exaggerated_view_draws_truly_reached_targets_reached() -> None:
    theo = Theodolite.from_dict(QA_INSTRUMENT)
    res = theo.aim(QA_TARGETS_M, face=2)  # exact: all three ok
    assert list(res.status) == ["ok"] * 3
    vis, window = _recording_visualizer()
    # at x1.5 the exaggerated copy cannot reach these targets (exact solver: unreachable)
    info = viz_draw.draw_aimed(vis, theo, res, face=2, exaggerate=1.5)
    objs = {c["path"]: c for c in window.commands if c["type"] == "set_object"}
    assert info.reached.tolist() == [True] * 3
    for i in range(3):
        beam = objs[f"/meshcat/ntheo/beams/{i}"]["object"]
        assert beam["materials"][0]["color"] == scene.COLOURS["beam"]
        np.testing.assert_allclose(_beam_vertices(beam)[1], QA_TARGETS_M[i], atol=1e-6)  # float32
        sph = objs[f"/meshcat/ntheo/targets/{i}"]["object"]
        assert sph["materials"][0]["color"] == scene.COLOURS["reached"]
    assert any("straight" in n for n in info.notes)


def test_cli_view_checks_the_target_count_before_aiming(tmp_path, capsys, monkeypatch) -> None:
    def no_aim(*a, **k):
        raise AssertionError("aimed before the target count was checked")

    monkeypatch.setattr(Theodolite, "aim", no_aim)
    path = tmp_path / "many.npy"
    np.save(path, np.tile([1000.0, 2000.0, 3000.0], (scene.MAX_TARGETS + 1, 1)))
    out = tmp_path / "v.html"
    assert main(["view", str(path), "--html", str(out)]) == 2
    assert f"at most {scene.MAX_TARGETS}" in capsys.readouterr().err
    assert not out.exists()


def _pin_geometry(chain):
    """Pinocchio's own visual GeometryModel of pan_tilt.urdf (its URDF parser, not yourdfpy)."""
    import pinocchio as pin

    with open(PAN_TILT_URDF, encoding="utf-8") as fh:
        text = fh.read()
    geom = pin.buildGeomFromUrdfString(chain.model, text, pin.VISUAL)
    return geom, pin.GeometryData(geom)


def _world_pose(commands: list, path: str, frame: int | None) -> np.ndarray:
    """Pose (4, 4) of meshcat ``path`` in the instrument frame: static transforms along the
    path, alidade and telescope from the animation keyframe ``frame`` (None: static ones)."""
    tfs = {c["path"]: np.array(c["matrix"]).reshape(4, 4).T for c in commands if c["type"] == "set_transform"}
    clips = {}
    for c in commands:
        if c["type"] == "set_animation":
            clips = {a["path"]: a["clip"] for a in c["animations"]}
    T = np.eye(4)
    parts = path.split("/")
    for k in range(len(["", "meshcat", "ntheo", ""]), len(parts) + 1):
        p = "/".join(parts[:k])
        if frame is not None and p in clips:
            T = T @ _track_pose(clips[p], frame)
        elif p in tfs:
            T = T @ tfs[p]
    return T


@pytest.mark.parametrize("q0", [None, {"torso_lift": 0.2}])
def test_urdf_visuals_drawn_at_pinocchio_placements(q0) -> None:
    import pinocchio as pin

    from ntheo_pin.robot.chain import ChainAimer

    chain = ChainAimer.from_urdf(PAN_TILT_URDF, joints=("head_pan", "head_tilt"), frame="camera_link", axis="x", q0=q0)
    res = chain.aim(PAN_TILT_TARGETS_M, face=1)
    assert list(res.status) == ["ok"] * 3
    visuals, notes = viz_urdf.urdf_visuals(chain, PAN_TILT_URDF)
    assert notes == []
    vis, window = _recording_visualizer()
    info = viz_draw.draw_aimed(vis, chain.lines, res, face=1, visuals=visuals)
    objs = {c["path"]: c["object"] for c in window.commands if c["type"] == "set_object"}
    assert not any(p.endswith(("/pedestal", "/tube", "/plate")) for p in objs)  # no generic body
    geom, gdata = _pin_geometry(chain)
    links = [chain.model.frames[o.parentFrame].name for o in geom.geometryObjects]
    assert links == ["base_link", "torso", "head_pan_link", "head_tilt_link"]
    assert [v.name.split("/")[0] for v in visuals] == links
    hold, move = scene.HOLD_FRAMES, scene.MOVE_FRAMES
    for i in range(len(res)):
        pin.updateGeometryPlacements(chain.model, chain.data, geom, gdata, chain.q(res.theta[i]))
        frames = [hold + (i + 1) * move + i * hold] + ([None] if i == 0 else [])
        for obj, oMg, v in zip(geom.geometryObjects, gdata.oMg, visuals, strict=True):
            ref = np.asarray(oMg.homogeneous)
            path = info.visual_paths[v.name]
            drawn = objs[path]["geometries"][0]
            for frame in frames:  # the keyframe, and the static pose at target 0
                T = _world_pose(window.commands, path, frame)
                # float64 keyframes and matrices: 1e-9 m / 1e-9 rad
                np.testing.assert_allclose(T[:3, 3], ref[:3, 3], atol=1e-9)
                if v.kind == "cylinder":
                    # three.js cylinder axis (local y) drawn along the URDF's (local z);
                    # with x kept, this fixes the (orthonormal) rotation
                    np.testing.assert_allclose(T[:3, 1], ref[:3, 2], atol=1e-9)
                    np.testing.assert_allclose(T[:3, 0], ref[:3, 0], atol=1e-9)
                else:
                    np.testing.assert_allclose(T[:3, :3], ref[:3, :3], atol=1e-9)
            if drawn["type"] == "BoxGeometry":
                size = 2 * np.asarray(obj.geometry.halfSide)
                np.testing.assert_allclose([drawn["width"], drawn["height"], drawn["depth"]], size, atol=1e-12)
            else:
                assert drawn["type"] == "CylinderGeometry"
                assert drawn["height"] == pytest.approx(2 * obj.geometry.halfLength, abs=1e-12)
                assert drawn["radiusTop"] == pytest.approx(obj.geometry.radius, abs=1e-12)
    # the head box moves with the tilt joint and the pan box with pan only
    assert [v.part for v in visuals] == ["base", "base", "alidade", "telescope"]


def test_urdf_mesh_visual_skipped_with_a_note(tmp_path) -> None:
    from ntheo_pin.robot.chain import ChainAimer

    with open(PAN_TILT_URDF, encoding="utf-8") as fh:
        text = fh.read()
    text = text.replace(
        '<link name="neck"/>',
        '<link name="neck"><visual><geometry><mesh filename="package://nowhere/neck.stl"/></geometry></visual></link>',
    )
    urdf = tmp_path / "mesh.urdf"
    urdf.write_text(text)
    chain = ChainAimer.from_urdf(urdf, joints=("head_pan", "head_tilt"), frame="camera_link")
    visuals, notes = viz_urdf.urdf_visuals(chain, urdf)
    assert len(visuals) == 4
    assert len(notes) == 1
    assert "neck" in notes[0]
    assert "mesh" in notes[0]


def test_cli_view_urdf_q0(tmp_path, capsys, monkeypatch) -> None:
    from ntheo_pin.robot.chain import ChainAimer
    from ntheo_pin.viz import robot as viz_robot

    csv = _write_csv(tmp_path / "pt.csv", PAN_TILT_TARGETS_M)
    q0 = tmp_path / "q0.json"
    q0.write_text('{"torso_lift": 0.2}')
    out = tmp_path / "u.html"
    calls = []
    original = viz_robot.draw_robot_aimed

    def spy(vis, chain, result, gmodel, **kw):
        calls.append((chain, result, gmodel))
        return original(vis, chain, result, gmodel, **kw)

    monkeypatch.setattr(viz_page, "draw_robot_aimed", spy)
    assert main(["view", csv, "--html", str(out), "--q0", str(q0)] + PAN_TILT_ARGS) == 0
    ((chain, res, gmodel),) = calls
    ref = ChainAimer.from_urdf(
        PAN_TILT_URDF, joints=("head_pan", "head_tilt"), frame="camera_link", q0={"torso_lift": 0.2}
    )
    # the drawn configurations have the torso lifted and the head at the aimed angles
    iq = ref.model.joints[ref.model.getJointId("torso_lift")].idx_q
    assert np.all(res.q[:, iq] == 0.2)
    P_ref, V_ref = ref.forward(res.theta)
    assert np.all(np.linalg.norm(np.cross(PAN_TILT_TARGETS_M - P_ref, V_ref), axis=1) < 1e-9)
    assert gmodel.ngeoms == 4  # the URDF's own visuals, by Pinocchio
    monkeypatch.undo()
    # errors: q0 naming the file, q0 without --urdf, nothing written
    out.unlink()
    q0.write_text('{"torso_lift": 9.0}')
    assert main(["view", csv, "--html", str(out), "--q0", str(q0)] + PAN_TILT_ARGS) == 2
    assert "q0.json" in capsys.readouterr().err
    q0.write_text("[1, 2]")
    assert main(["view", csv, "--html", str(out), "--q0", str(q0)] + PAN_TILT_ARGS) == 2
    assert "q0.json" in capsys.readouterr().err
    assert main(["view", csv, "--html", str(out), "--q0", str(q0)]) == 2
    assert "need --urdf" in capsys.readouterr().err
    assert not out.exists()
