"""ChainAimer with joint limits spanning more than 2 pi: the 2 pi representative taken.

Faces 1 / 2 take, of a solution's in-limit representatives, the one nearest the joint's angle
in ``q``; ``face="all"`` lists every in-limit representative; on the pan axis the default hint
is ``q``'s pan angle itself when inside the limits.  References: Pinocchio's forward kinematics
and a brute-force enumeration written here (least squares from a grid of starts, then every
``2 pi k`` shift inside the limits).
"""

from __future__ import annotations

import math
import os

import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import least_squares

from ntheo_pin import ChainAimer
from ntheo_pin.cli.main import main

TWO_PI = 2.0 * math.pi

WIDE_URDF = """<?xml version="1.0"?>
<robot name="wide_pan">
  <link name="base"/>
  <link name="yoke"/>
  <link name="head"/>
  <joint name="pan" type="revolute">
    <parent link="base"/><child link="yoke"/>
    <origin xyz="0 0 0.3" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="{lo!r}" upper="{hi!r}" effort="1" velocity="1"/>
  </joint>
  <joint name="tilt" type="revolute">
    <parent link="yoke"/><child link="head"/>
    <origin xyz="-0.1 0 0.2" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.2" upper="1.2" effort="1" velocity="1"/>
  </joint>
</robot>
"""


def _ray(model, data, frame_id, q, col):
    pin.framesForwardKinematics(model, data, q)
    M = data.oMf[frame_id]
    return M.translation.copy(), M.rotation[:, col].copy()


def _brute(chain: ChainAimer, q: np.ndarray, T: np.ndarray, col: int) -> np.ndarray:
    """Every in-limit solution ``(M, 2)`` of one target: least squares on Pinocchio's FK from a
    grid of starts, deduplicated modulo 2 pi, then every 2 pi shift inside the limits."""
    model, data = chain.model, chain.model.createData()
    fid = model.getFrameId(chain.frame)
    lim = chain.limits

    def res(th):
        P, V = _ray(model, data, fid, chain.with_head(q, th), col)
        return np.cross(T - P, V)

    sols: list[np.ndarray] = []
    for a in np.linspace(-math.pi, math.pi, 13)[:-1]:
        for b in np.linspace(lim[1, 0], lim[1, 1], 7):
            r = least_squares(res, [a, b], xtol=1e-15, ftol=1e-15, gtol=1e-15)
            P, V = _ray(model, data, fid, chain.with_head(q, r.x), col)
            if np.linalg.norm(r.fun) > 1e-10 or (T - P) @ V <= 0:
                continue
            w = (r.x + math.pi) % TWO_PI - math.pi
            if not any(np.abs((w - s + math.pi) % TWO_PI - math.pi).max() < 1e-7 for s in sols):
                sols.append(w)
    out = []
    for s in sols:
        for k1 in range(-4, 5):
            for k2 in range(-4, 5):
                c = s + TWO_PI * np.array([k1, k2])
                if np.all((c >= lim[:, 0] - 1e-9) & (c <= lim[:, 1] + 1e-9)):
                    out.append(c)
    return np.array(out).reshape(-1, 2)


def _same_set(got: np.ndarray, ref: np.ndarray) -> None:
    assert got.shape == ref.shape, (got, ref)
    for r in ref:
        assert np.abs(got - r).max(axis=1).min() < 1e-6, (got, r)


def _check_rows(chain, q, T, res, col):
    model, data = chain.model, chain.model.createData()
    fid = model.getFrameId(chain.frame)
    assert np.all(res.status == "ok")
    assert np.all(chain.in_limits(res.theta))
    Ts = np.asarray(T, dtype=float).reshape(-1, 3)[res.index]
    for th, t in zip(res.theta, Ts, strict=True):
        P, V = _ray(model, data, fid, chain.with_head(q, th), col)
        assert np.linalg.norm(np.cross(t - P, V)) < 1e-9
        assert (t - P) @ V > 0


@pytest.fixture
def wide(tmp_path):
    path = tmp_path / "wide.urdf"
    path.write_text(WIDE_URDF.format(lo=-3 * math.pi, hi=3 * math.pi))
    return ChainAimer.from_urdf(str(path), ("pan", "tilt"), "head", "x"), path


@pytest.mark.parametrize("pan_q", [-8.5, -4.0, -0.3, 2.9, 5.0, 9.0])
def test_wide_pan_nearest_to_q_and_all_complete(wide, pan_q):
    chain, _ = wide
    q = chain.with_head(chain.q_home, (pan_q, 0.2))
    T = np.array([[1.5, 0.7, 0.9], [-2.0, 0.4, 0.1], [0.3, -1.1, 1.6]])
    for face in (1, 2):
        for method in ("exact", "linear"):
            r = chain.aim(T, face=face, q=q, method=method)
            _check_rows(chain, q, T, r, 0)
            one = chain.aim(T[:1].copy(), face=face, q=q, method=method)
            assert np.array_equal(one.theta[0], r.theta[0])
            for th in r.theta:  # nearest to q among this solution's 2 pi shifts
                shifts = th[0] + TWO_PI * np.arange(-4, 5)
                shifts = shifts[(shifts >= chain.limits[0, 0]) & (shifts <= chain.limits[0, 1])]
                assert abs(th[0] - pan_q) <= np.abs(shifts - pan_q).min() + 1e-12
    full = chain.aim(T, face="all", q=q)
    for i in range(T.shape[0]):
        rows = full.index == i
        _check_rows(chain, q, T[i], chain.aim(T[i : i + 1], q=q), 0)
        ref = _brute(chain, q, T[i], 0)
        assert ref.shape[0] >= 3  # 3 pan turns of each solution
        _same_set(full.theta[rows], ref)


def test_wide_pan_axis_hint_is_q_pan_angle(wide):
    chain, _ = wide
    T = np.array([[0.0, 0.0, 0.6]])  # on the pan axis, tilt -pi / 4
    for pan_q in (-7.9, 3.7503, 8.8):
        q = chain.with_head(chain.q_home, (pan_q, 0.0))
        for face in (1, 2, "all"):
            r = chain.aim(T, face=face, q=q)
            assert np.all(r.status == "ok")
            assert np.all(r.extra["theta1_free"])
            assert np.all(r.theta[:, 0] == pan_q)
            _check_rows(chain, q, T[0], r, 0)


def _xarm():
    pd = pytest.importorskip("pybullet_data", reason="pybullet (pip install pybullet) not installed")
    path = os.path.join(pd.getDataPath(), "xarm", "xarm6_robot.urdf")
    return path, ChainAimer(pin.buildModelFromUrdf(path), ("joint4", "joint5"), "link6", "z")


def test_xarm_wrist_turn_nearest_and_all():
    _, ch = _xarm()
    m = ch.model
    assert ch.limits[0, 1] - ch.limits[0, 0] > TWO_PI
    q = pin.neutral(m)
    q[1:5] = [0.3, -0.8, 4.5, 0.6]
    d = m.createData()
    pin.framesForwardKinematics(m, d, q)
    M = d.oMf[m.getFrameId("link6")]
    T = M.translation + M.rotation[:, 2] * 1.0  # 1 m along the current beam
    for method in ("exact", "linear"):
        r = ch.aim(T[None], q=q, method=method)
        np.testing.assert_allclose(r.theta[0], [4.5, 0.6], atol=1e-9)  # no motion needed
    assert np.allclose(ch.look_at(T, q=q)[0][3], 4.5, atol=1e-9)
    full = ch.aim(T[None], q=q, face="all")
    _check_rows(ch, q, T, full, 2)
    ref = _brute(ch, q, T, 2)
    assert ref.shape[0] == 4
    _same_set(full.theta, ref)


def test_xarm_cli_full_q0_keeps_head_values(tmp_path):
    path, ch = _xarm()
    m = ch.model
    q0 = pin.neutral(m)
    q0[1:5] = [0.3, -0.8, 0.7, 0.6]
    d = m.createData()
    pin.framesForwardKinematics(m, d, q0)
    J = d.oMi[m.getJointId("joint4")]
    w = J.rotation @ np.array([0.0, 0.0, 1.0])  # joint4's axis in the world
    found = J.translation + 1.0 * w  # on it (the beam runs parallel, 76 mm off)
    r = ch.aim(found[None], q=q0)
    assert r.axis_distance[0] < 1e-12
    assert r.theta[0, 0] == 0.7  # Python: the pan angle in q (held)
    np.save(tmp_path / "q0.npy", q0)
    (tmp_path / "t.csv").write_text("x,y,z\n" + ",".join(repr(float(v)) for v in found) + "\n")
    out = tmp_path / "o.csv"
    assert main(
        [
            "aim",
            str(tmp_path / "t.csv"),
            "--urdf",
            path,
            "--joints",
            "joint4",
            "joint5",
            "--frame",
            "link6",
            "--axis",
            "z",
            "--q0",
            str(tmp_path / "q0.npy"),
            "-o",
            str(out),
        ]
    ) == (0 if r.status[0] == "ok" else 3)
    import csv

    row = next(csv.DictReader(out.open()))
    assert row["status"] == r.status[0]
    assert float(row["theta1"]) == 0.7
    np.testing.assert_allclose(float(row["theta2"]), r.theta[0, 1], atol=1e-12)
