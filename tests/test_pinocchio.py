"""Pinocchio backend vs our POE vs yourdfpy: frame placements, Jacobians, theta <-> q."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy
from helpers import random_instrument

from ntheo_pin import InputFileError, Theodolite
from ntheo_pin.core.lie import swap_twist_order
from ntheo_pin.robot.model import (
    InstrumentModel,
    frame_jacobian,
    frame_placement,
    joint_angle,
    model_from_urdf_file,
    model_from_urdf_text,
    set_joint_angle,
)
from ntheo_pin.robot.urdf import instrument_to_urdf, parse_urdf_text

#: Three implementations of the same rigid motions in double precision (exact algebra,
#: rounding ~1e-16 per operation): points compared relative to the instrument size, 1e-12.
FK_TOL = 1e-12
#: Central finite differences with h = 1e-6 rad: truncation ~h^2, rounding ~1e-16/h.
FD_TOL = 1e-6


def _cases(n_instruments=6, n_angles=25, seed=11):
    rng = np.random.default_rng(seed)
    out = [(Theodolite.paper(), rng.uniform(-np.pi, np.pi, (n_angles, 2)))]
    for _ in range(n_instruments):
        out.append((random_instrument(rng), rng.uniform(-np.pi, np.pi, (n_angles, 2))))
    return out


CASES = _cases()


def test_skewed_axes_become_unaligned_joints_and_continuous_has_nq_2(paper):
    m = InstrumentModel.from_theodolite(paper)
    jv, jh = m.model.joints[m.vertical], m.model.joints[m.horizontal]
    assert jv.shortname() == "JointModelRUBY"  # (0, 1, 0) exactly: aligned, unbounded
    assert jh.shortname() == "JointModelRevoluteUnaligned"
    assert (jv.nq, jv.nv, jh.nq, jh.nv) == (2, 1, 1, 1)
    assert (m.model.nq, m.model.nv) == (3, 2)
    rnd = InstrumentModel.from_theodolite(random_instrument(np.random.default_rng(0)))
    assert rnd.model.joints[rnd.vertical].shortname() == "JointModelRevoluteUnboundedUnaligned"
    # limits of the revolute joint from the instrument
    iq = jh.idx_q
    assert (m.model.lowerPositionLimit[iq], m.model.upperPositionLimit[iq]) == (-np.pi, np.pi)


def test_theta_to_q_matches_pin_integrate_and_inverts(paper):
    """Our (cos, sin) filling equals Pinocchio's own integrate from neutral by v = theta."""
    m = InstrumentModel.from_theodolite(paper)
    rng = np.random.default_rng(2)
    for th in rng.uniform(-np.pi, np.pi, (20, 2)):
        v = np.zeros(m.model.nv)
        v[m.model.joints[m.vertical].idx_v] = th[0]
        v[m.model.joints[m.horizontal].idx_v] = th[1]
        q_pin = pin.integrate(m.model, pin.neutral(m.model), v)
        np.testing.assert_allclose(m.q(th), q_pin, atol=1e-15)
        np.testing.assert_allclose(m.theta(m.q(th)), th, atol=1e-15)


@pytest.mark.parametrize(("theo", "theta"), CASES)
def test_laser_frame_pinocchio_equals_poe(theo, theta):
    m = InstrumentModel.from_theodolite(theo)
    P, V = m.forward(theta)
    P0, V0 = theo.forward(theta)
    np.testing.assert_allclose(P, P0, rtol=0, atol=FK_TOL * theo.size)
    np.testing.assert_allclose(V, V0, rtol=0, atol=FK_TOL)


@pytest.mark.parametrize(("theo", "theta"), CASES[:4])
def test_laser_frame_yourdfpy_equals_poe_and_pinocchio(theo, theta):
    """yourdfpy's own forward kinematics (update_cfg / get_transform) on the generated URDF."""
    robot = parse_urdf_text(instrument_to_urdf(theo))
    model = yourdfpy.URDF(robot=robot, build_scene_graph=True, load_meshes=False)
    m = InstrumentModel.from_theodolite(theo)
    P0, V0 = theo.forward(theta)
    for i, th in enumerate(theta):
        model.update_cfg({"vertical": th[0], "horizontal": th[1]})
        T = model.get_transform("laser", "base")
        np.testing.assert_allclose(T[:3, 3] / theo.metres_per_unit, P0[i], rtol=0, atol=FK_TOL * theo.size)
        np.testing.assert_allclose(T[:3, 0], V0[i], rtol=0, atol=FK_TOL)
        np.testing.assert_allclose(m.placement(th)[:3, :3], T[:3, :3], rtol=0, atol=FK_TOL)


@pytest.mark.parametrize(("theo", "theta"), CASES)
def test_world_frame_jacobian_equals_spatial_jacobian_eq17(theo, theta):
    """Pinocchio WORLD [v; omega] reordered to [omega; v] is eq. 17's [xi1, Ad(exp(xi1 t1)) xi2]."""
    m = InstrumentModel.from_theodolite(theo)
    Jp = m.spatial_jacobian(theta)
    J0 = theo.spatial_jacobian(theta)
    np.testing.assert_allclose(Jp[..., :3, :], J0[..., :3, :], rtol=0, atol=FK_TOL)
    np.testing.assert_allclose(Jp[..., 3:, :], J0[..., 3:, :], rtol=0, atol=FK_TOL * theo.size)


@pytest.mark.parametrize(("theo", "theta"), CASES[:3])
def test_local_world_aligned_linear_part_is_laser_point_velocity(theo, theta):
    """LOCAL_WORLD_ALIGNED differs from WORLD: its linear part is dP/dtheta = omega x P + v.

    Checked against central finite differences of our POE forward kinematics.
    """
    m = InstrumentModel.from_theodolite(theo)
    cols = [m.model.joints[j].idx_v for j in (m.vertical, m.horizontal)]
    h = 1e-6
    for th in theta[:8]:
        J = frame_jacobian(m.model, m.data, m.q(th), m.laser, pin.LOCAL_WORLD_ALIGNED)[:, cols]
        S = theo.spatial_jacobian(th)
        P, V = theo.forward(th)
        for i in range(2):
            e = np.zeros(2)
            e[i] = h
            Pp, Vp = theo.forward(th + e)
            Pm, Vm = theo.forward(th - e)
            dP = (Pp - Pm) / (2 * h)
            dV = (Vp - Vm) / (2 * h)
            lin = J[:3, i] / theo.metres_per_unit
            np.testing.assert_allclose(lin, dP, rtol=0, atol=FD_TOL * theo.size)
            np.testing.assert_allclose(np.cross(J[3:, i], V), dV, rtol=0, atol=FD_TOL)
            np.testing.assert_allclose(lin, np.cross(S[:3, i], P) + S[3:, i], rtol=0, atol=FK_TOL * theo.size)
        # and WORLD is not that (except by accident): the laser is ~20 mm off the axes
        Jw = frame_jacobian(m.model, m.data, m.q(th), m.laser)[:, cols]
        assert np.abs(Jw[:3] - J[:3]).max() > 1e-6


def test_swap_twist_order_swaps_halves():
    J = np.arange(12.0).reshape(6, 2)
    np.testing.assert_array_equal(swap_twist_order(J), np.vstack([J[3:], J[:3]]))
    np.testing.assert_array_equal(swap_twist_order(np.arange(6.0), axis=0), [3, 4, 5, 0, 1, 2])


def test_set_joint_angle_and_frame_placement_low_level(tmp_path, paper):
    path = tmp_path / "p.urdf"
    paper.to_urdf(path)
    model = model_from_urdf_file(path)
    data = model.createData()
    q = pin.neutral(model)
    jv = model.getJointId("vertical")
    set_joint_angle(model, q, jv, 2.5)
    assert q[model.joints[jv].idx_q : model.joints[jv].idx_q + 2].tolist() == [np.cos(2.5), np.sin(2.5)]
    assert joint_angle(model, q, jv) == pytest.approx(2.5, abs=1e-15)
    M = frame_placement(model, data, q, model.getFrameId("laser"))
    P0, V0 = paper.forward([2.5, 0.0])
    np.testing.assert_allclose(M.translation * 1e3, P0, atol=FK_TOL * paper.size)
    np.testing.assert_allclose(M.rotation[:, 0], V0, atol=FK_TOL)


def test_model_loading_errors(tmp_path, paper):
    with pytest.raises(InputFileError, match="not found"):
        model_from_urdf_file(tmp_path / "none.urdf")
    with pytest.raises(InputFileError, match="DOCTYPE"):
        model_from_urdf_text(
            '<?xml version="1.0"?><!DOCTYPE robot [<!ENTITY a "b">]><robot name="r"><link name="a"/></robot>'
        )
    path = tmp_path / "p.urdf"
    paper.to_urdf(path)
    with pytest.raises(InputFileError, match=r"no joint named 'pan'.*vertical"):
        InstrumentModel.from_urdf(path, vertical_joint="pan")
    with pytest.raises(InputFileError, match=r"no frame named 'cam'.*laser"):
        InstrumentModel.from_urdf(path, laser_frame="cam")
    m = InstrumentModel.from_urdf(path, unit="mm")
    np.testing.assert_allclose(m.forward([0.3, 0.4])[0], paper.forward([0.3, 0.4])[0], atol=FK_TOL * paper.size)


def test_fixed_joint_is_said_to_be_fixed_not_missing(tmp_path, paper):
    # Pinocchio keeps URDF fixed joints as FIXED_JOINT frames, not joints: the QA saw
    # "no joint named 'laser_joint'" for a joint that does exist.
    from ntheo_pin.robot.model import fixed_joint_names, joint_id

    path = tmp_path / "p.urdf"
    paper.to_urdf(path)
    model = model_from_urdf_file(path)
    assert fixed_joint_names(model) == ["laser_joint"]
    with pytest.raises(
        InputFileError,
        match=r"p\.urdf: joint 'laser_joint' exists but is fixed, "
        r"not revolute or continuous; movable joints: "
        r"\['vertical', 'horizontal'\]",
    ):
        joint_id(model, "laser_joint", str(path))
    with pytest.raises(InputFileError, match="exists but is fixed"):
        InstrumentModel.from_urdf(path, horizontal_joint="laser_joint")
    with pytest.raises(InputFileError, match="no joint named 'universe'"):
        joint_id(model, "universe")
    assert joint_id(model, "horizontal") == model.getJointId("horizontal")
