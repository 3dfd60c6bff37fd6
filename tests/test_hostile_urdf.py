"""Hostile URDFs and meshes: huge trees refused before Pinocchio, memory, meshes outside a package.

Huge trees, the mesh size limit and meshes outside their package.  The
deep chain runs in a child process (Pinocchio crashed on it: a crash must not
take pytest with it), the memory of a 300-joint model is the peak RSS of a
child; the mesh rules are checked through :func:`ntheo_pin.viz.robot.visual_model`
(what is drawn) and ``ntheo view --urdf ... --html`` (the message, the page).
"""

from __future__ import annotations

import base64
import os
import subprocess
import sys
import warnings
from pathlib import Path

import pytest
from helpers import run_cli

from ntheo_pin.robot import urdf_read

#: The limits (read from the module when it has them: the file also runs on older code).
MAX_URDF_LINKS = getattr(urdf_read, "MAX_URDF_LINKS", 1000)
MAX_URDF_DEPTH = getattr(urdf_read, "MAX_URDF_DEPTH", 100)

ROOT = Path(__file__).resolve().parents[1]
PAN_TILT = ROOT / "tests" / "data" / "pan_tilt.urdf"

HEAD = """<robot name="{name}">
  <link name="base"/><link name="pan_link"/><link name="cam">{visual}</link>
  <joint name="pan" type="revolute"><parent link="base"/><child link="pan_link"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="tilt" type="revolute"><parent link="pan_link"/><child link="cam"/>
    <origin xyz="0.02 0 0.1"/><axis xyz="0 1 0"/><limit lower="-1.5" upper="1.5" effort="1" velocity="1"/></joint>
"""
CHAIN = ["--joints", "pan", "tilt", "--frame", "cam", "--axis", "x"]
STL = b"""solid secret
facet normal 0 0 1
 outer loop
  vertex 0 0 0
  vertex 0.1 0 0
  vertex 0 0.1 0
 endloop
endfacet
endsolid secret
"""


def env() -> dict:
    return dict(
        os.environ,
        PYTHONPATH=os.pathsep.join([str(ROOT)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]),
    )


def robot(extra: str = "", visual: str = "", name: str = "r") -> str:
    return HEAD.format(name=name, visual=visual) + extra + "</robot>\n"


def fixed_chain(n: int) -> str:
    """A pan-tilt head on a chain of n fixed links."""
    parts = [
        f'<link name="f{i}"/><joint name="fj{i}" type="fixed"><parent link="{"base" if i == 0 else f"f{i - 1}"}"/>'
        f'<child link="f{i}"/></joint>'
        for i in range(n)
    ]
    return robot("\n".join(parts))


def star(n: int) -> str:
    """A pan-tilt head and n revolute joints on the base link (a 50 kB file for n = 300)."""
    parts = [
        f'<link name="l{i}"/><joint name="j{i}" type="revolute"><parent link="base"/>'
        f'<child link="l{i}"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" '
        'velocity="1"/></joint>'
        for i in range(n)
    ]
    return robot("\n".join(parts))


@pytest.fixture
def targets(tmp_path) -> Path:
    p = tmp_path / "t.csv"
    p.write_text("x,y,z\n1.0,2.0,0.5\n")
    return p


# ===================================== huge URDF trees refused before Pinocchio
def test_limits_are_generous_for_real_robots():
    assert urdf_read.MAX_URDF_LINKS == MAX_URDF_LINKS
    assert urdf_read.MAX_URDF_DEPTH == MAX_URDF_DEPTH
    assert MAX_URDF_LINKS >= 10 * 83
    assert MAX_URDF_DEPTH >= 5 * 15


def test_5000_fixed_links_in_a_chain_refused_not_a_crash(targets, tmp_path):
    u = tmp_path / "deep.urdf"
    u.write_text(fixed_chain(5000))
    p = subprocess.run(
        [
            sys.executable,
            "-c",
            "import sys; from ntheo_pin.cli import main; sys.exit(main())",
            "aim",
            str(targets),
            "--urdf",
            str(u),
            *CHAIN,
        ],
        capture_output=True,
        text=True,
        env=env(),
        timeout=120,
    )
    assert p.returncode == 2, (p.returncode, p.stderr[-2000:])
    assert "deep.urdf" in p.stderr
    assert f"limit of {MAX_URDF_LINKS}" in p.stderr


def test_deeper_than_the_depth_limit_refused(targets, tmp_path, capsys):
    u = tmp_path / "deep.urdf"
    u.write_text(fixed_chain(MAX_URDF_DEPTH + 50))
    rc, out, err = run_cli(["aim", targets, "--urdf", u, *CHAIN], capsys)
    assert rc == 2, err
    assert f"link 'f{MAX_URDF_DEPTH + 49}' is {MAX_URDF_DEPTH + 50} joints from the root" in err
    assert out == ""


def test_at_the_depth_limit_accepted(targets, tmp_path, capsys):
    u = tmp_path / "deep.urdf"
    u.write_text(fixed_chain(MAX_URDF_DEPTH - 1))
    rc, _, err = run_cli(["aim", targets, "--urdf", u, *CHAIN], capsys)
    assert rc == 0, err


def test_2000_joints_on_one_link_refused(targets, tmp_path, capsys):
    u = tmp_path / "star.urdf"
    u.write_text(star(2000))
    rc, out, err = run_cli(["aim", targets, "--urdf", u, *CHAIN], capsys)
    assert rc == 2, err
    assert "2003 <link> elements: more than the limit of 1000" in err
    assert "star.urdf" in err


MEMORY = """
import resource, sys
import numpy as np
from ntheo_pin.robot.chain import ChainAimer
small = ChainAimer.from_urdf(sys.argv[2], ("head_pan", "head_tilt"), "camera_link")
small.aim(np.array([[1.0, 2.0, 0.5]]))
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
chain = ChainAimer.from_urdf(sys.argv[1], ("pan", "tilt"), "cam")
res = chain.aim(np.array([[1.0, 2.0, 0.5], [3.0, -1.0, 0.2]]))
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print((peak - base) / 1024.0, ",".join(res.status))
"""


def test_300_joints_on_one_link_stay_under_200_mb(tmp_path):
    """Peak RSS of setting up and aiming a 300-joint model, beyond the same for a small one."""
    u = tmp_path / "star300.urdf"
    u.write_text(star(300))
    p = subprocess.run(
        [sys.executable, "-c", MEMORY, str(u), str(PAN_TILT)], capture_output=True, text=True, env=env(), timeout=300
    )
    assert p.returncode == 0, p.stderr[-2000:]
    mib, status = p.stdout.split()
    assert status == "ok,ok"
    assert float(mib) < 200.0, f"{mib} MiB more for 300 joints"


# ======================================== meshes outside the package, mesh size
@pytest.fixture
def workspace(tmp_path):
    """tmp/secret/x.stl outside; tmp/ws/src/mypkg/{meshes,urdf}; a link in meshes/ to the secret."""
    secret = tmp_path / "secret"
    secret.mkdir()
    (secret / "x.stl").write_bytes(STL)
    pkg = tmp_path / "ws" / "src" / "mypkg"
    (pkg / "meshes").mkdir(parents=True)
    (pkg / "urdf").mkdir()
    (pkg / "meshes" / "ok.stl").write_bytes(STL.replace(b"secret", b"inside"))
    (pkg / "urdf" / "ok.stl").write_bytes(STL.replace(b"secret", b"besides"))
    (pkg / "meshes" / "link.stl").symlink_to(secret / "x.stl")
    return tmp_path, pkg


def _mesh_robot(pkg: Path, filename: str) -> Path:
    u = pkg / "urdf" / "robot.urdf"
    u.write_text(robot(visual=f'<visual name="shell"><geometry><mesh filename="{filename}"/></geometry></visual>'))
    return u


def _drawn(pkg: Path, filename: str, **kw) -> tuple[bool, list[str]]:
    """Is the mesh in the visual model; the warnings issued."""
    from ntheo_pin.robot.chain import ChainAimer
    from ntheo_pin.viz.robot import MeshNotFoundWarning, visual_model

    u = _mesh_robot(pkg, filename)
    chain = ChainAimer.from_urdf(u, ("pan", "tilt"), "cam")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", MeshNotFoundWarning)
        gmodel, notes = visual_model(chain, u, [pkg.parent], **kw)
    meshes = [o for o in gmodel.geometryObjects if (o.meshPath or "").endswith(".stl")]
    return bool(meshes), [str(w.message) for w in caught]


@pytest.mark.parametrize("name", ["package://mypkg/meshes/ok.stl", "ok.stl", "./ok.stl"])
def test_meshes_inside_are_drawn(workspace, name):
    _, pkg = workspace
    drawn, warned = _drawn(pkg, name)
    assert drawn
    assert warned == []


@pytest.mark.parametrize(
    ("name", "why"),
    [
        ("../../../../secret/x.stl", "outside the URDF's folder"),
        ("../meshes/ok.stl", "outside the URDF's folder"),
        ("package://mypkg/../../../secret/x.stl", "outside the folder of package 'mypkg'"),
        ("package://mypkg/meshes/link.stl", "outside the folder of package 'mypkg'"),
    ],
)
def test_meshes_outside_are_a_named_warning_and_not_drawn(workspace, name, why):
    _, pkg = workspace
    drawn, warned = _drawn(pkg, name)
    assert not drawn
    assert len(warned) == 1, warned
    assert why in warned[0], warned
    assert name in warned[0], warned
    assert "robot.urdf:" in warned[0]
    assert "link 'cam'" in warned[0]
    assert "--allow-mesh-outside" in warned[0]


def test_allow_mesh_outside_draws_them(workspace):
    _, pkg = workspace
    drawn, warned = _drawn(pkg, "../../../../secret/x.stl", allow_outside=True)
    assert drawn
    assert warned == []


def test_absolute_file_url_stays_allowed(workspace):
    tmp, pkg = workspace
    drawn, warned = _drawn(pkg, f"file://{tmp / 'secret' / 'x.stl'}")
    assert drawn
    assert warned == []


def test_view_page_does_not_embed_an_outside_mesh(workspace, tmp_path, capsys):
    tmp, pkg = workspace
    u = _mesh_robot(pkg, "package://mypkg/../../../secret/x.stl")
    t = tmp_path / "t.csv"
    t.write_text("x,y,z\n1.0,2.0,0.5\n")
    page = tmp_path / "page.html"
    rc, out, err = run_cli(["view", t, "--urdf", u, *CHAIN, "--package-dir", pkg.parent, "--html", page], capsys)
    assert rc == 0, err
    assert "outside the folder of package 'mypkg'" in err
    html = page.read_bytes()
    assert b"solid secret" not in html
    assert base64.b64encode(STL)[:40] not in html
    rc, _, err = run_cli(
        ["view", t, "--urdf", u, *CHAIN, "--package-dir", pkg.parent, "--html", page, "--allow-mesh-outside"], capsys
    )
    assert rc == 0, err
    assert "outside" not in err, err


def test_mesh_file_over_the_size_limit_not_read(workspace):
    from ntheo_pin.viz import robot as viz_robot

    MAX_MESH_BYTES = getattr(viz_robot, "MAX_MESH_BYTES", 128 << 20)
    _, pkg = workspace
    with open(pkg / "meshes" / "huge.stl", "wb") as fh:
        fh.truncate(MAX_MESH_BYTES + 1)  # sparse: nothing is written to the disk
    drawn, warned = _drawn(pkg, "package://mypkg/meshes/huge.stl")
    assert not drawn
    assert len(warned) == 1, warned
    assert "larger than the limit" in warned[0], warned
