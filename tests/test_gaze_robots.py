"""Whole-body gaze on real robots, each claim against an independent reference:

- head only (two joints free): pink with LookAtTask lands on one of ChainAimer's exact in-limit
  solutions (all of them listed by face="all") within 1e-8 rad, on every example-robot-data
  pan-tilt head;
- Talos, feet held, free-flyer + legs + torso + head free, targets up to 120 deg to the side:
  pointing error, feet displacement and joint limits checked by Pinocchio's forward kinematics
  of the full model, built here;
- Valkyrie's 3-joint neck: two targets that no fixed value of the third joint lets the other two
  reach together (a grid over its range and bisection of the ends, with ChainAimer), reached by
  the three joints.
"""

from __future__ import annotations

import math
import os

import numpy as np
import pinocchio as pin
import pytest

pytest.importorskip("pink")

from test_robots import HEADS, ROBOTS, SHARE, IndependentFK, chain_of, targets_along_ray  # noqa: E402

from ntheo_pin import ChainAimer  # noqa: E402
from ntheo_pin.errors import SolverError  # noqa: E402
from ntheo_pin.pink import GazeSolver  # noqa: E402

pytestmark = pytest.mark.skipif(SHARE is None, reason="example-robot-data is not installed")
#: Pink's solve is iterated to this pointing angle [rad] for the head-only cross-check, so that
#: the angles are within ~1e-12 rad of the exact ones; they must agree within HEAD_TOL.
TIGHT = 1e-12
HEAD_TOL = 1e-8
TALOS_URDF = os.path.join(ROBOTS, "talos_data/robots/talos_reduced.urdf")
TALOS_FRAME = "rgbd_rgb_optical_frame"
LEGS = [f"leg_{s}_{i}_joint" for s in ("left", "right") for i in range(1, 7)]
TALOS_FREE = ["root_joint", *LEGS, "torso_1_joint", "torso_2_joint", "head_1_joint", "head_2_joint"]
FEET = ("left_sole_link", "right_sole_link")


def angle_between(u, v):
    """Angle [rad] between two vectors (atan2: accurate near 0, unlike acos)."""
    return math.atan2(float(np.linalg.norm(np.cross(u, v))), float(np.dot(u, v)))


def head_angles(fk, q):
    return np.array([math.atan2(q[j.idx_q + 1], q[j.idx_q]) if j.nq == 2 else q[j.idx_q] for j in fk.jq])


@pytest.mark.parametrize("head", HEADS, ids=[os.path.basename(h[0])[:-5] for h in HEADS])
def test_head_only_pink_converges_to_an_exact_chainaimer_answer(head):
    fk = IndependentFK(head)
    chain = chain_of(head)
    gaze = GazeSolver(fk.model, head[3], head[4], list(head[1:3]), tol=TIGHT)
    assert gaze.model.nv == 2
    rng = np.random.default_rng(abs(hash(head[0])) % 2**32)
    q0 = pin.neutral(fk.model)
    lim = fk.head_limits()
    # targets on rays of random in-limit head angles (in reach), away from the limits
    T = targets_along_ray(fk, q0, rng, 3, margin=0.1 * float(np.min(lim[:, 1] - lim[:, 0])))
    exact = chain.aim(T, face="all")
    for i, p in enumerate(T):
        q, err, _, its, status = gaze.solve(p)
        assert status == "ok", (i, status, err, its)
        assert err <= TIGHT, (i, status, err, its)
        P, V = fk.ray(q)  # independent check of the pointing
        assert np.linalg.norm(np.cross(p - P, V)) <= 1e-9
        assert (p - P) @ V > 0
        th = head_angles(fk, q)
        sols = exact.theta[(exact.index == i) & (exact.status == "ok")]
        assert len(sols), i
        gap = np.abs((sols - th + np.pi) % (2 * np.pi) - np.pi).max(axis=1)
        assert gap.min() <= HEAD_TOL, (i, th, sols, gap)
        mask = np.ones(fk.model.nq, bool)  # nothing else moved
        for j in fk.jq:
            mask[j.idx_q : j.idx_q + j.nq] = False
        np.testing.assert_array_equal(q[mask], q0[mask])


def talos():
    model = pin.buildModelFromUrdf(TALOS_URDF, pin.JointModelFreeFlyer())
    pin.loadReferenceConfigurations(model, os.path.join(ROBOTS, "talos_data/srdf/talos.srdf"))
    return model, model.referenceConfigurations["half_sitting"].copy()


def placements(model, q, names):
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    return [data.oMf[model.getFrameId(n)].copy() for n in names]


def side_targets(P, degrees, dist=2.0):
    out = []
    for k, a in enumerate(np.radians(degrees)):
        out.append([P[0] + dist * math.cos(a), P[1] + dist * math.sin(a), P[2] + 0.4 * (k % 3 - 1)])
    return np.array(out)


@pytest.mark.parametrize("seeded", [False, True], ids=["unseeded", "seeded"])
def test_talos_whole_body_feet_held_targets_up_to_120_deg_to_the_side(seeded):
    model, q0 = talos()
    gaze = GazeSolver(
        model,
        TALOS_FRAME,
        "z",
        TALOS_FREE,
        q0,
        hold=FEET,
        seed_joints=("head_1_joint", "head_2_joint") if seeded else None,
    )
    cam = placements(model, q0, [TALOS_FRAME])[0]
    T = side_targets(cam.translation, [-120, -90, -45, 20, 60, 100, 120])
    res = gaze.solve_targets(T)
    feet0 = placements(model, q0, FEET)
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    bounded = (hi < 1e20) & (lo > -1e20)
    arms = np.zeros(model.nq, bool)
    for j in range(1, model.njoints):
        if model.names[j].startswith(("arm", "gripper")):
            arms[model.joints[j].idx_q] = True
    for i, q in enumerate(res.q):
        assert res.status[i] == "ok", (i, res.status[i], res.pointing_error[i])
        M = placements(model, q, [TALOS_FRAME])[0]
        u = (T[i] - M.translation) / np.linalg.norm(T[i] - M.translation)
        phi = angle_between(u, M.rotation[:, 2])
        assert phi <= 1e-6, (i, phi)
        for F0, F in zip(feet0, placements(model, q, FEET), strict=True):
            assert np.linalg.norm(F.translation - F0.translation) <= 1e-6
            assert np.linalg.norm(pin.log3(F0.rotation.T @ F.rotation)) <= 1e-6
        assert np.all((q[bounded] >= lo[bounded]) & (q[bounded] <= hi[bounded])), i
        np.testing.assert_array_equal(q[arms], q0[arms])
    # the far targets need the torso (and legs): the head alone turns at most 75 deg
    yaw = res.q[:, model.joints[model.getJointId("torso_1_joint")].idx_q]
    assert abs(yaw[0]) > 0.5
    assert abs(yaw[-1]) > 0.5
    if seeded:  # within the head's own reach the exact seed is the answer: no pink step
        assert res.iterations[3] == 0
        assert res.seeded


def valkyrie_path():
    rtbdata = pytest.importorskip("rtbdata")
    p = os.path.join(
        os.path.dirname(rtbdata.__file__), "xacro", "val_description", "model", "robots", "valkyrie_sim.urdf"
    )
    if not os.path.isfile(p):
        pytest.skip("rtb-data has no valkyrie_sim.urdf")
    return p


NECK = ("lowerNeckPitch", "neckYaw", "upperNeckPitch")
VAL_FRAME = "left_camera_optical_frame"


def valkyrie_targets(model):
    """Looking up 30 deg and down 55 deg (2 m from the camera), and one to the side."""
    P = placements(model, pin.neutral(model), [VAL_FRAME])[0].translation

    def at(el, az):
        el, az = math.radians(el), math.radians(az)
        return P + 2.0 * np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])

    return np.array([at(30, 10), at(-55, -20), at(-10, 40)])


def reached(aimer, model, T, idx_fixed, value):
    """Targets that the two joints of ``aimer`` reach with the third at ``value`` (exact)."""
    q = pin.neutral(model)
    q[idx_fixed] = value
    r = aimer.aim(T, face="all", q=q)
    return set(r.index[r.status == "ok"].tolist())


def edge(aimer, model, T, idx, target, inside, outside):
    """Bisection of the end of the range of the fixed joint over which ``target`` is reached."""
    for _ in range(40):
        mid = 0.5 * (inside + outside)
        if target in reached(aimer, model, T, idx, mid):
            inside = mid
        else:
            outside = mid
    return inside, outside


def test_valkyrie_three_joint_neck_reaches_what_no_fixed_third_joint_does():
    model = pin.buildModelFromUrdf(valkyrie_path(), pin.JointModelFreeFlyer())
    T = valkyrie_targets(model)
    with pytest.raises(SolverError, match="two joints"):
        ChainAimer(model, NECK, VAL_FRAME, "z")
    gaze = GazeSolver(model, VAL_FRAME, "z", list(NECK), tol=1e-10)
    res = gaze.solve_targets(T)
    assert list(res.status) == ["ok"] * 3, res.pointing_error
    for i, q in enumerate(res.q):  # independent check by the full model's kinematics
        M = placements(model, q, [VAL_FRAME])[0]
        u = (T[i] - M.translation) / np.linalg.norm(T[i] - M.translation)
        assert angle_between(u, M.rotation[:, 2]) <= 1e-9
    jq = {n: model.joints[model.getJointId(n)].idx_q for n in NECK}
    # the third joint fixed (each possible choice), the other two aimed exactly:
    for pair, fixed in (((NECK[1], NECK[2]), NECK[0]), ((NECK[0], NECK[1]), NECK[2])):
        aimer = ChainAimer(model, pair, VAL_FRAME, "z")
        idx = jq[fixed]
        lo, hi = float(model.lowerPositionLimit[idx]), float(model.upperPositionLimit[idx])
        grid = np.linspace(lo, hi, 60)
        sets = [reached(aimer, model, T, idx, v) for v in grid]
        assert not any({0, 1} <= s for s in sets), fixed  # never both on the grid
        assert max(len(s) for s in sets) <= 2
        # between grid points too: target 0's range of the fixed joint ends before target 1's starts
        up = [v for v, s in zip(grid, sets, strict=True) if 0 in s]
        down = [v for v, s in zip(grid, sets, strict=True) if 1 in s]
        assert up
        assert down
        end0 = edge(aimer, model, T, idx, 0, max(up), min(v for v in grid if v > max(up)))
        end1 = edge(aimer, model, T, idx, 1, min(down), max(v for v in grid if v < min(down)))
        assert end0[1] < end1[1], (fixed, end0, end1)
        # and the three-joint answers use the fixed joint inside each target's own range
        assert res.q[0][idx] <= end0[1] + 1e-6
        assert res.q[1][idx] >= end1[1] - 1e-6


def test_gaze_solver_input_errors():
    model, q0 = talos()
    with pytest.raises(SolverError, match="joints"):
        GazeSolver(model, TALOS_FRAME, "z", "head_1_joint")
    with pytest.raises(SolverError, match="twice"):
        GazeSolver(model, TALOS_FRAME, "z", ["head_1_joint", "head_1_joint"])
    with pytest.raises(Exception, match="nope"):
        GazeSolver(model, TALOS_FRAME, "z", ["nope"])
    with pytest.raises(Exception, match="no_frame"):
        GazeSolver(model, "no_frame", "z", ["head_1_joint"])
    bad = q0.copy()
    bad[model.joints[model.getJointId("head_1_joint")].idx_q] = 3.0
    with pytest.raises(SolverError, match="outside its limits"):
        GazeSolver(model, TALOS_FRAME, "z", ["head_1_joint", "head_2_joint"], bad)
    g = GazeSolver(model, TALOS_FRAME, "z", ["head_1_joint", "head_2_joint"], q0)
    with pytest.raises(SolverError, match="target"):
        g.solve([1.0, np.nan, 0.0])
    with pytest.raises(SolverError, match="seed_joints"):
        g.solve([1.0, 0.0, 1.0], seed=True)
    # out of reach of the head alone: stopped at a limit, not "ok"
    q, err, _, its, status = g.solve([-2.0, 0.1, 1.0])
    assert status == "out_of_limits"
    assert err > 0.5


def test_chainaimer_seed_is_its_exact_answer_at_the_current_posture():
    head = HEADS[4]  # Talos, free-flyer
    fk = IndependentFK(head, floating_base=True)
    chain = chain_of(head, floating_base=True)
    rng = np.random.default_rng(8)
    q = fk.random_posture(rng, base=True)
    T = targets_along_ray(fk, q, rng, 2)
    from pink.configuration import Configuration

    for p in T:
        for given in (q, Configuration(chain.model, chain.model.createData(), q)):
            s = chain.seed(given, p)
            P, V = fk.ray(s)
            assert np.linalg.norm(np.cross(p - P, V)) <= 1e-9
            assert (p - P) @ V > 0
            np.testing.assert_array_equal(s, chain.aim(p.reshape(1, 3), q=q).q[0])
    far = fk.ray(q)[0] - 3.0 * fk.ray(q)[1]  # behind: best in-limit pointing
    s = chain.seed(q, far)
    res = chain.aim(far.reshape(1, 3), q=q)
    assert res.status[0] == "out_of_limits"
    np.testing.assert_array_equal(s, res.q[0])
    with pytest.raises(SolverError):
        chain.seed(q[:-1], T[0])


PR2_URDF = os.path.join(ROBOTS, "pr2_description/urdf/pr2.urdf")
PR2_FRAME = "wide_stereo_optical_frame"
PR2_UP = np.array([0.5, 0.0, 4.0])  # above the head: out of the head's tilt range


def grid_minimum(model, names, target, frame, n=(41, 41, 41), rounds=4):
    """Brute force, independent of the solver: the smallest angle [rad] between the frame's z
    axis and the direction to ``target`` over a grid of the named joints' limits (the others
    neutral), refined ``rounds`` times around the best point (the grid's span shrunk 8x)."""
    fid = model.getFrameId(frame)
    data = model.createData()
    idx = [model.joints[model.getJointId(j)].idx_q for j in names]
    lo, hi = model.lowerPositionLimit[idx].copy(), model.upperPositionLimit[idx].copy()
    a, b = lo.copy(), hi.copy()
    best, best_v = math.inf, None
    for _ in range(rounds):
        axes = [np.linspace(a[k], b[k], n[k]) for k in range(len(idx))]
        for v in np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, len(idx)):
            q = pin.neutral(model)
            q[idx] = v
            pin.forwardKinematics(model, data, q)
            M = pin.updateFramePlacement(model, data, fid)
            phi = angle_between(M.rotation[:, 2], target - M.translation)
            if phi < best:
                best, best_v = phi, v
        span = (b - a) / 8.0
        a, b = np.maximum(lo, best_v - span), np.minimum(hi, best_v + span)
    return best


@pytest.mark.parametrize(
    ("joints", "seed"),
    [
        (("head_pan_joint", "head_tilt_joint"), None),
        (("torso_lift_joint", "head_pan_joint", "head_tilt_joint"), ("head_pan_joint", "head_tilt_joint")),
    ],
)
def test_out_of_reach_target_ends_at_the_in_limit_minimum(joints, seed):
    """PR2 looking straight up: beyond the tilt limit.  The answer is the grid minimum (or
    better), never worse than the seed, within the limits, and out_of_limits as converged."""
    model = pin.buildModelFromUrdf(PR2_URDF)
    g = GazeSolver(model, PR2_FRAME, "z", list(joints), seed_joints=seed)
    q, err, _, its, status = g.solve(PR2_UP)
    ref = grid_minimum(model, joints, PR2_UP, PR2_FRAME, n=(21,) * len(joints))
    assert ref > 0.8  # truly out of reach
    assert err <= ref + 1e-3, (err, ref)
    assert status == "out_of_limits"
    assert its < g.max_iterations
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    M = data.oMf[model.getFrameId(PR2_FRAME)]
    assert abs(angle_between(M.rotation[:, 2], PR2_UP - M.translation) - err) <= 1e-12
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    assert np.all((q >= lo) & (q <= hi))
    if seed is not None:  # never worse than the exact seed
        s = g.aimer.seed(g.q0_reduced, PR2_UP)
        from pink.configuration import Configuration

        assert err <= g.task.pointing_error(Configuration(g.model, g.model.createData(), s))


def test_iteration_limit_is_not_converged_and_never_worse_than_the_start():
    """Stopped by max_iterations away from the minimum: not_converged, not out_of_limits."""
    model = pin.buildModelFromUrdf(PR2_URDF)
    joints = ["head_pan_joint", "head_tilt_joint"]
    g = GazeSolver(model, PR2_FRAME, "z", joints, max_iterations=3)
    q, err, _, its, status = g.solve(PR2_UP)
    assert its == 3
    assert status == "not_converged"
    data = model.createData()
    pin.framesForwardKinematics(model, data, g.q0)
    M = data.oMf[model.getFrameId(PR2_FRAME)]
    start = angle_between(M.rotation[:, 2], PR2_UP - M.translation)
    assert err < start


def test_valkyrie_neck_out_of_reach_ends_at_the_in_limit_minimum():
    """Valkyrie's three neck joints, a target above: the grid minimum or better, converged."""
    model = pin.buildModelFromUrdf(valkyrie_path())
    T = np.array([0.5, 0.0, 3.0])
    g = GazeSolver(model, VAL_FRAME, "z", list(NECK))
    q, err, _, its, status = g.solve(T)
    ref = grid_minimum(model, NECK, T, VAL_FRAME, n=(15, 15, 15))
    assert ref > 0.5, (err, ref)
    assert err <= ref + 1e-3, (err, ref)
    assert status == "out_of_limits"
    assert its < g.max_iterations
