"""Targets on the pan (vertical) axis, and the pointing error of every row.

On the pan axis theta1 is free: a rotation about that axis leaves the target
where it is, so the beam passes through it for every theta1 or for none.  The
references here are independent of the solver: the instruments' forward
kinematics are written with scipy's rotations, the robots' with Pinocchio
models built in the test, and "can a beam reach it?" is answered by a dense
grid over theta2 at the returned theta1 (exact on the axis) refined by scipy.

Robots outside example-robot-data: KUKA iiwa and Franka Panda from pybullet's
``pybullet_data`` (required: the test extra installs pybullet); a YuMi-like
wrist written here; the hand-written head of ``tests/data/pan_tilt.urdf``
(Fetch-like: pan z, tilt y, camera x, offsets).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import brentq, minimize, minimize_scalar
from scipy.spatial.transform import Rotation

from ntheo_pin import ChainAimer, Theodolite, aim
from ntheo_pin.solve.exact import aim_exact

pybullet_data = pytest.importorskip("pybullet_data")

REPO = Path(__file__).resolve().parents[1]
PAN_TILT = REPO / "tests" / "data" / "pan_tilt.urdf"
DATA = Path(pybullet_data.getDataPath())
KUKA = (DATA / "kuka_iiwa" / "model.urdf", ("lbr_iiwa_joint_5", "lbr_iiwa_joint_6"), "lbr_iiwa_link_7", "z")
PANDA = (DATA / "franka_panda" / "panda.urdf", ("panda_joint5", "panda_joint6"), "panda_hand", "z")
AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}

#: pointing_error against the FK angle of the returned angles: rounding of atan2 [rad].
IDENTITY_TOL = 1e-12
#: A reached target: perpendicular miss <= 1e-9 of max(range, 1 unit) (the issue's floor).
MISS_REL = 1e-9
#: The brute reference calls a target reachable below this pointing error [rad].
REACH_TOL = 1e-7
#: Best pointing no worse than the brute reference by more than this [rad].
BEST_TOL = 1e-8

YUMI_LIKE = """<?xml version="1.0"?>
<robot name="yumi_like">
  <link name="base"/><link name="link_4"/><link name="link_5"/><link name="gripper_r_base"/>
  <joint name="joint_4" type="revolute">
    <parent link="base"/><child link="link_4"/>
    <origin xyz="0.1 0.05 0.4" rpy="0.3 -0.2 0.1"/><axis xyz="0 0 1"/>
    <limit lower="-2.8" upper="2.8" effort="1" velocity="1"/>
  </joint>
  <joint name="joint_5" type="revolute">
    <parent link="link_4"/><child link="link_5"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.53" upper="2.409" effort="1" velocity="1"/>
  </joint>
  <joint name="gripper_mount" type="fixed">
    <parent link="link_5"/><child link="gripper_r_base"/>
    <origin xyz="0 0 0.036" rpy="0 0 0"/>
  </joint>
</robot>
"""


# ----------------------------------------------------------------- independent kinematics
def _rot(w, t):
    return Rotation.from_rotvec(np.asarray(w, float) * float(t)).as_matrix()


def inst_ray(theo, theta):
    """P, V of the instrument at theta (2,): own POE with scipy rotations."""
    w1, p1 = theo.vertical.direction, theo.vertical.point
    w2, p2 = theo.horizontal.direction, theo.horizontal.point
    vl, pl = theo.laser.direction, theo.laser.point
    R1, R2 = _rot(w1, theta[0]), _rot(w2, theta[1])
    return R1 @ (R2 @ (pl - p2) + p2 - p1) + p1, R1 @ R2 @ vl


def inst_face_value(theo, theta):
    """V . ((R1 w2) x w1), built here: > 0 on face 1, < 0 on face 2."""
    _, V = inst_ray(theo, theta)
    w1 = theo.vertical.direction
    return float(V @ np.cross(_rot(w1, theta[0]) @ theo.horizontal.direction, w1))


def inst_face(theo, theta):
    s = inst_face_value(theo, theta)
    return 1 if s > 0 else (2 if s < 0 else 0)


def angle(P, V, T):
    D = np.asarray(T, float) - P
    return math.atan2(float(np.linalg.norm(np.cross(D, V))), float(D @ V))


class RobotFK:
    """A URDF frame's ray by Pinocchio, built here (not through ntheo_pin)."""

    def __init__(self, path, joints, frame, axis):
        try:  # mimic joints following their leaders, as ChainAimer.from_urdf builds where it can
            self.model = pin.buildModelFromUrdf(str(path), mimic=True)
        except TypeError:
            self.model = pin.buildModelFromUrdf(str(path))
        self.data = self.model.createData()
        self.fid = self.model.getFrameId(frame)
        self.beam = np.array(AXES[axis])
        self.jids = [self.model.getJointId(n) for n in joints]
        self.iq = [self.model.joints[j].idx_q for j in self.jids]
        self.limits = np.array([[self.model.lowerPositionLimit[i], self.model.upperPositionLimit[i]] for i in self.iq])

    def ray(self, theta, q):
        q = np.array(q, float)
        q[self.iq] = theta
        pin.framesForwardKinematics(self.model, self.data, q)
        M = self.data.oMf[self.fid]
        return M.translation.copy(), M.rotation @ self.beam

    def pan_axis(self, q):
        """Point and direction of the pan joint's axis at q with the head at 0."""
        q = np.array(q, float)
        q[self.iq] = 0.0
        pin.computeJointJacobians(self.model, self.data, q)
        j = self.jids[0]
        iv = self.model.joints[j].idx_v
        J = pin.getJointJacobian(self.model, self.data, j, pin.WORLD)[3:, iv]
        return self.data.oMi[j].translation.copy(), J / np.linalg.norm(J)


# ----------------------------------------------------------------- brute references
def brute_t2(err, lo, hi, n=2001):
    """min over theta2 in [lo, hi] of err(t2): dense grid, then scipy's bounded search."""
    g = np.linspace(lo, hi, n)
    e = np.array([err(t) for t in g])
    i = int(np.argmin(e))
    a, b = g[max(i - 1, 0)], g[min(i + 1, n - 1)]
    if b > a:
        r = minimize_scalar(err, bounds=(a, b), method="bounded", options={"xatol": 1e-13})
        return min(float(e[i]), float(r.fun))
    return float(e[i])


def axis_hits(ray, t1, lo, hi, p, w, n=721):
    """Points of the axis (p, w) that the beam meets at theta1 = t1, theta2 in [lo, hi]:
    roots of the signed line-line distance; ``[(target, range)]``."""

    def f(t2):
        P, V = ray(t1, t2)
        return float((P - p) @ np.cross(V, w))

    g = np.linspace(lo, hi, n)
    v = np.array([f(t) for t in g])
    out = []
    if not np.abs(v).max() > 1e-9:  # the beam and the axis are coplanar at every theta2
        return out
    for a, b, fa, fb in zip(g[:-1], g[1:], v[:-1], v[1:], strict=True):
        if fa * fb < 0:
            t2 = brentq(f, a, b, xtol=1e-15)
            P, V = ray(t1, t2)
            A = np.stack([V, -w], axis=1)
            k, h = np.linalg.lstsq(A, p - P, rcond=None)[0]
            out.append((p + h * w, k))
    return out


def brutes(T, t2_range, errs_t2):
    """The brute reference of each target: min pointing error over theta2 (:func:`brute_t2`)."""
    return [brute_t2(lambda t2, i=i: errs_t2(t2, i), *t2_range) for i in range(len(T))]


def check_axis_rows(res, T, ray, hint, bests):
    """The on-axis contract, row by row against the independent references ``bests``."""
    for i in range(len(res)):
        th = res.theta[i]
        P, V = ray(th[0], th[1])
        e = angle(P, V, T[i])
        assert abs(res.pointing_error[i] - e) <= IDENTITY_TOL, (i, res.status[i])
        assert abs(th[0] - hint) <= 1e-12, (i, th, hint)
        best = bests[i]
        if best <= REACH_TOL:
            assert res.status[i] == "ok", (i, res.status[i], best)
            assert bool(res.extra["theta1_free"][i])
            D = T[i] - P
            assert float(np.linalg.norm(np.cross(D, V))) <= MISS_REL * max(float(D @ V), 1.0)
            assert float(D @ V) > 0
        else:
            assert res.status[i] in ("unreachable", "out_of_limits"), (i, res.status[i], best)
            assert not bool(res.extra["theta1_free"][i])
            assert res.pointing_error[i] <= best + BEST_TOL, (i, res.pointing_error[i], best)
            assert res.pointing_error[i] >= best - BEST_TOL


# ----------------------------------------------------------------- instrument form
def skew(rng, dev_deg=10.0, radius=100.0):
    def unit(v):
        return v / np.linalg.norm(v)

    w1 = unit(rng.normal(size=3))
    n = unit(np.cross(w1, rng.normal(size=3)))
    d1, d2 = np.deg2rad(rng.uniform(-dev_deg, dev_deg, 2))
    w2 = np.cos(d1) * n + np.sin(d1) * w1
    m = unit(np.cross(w2, rng.normal(size=3)))
    vl = np.cos(d2) * m + np.sin(d2) * w2

    def pt():
        return unit(rng.normal(size=3)) * radius * rng.uniform() ** (1 / 3)

    return Theodolite.from_axes(w1, pt(), w2, pt(), vl, pt(), unit="mm", name="skew")


def face_interval_ref(theo, face):
    """theta2 half-turn of ``face`` as (lo, lo + pi): where the independent face value turns
    positive (face 1) or negative (face 2), by a sign change and brentq."""
    sign = 1.0 if face == 1 else -1.0

    def f(t):
        return sign * inst_face_value(theo, (0.0, t))

    g = np.linspace(-math.pi, math.pi, 721)
    v = np.array([f(t) for t in g])
    i = np.flatnonzero((v[:-1] <= 0) & (v[1:] > 0))[0]
    lo = brentq(f, g[i], g[i + 1], xtol=1e-15)
    return lo, lo + math.pi


def instrument_axis_targets(theo, rng, hint):
    """Points of the vertical axis: where the beam meets it (both faces), and random heights."""
    w1, p1 = theo.vertical.direction, theo.vertical.point
    T = [p1 + h * w1 for h in rng.choice([-1, 1], 4) * rng.uniform(100, 5000, 4)]
    front = {}
    for face in (1, 2):
        lo, hi = face_interval_ref(theo, face)
        hits = axis_hits(lambda a, b: inst_ray(theo, (a, b)), hint, lo, hi, p1, w1)
        T += [t for t, _ in hits]
        front[face] = sum(k > 1e-6 for _, k in hits)
    return np.array(T), front


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("face", [1, 2])
def test_instrument_axis_targets_hit_with_theta1_hint_or_get_the_best_pointing(seed, face):
    rng = np.random.default_rng(100 + seed)
    theo = skew(rng)
    hint = float(rng.uniform(-3, 3))
    T, front = instrument_axis_targets(theo, rng, hint)
    res = theo.aim(T, face=face, theta1_hint=hint)
    lo, hi = face_interval_ref(theo, face)

    def err(t2, i):
        P, V = inst_ray(theo, (hint, t2))
        return angle(P, V, T[i])

    check_axis_rows(res, T, lambda a, b: inst_ray(theo, (a, b)), hint, brutes(T, (lo, hi), err))
    assert np.all(res.face[res.ok] == face)
    assert np.count_nonzero(res.ok) >= front[face]  # the constructed hits in front are reached


def test_paper_instrument_vertical_axis_target_is_unreachable_with_its_best_pointing(paper):
    T = np.array([[0.0, 2000.0, 0.0], [0.0, -2000.0, 0.0], [0.0, 20000.0, 0.0]])
    for hint in (0.0, 1.1):
        res = paper.aim(T, theta1_hint=hint)
        lo, hi = face_interval_ref(paper, 1)

        def err(t2, i, hint=hint):
            P, V = inst_ray(paper, (hint, t2))
            return angle(P, V, T[i])

        check_axis_rows(res, T, lambda a, b: inst_ray(paper, (a, b)), hint, brutes(T, (lo, hi), err))
        assert res.status.tolist() == ["unreachable"] * 3
        assert np.all(res.pointing_error > 1e-3)
    # where the paper's beam does meet its vertical axis (about 126 mm from the centre)
    hits = axis_hits(
        lambda a, b: inst_ray(paper, (a, b)), 0.0, -math.pi, math.pi, paper.vertical.point, paper.vertical.direction
    )
    assert hits
    for t, k in hits:
        for face in (1, 2):
            r = paper.aim(t, face=face)
            ok = [inst_face(paper, (0.0, x)) for x in r.theta[:, 1]]
            if r.ok[0]:
                assert k > 0
                assert ok[0] == face
                assert r.theta[0, 0] == 0.0


def test_instrument_face_all_linear_numpy_and_dispatch_agree_on_axis_targets():
    rng = np.random.default_rng(7)
    theo = skew(rng)
    hint = 0.4
    T, _ = instrument_axis_targets(theo, rng, hint)
    one = {f: theo.aim(T, face=f, theta1_hint=hint) for f in (1, 2)}
    allr = theo.aim(T, face="all", theta1_hint=hint)
    for i in range(len(T)):
        rows = np.flatnonzero(allr.index == i)
        ok = [r for r in rows if allr.status[r] == "ok"]
        got = sorted(allr.face[ok].tolist())
        want = sorted(f for f in (1, 2) if one[f].ok[i])
        assert set(want) <= set(got)
        for r in rows:
            P, V = inst_ray(theo, allr.theta[r])
            assert abs(allr.pointing_error[r] - angle(P, V, T[i])) <= IDENTITY_TOL
            if allr.status[r] == "ok":
                assert allr.theta[r, 0] == pytest.approx(hint, abs=1e-12)
                assert allr.extra["theta1_free"][r]
        if not ok:
            assert len(rows) == 1
            assert allr.pointing_error[rows[0]] > 0
    for f in (1, 2):
        lin = aim(theo, T, face=f, method="linear", theta1_hint=hint)
        num = aim_exact(theo, T, face=f, theta1_hint=hint, backend="numpy")
        assert lin.status.tolist() == one[f].status.tolist() == num.status.tolist()
        np.testing.assert_allclose(lin.theta[lin.ok], one[f].theta[lin.ok], atol=1e-12)
        np.testing.assert_allclose(num.theta, one[f].theta, atol=1e-9)
        for r in (lin, num):
            for i in range(len(T)):
                P, V = inst_ray(theo, r.theta[i])
                assert abs(r.pointing_error[i] - angle(P, V, T[i])) <= IDENTITY_TOL


def test_theta1_hint_is_checked():
    theo = Theodolite.paper()
    with pytest.raises(Exception, match="theta1_hint"):
        theo.aim([[0.0, 2000.0, 0.0]], theta1_hint=float("nan"))
    with pytest.raises(Exception, match="theta1_hint"):
        theo.aim([[0.0, 2000.0, 0.0]] * 2, theta1_hint=np.zeros(3))
    r = theo.aim([[0.0, 2000.0, 0.0]] * 2, theta1_hint=np.array([0.5, -0.5]))
    assert r.theta[:, 0].tolist() == [0.5, -0.5]


@pytest.mark.parametrize("seed", range(4))
def test_pointing_error_is_the_fk_angle_on_every_status_random_instruments(seed):
    rng = np.random.default_rng(300 + seed)
    theo = skew(rng)
    lim = sorted(rng.uniform(-2.5, 2.5, 2))
    theo = Theodolite.from_axes(
        theo.vertical.direction,
        theo.vertical.point,
        theo.horizontal.direction,
        theo.horizontal.point,
        theo.laser.direction,
        theo.laser.point,
        unit="mm",
        horizontal_limits=lim,
    )
    d = rng.normal(size=(60, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    T = np.concatenate([d * rng.uniform(20, 5e4, (60, 1)), instrument_axis_targets(theo, rng, 0.0)[0]])
    seen = set()
    for kw in (
        {"face": 1},
        {"face": 2},
        {"face": "all"},
        {"face": 1, "method": "linear"},
        {"face": 2, "backend": "numpy"},
    ):
        r = theo.aim(T, **kw)
        seen |= set(r.status.tolist())
        for i in range(len(r)):
            P, V = inst_ray(theo, r.theta[i])
            e = angle(P, V, T[r.index[i]])
            assert abs(r.pointing_error[i] - e) <= IDENTITY_TOL, (kw, i, r.status[i])
            if r.status[i] == "ok":
                assert e <= 1e-9
    assert {"ok", "unreachable", "out_of_limits"} <= seen


# ----------------------------------------------------------------- robots
def chain_of(spec):
    path, joints, frame, axis = spec
    return ChainAimer.from_urdf(path, joints, frame, axis), RobotFK(path, joints, frame, axis)


@pytest.fixture(scope="module")
def kuka():
    return chain_of(KUKA)


@pytest.fixture(scope="module")
def panda():
    return chain_of(PANDA)


@pytest.fixture(scope="module")
def yumi(tmp_path_factory):
    p = tmp_path_factory.mktemp("yumi") / "yumi_like.urdf"
    p.write_text(YUMI_LIKE)
    return chain_of((p, ("joint_4", "joint_5"), "gripper_r_base", "z"))


@pytest.fixture(scope="module")
def fetch():
    """Fetch's head from rtb-data (optional: skipped when rtb-data is not installed)."""
    rtbdata = pytest.importorskip("rtbdata")
    path = Path(rtbdata.__file__).parent / "xacro" / "fetch_description" / "robots" / "fetch_camera.urdf"
    return chain_of((path, ("head_pan_joint", "head_tilt_joint"), "head_camera_link", "x"))


@pytest.fixture(scope="module")
def head():
    return chain_of((PAN_TILT, ("head_pan", "head_tilt"), "camera_link", "x"))


def robot_axis_targets(chain, fk, q, hint):
    p, w = fk.pan_axis(q)
    lo, hi = fk.limits[1]
    T = [p + h * w for h in (-2.0, -0.7, -0.25, 0.3, 1.5, 4.0)]
    T += [t for t, _ in axis_hits(lambda a, b: fk.ray((a, b), q), hint, lo, hi, p, w)][:6]
    return np.array(T)


@pytest.mark.parametrize("name", ["kuka", "panda", "yumi", "head", "fetch"])
def test_robot_axis_targets_hit_with_the_pan_angle_of_q_or_get_the_best_pointing(name, request):
    chain, fk = request.getfixturevalue(name)
    rng = np.random.default_rng(5)
    q = pin.neutral(fk.model)
    q[fk.iq[0]] = hint = float(rng.uniform(*(0.8 * fk.limits[0])))
    q[fk.iq[1]] = 0.3
    T = robot_axis_targets(chain, fk, q, hint)
    lo, hi = fk.limits[1]

    def err(t2, i):
        P, V = fk.ray((hint, t2), q)
        return angle(P, V, T[i])

    bests = brutes(T, (lo, hi), err)
    for kw in ({}, {"verify": "pinocchio"}, {"method": "linear"}, {"face": 2}):
        res = chain.aim(T, q=q, **kw)
        check_axis_rows(res, T, lambda a, b: fk.ray((a, b), q), hint, bests)
        assert np.all((res.theta >= fk.limits[:, 0]) & (res.theta <= fk.limits[:, 1]))
    # one target at a time (the single-call path), and the explicit hint
    for i in range(len(T)):
        one = chain.aim(T[i], q=q)
        assert one.status[0] == res.status[i]
        assert one.theta[0, 0] == hint
        qn, r = chain.look_at(T[i], q)
        assert r.status[0] == res.status[i]
        assert qn[fk.iq[0]] == hint
    h2 = float(0.5 * fk.limits[0, 1])
    r2 = chain.aim(T, q=q, theta1_hint=h2)
    assert np.all(r2.theta[:, 0] == h2)
    assert r2.status.tolist() == res.status.tolist()
    r3 = chain.aim(T, q=q, theta1_hint=100.0)  # projected into the pan limits
    assert np.all((r3.theta[:, 0] >= fk.limits[0, 0]) & (r3.theta[:, 0] <= fk.limits[0, 1]))


def test_kuka_behind_on_the_joint5_axis_is_out_of_limits_with_its_best_pointing(kuka):
    chain, fk = kuka
    q = pin.neutral(fk.model)
    p, w = fk.pan_axis(q)
    P0, V0 = fk.ray((0.0, 0.0), q)
    s = 1.0 if w @ V0 > 0 else -1.0
    T = p - s * 1.5 * w  # behind the tool, on the joint-5 axis
    res = chain.aim(T)
    assert res.status[0] == "out_of_limits"  # a beam through it exists: theta2 = pi, beyond 2.09
    assert abs(res.theta[0, 1]) <= fk.limits[1, 1] + 1e-12
    P, V = fk.ray(res.theta[0], q)
    assert abs(res.pointing_error[0] - angle(P, V, T)) <= IDENTITY_TOL
    assert res.pointing_error[0] == pytest.approx(1.07, abs=0.03)
    best = brute_t2(lambda t2: angle(*fk.ray((0.0, t2), q), T), *fk.limits[1])
    assert res.pointing_error[0] <= best + BEST_TOL
    allr = chain.aim(T, face="all")
    assert allr.status.tolist() == ["out_of_limits"]
    assert allr.pointing_error[0] == pytest.approx(res.pointing_error[0], abs=1e-9)
    front = chain.aim(p + s * 1.5 * w, face="all")
    assert set(front.status.tolist()) == {"ok"}
    assert np.all(front.theta[:, 0] == 0.0)
    for th in front.theta:
        P, V = fk.ray(th, q)
        assert angle(P, V, p + s * 1.5 * w) <= 1e-9


def _random_q(fk, rng):
    q = pin.neutral(fk.model)
    for j in range(1, fk.model.njoints):
        jm = fk.model.joints[j]
        if jm.nq == 1:
            q[jm.idx_q] = rng.uniform(fk.model.lowerPositionLimit[jm.idx_q], fk.model.upperPositionLimit[jm.idx_q])
    return q


@pytest.mark.parametrize("name", ["kuka", "panda"])
def test_robot_random_reachable_targets_are_hit_by_independent_fk(name, request):
    chain, fk = request.getfixturevalue(name)
    rng = np.random.default_rng(11)
    for _ in range(3):
        q = _random_q(fk, rng)
        th = rng.uniform(fk.limits[:, 0], fk.limits[:, 1], (40, 2))
        T = np.array([P + rng.uniform(0.2, 3.0) * V for P, V in (fk.ray(t, q) for t in th)])
        res = chain.aim(T, q=q)
        assert res.ok.all(), res.counts()
        for i in range(len(T)):
            P, V = fk.ray(res.theta[i], q)
            D = T[i] - P
            assert float(np.linalg.norm(np.cross(D, V))) <= MISS_REL * max(float(D @ V), 1.0)
            assert abs(res.pointing_error[i] - angle(P, V, T[i])) <= IDENTITY_TOL
        assert np.all((res.theta >= fk.limits[:, 0]) & (res.theta <= fk.limits[:, 1]))
        for i in range(3):  # the single-call path
            one = chain.aim(T[i], q=q)
            assert one.ok[0]
            assert abs(one.pointing_error[0] - angle(*fk.ray(one.theta[0], q), T[i])) <= 1e-12


def _brute_box(fk, q, T, n=61):
    """min pointing error over the limit box: grid, then scipy's bounded refinement."""
    lo, hi = fk.limits[:, 0], fk.limits[:, 1]

    def e(th):
        P, V = fk.ray(th, q)
        return angle(P, V, T)

    g1, g2 = np.linspace(lo[0], hi[0], n), np.linspace(lo[1], hi[1], n)
    E = np.array([[e((a, b)) for b in g2] for a in g1])
    best = float(E.min())
    for i, j in zip(*np.unravel_index(np.argsort(E, axis=None)[:3], E.shape), strict=True):
        r = minimize(
            e,
            (g1[i], g2[j]),
            method="L-BFGS-B",
            bounds=list(zip(lo, hi, strict=True)),
            options={"ftol": 1e-15, "gtol": 1e-12},
        )
        best = min(best, float(r.fun))
    return best


@pytest.mark.parametrize("name", ["kuka", "panda"])
def test_robot_out_of_limit_targets_get_a_pointing_no_worse_than_a_brute_grid(name, request):
    chain, fk = request.getfixturevalue(name)
    rng = np.random.default_rng(3)
    q = pin.neutral(fk.model)
    T = []
    for _ in range(4):  # beyond the tilt limits
        t2 = fk.limits[1, 1] + rng.uniform(0.3, 0.8) if rng.uniform() < 0.5 else fk.limits[1, 0] - rng.uniform(0.3, 0.8)
        P, V = fk.ray((rng.uniform(*fk.limits[0]), t2), q)
        T.append(P + rng.uniform(0.3, 2.0) * V)
    T = np.array(T)
    res = chain.aim(T, q=q)
    for i in range(len(T)):
        P, V = fk.ray(res.theta[i], q)
        assert abs(res.pointing_error[i] - angle(P, V, T[i])) <= IDENTITY_TOL
        best = _brute_box(fk, q, T[i])
        if best > REACH_TOL:
            assert res.status[i] in ("out_of_limits", "unreachable")
            assert res.pointing_error[i] <= best + 1e-7, (i, res.pointing_error[i], best)
        else:
            assert res.status[i] == "ok"


def test_pointing_error_is_the_fk_angle_on_every_status_robots(kuka, panda, head):
    rng = np.random.default_rng(9)
    seen = set()
    for chain, fk in (kuka, panda, head):
        q = _random_q(fk, rng)
        p, w = fk.pan_axis(q)
        d = rng.normal(size=(40, 3))
        d /= np.linalg.norm(d, axis=1)[:, None]
        T = np.concatenate([p + d * rng.uniform(0.05, 4.0, (40, 1)), [p + h * w for h in (-1.0, 0.5, 2.0)]])
        for kw in ({}, {"face": 2}, {"face": "all"}, {"verify": "pinocchio"}, {"method": "linear"}):
            r = chain.aim(T, q=q, **kw)
            seen |= set(r.status.tolist())
            for i in range(len(r)):
                P, V = fk.ray(r.theta[i], q)
                assert abs(r.pointing_error[i] - angle(P, V, T[r.index[i]])) <= IDENTITY_TOL, (kw, i, r.status[i])
    assert {"ok", "out_of_limits"} <= seen


def test_other_face_path_takes_the_in_limit_line_of_the_requested_face_first(panda, kuka):
    # every line through each target from the all-lines solver (solve_lines on the posture's
    # lines), the limits applied here: the answer is an in-limit front line, on face 1 when one
    # of those is on face 1, and the only one of its face when its face holds one
    from ntheo_pin.solve.exact import solve_lines

    rng = np.random.default_rng(21)
    for chain, fk in (panda, kuka):
        q = _random_q(fk, rng)
        lines = chain.posture(q).instrument()
        th = rng.uniform(fk.limits[:, 0] - 0.5, fk.limits[:, 1] + 0.5, (300, 2))
        P, V = lines.forward(th)
        T = P + rng.uniform(0.1, 3.0, (300, 1)) * V
        res = chain.aim(T, q=q)
        out, _, _ = solve_lines(lines, T)
        lo, hi = fk.limits[:, 0], fk.limits[:, 1]
        for i in range(len(T)):
            cand = []
            for j in np.flatnonzero(out["valid"][i] & (out["k"][i] > 0)):
                t = np.array([out["t1"][i, j], out["t2"][i, j]])
                t = np.array(
                    [
                        min(
                            (x + 2 * np.pi * m for m in (-2, -1, 0, 1, 2) if lo[a] <= x + 2 * np.pi * m <= hi[a]),
                            key=abs,
                            default=np.nan,
                        )
                        for a, x in enumerate(t)
                    ]
                )
                if np.isfinite(t).all():
                    cand.append((t, int(chain.face_of(t[None], q)[0])))
            if not cand:
                assert res.status[i] in ("out_of_limits", "unreachable"), i
                continue
            assert res.status[i] == "ok", (i, res.status[i])
            d = [np.abs(np.angle(np.exp(1j * (res.theta[i] - t)))).max() for t, _ in cand]
            assert min(d) <= 1e-9, i  # one of the in-limit lines
            faces = {f for _, f in cand}
            assert res.face[i] == (1 if 1 in faces else min(faces)), i
            same = [t for t, f in cand if f == res.face[i]]
            if len(same) == 1:
                assert np.abs(np.angle(np.exp(1j * (res.theta[i] - same[0])))).max() <= 1e-9
        assert np.count_nonzero(res.face == 2) > 0
        assert np.count_nonzero(res.face == 1) > 0


def test_targets_just_off_a_reached_axis_point_are_solved_near_the_axis():
    # within singular_tol of the axis but farther than the residual tolerance: not on the free
    # family at the hint, solved by the general solver without the axis cut-off
    rng = np.random.default_rng(33)
    done = general = 0
    for _ in range(40):
        theo = skew(rng)
        w1, p1 = theo.vertical.direction, theo.vertical.point
        lo, hi = face_interval_ref(theo, 1)
        hits = [
            (t, k)
            for t, k in axis_hits(lambda a, b, theo=theo: inst_ray(theo, (a, b)), 0.0, lo, hi, p1, w1)
            if k > 50.0
        ]
        if not hits:
            continue
        t, k = hits[0]
        perp = np.cross(w1, rng.normal(size=3))
        perp /= np.linalg.norm(perp)
        sweep = np.cross(theo.horizontal.direction, t - theo.horizontal.point)  # what theta2 moves
        perp = np.cross(w1, sweep) if rng.uniform() < 0.7 else perp  # mostly beyond theta2's reach
        perp /= np.linalg.norm(perp)
        T = t + 9e-10 * np.linalg.norm(t - p1) * perp
        r = theo.aim(T, face=1)
        P, V = inst_ray(theo, r.theta[0])
        D = T - P
        assert r.status[0] == "ok", r.status
        assert float(np.linalg.norm(np.cross(D, V))) <= MISS_REL * float(D @ V)
        assert float(D @ V) > 0
        assert abs(r.pointing_error[0] - angle(P, V, T)) <= IDENTITY_TOL
        general += not r.extra["theta1_free"][0]  # the general solver's line, theta1 moved
        done += 1
        if done == 5:
            break
    assert done == 5
    assert general >= 1
