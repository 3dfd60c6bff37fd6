"""LookAtTask: its error against an independent pointing angle, its Jacobian against central
finite differences (stepping with pin.integrate), the pink Task contract, and targets behind.

Models are built here with ``pin.buildModelFromUrdf`` (free-flyer: ``pin.JointModelFreeFlyer()``);
rays from ``framesForwardKinematics``.
"""

from __future__ import annotations

import math
import os

import numpy as np
import pinocchio as pin
import pytest

pink = pytest.importorskip("pink")

from pink import solve_ik  # noqa: E402
from pink.configuration import Configuration  # noqa: E402
from pink.exceptions import TargetNotSet  # noqa: E402
from pink.limits import ConfigurationLimit  # noqa: E402
from pink.tasks import FrameTask, Task  # noqa: E402

from ntheo_pin.errors import SolverError  # noqa: E402
from ntheo_pin.pink import LookAtTask  # noqa: E402
from ntheo_pin.pink.look_at import BACK_TOL, SERIES_TOL, across_basis  # noqa: E402
from ntheo_pin.viz.robot import example_robot_data_share  # noqa: E402

SHARE = example_robot_data_share()
ROBOTS = os.path.join(SHARE or "", "example-robot-data", "robots")
#: Central differences with this step [rad or m along each tangent direction]: truncation
#: ~ EPS^2 * third derivative ~ 1e-12, rounding ~ 1e-16 / EPS ~ 1e-10: well under 1e-6.
EPS = 1e-6
FD_REL_TOL = 1e-6


def angle_between(u, v):
    """Angle [rad] between two vectors (atan2: accurate near 0, unlike acos)."""
    return math.atan2(float(np.linalg.norm(np.cross(u, v))), float(np.dot(u, v)))


def _valkyrie_path():
    try:
        import rtbdata
    except ImportError:
        return None
    p = os.path.join(
        os.path.dirname(rtbdata.__file__), "xacro", "val_description", "model", "robots", "valkyrie_sim.urdf"
    )
    return p if os.path.isfile(p) else None


VALKYRIE = _valkyrie_path()
#: (name, URDF, free-flyer, camera frame, axis)
ROBOT_CASES = [
    ("tiago", os.path.join(ROBOTS, "tiago_description/robots/tiago.urdf"), False, "xtion_rgb_optical_frame", "z"),
    ("talos", os.path.join(ROBOTS, "talos_data/robots/talos_reduced.urdf"), True, "rgbd_rgb_optical_frame", "z"),
    ("valkyrie-3-joint-neck", VALKYRIE or "", True, "left_camera_optical_frame", "z"),
]
_MODELS: dict = {}


def model_of(path: str, free: bool):
    if not os.path.isfile(path):
        pytest.skip(f"{path or 'rtb-data'} is not installed")
    key = (path, free)
    if key not in _MODELS:
        _MODELS[key] = pin.buildModelFromUrdf(path, pin.JointModelFreeFlyer()) if free else pin.buildModelFromUrdf(path)
    return _MODELS[key]


def random_q(model, rng):
    """A random configuration (every joint moved; free-flyer and continuous joints by integrate)."""
    q = pin.integrate(model, pin.neutral(model), rng.uniform(-1.0, 1.0, model.nv))
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    bounded = (hi < 1e20) & (lo > -1e20)
    return np.where(bounded, np.clip(q, lo, hi), q)


def ray(model, q, frame, axis):
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    M = data.oMf[model.getFrameId(frame)]
    return M.translation.copy(), M.rotation @ np.array({"x": [1.0, 0, 0], "y": [0, 1.0, 0], "z": [0, 0, 1.0]}[axis])


def target_at(P, V, angle, rng, dist=None):
    """A point at ``angle`` [rad] from the ray (P, V), at a random distance, random side."""
    a = rng.normal(size=3)
    a -= V * (a @ V)
    a /= np.linalg.norm(a)
    d = V * math.cos(angle) + a * math.sin(angle)
    return P + d * (rng.uniform(0.3, 3.0) if dist is None else dist)


def fd_jacobian(task, model, q):
    data = model.createData()
    J = np.empty((2, model.nv))
    for k in range(model.nv):
        dv = np.zeros(model.nv)
        dv[k] = EPS
        ep = task.compute_error(Configuration(model, data, pin.integrate(model, q, dv), copy_data=False))
        em = task.compute_error(Configuration(model, data, pin.integrate(model, q, -dv), copy_data=False))
        J[:, k] = (ep - em) / (2 * EPS)
    return J


@pytest.mark.parametrize("case", ROBOT_CASES, ids=[c[0] for c in ROBOT_CASES])
def test_jacobian_matches_central_differences_on_random_configurations(case):
    _, path, free, frame, axis = case
    model = model_of(path, free)
    rng = np.random.default_rng(21)
    task = LookAtTask(frame, axis)
    worst = 0.0
    # angles from the axis: near it (the series), in front, across, behind (up to 170 deg)
    for angle in (1e-5, 0.3, 1.2, 2.0, 2.9):
        q = random_q(model, rng)
        P, V = ray(model, q, frame, axis)
        task.set_target(target_at(P, V, angle, rng))
        J = task.compute_jacobian(Configuration(model, model.createData(), q))
        Jfd = fd_jacobian(task, model, q)
        assert J.shape == (2, model.nv)
        rel = np.abs(J - Jfd).max() / np.abs(Jfd).max()
        worst = max(worst, rel)
        assert rel <= FD_REL_TOL, (angle, rel)
    assert worst > 0.0  # the comparison compared something


@pytest.mark.parametrize("case", ROBOT_CASES[:2], ids=[c[0] for c in ROBOT_CASES[:2]])
def test_error_is_the_pointing_angle_across_the_axis(case):
    _, path, free, frame, axis = case
    model = model_of(path, free)
    rng = np.random.default_rng(5)
    task = LookAtTask(frame, axis)
    for angle in (0.0, 1e-7, 0.4, 1.5, 2.5, 3.1):
        q = random_q(model, rng)
        P, V = ray(model, q, frame, axis)
        p = target_at(P, V, angle, rng)
        task.set_target(p)
        conf = Configuration(model, model.createData(), q)
        e = task.compute_error(conf)
        u = (p - P) / np.linalg.norm(p - P)
        phi = angle_between(u, V)  # independent: from the ray
        assert abs(np.linalg.norm(e) - phi) <= 1e-7 * max(1.0, phi) + 1e-15
        assert abs(task.pointing_error(conf) - phi) <= 1e-7 * max(1.0, phi) + 1e-15
        if phi > 1e-6:  # direction: the target's components across the axis, in the frame
            M = conf.get_transform_frame_to_world(frame)
            s = task.basis @ (M.rotation.T @ u)
            assert np.allclose(e / np.linalg.norm(e), s / np.linalg.norm(s), atol=1e-9)


def test_series_and_closed_form_agree_at_the_switch():
    model = model_of(*ROBOT_CASES[0][1:3])
    frame, axis = ROBOT_CASES[0][3:]
    q = pin.neutral(model)
    P, V = ray(model, q, frame, axis)
    task = LookAtTask(frame, axis)
    rng = np.random.default_rng(1)
    side = target_at(np.zeros(3), V, math.pi / 2, rng, 1.0)
    J = []
    for t in (SERIES_TOL * (1 - 1e-9), SERIES_TOL * (1 + 1e-9)):
        task.set_target(P + V + t * side)
        J.append(task.compute_jacobian(Configuration(model, model.createData(), q)))
    assert np.abs(J[0] - J[1]).max() <= 1e-8 * np.abs(J[0]).max()


def test_pink_task_contract_and_errors():
    task = LookAtTask("camera", "-x", [1, 2, 3], cost=[1.0, 2.0], gain=0.5, lm_damping=1e-3)
    assert isinstance(task, Task)
    assert np.allclose(task.axis, [-1, 0, 0])
    assert np.allclose(np.cross(*task.basis), task.axis)
    assert "LookAtTask(frame=camera" in repr(task)
    assert "[1.0, 2.0, 3.0]" in repr(task)
    for a in ("x", "y", "z", "-x", "-y", "-z", [0.3, -0.2, 0.9]):
        B = across_basis(LookAtTask("f", a).axis)
        assert np.allclose(B @ B.T, np.eye(2))
        assert np.allclose(B @ LookAtTask("f", a).axis, 0)
    with pytest.raises(SolverError, match="axis"):
        LookAtTask("f", "w")
    with pytest.raises(SolverError, match="axis"):
        LookAtTask("f", [0, 0, 0])
    with pytest.raises(SolverError, match="target"):
        LookAtTask("f", "x", [1, 2])
    with pytest.raises(SolverError, match="target"):
        LookAtTask("f", "x").set_target([np.nan, 0, 0])
    with pytest.raises(SolverError, match="cost"):
        LookAtTask("f", cost=-1.0)
    with pytest.raises(SolverError, match="gain"):
        LookAtTask("f", gain=2.0)
    model = model_of(*ROBOT_CASES[0][1:3])
    frame = ROBOT_CASES[0][3]
    conf = Configuration(model, model.createData(), pin.neutral(model))
    with pytest.raises(TargetNotSet):
        LookAtTask(frame).compute_error(conf)
    P, _ = ray(model, pin.neutral(model), frame, "z")
    with pytest.raises(SolverError, match="origin"):
        LookAtTask(frame, "z", P).compute_error(conf)
    t = LookAtTask(frame, "z")
    t.set_target_from_configuration(conf, distance=2.0)
    assert np.abs(t.compute_error(conf)).max() <= 1e-15


class CrossOnlyTask(LookAtTask):
    """The bare cross components s = B d as the error (zero in front AND behind), for contrast."""

    def compute_error(self, configuration):
        M = configuration.get_transform_frame_to_world(self.frame)
        x = M.rotation.T @ (self.target - M.translation)
        return self.basis @ (x / np.linalg.norm(x))

    def compute_jacobian(self, configuration):
        M = configuration.get_transform_frame_to_world(self.frame)
        x = M.rotation.T @ (self.target - M.translation)
        r = np.linalg.norm(x)
        d = x / r
        J6 = configuration.get_frame_jacobian(self.frame)
        X = np.cross(x, J6[3:].T).T - J6[:3]
        return self.basis @ ((X - np.outer(d, d @ X)) / r)


def talos_whole_body():
    path = os.path.join(ROBOTS, "talos_data/robots/talos_reduced.urdf")
    full = model_of(path, True)
    pin.loadReferenceConfigurations(full, os.path.join(ROBOTS, "talos_data/srdf/talos.srdf"))
    q0 = full.referenceConfigurations["half_sitting"].copy()
    lock = [j for j in range(1, full.njoints) if full.names[j].startswith(("arm", "gripper"))]
    model = pin.buildReducedModel(full, lock, q0)
    keep = [j for j in range(1, full.njoints) if j not in lock]
    qr = np.concatenate([q0[full.joints[j].idx_q : full.joints[j].idx_q + full.joints[j].nq] for j in keep])
    return model, qr


def iterate(model, q, tasks, n):
    conf = Configuration(model, model.createData(), q)
    limit = ConfigurationLimit(model)
    for _ in range(n):
        v = solve_ik(conf, tasks, 1.0, "daqp", damping=1e-8, limits=[limit])
        conf.update(pin.integrate(model, conf.q, v))
    return conf


@pytest.mark.parametrize("behind_deg", [150.0, 175.0, 180.0])
def test_targets_behind_turn_forward_never_to_the_back_line(behind_deg):
    # Talos, feet held, legs + torso + head + free-flyer free; target behind the camera (the
    # exact back line at 180 deg: the error's fallback direction)
    model, q0 = talos_whole_body()
    frame = "rgbd_rgb_optical_frame"
    P, V = ray(model, q0, frame, "z")
    a = np.cross(V, [0.0, 0.0, 1.0])
    a /= np.linalg.norm(a)
    ang = math.radians(behind_deg)
    p = P + 2.0 * (V * math.cos(ang) + a * math.sin(ang))
    conf0 = Configuration(model, model.createData(), q0)
    feet = []
    for f in ("left_sole_link", "right_sole_link"):
        ft = FrameTask(f, position_cost=1.0, orientation_cost=1.0)
        ft.set_target_from_configuration(conf0)
        feet.append(ft)
    look = LookAtTask(frame, "z", p)
    phi0 = look.pointing_error(conf0)
    assert phi0 > math.pi / 2  # behind the camera
    conf = iterate(model, q0, [look, *feet], 60)
    phi = look.pointing_error(conf)
    # turned toward the target: far from the back line, and in front wherever reachable
    assert phi < phi0 - 1.0, (phi0, phi)
    if behind_deg <= 150.0:
        assert phi <= 1e-9
    naive = CrossOnlyTask(frame, "z", p)
    if behind_deg < 180.0:  # the bare cross components settle on the back-facing line
        conf_n = iterate(model, q0, [naive, *feet], 60)
        assert look.pointing_error(conf_n) >= math.pi - 1e-6


def test_exact_back_line_error_is_nonzero_with_a_usable_jacobian():
    model = model_of(*ROBOT_CASES[0][1:3])
    frame = ROBOT_CASES[0][3]
    q = pin.neutral(model)
    P, V = ray(model, q, frame, "z")
    task = LookAtTask(frame, "z", P - 2.0 * V)
    conf = Configuration(model, model.createData(), q)
    e, J = task.compute_error(conf), task.compute_jacobian(conf)
    assert abs(np.linalg.norm(e) - math.pi) <= 1e-12
    assert np.isfinite(J).all()
    assert np.abs(J).max() > 0.1
    assert BACK_TOL < 1e-6
