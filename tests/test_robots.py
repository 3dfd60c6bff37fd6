"""Real robots of example-robot-data: every pan-tilt head aims, free-flyer postures, best effort,
the CLI, and the robot's own meshes in the viewer.

References are independent of the code under test: Pinocchio models built here with
``pin.buildModelFromUrdf`` (a free-flyer with ``pin.JointModelFreeFlyer()``), configurations
taken from ``result.q`` as they are, rays from ``framesForwardKinematics``; "no better pose" claims
by dense grids over the joint-limit box.
"""

from __future__ import annotations

import csv
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from ntheo_pin import ChainAimer
from ntheo_pin.cli import main
from ntheo_pin.viz.robot import example_robot_data_share

SHARE = example_robot_data_share()
pytestmark = pytest.mark.skipif(SHARE is None, reason="example-robot-data is not installed")
ROBOTS = os.path.join(SHARE or "", "example-robot-data", "robots")
AXES = {"x": [1.0, 0, 0], "y": [0, 1.0, 0], "z": [0, 0, 1.0]}
MISS_TOL_M = 1e-9

#: Every pan-tilt head of example-robot-data 6.0.0 (/tmp/h11/REPORT.md): URDF, pan, tilt,
#: camera frame, ray axis.  Pan is the joint nearer the root (Talos and iCub turn pitch first).
HEADS = [
    ("tiago_description/robots/tiago_no_hand.urdf", "head_1_joint", "head_2_joint", "xtion_rgb_optical_frame", "z"),
    ("tiago_description/robots/tiago.urdf", "head_1_joint", "head_2_joint", "xtion_rgb_optical_frame", "z"),
    ("tiago_description/robots/tiago_dual.urdf", "head_1_joint", "head_2_joint", "xtion_rgb_optical_frame", "z"),
    ("tiago_pro_description/robots/tiago_pro.urdf", "head_1_joint", "head_2_joint", "head_front_camera_link", "x"),
    ("talos_data/robots/talos_reduced.urdf", "head_1_joint", "head_2_joint", "rgbd_rgb_optical_frame", "z"),
    ("talos_data/robots/talos_reduced_box.urdf", "head_1_joint", "head_2_joint", "rgbd_rgb_optical_frame", "z"),
    ("talos_data/robots/talos_reduced_corrected.urdf", "head_1_joint", "head_2_joint", "rgbd_rgb_optical_frame", "z"),
    ("talos_data/robots/talos_full_v2.urdf", "head_1_joint", "head_2_joint", "rgbd_rgb_optical_frame", "z"),
    ("talos_data/robots/talos_full_v2_box.urdf", "head_1_joint", "head_2_joint", "rgbd_rgb_optical_frame", "z"),
    ("pr2_description/urdf/pr2.urdf", "head_pan_joint", "head_tilt_joint", "high_def_optical_frame", "z"),
    ("romeo_description/urdf/romeo.urdf", "NeckYaw", "NeckPitch", "CameraLeft_frame", "x"),
    ("romeo_description/urdf/romeo_small.urdf", "NeckYaw", "NeckPitch", "CameraLeft_frame", "x"),
    ("romeo_description/urdf/romeo_laas_small.urdf", "NeckYaw_joint", "NeckPitch_joint", "CameraLeft_sensor", "x"),
    ("icub_description/robots/icub.urdf", "neck_pitch", "neck_yaw", "head", "x"),
    ("alex_description/urdf/alex_nub_hands.urdf", "NeckYaw", "NeckPitch", "Head", "x"),
    ("alex_description/urdf/alex_psyonic_hands.urdf", "NeckYaw", "NeckPitch", "Head", "x"),
    ("alex_description/urdf/alex_sake_hands.urdf", "NeckYaw", "NeckPitch", "Head", "x"),
    ("centauro_description/urdf/centauro.urdf", "torso_yaw", "d435_head_joint", "D435_head_camera_link", "x"),
]
TIAGO = HEADS[0]
TALOS = HEADS[4]
_CACHE: dict = {}


def chain_of(head, floating_base=False) -> ChainAimer:
    key = (head[0], floating_base)
    if key not in _CACHE:
        _CACHE[key] = ChainAimer.from_urdf(
            os.path.join(ROBOTS, head[0]), head[1:3], head[3], head[4], floating_base=floating_base, mimic=False
        )  # as IndependentFK builds them
    return _CACHE[key]


class IndependentFK:
    """The camera ray of a robot by Pinocchio, built here (not by ntheo_pin)."""

    def __init__(self, head, floating_base=False):
        path = os.path.join(ROBOTS, head[0])
        self.model = (
            pin.buildModelFromUrdf(path, pin.JointModelFreeFlyer()) if floating_base else pin.buildModelFromUrdf(path)
        )
        self.data = self.model.createData()
        self.fid = self.model.getFrameId(head[3])
        self.axis = np.array(AXES[head[4]])
        self.jq = [self.model.joints[self.model.getJointId(n)] for n in head[1:3]]

    def ray(self, q):
        pin.framesForwardKinematics(self.model, self.data, q)
        M = self.data.oMf[self.fid]
        return M.translation.copy(), M.rotation @ self.axis

    def frame(self, name, q):
        pin.framesForwardKinematics(self.model, self.data, q)
        M = self.data.oMf[self.model.getFrameId(name)]
        return M.rotation.copy(), M.translation.copy()

    def set_head(self, q, th):
        q = q.copy()
        for j, t in zip(self.jq, th, strict=True):
            if j.nq == 2:
                q[j.idx_q : j.idx_q + 2] = np.cos(t), np.sin(t)
            else:
                q[j.idx_q] = t
        return q

    def head_limits(self):
        out = []
        for j in self.jq:
            out.append(
                (-np.pi, np.pi)
                if j.nq == 2
                else (self.model.lowerPositionLimit[j.idx_q], self.model.upperPositionLimit[j.idx_q])
            )
        return np.array(out)

    def random_posture(self, rng, base=False):
        """Neutral, every bounded 1-dof joint at a random in-limit value, a random base pose."""
        q = pin.neutral(self.model)
        for jid in range(1, self.model.njoints):
            j = self.model.joints[jid]
            if j.nq == 1 and j.nv == 1:
                lo, hi = self.model.lowerPositionLimit[j.idx_q], self.model.upperPositionLimit[j.idx_q]
                if np.isfinite(lo) and np.isfinite(hi):
                    q[j.idx_q] = rng.uniform(lo, hi)
        if base:
            q[:3] = rng.uniform(-3, 3, 3)
            quat = rng.normal(size=4)
            q[3:7] = quat / np.linalg.norm(quat)
        return q


def check_rows(fk, res, T, q_rest=None):
    """Every row ok, result.q used as is: miss <= 1e-9 m, in front, head within its limits,
    the rest of the body as given."""
    assert list(res.status) == ["ok"] * len(T), res.counts()
    lim = fk.head_limits()
    for i, qi in enumerate(res.q):
        P, V = fk.ray(qi)
        D = T[i] - P
        assert np.linalg.norm(np.cross(D, V)) <= MISS_TOL_M
        assert D @ V > 0
        for k, j in enumerate(fk.jq):
            if j.nq == 1:
                assert lim[k, 0] <= qi[j.idx_q] <= lim[k, 1]
        if q_rest is not None:
            mask = np.ones(len(qi), bool)
            for j in fk.jq:
                mask[j.idx_q : j.idx_q + j.nq] = False
            np.testing.assert_array_equal(qi[mask], q_rest[mask])
        # pointing_error is the angle of the returned pose's own ray (rounding on a hit)
        assert abs(res.pointing_error[i] - np.arctan2(np.linalg.norm(np.cross(D, V)), D @ V)) <= 1e-12
    assert np.all(res.pointing_error <= 1e-12)


def targets_along_ray(fk, q, rng, n, margin=0.02):
    lim = fk.head_limits()
    th = rng.uniform(lim[:, 0] + margin, lim[:, 1] - margin, (n, 2))
    T = []
    for t in th:
        P, V = fk.ray(fk.set_head(q, t))
        T.append(P + rng.uniform(0.3, 6.0) * V)
    return np.array(T)


@pytest.mark.parametrize("head", HEADS, ids=[os.path.basename(h[0])[:-5] for h in HEADS])
def test_every_pan_tilt_head_aims_reachable_in_limit_targets(head):
    fk = IndependentFK(head)
    chain = chain_of(head)
    rng = np.random.default_rng(abs(hash(head[0])) % 2**32)
    q = pin.neutral(fk.model)
    T = targets_along_ray(fk, q, rng, 6)
    check_rows(fk, chain.aim(T), T)
    # another posture of the rest of the body, given as a full q
    q2 = fk.random_posture(rng)
    T2 = targets_along_ray(fk, q2, rng, 4)
    check_rows(fk, chain.aim(T2, q=q2), T2, q_rest=q2)


@pytest.mark.parametrize("head", [TIAGO, TALOS], ids=["tiago", "talos"])
def test_verify_pinocchio_and_linear_agree(head):
    fk, chain = IndependentFK(head), chain_of(head)
    rng = np.random.default_rng(3)
    T = targets_along_ray(fk, pin.neutral(fk.model), rng, 20)
    a, b, c = chain.aim(T), chain.aim(T, verify="pinocchio"), chain.aim(T, method="linear")
    check_rows(fk, b, T)
    check_rows(fk, c, T)
    np.testing.assert_allclose(a.residual, b.residual, atol=1e-12)
    np.testing.assert_allclose(a.range, b.range, atol=1e-12)
    assert np.abs(a.theta - c.theta).max() <= 1e-9


def test_talos_free_flyer_world_and_frame_targets():
    head = TALOS
    fk = IndependentFK(head, floating_base=True)
    chain = chain_of(head, floating_base=True)
    assert chain.model.nq == fk.model.nq == 39
    rng = np.random.default_rng(11)
    for _ in range(3):
        q = fk.random_posture(rng, base=True)
        T = targets_along_ray(fk, q, rng, 8)
        check_rows(fk, chain.aim(T, q=q), T, q_rest=q)
        R, p = fk.frame("torso_2_link", q)
        T_local = (T - p) @ R  # the same points in the torso frame at q
        res = chain.aim(T_local, q=q, target_frame="torso_2_link")
        check_rows(fk, res, T, q_rest=q)
        np.testing.assert_allclose(res.targets, T, atol=1e-12)
        q_new, row = chain.look_at(T[0], q)
        check_rows(fk, row, T[:1], q_rest=q)
        np.testing.assert_array_equal(q_new, row.q[0])


@pytest.mark.parametrize("head", [TIAGO, TALOS, HEADS[14]], ids=["tiago", "talos", "alex"])
def test_behind_the_robot_best_effort_beats_a_dense_grid(head):
    fk, chain = IndependentFK(head), chain_of(head)
    q = pin.neutral(fk.model)
    P0, V0 = fk.ray(q)
    side = np.cross(V0, [0, 0, 1.0])
    T = np.array([P0 - 2.5 * V0, P0 - 2.0 * V0 + 0.8 * side, P0 - 3.0 * V0 - 0.5 * side + [0, 0, 1.0]])
    res = chain.aim(T)
    assert list(res.status) == ["out_of_limits"] * len(T)
    lim = fk.head_limits()
    G = np.stack(np.meshgrid(np.linspace(*lim[0], 121), np.linspace(*lim[1], 121), indexing="ij"), axis=-1).reshape(
        -1, 2
    )
    rays = [fk.ray(fk.set_head(q, g)) for g in G]
    Pg = np.array([r[0] for r in rays])
    Vg = np.array([r[1] for r in rays])
    for i, t in enumerate(T):
        P, V = fk.ray(res.q[i])
        D = t - P
        e = np.arctan2(np.linalg.norm(np.cross(D, V)), D @ V)
        assert abs(e - res.pointing_error[i]) <= 1e-9
        assert res.pointing_error[i] > 0
        Dg = t - Pg
        eg = np.arctan2(np.linalg.norm(np.cross(Dg, Vg), axis=1), np.einsum("ij,ij->i", Dg, Vg))
        assert res.pointing_error[i] <= eg.min() + 1e-6
        assert np.all((res.theta[i] >= lim[:, 0]) & (res.theta[i] <= lim[:, 1]))


@pytest.mark.parametrize("head", [TALOS, HEADS[13]], ids=["talos", "icub"])
def test_compiled_best_pointing_equals_the_numpy_reference(head):
    # the same search (grid, local minima, zooms) compiled and in numpy: errors equal to
    # rounding, angles in the limits; on targets all around the head (most out of reach)
    from ntheo_pin.solve.limits import best_pointing

    chain = chain_of(head)
    post = chain.posture(pin.neutral(chain.model))
    rng = np.random.default_rng(12)
    T = post.L[1] + rng.normal(size=(150, 3)) * 2.0
    a_th, a_e = best_pointing(post.params(), T, chain.limits)
    b_th, b_e = best_pointing(post.params(), T, chain.limits, backend="numpy")
    assert np.abs(a_e - b_e).max() <= 1e-12
    assert np.count_nonzero(a_e > 1e-3) > 50
    assert np.all((a_th >= chain.limits[:, 0]) & (a_th <= chain.limits[:, 1]))
    with pytest.raises(ValueError, match="unknown backend"):
        best_pointing(post.params(), T[:1], chain.limits, backend="torch")


# ------------------------------------------------------------------ command line
def _write(path, T):
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["x", "y", "z"])
        w.writerows([[repr(float(x)) for x in row] for row in T])


@pytest.mark.parametrize(
    ("head", "base"), [(TIAGO, False), (TALOS, False), (TALOS, True)], ids=["tiago", "talos", "talos-free-flyer"]
)
def test_cli_aims_tiago_and_talos(tmp_path, head, base):
    fk = IndependentFK(head, floating_base=base)
    rng = np.random.default_rng(5)
    q = fk.random_posture(rng, base=base)
    T = targets_along_ray(fk, q, rng, 10)
    _write(tmp_path / "t.csv", T)
    np.save(tmp_path / "q.npy", q)
    argv = [
        "aim",
        str(tmp_path / "t.csv"),
        "--urdf",
        os.path.join(ROBOTS, head[0]),
        "--joints",
        head[1],
        head[2],
        "--frame",
        head[3],
        "--axis",
        head[4],
        "--q0",
        str(tmp_path / "q.npy"),
        "-o",
        str(tmp_path / "o.csv"),
    ]
    assert main(argv + (["--floating-base"] if base else [])) == 0
    with open(tmp_path / "o.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["status"] for r in rows] == ["ok"] * len(T)
    assert all(float(r["pointing_error"]) <= 1e-12 for r in rows)  # the FK angle of a hit
    for r, t in zip(rows, T, strict=True):
        P, V = fk.ray(fk.set_head(q, [float(r["theta1"]), float(r["theta2"])]))
        assert np.linalg.norm(np.cross(t - P, V)) <= MISS_TOL_M
        assert (t - P) @ V > 0


def test_cli_axis_with_a_space_and_behind_target_pointing_error(tmp_path, capsys):
    _write(tmp_path / "t.csv", [[3.0, 0.0, 1.0]])  # in front: behind the reversed ray -z
    argv = [
        "aim",
        str(tmp_path / "t.csv"),
        "--urdf",
        os.path.join(ROBOTS, TIAGO[0]),
        "--joints",
        TIAGO[1],
        TIAGO[2],
        "--frame",
        TIAGO[3],
        "--axis",
        "-z",
    ]
    assert main(argv) == 3
    out = capsys.readouterr().out.splitlines()
    assert out[0].endswith(",pointing_error")
    assert ",out_of_limits," in out[1]
    assert float(out[1].split(",")[-1]) > 0


# ------------------------------------------------------------------ viewer
def _chromium():
    exe = shutil.which("chromium") or (os.path.exists("/usr/bin/chromium") and "/usr/bin/chromium")
    return exe or None


def test_tiago_page_draws_the_robot_meshes_in_headless_chromium(tmp_path, capsys):
    exe = _chromium()
    if not exe:
        pytest.skip("chromium not installed")
    T = np.array([[2.0, 0.6, 1.3], [2.5, -0.8, 0.7], [1.8, 0.1, 0.4]])
    _write(tmp_path / "t.csv", T)
    page = tmp_path / "tiago.html"
    assert (
        main(
            [
                "view",
                str(tmp_path / "t.csv"),
                "--urdf",
                os.path.join(ROBOTS, TIAGO[0]),
                "--joints",
                TIAGO[1],
                TIAGO[2],
                "--frame",
                TIAGO[3],
                "--axis",
                TIAGO[4],
                "--html",
                str(page),
            ]
        )
        == 0
    )
    html = page.read_text()
    assert 'src="http' not in html
    assert "<script" in html
    assert page.stat().st_size < 30e6
    png = tmp_path / "tiago.png"
    with tempfile.TemporaryDirectory() as profile:
        proc = subprocess.run(
            [
                exe,
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--enable-unsafe-swiftshader",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "--no-first-run",
                f"--user-data-dir={profile}",
                "--host-resolver-rules=MAP * ~NOTFOUND",
                "--proxy-server=http://127.0.0.1:9",
                f"--screenshot={png}",
                "--window-size=1024,768",
                "--virtual-time-budget=3000",
                "--run-all-compositor-stages-before-draw",
                "file://" + str(page),
            ],
            capture_output=True,
            text=True,
            timeout=180,
        )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert png.exists(), proc.stderr[-2000:]
    from PIL import Image

    px = np.asarray(Image.open(png).convert("RGB")).astype(int)
    r, g, b = px[..., 0], px[..., 1], px[..., 2]
    orange = (r > 180) & (g > 70) & (g < 170) & (b < 80)  # TIAGo's base ring (its mesh colour)
    beam = (r > 200) & (g < 70) & (b < 70)
    green = (g > 60) & (g > 2 * r) & (g > 2 * b)
    assert orange.sum() > 150, orange.sum()
    assert beam.sum() > 50
    assert green.sum() > 50


def test_missing_mesh_is_a_named_warning_not_a_crash(tmp_path):
    from ntheo_pin.viz.robot import MeshNotFoundWarning, visual_model

    src = os.path.join(ROBOTS, TIAGO[0])
    text = Path(src).read_text(encoding="utf-8")
    i = text.index("head_1.stl") if "head_1.stl" in text else text.index(".stl")
    j = text.rindex('"', 0, i) + 1
    text = text[:j] + "package://nowhere/NO_SUCH" + text[i + 4 + (0 if "head_1.stl" not in text else 6) :]
    bad = tmp_path / "tiago_missing.urdf"
    bad.write_text(text.replace("package://example-robot-data", "package://example-robot-data"), encoding="utf-8")
    chain = ChainAimer.from_urdf(bad, TIAGO[1:3], TIAGO[3], TIAGO[4])
    with pytest.warns(MeshNotFoundWarning, match=r"tiago_missing\.urdf:\d+: link '.*NO_SUCH"):
        gmodel, notes = visual_model(chain, bad, [SHARE])
    assert len(notes) == 1
    assert gmodel.ngeoms >= 20


def test_bench_chain_quick_runs(capsys):
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location(
        "bench_chain", Path(__file__).resolve().parent.parent / "scripts" / "bench_chain.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.main(["--quick"]) in (0, 3)  # numbers are not asserted on shared machines
    out = capsys.readouterr().out
    assert "TIAGo head (ChainAimer)" in out
    assert "machine load" in out
