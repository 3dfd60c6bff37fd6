"""Tracking (ntheo_pin.track): limits on the returned samples, the pan axis, continuous joints,
the time-optimal trace, and a brute-force reference of the branch choice.

References are independent of the code under test: joint limits read from the URDF text with lxml,
rays from Pinocchio models built here (TIAGo) or the core POE (the instrument), the "best in-limit
pointing" from a dense grid, the branch choice from every discrete solution of the public
``aim(face="all")`` at every 2 pi wrap, timed by ruckig directly.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from lxml import etree

from ntheo_pin import ChainAimer, Theodolite
from ntheo_pin.core.kinematics import forward
from ntheo_pin.errors import SolverError
from ntheo_pin.track import Tracker, trace, track
from ntheo_pin.track.limits import motion_limits
from ntheo_pin.viz.robot import example_robot_data_share

ruckig = pytest.importorskip("ruckig")
pytest.importorskip("toppra")

SHARE = example_robot_data_share()
TIAGO_URDF = os.path.join(SHARE or "", "example-robot-data", "robots", "tiago_description", "robots", "tiago.urdf")
needs_tiago = pytest.mark.skipif(SHARE is None, reason="example-robot-data is not installed")
HEAD = ("head_1_joint", "head_2_joint")
FRAME = "xtion_rgb_optical_frame"
#: ruckig meets its limits and targets to about 1e-9 (its own tolerances): relative slack on limits.
SLACK = 1e-6
TRACK_TOL = 1e-9
_CHAINS: dict = {}


def tiago(path: str = TIAGO_URDF) -> ChainAimer:
    if path not in _CHAINS:
        _CHAINS[path] = ChainAimer.from_urdf(path, HEAD, FRAME, "z")
    return _CHAINS[path]


def urdf_limits(path: str) -> dict:
    """``{joint: (type, lower, upper, velocity)}`` read from the URDF text (lxml, not ntheo_pin)."""
    root = etree.parse(path).getroot()
    out = {}
    for j in root.findall("joint"):
        lim = j.find("limit")
        if lim is not None:
            out[j.get("name")] = (
                j.get("type"),
                float(lim.get("lower", "nan")),
                float(lim.get("upper", "nan")),
                float(lim.get("velocity", "nan")),
            )
    return out


class PinRay:
    """The camera ray of TIAGo by a Pinocchio model built here."""

    def __init__(self, path: str) -> None:
        self.model = pin.buildModelFromUrdf(path)
        self.data = self.model.createData()
        self.fid = self.model.getFrameId(FRAME)

    def error(self, q: np.ndarray, T: np.ndarray) -> float:
        pin.framesForwardKinematics(self.model, self.data, q)
        M = self.data.oMf[self.fid]
        V, D = M.rotation[:, 2], T - M.translation
        return math.atan2(np.linalg.norm(np.cross(D, V)), D @ V)


def assert_within_limits(traj, lo, hi, v, a, j, dt):
    """Positions, velocities, accelerations and jerks of the samples, returned and by finite differences."""
    th, dth, ddth = traj.theta, traj.dtheta, traj.ddtheta
    assert np.all(th >= lo - 1e-12)
    assert np.all(th <= hi + 1e-12)
    assert np.all(np.abs(dth) <= v * (1 + SLACK))
    assert np.all(np.abs(ddth) <= a * (1 + SLACK))
    assert np.all(np.abs(np.diff(th, axis=0)) <= v * dt * (1 + SLACK))  # no jump above v_max dt
    assert np.all(np.abs(np.diff(dth, axis=0)) <= a * dt * (1 + SLACK))
    assert np.all(np.abs(np.diff(ddth, axis=0)) <= j * dt * (1 + SLACK))


def circle(t, radius=2.0, speed=1.0, height=1.2):
    w = speed / radius
    return np.stack([radius * np.cos(w * t), radius * np.sin(w * t), np.full_like(t, height)], axis=1)


# ------------------------------------------------------------------ limits
@needs_tiago
def test_tiago_limits_come_from_the_urdf_and_acceleration_is_required():
    lim = urdf_limits(TIAGO_URDF)
    ml = motion_limits(tiago(), a_max=3.0, j_max=30.0)
    for i, n in enumerate(HEAD):
        assert ml.v_max[i] == lim[n][3]
        assert (ml.lower[i], ml.upper[i]) == (lim[n][1], lim[n][2])
    with pytest.raises(SolverError, match="a_max is required for a URDF chain"):
        Tracker(tiago(), j_max=30.0)
    with pytest.raises(SolverError, match="j_max is required"):
        Tracker(tiago(), a_max=3.0)
    with pytest.raises(SolverError, match="v_max is required for an instrument"):
        Tracker(Theodolite.paper(), a_max=1.0, j_max=1.0)
    with pytest.raises(SolverError, match="positive"):
        Tracker(Theodolite.paper(), v_max=-1, a_max=1.0, j_max=1.0)


# ------------------------------------------------------------------ TIAGo circling target
@needs_tiago
@pytest.mark.parametrize("v_max", [None, 1.5], ids=["urdf-velocity", "v1.5"])
def test_tiago_tracks_a_target_circling_the_robot_within_every_limit(v_max):
    chain, dt = tiago(), 0.01
    t = np.arange(0.0, 16.0, dt)  # 1.27 turns at 1 m/s on a 2 m circle
    T = circle(t)
    traj = track(chain, t, T, v_max=v_max, a_max=3.0, j_max=30.0)
    lim = urdf_limits(TIAGO_URDF)
    lo = np.array([lim[n][1] for n in HEAD])
    hi = np.array([lim[n][2] for n in HEAD])
    v = np.array([lim[n][3] for n in HEAD]) if v_max is None else np.full(2, v_max)
    assert_within_limits(traj, lo, hi, v, np.full(2, 3.0), np.full(2, 30.0), dt)
    ray = PinRay(TIAGO_URDF)
    err = np.array([ray.error(q, x) for q, x in zip(traj.q, T, strict=True)])
    np.testing.assert_allclose(err, traj.pointing_error, rtol=0, atol=1e-9)
    on = traj.status == "tracking"
    assert on.sum() > 0.3 * len(t)
    assert err[on].max() <= TRACK_TOL
    # which targets have an in-limit solution: a dense grid of the limit box (independent)
    g1, g2 = np.meshgrid(np.linspace(lo[0], hi[0], 181), np.linspace(lo[1], hi[1], 121), indexing="ij")
    G = np.stack([g1.ravel(), g2.ravel()], axis=1)
    q0 = chain.q_home
    rays = []
    for th in G:
        pin.framesForwardKinematics(ray.model, ray.data, chain.with_head(q0, th))
        M = ray.data.oMf[ray.fid]
        rays.append((M.translation.copy(), M.rotation[:, 2].copy()))
    P = np.array([r[0] for r in rays])
    V = np.array([r[1] for r in rays])
    rows = np.arange(0, len(t), 5)
    best = np.empty(len(rows))
    for i, k in enumerate(rows):
        D = T[k] - P
        best[i] = np.arctan2(np.linalg.norm(np.cross(D, V), axis=1), np.einsum("ij,ij->i", D, V)).min()
    grid_step = 1.3 * max((hi - lo) / np.array([180, 120]))  # the grid misses at most this much
    st = traj.status[rows]
    assert set(traj.status) <= {"tracking", "slewing", "out_of_limits"}
    assert np.all(best[st == "out_of_limits"] > 0)
    assert np.all(best[st != "out_of_limits"] <= grid_step)  # reachable: never "out of limits"
    assert np.any(st == "out_of_limits")
    # settled out_of_limits samples point as well as the best in-limit pose (not worse than the grid)
    settled = (st == "out_of_limits") & (np.abs(traj.theta[rows] - traj.goal[rows]).max(axis=1) < 1e-6)
    assert settled.sum() >= 5
    assert np.all(traj.pointing_error[rows][settled] <= best[settled] + 1e-6)
    np.testing.assert_allclose(traj.pointing_error[rows][settled], traj.goal_error[rows][settled], atol=1e-5)


@needs_tiago
def test_online_updates_equal_the_offline_track():
    chain, dt = tiago(), 0.01
    t = np.arange(0.0, 3.0, dt)
    T = circle(t, speed=0.8) + [0.0, 0.0, 0.1]
    off = track(chain, t, T, a_max=3.0, j_max=30.0)
    tr = Tracker(chain, a_max=3.0, j_max=30.0, t0=t[0])
    on = [tr.update(x, t=tk) for x, tk in zip(T[1:], t[1:], strict=True)]
    np.testing.assert_array_equal(np.array([s.theta for s in on]), off.theta[1:])
    np.testing.assert_array_equal(np.array([s.status for s in on]), off.status[1:])
    np.testing.assert_array_equal(np.array([s.q for s in on]), off.q[1:])


# ------------------------------------------------------------------ the pan axis
def axis_point(theo) -> np.ndarray:
    """A point of the pan axis that the beam reaches (the beam line meets the axis line), by a
    1-D search of the core POE at theta1 = 0 (independent of the tracker)."""
    from scipy.optimize import minimize_scalar

    w1, p1 = theo.vertical.direction, theo.vertical.point

    def dist(t2):
        P, V = forward(theo, np.array([[0.0, t2]]))
        n = np.cross(V[0], w1)
        return abs((P[0] - p1) @ n) / np.linalg.norm(n)

    r = minimize_scalar(dist, bounds=(-1.0, 1.0), method="bounded", options={"xatol": 1e-15})
    P, V = forward(theo, np.array([[0.0, r.x]]))
    s, u = np.linalg.lstsq(np.stack([V[0], -w1], 1), p1 - P[0], rcond=None)[0]
    return p1 + u * w1  # on the axis exactly


def test_paper_instrument_keeps_theta1_through_the_pan_axis():
    theo = Theodolite.paper()
    X0 = axis_point(theo)
    on_axis = theo.aim(X0[None], face="all")  # theta1 is free there: hit at the hint
    assert on_axis.status[0] == "ok"
    assert on_axis.extra["theta1_free"][0]
    dt = 0.01
    x = np.linspace(-20.0, 20.0, 401)  # mm, x = 0 exactly at sample 200
    T = X0 + np.stack([x, np.zeros_like(x), np.zeros_like(x)], axis=1)
    t = np.arange(len(x)) * dt
    start = theo.aim(T[:1], face=1).theta[0]
    traj = track(theo, t, T, theta=start, v_max=1.0, a_max=2.0, j_max=20.0)
    assert np.all(traj.status[50:] == "tracking"), traj.counts()  # after the start from rest
    th1 = traj.theta[:, 0]
    assert np.abs(np.diff(th1)).max() < 1e-3  # no pi (nor pi/2) flip at the axis
    assert abs(th1[200] - th1[199]) < 1e-3
    P, V = forward(theo, traj.theta)
    D = T - P
    err = np.arctan2(np.linalg.norm(np.cross(D, V), axis=1), np.einsum("ij,ij->i", D, V))
    assert err[50:].max() <= TRACK_TOL


def test_trace_through_the_pan_axis_is_continuous_and_time_optimal():
    theo = Theodolite.paper()
    X0 = axis_point(theo)
    path = np.array([X0 - [20.0, 0, 0], X0 + [20.0, 0, 0]])
    speed = 30.0  # mm/s
    v, a = np.array([1.0, 1.0]), np.array([2.0, 2.0])
    traj = trace(theo, path, speed, v_max=v, a_max=a, dt=0.005, spacing=0.05)
    assert np.abs(np.diff(traj.theta[:, 0])).max() < 1e-3
    check_time_optimal(theo, traj, path, speed, v, a)


# ------------------------------------------------------------------ continuous joints
@needs_tiago
def test_continuous_pan_joint_has_no_two_pi_jumps_over_ten_turns(tmp_path):
    text = Path(TIAGO_URDF).read_text(encoding="utf-8")
    i = text.index('<joint name="head_1_joint" type="revolute">')
    text = text[:i] + text[i:].replace('type="revolute"', 'type="continuous"', 1)
    path = tmp_path / "tiago_continuous_pan.urdf"
    path.write_text(text.replace("package://", "package://"), encoding="utf-8")
    assert urdf_limits(str(path))["head_1_joint"][0] == "continuous"
    chain = ChainAimer.from_urdf(path, HEAD, FRAME, "z", package_dirs=[SHARE])
    assert chain.continuous[0]
    dt, w = 0.01, 2.5  # rad/s of the target about the robot
    t = np.arange(0.0, 10 * 2 * np.pi / w + 8.0, dt)
    T = np.stack([2 * np.cos(w * t), 2 * np.sin(w * t), np.full_like(t, 1.2)], axis=1)
    traj = track(chain, t, T, a_max=3.0, j_max=30.0)
    th1 = traj.theta[:, 0]
    assert np.abs(np.diff(th1)).max() <= 3.0 * dt * (1 + SLACK)  # no 2 pi jump
    k0 = int(np.argmax(traj.status == "tracking"))  # caught up (from rest)
    assert t[k0] < 8.0
    assert (traj.status[k0:] == "tracking").all()
    assert th1[-1] - th1[k0] > 10 * 2 * np.pi  # ten turns, unwrapped
    np.testing.assert_allclose(th1[-1] - th1[k0], w * (t[-1] - t[k0]), atol=0.1)
    q = traj.q[:, chain.idx_q[0] : chain.idx_q[0] + 2]  # Pinocchio's cos, sin
    np.testing.assert_allclose(q, np.stack([np.cos(th1), np.sin(th1)], axis=1), atol=1e-12)
    ray = PinRay(str(path))
    ks = np.arange(k0, len(t), 97)
    assert max(ray.error(traj.q[k], T[k]) for k in ks) <= TRACK_TOL


# ------------------------------------------------------------------ trace: the square
def wall_spot(theo, theta, z_wall):
    """Where the beam meets the plane z = z_wall (core POE)."""
    P, V = forward(theo, theta)
    s = (z_wall - P[:, 2]) / V[:, 2]
    return P + s[:, None] * V


def distance_to_polyline(X, path):
    d = np.full(len(X), np.inf)
    for A, B in zip(path[:-1], path[1:], strict=True):
        u = np.clip(((X - A) @ (B - A)) / ((B - A) @ (B - A)), 0.0, 1.0)
        d = np.minimum(d, np.linalg.norm(X - (A + u[:, None] * (B - A)), axis=1))
    return d


def check_time_optimal(theo, traj, path, speed, v, a):
    """Spot speed = the requested one within 1 % unless a joint is at a velocity or acceleration limit."""
    P, V = forward(theo, traj.theta)
    D = traj.targets - P
    assert np.all(np.linalg.norm(np.cross(D, V), axis=1) <= 1e-9 * np.linalg.norm(D, axis=1) + 1e-12)
    assert np.all(distance_to_polyline(traj.targets, path) <= 1e-3)  # 1e-6 m in mm
    dt = np.diff(traj.t)
    spot = np.linalg.norm(np.diff(traj.targets, axis=0), axis=1) / dt  # by finite differences
    assert spot.max() <= speed * 1.01
    dth, ddth = traj.dtheta, traj.ddtheta
    at_limit = ((np.abs(dth) >= 0.99 * v) | (np.abs(ddth) >= 0.99 * a)).any(axis=1)
    slow = np.flatnonzero(spot < 0.99 * speed)
    assert np.all(at_limit[slow] | at_limit[slow + 1]), slow[~(at_limit[slow] | at_limit[slow + 1])]
    assert np.all(np.abs(dth) <= v * (1 + SLACK))
    assert np.all(np.abs(ddth) <= a * (1 + 1e-3))
    # the returned velocities are those of the positions: the trapezoid rule misses at most
    # a_max dt / 4 where the acceleration jumps (toppra's is piecewise constant in time)
    np.testing.assert_allclose(
        np.diff(traj.theta, axis=0) / dt[:, None], 0.5 * (dth[1:] + dth[:-1]), atol=a.max() * dt.max() / 4 + 1e-9
    )


def test_trace_of_a_square_on_a_wall_is_on_the_path_and_time_optimal():
    theo = Theodolite.paper()  # mm
    y0, z = 1000.0, 5000.0
    sq = np.array(
        [[-500, y0 - 500, z], [500, y0 - 500, z], [500, y0 + 500, z], [-500, y0 + 500, z], [-500, y0 - 500, z]],
        dtype=float,
    )
    v, a = np.array([1.0, 1.0]), np.array([0.3, 0.3])
    traj = trace(theo, sq, 500.0, v_max=v, a_max=a, dt=0.005)
    spot = wall_spot(theo, traj.theta, z)
    assert distance_to_polyline(spot, sq).max() <= 1e-3  # 1e-6 m
    assert np.all(traj.status == "tracking")
    check_time_optimal(theo, traj, sq, 500.0, v, a)
    assert np.mean(np.linalg.norm(np.diff(traj.targets, axis=0), axis=1) / np.diff(traj.t) > 495) > 0.5


def test_trace_reports_where_the_velocity_limit_slows_the_spot():
    theo = Theodolite.paper()
    path = np.array([[-2000.0, 1000.0, 3000.0], [2000.0, 1000.0, 3000.0]])
    v, a = np.array([0.2, 0.2]), np.array([1.0, 1.0])
    traj = trace(theo, path, 1000.0, v_max=v, a_max=a, dt=0.01)
    slow = traj.extra["slow"]
    assert slow, "a 1 m/s spot at 3 m needs more than 0.2 rad/s"
    seg, s_from, s_to, allowed = slow[0]
    assert seg == 0
    assert 0 < allowed < 1000.0
    assert s_from < 2000.0 < s_to
    check_time_optimal(theo, traj, path, 1000.0, v, a)


def test_trace_refuses_a_path_outside_the_limits_naming_the_segment():
    theo = Theodolite.paper()
    path = np.array([[0.0, 1000.0, 3000.0], [0.0, 1000.0, -3000.0]])  # through the instrument's plane
    with pytest.raises(SolverError, match="path segment 0"):
        trace(theo, path, 100.0, v_max=1.0, a_max=1.0, spacing=50.0)


# ------------------------------------------------------------------ brute-force reference
def reference_choice(aimer, T, p, v, a, limits, wraps_k=2):
    """Every discrete solution (public aim, face "all") at every 2 pi wrap within the limits; the
    one of shortest ruckig duration from the state (p, v, a) to it at rest."""
    res = aimer.aim(T[None], face="all")
    sols = res.theta[res.status == "ok"]
    cands = []
    for s in sols:
        for k1 in range(-wraps_k, wraps_k + 1):
            for k2 in range(-wraps_k, wraps_k + 1):
                c = s + 2 * np.pi * np.array([k1, k2])
                if np.all(c >= limits.lower - 1e-12) and np.all(c <= limits.upper + 1e-12):
                    cands.append(np.clip(c, limits.lower, limits.upper))
    r = ruckig.Ruckig(2)
    inp = ruckig.InputParameter(2)
    inp.max_velocity, inp.max_acceleration = limits.v_max.tolist(), limits.a_max.tolist()
    inp.max_jerk = limits.j_max.tolist()
    out = ruckig.Trajectory(2)
    best, best_d = None, np.inf
    for c in cands:
        inp.current_position, inp.current_velocity, inp.current_acceleration = p, v, a
        inp.target_position = c.tolist()
        r.calculate(inp, out)
        if out.duration < best_d:
            best, best_d = c, out.duration
    return best


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_branch_choice_agrees_with_a_brute_force_reference(seed):
    rng = np.random.default_rng(seed)
    theo = Theodolite.paper()
    dt = 0.02
    t = np.arange(0.0, 8.0, dt)
    az = rng.uniform(-np.pi, np.pi) + np.cumsum(rng.uniform(0.2, 0.9) * dt * np.ones_like(t))
    el = 0.3 + 0.6 * np.sin(rng.uniform(0.3, 1.0) * t + rng.uniform(0, 6))  # over the horizon
    r = 4000.0 + 500.0 * np.sin(0.7 * t)
    T = np.stack([r * np.cos(el) * np.cos(az), r * np.sin(el), r * np.cos(el) * np.sin(az)], axis=1)
    start = theo.aim(T[:1], face=1).theta[0]
    traj = track(theo, t, T, theta=start, v_max=1.5, a_max=4.0, j_max=40.0)
    lim = motion_limits(theo, 1.5, 4.0, 40.0)
    for k in range(1, len(t), 3):
        ref = reference_choice(
            theo, T[k], traj.theta[k - 1].tolist(), traj.dtheta[k - 1].tolist(), traj.ddtheta[k - 1].tolist(), lim
        )
        np.testing.assert_allclose(traj.goal[k], ref, atol=1e-9, err_msg=f"sample {k}")
    assert (traj.status == "tracking").mean() > 0.5  # compared while tracking and while slewing


@needs_tiago
def test_branch_choice_agrees_with_a_brute_force_reference_on_tiago():
    chain = tiago()
    rng = np.random.default_rng(7)
    dt = 0.02
    t = np.arange(0.0, 6.0, dt)
    az = 0.9 * np.sin(rng.uniform(0.4, 0.8) * t + rng.uniform(0, 6))
    T = np.stack([2.0 * np.cos(az), 2.0 * np.sin(az), 1.0 + 0.5 * np.sin(0.9 * t)], axis=1)
    traj = track(chain, t, T, a_max=3.0, j_max=30.0)
    lim = motion_limits(chain, None, 3.0, 30.0)
    for k in range(1, len(t), 3):
        ref = reference_choice(
            chain,
            T[k],
            traj.theta[k - 1].tolist(),
            traj.dtheta[k - 1].tolist(),
            traj.ddtheta[k - 1].tolist(),
            lim,
            wraps_k=1,
        )
        np.testing.assert_allclose(traj.goal[k], ref, atol=1e-9, err_msg=f"sample {k}")


# ------------------------------------------------------------------ theta1_hint and errors
def test_on_axis_uses_theta1_hint_when_aim_takes_it():
    calls = []

    class Hinted(Theodolite):
        def aim(self, targets, face=1, method=None, theta1_hint=None, **kw):
            calls.append(theta1_hint)
            res = super().aim(targets, face=face, method=method, **kw)
            res.status[:] = "ok"
            res.theta[:, 0] = theta1_hint
            res.face[:] = 1
            return res

    base = Theodolite.paper()
    theo = Hinted.from_dict(base.to_dict())
    X0 = axis_point(theo)
    tr = Tracker(theo, theta=[0.3, 0.2], v_max=1.0, a_max=1.0, j_max=10.0)
    tr.update(X0)
    assert calls == [0.3]


def test_bad_times_and_targets_are_named():
    theo = Theodolite.paper()
    with pytest.raises(SolverError, match="time 2"):
        track(theo, [0.0, 0.1, 0.1], np.ones((3, 3)) * 1000, v_max=1, a_max=1, j_max=1)
    with pytest.raises(SolverError, match="target 1 is not finite"):
        track(theo, [0.0, 0.1], [[1000.0, 0, 0], [np.nan, 0, 0]], v_max=1, a_max=1, j_max=1)
    tr = Tracker(theo, v_max=1, a_max=1, j_max=1)
    with pytest.raises(SolverError, match="not after"):
        tr.update([1000.0, 0, 0], t=-1.0)
    with pytest.raises(SolverError, match="outside the joint limits"):
        Tracker(
            Theodolite.from_dict({**theo.to_dict(), "horizontal_limits": [0.0, 1.0]}),
            theta=[0.0, 2.0],
            v_max=1,
            a_max=1,
            j_max=1,
        )


# ------------------------------------------------------------------ offline: vectorised stretches
def wobbling_target(t):
    """A target 5 m from the instrument circling slowly, with a side-to-side wobble fast enough
    that the joints' jerk limit (20 rad/s^3) is reached now and then [mm]."""
    return np.stack(
        [
            5000 * np.cos(0.2 * t),
            1000 + 300 * np.sin(0.3 * t) + 400 * np.sin(3 * t) * np.sin(0.7 * t),
            5000 * np.sin(0.2 * t),
        ],
        axis=1,
    )


def test_offline_stretches_equal_the_online_ticks_sample_for_sample(monkeypatch):
    theo = Theodolite.paper()
    dt, jm = 1e-3, 20.0
    t = np.arange(0.0, 4.0, dt)
    T = wobbling_target(t)
    start = theo.aim(T[:1], face=1).theta[0]
    kw = dict(theta=start, v_max=1.0, a_max=2.0, j_max=jm)
    ticked = []
    advance_rows = Tracker.advance_rows

    def counted(self, *args):
        ticked.append(round((self.t - t[0]) / dt) + 1)  # the sample this tick computes
        return advance_rows(self, *args)

    monkeypatch.setattr(Tracker, "advance_rows", counted)
    off = track(theo, t, T, **kw)
    monkeypatch.undo()
    # both forms were used: vectorised stretches, ticks between them, stretches resumed after ticks
    ticked = np.array(ticked)
    vec = np.setdiff1d(np.arange(1, len(t)), ticked)
    assert vec.size > 0.25 * len(t)
    assert ticked.size > 0.1 * len(t)
    assert np.count_nonzero(np.diff(vec) > 1) >= 5  # >= 5 runs of ticks inside
    assert np.any(off.status[ticked] == "slewing")
    assert np.all(off.status[vec] == "tracking")
    tr = Tracker(theo, t0=t[0], **kw)
    on = [tr.update(x, t=tk) for x, tk in zip(T[1:], t[1:], strict=True)]
    for name, field in (
        ("theta", "theta"),
        ("dtheta", "dtheta"),
        ("ddtheta", "ddtheta"),
        ("goal", "goal"),
        ("status", "status"),
        ("pointing_error", "pointing_error"),
    ):
        np.testing.assert_array_equal(np.array([getattr(s, name) for s in on]), getattr(off, field)[1:], err_msg=name)
    inf = np.full(2, np.inf)
    assert_within_limits(off, -inf, inf, np.full(2, 1.0), np.full(2, 2.0), np.full(2, jm), dt)


def test_steps_reachable_are_reached_by_ruckig_within_the_tick():
    """Every step :func:`steps_reachable` accepts is reached by ruckig (called here directly) in
    exactly the tick; a step needing more than j_max is refused (brute force over random states)."""
    from ntheo_pin.track.offline import steps_reachable

    rng = np.random.default_rng(3)
    lim = motion_limits(Theodolite.paper(), 1.0, 2.0, 20.0)
    v, a, j = 1.0, 2.0, 20.0
    n, h = 4000, 1e-3
    P0 = rng.uniform(-3, 3, (n, 2))
    V0 = rng.uniform(-0.9, 0.9, (n, 2))
    A0 = rng.uniform(-1.8, 1.8, (n, 2))
    jerk = rng.uniform(-1.5, 1.5, (n, 2)) * j  # constant jerk over the tick
    off = rng.normal(0, 1, (n, 3, 2)) * np.array([[1e-4], [1e-4], [0.0]])  # off the cubic
    P1 = P0 + V0 * h + A0 * h * h / 2 + jerk * h**3 / 6 + off[:, 0] * h * h
    V1 = V0 + A0 * h + jerk * h * h / 2 + off[:, 1] * h
    A1 = A0 + jerk * h
    ok = np.array(
        [
            steps_reachable(
                lim, np.stack([P0[i], P1[i]]), np.stack([V0[i], V1[i]]), np.stack([A0[i], A1[i]]), np.array([h])
            )[0]
            for i in range(n)
        ]
    )
    assert 0.1 * n < ok.sum() < 0.9 * n
    assert not np.any(ok & (np.abs(A1 - A0) > j * h).any(axis=1))  # more than j_max h of acceleration
    r = ruckig.Ruckig(2)
    inp = ruckig.InputParameter(2)
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v, v], [a, a], [j, j]
    out = ruckig.Trajectory(2)
    for i in np.flatnonzero(ok):
        inp.current_position, inp.current_velocity, inp.current_acceleration = P0[i], V0[i], A0[i]
        inp.target_position, inp.target_velocity, inp.target_acceleration = P1[i], V1[i], A1[i]
        inp.minimum_duration = h
        assert r.calculate(inp, out) in (ruckig.Result.Working, ruckig.Result.Finished), i
        assert out.duration <= h * (1 + 1e-12), i
        q, qd, qdd = out.at_time(h)
        np.testing.assert_allclose(q, P1[i], rtol=0, atol=1e-9)


# ------------------------------------------------------------------ target states ruckig can arrive in
def recording_plans(monkeypatch):
    """Every plan's requested target state and what it fell back to: ``[(gv, ga, fallback), ...]``."""
    from ntheo_pin.track.motion import JerkLimited

    plans = []
    calc = JerkLimited._calc

    def recorded(self, p, v, a, goal, goal_v, minimum, goal_a=None):
        ok = calc(self, p, v, a, goal, goal_v, minimum, goal_a)
        plans.append((list(goal_v), None if goal_a is None else list(goal_a), self.fallback))
        return ok

    monkeypatch.setattr(JerkLimited, "_calc", recorded)
    return plans


def assert_arrivable(plans, v, j):
    """Each requested goal state within ``|gv| + ga^2 / (2 j) <= v`` (ruckig's check of a target
    arrived at decelerating, on either side), and no plan fell back."""
    for gv, ga, fallback in plans:
        ga = [0.0, 0.0] if ga is None else ga
        assert np.all(np.abs(gv) + np.square(ga) / (2.0 * j) <= v), (gv, ga)
        assert fallback is None, (gv, ga, fallback)


def test_target_over_the_pan_axis_at_full_pan_speed_stays_within_the_limits(monkeypatch):
    """A target crossing the paper instrument's pan axis (the y axis) at x = 0, t = 4 s: the goal
    speed is at v_max and its acceleration estimate at a_max; the goal state handed to ruckig
    must still be one it can arrive in (offline and online alike)."""
    theo = Theodolite.paper()
    t = np.arange(0, 4.15, 0.01)
    T = np.stack([-2000 + 500 * t, np.full_like(t, 3000.0), np.zeros_like(t)], 1)
    kw = dict(v_max=1.0, a_max=2.0, j_max=20.0)
    plans = recording_plans(monkeypatch)
    off = track(theo, t, T, **kw)
    tr = Tracker(theo, t0=t[0], **kw)
    on = [tr.update(x, t=tk) for x, tk in zip(T[1:], t[1:], strict=True)]
    np.testing.assert_array_equal(np.array([s.theta for s in on]), off.theta[1:])
    np.testing.assert_array_equal(np.array([s.status for s in on]), off.status[1:])
    inf = np.full(2, np.inf)
    assert_within_limits(off, -inf, inf, np.full(2, 1.0), np.full(2, 2.0), np.full(2, 20.0), 0.01)
    assert np.abs(off.dtheta[:, 0]).max() > 0.99  # the pan at full speed over the axis
    assert_arrivable(plans, np.full(2, 1.0), np.full(2, 20.0))
    assert off.status[-1] != "unreachable"
    assert np.count_nonzero(off.status == "tracking") > 100


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_targets_sweeping_over_the_pan_axis_stay_within_the_limits(monkeypatch, seed):
    """Straight lines over (or just beside) the pan axis at several heights, speeds, directions and
    limits: no error, every sample within the limits by finite differences, the online ticks
    equal to the offline track, every goal state arrivable."""
    rng = np.random.default_rng(seed)
    theo = Theodolite.paper()
    plans = recording_plans(monkeypatch)
    dt = 0.01
    for _ in range(3):
        h = rng.uniform(500.0, 5000.0)
        speed = h * rng.uniform(0.3, 3.0)  # mm/s: 0.3 .. 3 rad/s of pan rate far off
        ang = rng.uniform(0.0, 2.0 * np.pi)
        u = np.array([np.cos(ang), 0.0, np.sin(ang)])
        miss = rng.choice([0.0, rng.uniform(-0.05, 0.05) * h])  # through the axis, or beside it
        perp = np.array([-u[2], 0.0, u[0]])
        t = np.arange(0.0, rng.uniform(1.5, 3.0), dt)
        tc = rng.uniform(0.4, 0.8) * t[-1]  # the crossing
        T = np.array([0.0, h, 0.0]) + miss * perp + (t - tc)[:, None] * speed * u
        v = rng.uniform(0.5, 2.0, 2)
        a = rng.uniform(1.0, 4.0, 2)
        j = rng.uniform(10.0, 50.0, 2)
        kw = dict(v_max=v, a_max=a, j_max=j)
        off = track(theo, t, T, **kw)
        tr = Tracker(theo, t0=t[0], **kw)
        on = [tr.update(x, t=tk) for x, tk in zip(T[1:], t[1:], strict=True)]
        np.testing.assert_array_equal(np.array([s.theta for s in on]), off.theta[1:])
        inf = np.full(2, np.inf)
        assert_within_limits(off, -inf, inf, v, a, j, dt)
        assert_arrivable(plans, v, j)
        plans.clear()


def test_ruckig_refusing_a_target_state_falls_back_within_the_limits(monkeypatch):
    """The adapter: a goal state ruckig refuses (arriving at 0.95 v_max decelerating at a_max
    needs 0.95 + a_max^2 / (2 j_max) = 1.05 v_max just before) is planned with acceleration 0; a
    goal velocity above v_max at rest; no plan at all brakes (duration inf).  Every returned state
    within the limits."""
    from ntheo_pin.track.motion import JerkLimited

    lim = motion_limits(Theodolite.paper(), 1.0, 2.0, 20.0)
    gen = JerkLimited(lim)
    p, v, a = [0.0, 0.0], [0.5, 0.0], [0.0, 0.0]
    r, inp = ruckig.Ruckig(1), ruckig.InputParameter(1)
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [1.0], [2.0], [20.0]
    inp.target_position, inp.target_velocity, inp.target_acceleration = [0.3], [0.95], [-2.0]
    with pytest.raises(ruckig.RuckigError):  # ruckig itself refuses it
        r.calculate(inp, ruckig.Trajectory(1))
    q, qd, qdd, d = gen.step(p, v, a, [0.3, 0.0], [0.95, 0.0], 0.01, goal_a=[-2.0, 0.0])
    assert gen.fallback == "goal_acceleration"
    assert math.isfinite(d)
    assert gen.duration(p, v, a, [0.3, 0.0], [1.5, 0.0]) > 0
    assert gen.fallback == "goal_at_rest"

    def states_ok(q, qd, qdd, q0, v0):
        assert np.all(np.abs(qd) <= 1.0 + 1e-9)
        assert np.all(np.abs(qdd) <= 2.0 + 1e-9)
        assert np.all(np.abs(np.subtract(qd, v0)) <= 2.0 * 0.01 * (1 + 1e-9))
        assert np.all(np.abs(np.subtract(q, q0)) <= 1.0 * 0.01 * (1 + 1e-9))

    states_ok(q, qd, qdd, p, v)
    real = gen._r

    class Refusing:  # refuses every position-control plan
        def calculate(self, inp, traj):
            if inp.control_interface == ruckig.ControlInterface.Position:
                raise ruckig.RuckigError("refused")
            return real.calculate(inp, traj)

    monkeypatch.setattr(gen, "_r", Refusing())
    assert gen.duration(p, v, a, [0.3, 0.0], [0.0, 0.0]) == math.inf
    assert gen.fallback == "no_plan"
    q2, qd2, qdd2, d2 = gen.step(p, v, a, [0.3, 0.0], [0.9, 0.0], 0.01)
    assert gen.fallback == "brake"
    assert d2 == math.inf
    states_ok(q2, qd2, qdd2, p, v)
    assert qd2[0] < v[0]
    assert qdd2[0] < 0.0
    assert abs(qdd2[0]) <= 20.0 * 0.01 * (1 + 1e-9)
