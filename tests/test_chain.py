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

from ntheo_pin import InputFileError, SolverError, Theodolite
from ntheo_pin.chain import ChainAimer
from ntheo_pin.cli import main
from ntheo_pin.kinematics import wrap_angle
from ntheo_pin.reproduce import table2_grid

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

    def __init__(self, path, frame, axis, q0=None):
        self.model = pin.buildModelFromUrdf(str(path))
        self.data = self.model.createData()
        self.fid = self.model.getFrameId(frame)
        self.axis = np.asarray(axis, dtype=float)
        self.v0 = np.zeros(self.model.nv)
        for name, value in (q0 or {}).items():
            self.v0[self.model.joints[self.model.getJointId(name)].idx_v] = value
        self.iv = [self.model.joints[self.model.getJointId(n)].idx_v for n in JOINTS]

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


@pytest.mark.parametrize("frame,axis,vec", [("camera_link", "x", [1, 0, 0]),
                                            ("camera_optical_frame", "z", [0, 0, 1])])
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
    pan_out = np.column_stack([rng.choice([-1, 1], n) * rng.uniform(2.8, np.pi, n),
                               rng.uniform(-0.8, 1.1, n)])
    tilt_out = np.column_stack([rng.uniform(-2.4, 2.4, n), rng.uniform(-1.5, -1.05, n)])
    theta = np.vstack([pan_out, tilt_out])
    P, V = fk.ray(theta)
    T = P + rng.uniform(1.0, 5.0, len(theta))[:, None] * V

    # Independent claim "no solution within the limits": dense grid over the limit box of the
    # angle between the ray and the target direction, on the lines read from the URDF by
    # yourdfpy (checked against Pinocchio below).  Grid step 0.02 rad: a node lies within
    # 0.01 rad per joint of any in-limit pose; the angle changes by at most (1 + lever 0.25 m /
    # distance >= 0.8 m) per rad per joint, i.e. < 0.03 rad, so a minimum > 0.05 rad proves it.
    lines = Theodolite.from_urdf(PAN_TILT, vertical_joint=JOINTS[0], horizontal_joint=JOINTS[1],
                                 laser_frame="camera_link", unit="m")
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
    for face in (1, 2):
        res = chain.aim(T, face=face)
        assert res.status.tolist() == ["out_of_limits"] * len(T)
        assert not np.any(res.extra["in_limits"])
        # the reported angles do aim at the target, they are just outside the limits
        miss, k = _miss_and_range(fk, res.theta, T)
        assert miss.max() <= MISS_TOL_M and np.all(k > 0)
        assert np.all(np.any((res.theta < LIMITS[:, 0]) | (res.theta > LIMITS[:, 1]), axis=1))


def test_other_face_is_used_when_limits_exclude_the_requested_one(tmp_path, paper):
    rng = np.random.default_rng(4)
    theta = np.column_stack([rng.uniform(-np.pi, np.pi, 50), rng.uniform(0.2, 2.9, 50)])
    P, V = paper.forward(theta)
    T = P + 3000.0 * V  # [mm]
    for lim, face_in, face_out in (((-3.0, -0.05), 1, 2), ((0.05, 3.0), 2, 1)):
        theo = Theodolite.from_axes(paper.vertical.direction, paper.vertical.point,
                                    paper.horizontal.direction, paper.horizontal.point,
                                    paper.laser.direction, paper.laser.point,
                                    name="limited", horizontal_limits=lim)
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
    T, th = table2_grid(paper)
    T = T[::97] * 1e-3
    res = chain.aim(T, face="all")
    assert np.all(np.bincount(res.index) == 2)
    assert sorted(set(res.face.tolist())) == [1, 2] and np.all(res.status == "ok")
    for f in (1, 2):
        ref = paper.aim(T * 1e3, face=f, method="linear")
        got = res.theta[res.face == f]
        assert np.abs(wrap_angle(got - ref.theta)).max() <= ANGLE_TOL


def test_pinocchio_jacobian_iteration_equals_numpy_iteration():
    q0 = {"torso_lift": 0.05}
    chain = ChainAimer.from_urdf(PAN_TILT, joints=JOINTS, frame="camera_optical_frame",
                                 axis="z", q0=q0)
    fk = IndependentFK(PAN_TILT, "camera_optical_frame", [0, 0, 1], q0)
    rng = np.random.default_rng(5)
    theta = _in_limit_angles(rng, 40)
    P, V = fk.ray(theta)
    T = P + rng.uniform(0.5, 4.0, len(theta))[:, None] * V
    a = chain.aim(T, jacobian="numpy")
    b = chain.aim(T, jacobian="pinocchio")
    assert np.all(a.ok) and np.all(b.ok)
    assert np.abs(a.theta - b.theta).max() <= 1e-10
    assert b.extra["jacobian"] == "pinocchio"


def test_target_on_the_pan_axis_is_singular():
    chain = ChainAimer.from_urdf(PAN_TILT, joints=JOINTS, frame="camera_link")
    L = chain.lines.vertical
    res = chain.aim(L.point + 3.0 * L.direction)
    assert res.status.tolist() == ["singular"] and res.face.tolist() == [0]


def test_chain_errors_name_file_and_list_what_exists():
    def make(**kw):
        args = dict(joints=JOINTS, frame="camera_link", axis="x", q0=None)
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
    rc_u = main(["aim", str(tmp_path / "t_m.csv"), "--urdf", str(PAPER_URDF),
                 "--joints", "vertical", "horizontal", "--frame", "laser", "--axis", "x",
                 "-o", str(tmp_path / "u.csv")])
    rc_i = main(["aim", str(tmp_path / "t_mm.csv"), "--method", "linear",
                 "-o", str(tmp_path / "i.csv")])
    assert (rc_u, rc_i) == (0, 0), capsys.readouterr().err
    u, i = _read_csv(tmp_path / "u.csv"), _read_csv(tmp_path / "i.csv")
    assert len(u) == len(i) == len(T_mm) == 3060
    tu = np.array([[float(r["theta1"]), float(r["theta2"])] for r in u])
    ti = np.array([[float(r["theta1"]), float(r["theta2"])] for r in i])
    assert {r["status"] for r in u} == {"ok"} and {r["face"] for r in u} == {"1"}
    assert np.abs(wrap_angle(tu - ti)).max() <= ANGLE_TOL
    assert np.abs(wrap_angle(tu - theta)).max() <= ANGLE_TOL  # the generating angles
    np.testing.assert_allclose([float(r["range"]) for r in u],
                               [float(r["range"]) * 1e-3 for r in i], rtol=1e-12)


def test_cli_pan_tilt_with_q0_exit_codes(tmp_path, capsys):
    q0 = {"torso_lift": 0.12}
    fk = IndependentFK(PAN_TILT, "camera_link", [1, 0, 0], q0)
    P, V = fk.ray(np.array([[0.3, 0.2], [-1.0, -0.4], [3.0, 0.0]]))  # the last: pan out
    T = P + 2.0 * V
    _write_csv(tmp_path / "t.csv", T)
    (tmp_path / "q0.json").write_text(json.dumps(q0))
    argv = ["aim", str(tmp_path / "t.csv"), "--urdf", str(PAN_TILT), "--joints", *JOINTS,
            "--frame", "camera_link", "--q0", str(tmp_path / "q0.json"),
            "-o", str(tmp_path / "out.csv")]
    assert main(argv) == 3
    rows = _read_csv(tmp_path / "out.csv")
    assert [r["status"] for r in rows] == ["ok", "ok", "out_of_limits"]
    np.testing.assert_allclose([[float(r["theta1"]), float(r["theta2"])] for r in rows[:2]],
                               [[0.3, 0.2], [-1.0, -0.4]], atol=1e-10)

    (tmp_path / "q0.json").write_text(json.dumps({"knee": 1.0}))
    out2 = tmp_path / "out2.csv"
    assert main(argv[:-1] + [str(out2)]) == 2
    err = capsys.readouterr().err
    assert "ntheo: error:" in err and "knee" in err and "pan_tilt.urdf" in err
    assert not out2.exists()
    assert main(["aim", str(tmp_path / "t.csv"), "--urdf", str(PAN_TILT),
                 "--frame", "camera_link"]) == 2
    assert main(["aim", str(tmp_path / "t.csv"), "--urdf", str(PAN_TILT), "--joints", "a", "b",
                 "--frame", "camera_link", "-o", str(out2)]) == 2
    assert "no joint named 'a'" in capsys.readouterr().err and not out2.exists()
