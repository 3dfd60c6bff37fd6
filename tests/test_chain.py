"""Aiming URDF pan-tilt chains (ChainAimer, ``ntheo aim --urdf``).

Reference computations are independent of the code under test: Pinocchio models
built directly with ``pin.buildModelFromUrdf`` and configurations made with
``pin.integrate``; dense sampling of the joint-limit box for "no solution" claims;
the instrument form of ``ntheo aim`` for the paper's URDF.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from ntheo_pin import InputFileError, InstrumentError, SolverError, Theodolite
from ntheo_pin.analysis.paper import table2_grid
from ntheo_pin.cli import main
from ntheo_pin.core.kinematics import wrap_angle
from ntheo_pin.robot.chain import ChainAimer

REPO = Path(__file__).resolve().parents[1]
PAN_TILT = REPO / "tests" / "data" / "pan_tilt.urdf"
PAPER_URDF = REPO / "urdf" / "paper-table1.urdf"
JOINTS = ("head_pan", "head_tilt")
LIMITS = np.array([[-2.6, 2.6], [-0.9, 1.2]])  # from tests/data/pan_tilt.urdf [rad]

#: The issue's requirement for reached targets: perpendicular miss <= 1e-9 m.
MISS_TOL_M = 1e-9
#: URDF form vs instrument form on the Table 2 grid (issue requirement) [rad].
ANGLE_TOL = 1e-10


class IndependentFK:
    """Ray of a URDF frame by Pinocchio, built and configured without ntheo_pin."""

    def __init__(self, path, frame, axis, q0=None, joints=JOINTS):
        self.model = pin.buildModelFromUrdf(str(path))
        self.data = self.model.createData()
        self.fid = self.model.getFrameId(frame)
        self.axis = np.asarray(axis, dtype=float)
        self.v0 = np.zeros(self.model.nv)
        for name, value in (q0 or {}).items():
            self.v0[self.model.joints[self.model.getJointId(name)].idx_v] = value
        self.iv = [self.model.joints[self.model.getJointId(n)].idx_v for n in joints]

    def ray(self, theta):
        P, V = [], []
        for th in np.atleast_2d(theta):
            v = self.v0.copy()
            v[self.iv] = th
            q = pin.integrate(self.model, pin.neutral(self.model), v)
            pin.framesForwardKinematics(self.model, self.data, q)
            M = self.data.oMf[self.fid]
            P.append(M.translation.copy())
            V.append(M.rotation @ self.axis)
        return np.array(P), np.array(V)


def _miss_and_range(fk, theta, T):
    P, V = fk.ray(theta)
    D = T - P
    return np.linalg.norm(np.cross(D, V), axis=1), np.einsum("ij,ij->i", D, V)


def _in_limit_angles(rng, n, margin=1e-6):
    lo, hi = LIMITS[:, 0] + margin, LIMITS[:, 1] - margin
    return rng.uniform(lo, hi, (n, 2))


@pytest.mark.parametrize(
    ("frame", "axis", "vec"), [("camera_link", "x", [1, 0, 0]), ("camera_optical_frame", "z", [0, 0, 1])]
)
def test_hand_written_head_reaches_every_reachable_in_limit_target(frame, axis, vec):
    q0 = {"torso_lift": 0.12, "arm_joint": 0.5}
    fk = IndependentFK(PAN_TILT, frame, vec, q0)
    rng = np.random.default_rng(7)
    theta = _in_limit_angles(rng, 400)
    P, V = fk.ray(theta)
    k = rng.uniform(0.4, 6.0, len(theta))  # [m] in front of the camera
    T = P + k[:, None] * V
    chain = ChainAimer.from_urdf(PAN_TILT, joints=JOINTS, frame=frame, axis=axis, q0=q0)
    for face in (1, 2):  # face 2 (over the top) is outside the tilt limits: face 1 is used
        res = chain.aim(T, face=face)
        assert res.status.tolist() == ["ok"] * len(T), res.counts()
        assert np.all(res.index == np.arange(len(T)))
        assert np.all(res.face == 1)
        th = res.theta
        assert np.all((th >= LIMITS[:, 0]) & (th <= LIMITS[:, 1]))
        miss, rng_k = _miss_and_range(fk, th, T)
        assert miss.max() <= MISS_TOL_M, miss.max()
        assert np.all(rng_k > 0)
        np.testing.assert_allclose(res.residual, miss, rtol=0, atol=1e-12)
        np.testing.assert_allclose(res.range, rng_k, rtol=0, atol=1e-12)


def test_hand_written_head_reports_out_of_limits_and_no_in_limit_solution_exists():
    fk = IndependentFK(PAN_TILT, "camera_link", [1, 0, 0])
    rng = np.random.default_rng(8)
    n = 12
    # pan beyond its limits (behind the robot), or tilt looking up past -0.9 rad
    pan_out = np.column_stack([rng.choice([-1, 1], n) * rng.uniform(2.8, np.pi, n), rng.uniform(-0.8, 1.1, n)])
    tilt_out = np.column_stack([rng.uniform(-2.4, 2.4, n), rng.uniform(-1.5, -1.05, n)])
    theta = np.vstack([pan_out, tilt_out])
    P, V = fk.ray(theta)
    T = P + rng.uniform(1.0, 5.0, len(theta))[:, None] * V

    # Independent claim "no solution within the limits": dense grid over the limit box of the
    # angle between the ray and the target direction, on the lines read from the URDF by
    # yourdfpy (checked against Pinocchio below).  Grid step 0.02 rad: a node lies within
    # 0.01 rad per joint of any in-limit pose; the angle changes by at most (1 + lever 0.25 m /
    # distance >= 0.8 m) per rad per joint, i.e. < 0.03 rad, so a minimum > 0.05 rad proves it.
    lines = Theodolite.from_urdf(
        PAN_TILT, vertical_joint=JOINTS[0], horizontal_joint=JOINTS[1], laser_frame="camera_link", unit="m"
    )
    chk = np.random.default_rng(1).uniform(-1, 1, (10, 2))
    Pl, Vl = lines.forward(chk)
    Pf, Vf = fk.ray(chk)
    np.testing.assert_allclose(Pl, Pf, atol=1e-12)
    np.testing.assert_allclose(Vl, Vf, atol=1e-12)
    g1 = np.linspace(LIMITS[0, 0], LIMITS[0, 1], 261)
    g2 = np.linspace(LIMITS[1, 0], LIMITS[1, 1], 106)
    G = np.stack(np.meshgrid(g1, g2, indexing="ij"), axis=-1).reshape(-1, 2)
    Pg, Vg = lines.forward(G)
    for t in T:
        D = t - Pg
        assert np.linalg.norm(D, axis=1).min() > 0.8
        cosang = np.einsum("ij,ij->i", D, Vg) / np.linalg.norm(D, axis=1)
        assert np.arccos(np.clip(cosang, -1, 1)).min() > 0.05

    chain = ChainAimer.from_urdf(PAN_TILT, joints=JOINTS, frame="camera_link", axis="x")
    grid_min = []
    for t in T:
        D = t - Pg
        grid_min.append(np.arctan2(np.linalg.norm(np.cross(D, Vg), axis=1), np.einsum("ij,ij->i", D, Vg)).min())
    for face in (1, 2):
        res = chain.aim(T, face=face)
        assert res.status.tolist() == ["out_of_limits"] * len(T)
        # the best reachable pointing instead: in-limit angles, their pointing error
        # recomputed by independent FK, no worse than the grid's best (+1e-6 rad)
        assert np.all((res.theta >= LIMITS[:, 0]) & (res.theta <= LIMITS[:, 1]))
        P_, V_ = fk.ray(res.theta)
        D_ = T - P_
        e = np.arctan2(np.linalg.norm(np.cross(D_, V_), axis=1), np.einsum("ij,ij->i", D_, V_))
        np.testing.assert_allclose(res.pointing_error, e, rtol=0, atol=1e-12)
        assert np.all(res.pointing_error > 0.05)
        assert np.all(res.pointing_error <= np.array(grid_min) + 1e-6)
        np.testing.assert_allclose(res.q[:, [chain.idx_q[0], chain.idx_q[1]]], res.theta)


def test_other_face_is_used_when_limits_exclude_the_requested_one(tmp_path, paper):
    rng = np.random.default_rng(4)
    theta = np.column_stack([rng.uniform(-np.pi, np.pi, 50), rng.uniform(0.2, 2.9, 50)])
    P, V = paper.forward(theta)
    T = P + 3000.0 * V  # [mm]
    for lim, face_in, face_out in (((-3.0, -0.05), 1, 2), ((0.05, 3.0), 2, 1)):
        theo = Theodolite.from_axes(
            paper.vertical.direction,
            paper.vertical.point,
            paper.horizontal.direction,
            paper.horizontal.point,
            paper.laser.direction,
            paper.laser.point,
            name="limited",
            horizontal_limits=lim,
        )
        path = tmp_path / "limited.urdf"
        theo.to_urdf(path)
        chain = ChainAimer.from_urdf(path, joints=("vertical", "horizontal"), frame="laser")
        res = chain.aim(T * 1e-3, face=face_in)
        assert res.status.tolist() == ["ok"] * len(T)
        assert np.all(res.face == face_out)
        assert np.all((res.theta[:, 1] > lim[0]) & (res.theta[:, 1] < lim[1]))
        ref = paper.aim(T, face=face_out, method="linear")
        assert np.all(ref.ok)
        assert np.abs(wrap_angle(res.theta - ref.theta)).max() <= ANGLE_TOL


def test_face_all_returns_both_faces_with_limit_status(paper):
    chain = ChainAimer.from_urdf(PAPER_URDF, joints=("vertical", "horizontal"), frame="laser")
    T, _ = table2_grid(paper)
    T = T[::97] * 1e-3
    res = chain.aim(T, face="all")
    assert np.all(np.bincount(res.index) == 2)
    assert sorted(set(res.face.tolist())) == [1, 2]
    assert np.all(res.status == "ok")
    for f in (1, 2):
        ref = paper.aim(T * 1e3, face=f, method="linear")
        got = res.theta[res.face == f]
        assert np.abs(wrap_angle(got - ref.theta)).max() <= ANGLE_TOL


def test_pinocchio_verification_and_linear_method_agree_with_exact():
    q0 = {"torso_lift": 0.05}
    chain = ChainAimer.from_urdf(PAN_TILT, joints=JOINTS, frame="camera_optical_frame", axis="z", q0=q0)
    fk = IndependentFK(PAN_TILT, "camera_optical_frame", [0, 0, 1], q0)
    rng = np.random.default_rng(5)
    theta = _in_limit_angles(rng, 40)
    P, V = fk.ray(theta)
    T = P + rng.uniform(0.5, 4.0, len(theta))[:, None] * V
    a = chain.aim(T)
    b = chain.aim(T, verify="pinocchio")
    c = chain.aim(T, method="linear")
    assert np.all(a.ok)
    assert np.all(b.ok)
    assert np.all(c.ok)
    assert np.abs(a.theta - b.theta).max() == 0
    assert np.abs(a.theta - c.theta).max() <= 1e-10
    np.testing.assert_allclose(a.residual, b.residual, atol=1e-12)
    np.testing.assert_allclose(a.range, b.range, atol=1e-12)
    assert b.extra["verify"] == "pinocchio"


def test_target_on_the_pan_axis_gets_the_best_pointing_at_the_pan_angle_of_q():
    # straight above this head the camera (offset from the pan axis) never looks through the
    # axis: unreachable, the best in-limit pointing with the pan angle of q kept
    chain = ChainAimer.from_urdf(PAN_TILT, joints=JOINTS, frame="camera_link")
    L = chain.lines.vertical
    T = L.point + 3.0 * L.direction
    res = chain.aim(T)
    assert res.status.tolist() == ["unreachable"]
    assert res.face.tolist() == [0]
    assert res.theta[0, 0] == 0.0
    assert res.theta[0, 1] == pytest.approx(LIMITS[1, 0])
    P, V = IndependentFK(PAN_TILT, "camera_link", (1, 0, 0)).ray(res.theta)
    D = T - P[0]
    assert res.pointing_error[0] == pytest.approx(np.arctan2(np.linalg.norm(np.cross(D, V[0])), D @ V[0]), abs=1e-12)


def test_chain_errors_name_file_and_list_what_exists():
    def make(**kw):
        args = {"joints": JOINTS, "frame": "camera_link", "axis": "x", "q0": None}
        args.update(kw)
        return ChainAimer.from_urdf(PAN_TILT, **args)

    with pytest.raises(InputFileError, match=r"pan_tilt.urdf.*no joint named 'pan'.*head_tilt"):
        make(joints=("pan", "head_tilt"))
    with pytest.raises(InputFileError, match=r"no frame named 'eye'.*camera_optical_frame"):
        make(frame="eye")
    with pytest.raises(InputFileError, match="torso_lift.*not a revolute"):
        make(joints=("torso_lift", "head_tilt"))
    with pytest.raises(InputFileError, match="give the joint nearer the root first"):
        make(joints=("head_tilt", "head_pan"))
    with pytest.raises(InputFileError, match="not moved by joint 'arm_joint'"):
        make(joints=("head_pan", "arm_joint"))
    with pytest.raises(InputFileError, match="not moved by joint 'head_tilt'"):
        make(frame="head_pan_link")
    with pytest.raises(InputFileError, match=r"q0: no joint named 'elbow'.*torso_lift"):
        make(q0={"elbow": 1.0})
    with pytest.raises(InputFileError, match="q0: 'head_pan' is an aimed joint"):
        make(q0={"head_pan": 1.0})
    with pytest.raises(InputFileError, match="finite number"):
        make(q0={"torso_lift": float("nan")})
    with pytest.raises(SolverError, match="axis"):
        make(axis="w")
    chain = make()
    with pytest.raises(SolverError, match="face"):
        chain.aim([[1.0, 0.0, 1.0]], face=3)
    with pytest.raises(SolverError):
        chain.aim([[np.inf, 0.0, 1.0]])


# ------------------------------------------------------------------ command line
def _write_csv(path, T):
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["x", "y", "z"])
        for row in T:
            w.writerow([repr(float(x)) for x in row])


def _read_csv(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_cli_urdf_form_equals_instrument_form_on_table2_grid(tmp_path, paper, capsys):
    T_mm, theta = table2_grid(paper)
    _write_csv(tmp_path / "t_mm.csv", T_mm)
    _write_csv(tmp_path / "t_m.csv", T_mm * 1e-3)
    rc_u = main(
        [
            "aim",
            str(tmp_path / "t_m.csv"),
            "--urdf",
            str(PAPER_URDF),
            "--joints",
            "vertical",
            "horizontal",
            "--frame",
            "laser",
            "--axis",
            "x",
            "-o",
            str(tmp_path / "u.csv"),
        ]
    )
    rc_i = main(["aim", str(tmp_path / "t_mm.csv"), "--method", "linear", "-o", str(tmp_path / "i.csv")])
    assert (rc_u, rc_i) == (0, 0), capsys.readouterr().err
    u, i = _read_csv(tmp_path / "u.csv"), _read_csv(tmp_path / "i.csv")
    assert len(u) == len(i) == len(T_mm) == 3060
    tu = np.array([[float(r["theta1"]), float(r["theta2"])] for r in u])
    ti = np.array([[float(r["theta1"]), float(r["theta2"])] for r in i])
    assert {r["status"] for r in u} == {"ok"}
    assert {r["face"] for r in u} == {"1"}
    assert np.abs(wrap_angle(tu - ti)).max() <= ANGLE_TOL
    assert np.abs(wrap_angle(tu - theta)).max() <= ANGLE_TOL  # the generating angles
    np.testing.assert_allclose([float(r["range"]) for r in u], [float(r["range"]) * 1e-3 for r in i], rtol=1e-12)


def test_cli_pan_tilt_with_q0_exit_codes(tmp_path, capsys):
    q0 = {"torso_lift": 0.12}
    fk = IndependentFK(PAN_TILT, "camera_link", [1, 0, 0], q0)
    P, V = fk.ray(np.array([[0.3, 0.2], [-1.0, -0.4], [3.0, 0.0]]))  # the last: pan out
    T = P + 2.0 * V
    _write_csv(tmp_path / "t.csv", T)
    (tmp_path / "q0.json").write_text(json.dumps(q0))
    argv = [
        "aim",
        str(tmp_path / "t.csv"),
        "--urdf",
        str(PAN_TILT),
        "--joints",
        *JOINTS,
        "--frame",
        "camera_link",
        "--q0",
        str(tmp_path / "q0.json"),
        "-o",
        str(tmp_path / "out.csv"),
    ]
    assert main(argv) == 3
    rows = _read_csv(tmp_path / "out.csv")
    assert [r["status"] for r in rows] == ["ok", "ok", "out_of_limits"]
    np.testing.assert_allclose(
        [[float(r["theta1"]), float(r["theta2"])] for r in rows[:2]], [[0.3, 0.2], [-1.0, -0.4]], atol=1e-10
    )

    (tmp_path / "q0.json").write_text(json.dumps({"knee": 1.0}))
    out2 = tmp_path / "out2.csv"
    assert main(argv[:-1] + [str(out2)]) == 2
    err = capsys.readouterr().err
    assert "ntheo: error:" in err
    assert "knee" in err
    assert "pan_tilt.urdf" in err
    assert not out2.exists()
    assert main(["aim", str(tmp_path / "t.csv"), "--urdf", str(PAN_TILT), "--frame", "camera_link"]) == 2
    assert (
        main(
            [
                "aim",
                str(tmp_path / "t.csv"),
                "--urdf",
                str(PAN_TILT),
                "--joints",
                "a",
                "b",
                "--frame",
                "camera_link",
                "-o",
                str(out2),
            ]
        )
        == 2
    )
    assert "no joint named 'a'" in capsys.readouterr().err
    assert not out2.exists()


# ------------------------------------------------------------------ QA fixes
def _unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def _rot(w, t, x):
    """Rodrigues rotation of x about unit w by t, written out here (independent of the package)."""
    t = np.asarray(t, dtype=float)[..., None]
    return (
        x * np.cos(t) + np.cross(w, x) * np.sin(t) + w * (np.einsum("...i,i->...", x, w)[..., None] * (1 - np.cos(t)))
    )


@pytest.mark.parametrize("gap", [1e-2, 1e-4, 1e-6, 1e-8])
def test_axes_centre_is_the_common_perpendicular_foot_for_nearly_parallel_axes(gap):
    # Lines built around a known nearest point C: line 2 through C, line 1 through C + 0.5 n
    # (n the common normal).  Conditioning of the nearest point: |d| eps / gap, |d| ~ 10, so
    # 1e-6 allows gap = 1e-8.  The old 1 - c^2 formula divided by zero at 1e-8.
    from ntheo_pin.core.geometry import axes_centre

    w1 = np.array([0.0, 0.0, 1.0])
    w2 = np.array([np.sin(gap), 0.0, np.cos(gap)])
    n = _unit(np.cross(w1, w2))
    C = np.array([1.0, 2.0, 3.0])
    p1 = C + 0.5 * n - 7.0 * w1
    p2 = C + 4.0 * w2
    got = axes_centre(w1, p1, w2, p2)
    assert np.all(np.isfinite(got))
    np.testing.assert_allclose(got, C, rtol=0, atol=1e-6)
    # exactly parallel, or a nearest point beyond max_offset: the foot of p1 on line 2
    foot = p2 - ((p2 - p1) @ w1) * w1
    np.testing.assert_allclose(axes_centre(w1, p1, w1, p2), foot, rtol=0, atol=1e-12)
    np.testing.assert_allclose(
        axes_centre(w1, p1, w2, p2, max_offset=1.0), p2 - ((p2 - p1) @ w2) * w2, rtol=0, atol=1e-12
    )


@pytest.mark.parametrize("gap", [1e-4, 1e-6, 1e-8])
def test_direction_solutions_reproduce_reachable_directions_for_nearly_parallel_axes(gap):
    # u = R1(t1) R2(t2) vl by an independent Rodrigues; one branch must turn vl onto u.
    # 1e-13: a few hundred ulps; the old 1 - c^2 formula missed by 2.6e-10 at 1e-6 rad and
    # returned NaN at 1e-8 rad.
    from ntheo_pin.core.geometry import direction_solution

    rng = np.random.default_rng(3)
    w1 = np.array([0.0, 0.0, 1.0])
    w2 = np.array([np.sin(gap), 0.0, np.cos(gap)])
    vl = _unit([1.0, 0.2, 0.3])
    th = rng.uniform(-3, 3, (200, 2))
    u = _rot(w1, th[:, 0], _rot(w2, th[:, 1], np.broadcast_to(vl, (200, 3))))
    branches = [direction_solution(w1, w2, vl, u, sign) for sign in (1.0, -1.0)]
    sol = np.stack([np.stack(b[:2], axis=-1) for b in branches], axis=1)
    exact = branches[0][2] & branches[1][2]
    assert np.all(exact)
    assert np.all(np.isfinite(sol))
    miss = [
        np.linalg.norm(_rot(w1, sol[:, b, 0], _rot(w2, sol[:, b, 1], np.broadcast_to(vl, (200, 3)))) - u, axis=1)
        for b in range(2)
    ]
    assert np.minimum(*miss).max() <= 1e-13
    with pytest.raises(InstrumentError, match="parallel"):
        direction_solution(w1, w1, vl, u, 1.0)


def _nearly_parallel(gap):
    """The near-parallel instrument of docs/example/instruments/near-parallel.json (mm).

    Vertical axis z, horizontal axis ``gap`` rad off it.
    """
    return Theodolite.from_axes([0, 0, 1], [0, 0, 0], [gap, 0, 1], [0, 0, 10], [1, 0, 0.3], [0, 5, 10], name="nearpar")


@pytest.mark.parametrize("gap", [1e-8, 1e-6])
def test_chain_on_nearly_parallel_instrument_urdf_is_a_clear_error(tmp_path, gap, capsys):
    path = tmp_path / "np.urdf"
    _nearly_parallel(gap).to_urdf(path)  # ZeroDivisionError here before the fix (1e-8)
    with pytest.raises(InputFileError, match=r"np\.urdf.*from parallel"):
        ChainAimer.from_urdf(path, joints=("vertical", "horizontal"), frame="laser")
    _write_csv(tmp_path / "t.csv", [[1.0, 0.0, 0.3]])
    out = tmp_path / "o.csv"
    assert (
        main(
            [
                "aim",
                str(tmp_path / "t.csv"),
                "--urdf",
                str(path),
                "--joints",
                "vertical",
                "horizontal",
                "--frame",
                "laser",
                "-o",
                str(out),
            ]
        )
        == 2
    )
    assert "from parallel" in capsys.readouterr().err
    assert not out.exists()


def test_chain_just_above_the_parallel_limit_aims_correctly(tmp_path):
    # 1e-3 rad: above PARALLEL_AXES_TOL.  Every target is reachable by construction: each
    # row is ok (verified by independent Pinocchio FK) or, rarely (measured 3/2000 at this
    # angle), honestly not_converged; never unreachable or NaN.
    path = tmp_path / "np.urdf"
    _nearly_parallel(1e-3).to_urdf(path)
    chain = ChainAimer.from_urdf(path, joints=("vertical", "horizontal"), frame="laser")
    fk = IndependentFK(path, "laser", [1, 0, 0], joints=("vertical", "horizontal"))
    rng = np.random.default_rng(12)
    theta = rng.uniform(-3, 3, (60, 2))
    P, V = fk.ray(theta)
    T = P + rng.uniform(0.05, 5.0, (60, 1)) * V
    res = chain.aim(T, face="all")
    assert np.all(np.isfinite(res.theta))
    assert set(res.status) <= {"ok", "not_converged"}
    assert np.unique(res.index).size == len(T)
    ok = res.status == "ok"
    assert np.unique(res.index[ok]).size >= 0.95 * len(T)
    miss, k = _miss_and_range(fk, res.theta[ok], T[res.index[ok]])
    assert miss.max() <= MISS_TOL_M
    assert np.all(k > 0)


def test_q0_errors_name_the_q0_file_and_check_limits_and_fixed_joints(tmp_path):
    q0_file = str(tmp_path / "q0.json")

    def make(q0, **kw):
        return ChainAimer.from_urdf(PAN_TILT, joints=JOINTS, frame="camera_link", q0=q0, **kw)

    with pytest.raises(
        InputFileError,
        match=r"q0\.json: q0: no joint named 'knee' in "
        r"pan_tilt\.urdf; joints",
    ) as exc:
        make({"knee": 1.0}, q0_file=q0_file)
    assert exc.value.file == q0_file
    with pytest.raises(
        InputFileError,
        match=r"q0: value 5\.0 of joint 'torso_lift' is outside "
        r"its limits \[0\.0, 0\.3\]",
    ) as exc:
        make({"torso_lift": 5.0}, q0_file=q0_file)
    assert exc.value.file == q0_file
    with pytest.raises(InputFileError, match=r"arm_joint.*outside its limits \[-1\.0, 1\.0\]"):
        make({"arm_joint": -1.2})
    with pytest.raises(InputFileError, match="'camera_joint' in pan_tilt.urdf exists but is fixed"):
        make({"camera_joint": 0.0}, q0_file=q0_file)
    # the limits themselves are accepted (URDF limits are inclusive)
    make({"torso_lift": 0.3, "arm_joint": -1.0}, q0_file=q0_file)


def test_fixed_joint_as_aimed_joint_is_said_to_be_fixed(paper, tmp_path):
    with pytest.raises(
        InputFileError,
        match=r"paper-table1\.urdf: joint 'laser_joint' exists "
        r"but is fixed, not revolute or continuous",
    ):
        ChainAimer.from_urdf(PAPER_URDF, joints=("vertical", "laser_joint"), frame="laser")


def test_truly_unreachable_target_is_unreachable_in_both_forms(paper):
    # Targets a few mm from the paper instrument's centre, off the vertical axis.  Independent
    # proof that no beam line passes through them: a grid over the whole torus with step
    # h = 2 pi / 628 rad; the line's distance from a target changes by at most
    # (lever <= 0.05 m) x h / 2 per joint, < 5e-4 m between a node and any pose, so a grid
    # minimum above 1e-3 m proves it.
    T = np.array([[0.005, 0.0, 0.0], [0.003, 0.002, 0.004], [-0.004, 0.001, 0.002]])  # [m]
    g = np.linspace(-np.pi, np.pi, 629)
    G = np.stack(np.meshgrid(g, g, indexing="ij"), axis=-1).reshape(-1, 2)
    Pg, Vg = paper.forward(G)
    Pg = Pg * 1e-3
    for t in T:
        assert np.linalg.norm(np.cross(t - Pg, Vg), axis=1).min() > 1e-3
        assert np.linalg.norm(t - Pg, axis=1).max() < 0.05
    chain = ChainAimer.from_urdf(PAPER_URDF, joints=("vertical", "horizontal"), frame="laser")
    for face in (1, 2, "all"):
        res = chain.aim(T, face=face)
        assert res.status.tolist() == ["unreachable"] * 3, res.status  # was not_converged
        assert np.all(np.isfinite(res.theta))
        assert np.all(res.face == 0)
    for face in (1, 2):
        assert paper.aim(T * 1e3, face=face, method="exact").status.tolist() == ["unreachable"] * 3


def _ray_face(V, w1, w2_moved):
    """Face by its definition, independently: sign of V . (w2(theta1) x w1) -> 1, 2 (0 on the plane)."""
    s = np.einsum("...i,...i->...", V, np.cross(w2_moved, w1))
    return np.where(s > 0, 1, np.where(s < 0, 2, 0))


def test_face_of_is_the_general_definition():
    # The package's face_of (theta2 only, A cos + B sin) against the definition evaluated on
    # rays moved by an independent Rodrigues, over random instruments and poses.
    from ntheo_pin.core.kinematics import face_of

    rng = np.random.default_rng(4)
    for _ in range(20):
        w1, w2, vl = (_unit(rng.normal(size=3)) for _ in range(3))
        theo = Theodolite.from_axes(w1, rng.normal(size=3), w2, rng.normal(size=3), vl, rng.normal(size=3), unit="m")
        th = rng.uniform(-np.pi, np.pi, (300, 2))
        V = _rot(w1, th[:, 0], _rot(w2, th[:, 1], np.broadcast_to(vl, (300, 3))))
        w2m = _rot(w1, th[:, 0], np.broadcast_to(w2, (300, 3)))
        np.testing.assert_array_equal(face_of(theo, th), _ray_face(V, w1, w2m))


@pytest.mark.parametrize("face", [1, 2])
def test_paper_urdf_faces_agree_with_instrument_form_for_theta2_5_to_175_deg(paper, face):
    # Targets generated by the instrument's forward kinematics at |theta2| in 5..175 deg on the
    # requested face's side (theta2 > 0 face 1, < 0 face 2): the chain's general face and the
    # instrument form's theta2-sign face coincide there.  Expected angles: the generating ones.
    rng = np.random.default_rng(21)
    n = 300
    t2 = np.deg2rad(rng.uniform(5.0, 175.0, n)) * (1 if face == 1 else -1)
    theta = np.column_stack([rng.uniform(-np.pi, np.pi, n), t2])
    P, V = paper.forward(theta)
    T_mm = P + rng.uniform(2000.0, 10000.0, (n, 1)) * V
    chain = ChainAimer.from_urdf(PAPER_URDF, joints=("vertical", "horizontal"), frame="laser")
    got = chain.aim(T_mm * 1e-3, face=face)
    assert set(got.status) == {"ok"}
    assert np.all(got.face == face)
    for method in ("linear", "exact"):
        ref = paper.aim(T_mm, face=face, method=method)
        assert set(ref.status) == {"ok"}
        assert np.all(ref.face == face)
        assert np.abs(wrap_angle(got.theta - ref.theta)).max() <= ANGLE_TOL
    assert np.abs(wrap_angle(got.theta - theta)).max() <= ANGLE_TOL
    # the other face's request is answered on the other side
    other = chain.aim(T_mm * 1e-3, face=3 - face)
    assert np.all(other.face == 3 - face)
    assert np.all(np.sign(other.theta[:, 1]) == -np.sign(t2))


def test_pan_tilt_chain_and_instrument_form_find_the_same_solutions_face_of_labels_them():
    # Theodolite.from_urdf on the hand-written head vs ChainAimer: the same two lines per
    # target (set equality, 1e-10 rad), and chain.face_of's general definition applied to
    # the instrument form's solutions gives the chain's face labels (the instrument form's
    # own theta2-sign labels differ here: the head's beam is horizontal at home).
    theo = Theodolite.from_urdf(
        PAN_TILT, vertical_joint=JOINTS[0], horizontal_joint=JOINTS[1], laser_frame="camera_link", unit="m"
    )
    chain = ChainAimer.from_urdf(PAN_TILT, joints=JOINTS, frame="camera_link")
    rng = np.random.default_rng(22)
    th = _in_limit_angles(rng, 40)
    P, V = theo.forward(th)
    T = P + rng.uniform(1.0, 5.0, (40, 1)) * V
    # the limits of the head exclude every face-2 line: face="all" of a chain returns the
    # in-limit ones; without limits (a copy of the model) both faces
    free = ChainAimer.from_urdf(PAN_TILT, joints=JOINTS, frame="camera_link")
    free.limits = np.array([[-np.inf, np.inf], [-np.inf, np.inf]])
    free.continuous = np.array([False, False])
    rc = free.aim(T, face="all")
    lim = chain.aim(T, face="all")
    assert np.all(lim.status == "ok")
    assert np.all(np.bincount(lim.index) == 1)
    assert np.all(lim.face == 1)
    assert np.abs(lim.theta - rc.theta[rc.face == 1]).max() <= 1e-12
    # the instrument form with the URDF's limits lists the in-limit lines only, as the chain
    assert np.array_equal(np.bincount(theo.aim(T, face="all").index), np.bincount(lim.index))
    d = theo.to_dict()
    d.pop("horizontal_limits", None)
    theo = Theodolite.from_dict(d)  # without limits: both lines per target, as `free`
    ri = theo.aim(T, face="all", method="exact")
    assert np.all(np.bincount(rc.index) == 2)
    assert np.all(np.bincount(ri.index) == 2)
    w1 = theo.vertical.direction
    _, Vi = theo.forward(ri.theta)
    w2m = _rot(w1, ri.theta[:, 0], np.broadcast_to(theo.horizontal.direction, Vi.shape))
    fi = _ray_face(Vi, w1, w2m)
    for n in range(len(T)):
        a, b = rc.theta[rc.index == n], ri.theta[ri.index == n]
        fa, fb = rc.face[rc.index == n], fi[ri.index == n]
        for f in (1, 2):
            assert np.sum(fa == f) == 1
            assert np.sum(fb == f) == 1
            d = wrap_angle(a[fa == f] - b[fb == f])
            assert np.abs(d).max() <= ANGLE_TOL, (n, f, a, b)


# ------------------------------------------------------------------ bad arguments
def _refuses(f):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a ComplexWarning is not a refusal
        with pytest.raises(SolverError):
            f()


def test_chain_refuses_complex_bool_targets_bad_face_and_bad_arguments():
    chain = ChainAimer.from_urdf(PAN_TILT, joints=JOINTS, frame="camera_link")
    _refuses(lambda: chain.aim(np.array([[1.5 + 1j, 0.3, 1.2]])))
    _refuses(lambda: chain.aim(np.array([[True, False, True]])))
    _refuses(lambda: chain.aim([[1.5, 0.3, 1.2]], face=True))
    _refuses(lambda: chain.aim([[1.5, 0.3, 1.2]], q=np.zeros(3)))
    _refuses(lambda: chain.aim([[1.5, 0.3, 1.2]], q=np.full(chain.model.nq, np.nan)))
    _refuses(lambda: chain.aim([[1.5, 0.3, 1.2]], method="newton"))
    _refuses(lambda: chain.aim([[1.5, 0.3, 1.2]], verify="maybe"))
    for bad in (None, "head_pan", ("head_pan",), ("head_pan", 3)):
        with pytest.raises(SolverError, match="joints"):
            ChainAimer.from_urdf(PAN_TILT, joints=bad, frame="camera_link")
    with pytest.raises(SolverError, match="frame"):
        ChainAimer.from_urdf(PAN_TILT, joints=JOINTS, frame=None)
    with pytest.raises(SolverError, match="model"):
        ChainAimer("not a model", JOINTS, "camera_link")


def test_full_q_vector_and_look_at():
    chain = ChainAimer.from_urdf(PAN_TILT, joints=JOINTS, frame="camera_link")
    q = pin.neutral(chain.model)
    iq = chain.model.joints[chain.model.getJointId("torso_lift")].idx_q
    q[iq] = 0.15
    fk = IndependentFK(PAN_TILT, "camera_link", [1, 0, 0], {"torso_lift": 0.15})
    P, V = fk.ray(np.array([[0.4, 0.3]]))
    q_new, row = chain.look_at(P[0] + 2.0 * V[0], q)
    assert row.status.tolist() == ["ok"]
    assert q_new[iq] == 0.15
    np.testing.assert_allclose(chain.head_angles(q_new), [0.4, 0.3], atol=1e-10)
    # the same posture as a q0 vector gives the same default
    c2 = ChainAimer.from_urdf(PAN_TILT, joints=JOINTS, frame="camera_link", q0=q)
    np.testing.assert_allclose(c2.aim(P[0] + 2.0 * V[0]).theta, row.theta, atol=0)


def test_a_new_q_retakes_the_lines_and_checks_them_again():
    chain = ChainAimer.from_urdf(PAN_TILT, joints=JOINTS, frame="camera_link")
    iq = chain.model.joints[chain.model.getJointId("torso_lift")].idx_q
    q1, q2 = pin.neutral(chain.model), pin.neutral(chain.model)
    q1[iq], q2[iq] = 0.05, 0.25
    fk2 = IndependentFK(PAN_TILT, "camera_link", [1, 0, 0], {"torso_lift": 0.25})
    P, V = fk2.ray(np.array([[0.4, 0.3]]))
    T = P[0] + 2.0 * V[0]
    first = chain.aim(T[None], q=q1)
    second = chain.aim(T[None], q=q2)  # the lines of q2, not those kept from q1
    fresh = ChainAimer.from_urdf(PAN_TILT, joints=JOINTS, frame="camera_link", q0=q2)
    assert second.status.tolist() == ["ok"] == fresh.aim(T).status.tolist()
    np.testing.assert_allclose(second.theta, [[0.4, 0.3]], atol=1e-10)
    np.testing.assert_allclose(second.theta, fresh.aim(T).theta, atol=1e-12)
    assert np.abs(first.theta - second.theta).max() > 1e-3
    assert second.q[0, iq] == 0.25
    assert first.q[0, iq] == 0.05
    # look_at at q1 again gives the q1 answer
    np.testing.assert_allclose(chain.look_at(T, q1)[1].theta, first.theta, atol=1e-12)
    # the POE check runs for every new q: a corrupted tilt axis is refused at the next new q
    chain.local_axes[1] *= -1.0
    np.testing.assert_allclose(chain.aim(T[None], q=q1).theta, first.theta, atol=1e-12)  # kept
    q3 = q2.copy()
    q3[iq] = 0.2
    with pytest.raises(SolverError, match="differs from Pinocchio"):
        chain.aim(T[None], q=q3)


def test_one_target_fast_path_equals_the_general_path():
    chain = ChainAimer.from_urdf(PAN_TILT, joints=JOINTS, frame="camera_link")
    rng = np.random.default_rng(5)
    q = pin.neutral(chain.model)
    iq = chain.model.joints[chain.model.getJointId("torso_lift")].idx_q
    th = rng.uniform(-3.5, 3.5, (40, 2))
    P, V = chain.forward(th)
    T = P + rng.uniform(-1.0, 3.0, (40, 1)) * V
    for face in (1, 2):
        q[iq] = rng.uniform(0.0, 0.3)
        L = chain.posture(q).L
        T[0] = L[1] + 2.0 * L[0]  # on the pan axis: unreachable
        batch = chain.aim(np.vstack([T, T[:1]]), face, q=q)  # N > 1: the general path
        for i in range(len(T)):
            one = chain.aim(T[i], face, q=q)
            assert one.status[0] == batch.status[i]
            assert one.face[0] == batch.face[i]
            for name in ("theta", "residual", "range", "axis_distance", "pointing_error", "q"):
                np.testing.assert_allclose(
                    getattr(one, name)[0], getattr(batch, name)[i], rtol=1e-12, atol=1e-12, err_msg=name
                )
            assert one.iterations[0] == batch.iterations[i]
            assert one.index.tolist() == [0]
            np.testing.assert_array_equal(one.targets[0], T[i])
        assert {"ok", "unreachable", "out_of_limits"} <= set(batch.status.tolist())
