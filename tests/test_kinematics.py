"""Forward kinematics and Jacobians against independent constructions.

* Forward: our component-arithmetic POE vs rotations about lines built with
  scipy's rotation vectors (an independent Rodrigues) and vs the 4x4 product of
  exponentials of eq. 9 (lie.exp_twist).
* Spatial Jacobian (eq. 17) vs a central finite difference of g(theta) g^-1.
* Jacobian of eq. 22 vs a central finite difference of r = (T - P) x V.
"""

from __future__ import annotations

import numpy as np
import pytest
from helpers import random_instrument
from scipy.spatial.transform import Rotation

from ntheo_pin.core.kinematics import aim_residual, beam_range, wrap_angle
from ntheo_pin.core.lie import adjoint, exp_twist, hat, rotation, swap_twist_order, unit_twist

SEEDS = range(6)


def scipy_rotate_about_line(w, p, theta, x):
    R = Rotation.from_rotvec(np.asarray(w) * theta).as_matrix()
    return R @ (np.asarray(x) - p) + p


@pytest.mark.parametrize("seed", SEEDS)
def test_forward_matches_scipy_rotations_about_lines(seed):
    rng = np.random.default_rng(seed)
    theo = random_instrument(rng)
    for _ in range(20):
        t1, t2 = rng.uniform(-np.pi, np.pi, 2)
        # rotate the laser line about the horizontal axis, then about the vertical axis
        q = scipy_rotate_about_line(theo.horizontal.direction, theo.horizontal.point, t2, theo.laser.point)
        q = scipy_rotate_about_line(theo.vertical.direction, theo.vertical.point, t1, q)
        v = Rotation.from_rotvec(theo.vertical.direction * t1).as_matrix() @ (
            Rotation.from_rotvec(theo.horizontal.direction * t2).as_matrix() @ theo.laser.direction
        )
        P, V = theo.forward([t1, t2])
        # 1e-12 of the instrument size: a few ulps of mm-scale coordinates
        np.testing.assert_allclose(P, q, rtol=0, atol=1e-12 * theo.size)
        np.testing.assert_allclose(V, v, rtol=0, atol=1e-14)


def test_forward_matches_product_of_exponentials_eq9(paper):
    rng = np.random.default_rng(1)
    th = rng.uniform(-np.pi, np.pi, (50, 2))
    xi = paper.twists()
    g = exp_twist(xi[0], th[:, 0]) @ exp_twist(xi[1], th[:, 1])
    P_ref = (g[:, :3, :3] @ paper.laser.point) + g[:, :3, 3]
    V_ref = g[:, :3, :3] @ paper.laser.direction
    P, V = paper.forward(th)
    np.testing.assert_allclose(P, P_ref, rtol=0, atol=1e-11)
    np.testing.assert_allclose(V, V_ref, rtol=0, atol=1e-14)


def test_forward_zero_is_home_pose(paper):
    P, V = paper.forward([0.0, 0.0])
    np.testing.assert_array_equal(P, paper.laser.point)
    np.testing.assert_allclose(V, paper.laser.direction, atol=1e-16)


def test_forward_is_vectorised_over_any_batch_shape(paper):
    rng = np.random.default_rng(2)
    th = rng.uniform(-3, 3, (4, 5, 2))
    P, V = paper.forward(th)
    assert P.shape == (4, 5, 3)
    assert V.shape == (4, 5, 3)
    P1, V1 = paper.forward(th[2, 3])
    np.testing.assert_array_equal(P[2, 3], P1)
    np.testing.assert_allclose(np.linalg.norm(V, axis=-1), 1.0, atol=1e-15)


def test_exp_twist_translation_equals_i_minus_r_p():
    # eq. 8 for a unit twist through p: b = (I - R) p
    rng = np.random.default_rng(3)
    w = rng.normal(size=3)
    w /= np.linalg.norm(w)
    p = rng.normal(size=3) * 10
    g = exp_twist(unit_twist(w, p), 0.7)
    R = rotation(w, 0.7)
    np.testing.assert_allclose(g[:3, :3], R, atol=1e-15)
    np.testing.assert_allclose(g[:3, 3], (np.eye(3) - R) @ p, atol=1e-13)


def _g(theo, th):
    xi = theo.twists()
    return exp_twist(xi[0], th[0]) @ exp_twist(xi[1], th[1])


@pytest.mark.parametrize("seed", SEEDS)
def test_spatial_jacobian_matches_finite_differences(seed):
    rng = np.random.default_rng(seed)
    theo = random_instrument(rng)
    th = rng.uniform(-np.pi, np.pi, 2)
    J = theo.spatial_jacobian(th)
    h = 1e-6
    g0inv = np.linalg.inv(_g(theo, th))
    for i in range(2):
        e = np.zeros(2)
        e[i] = h
        dg = (_g(theo, th + e) - _g(theo, th - e)) / (2 * h)
        X = dg @ g0inv  # twist matrix [[w^, v], [0, 0]]
        w = np.array([X[2, 1], X[0, 2], X[1, 0]])
        v = X[:3, 3]
        # central differences: error ~ h^2 * |x| ~ 1e-12 * 100 mm, plus rounding 1e-16/h * |x|
        np.testing.assert_allclose(J[:3, i], w, atol=1e-8)
        np.testing.assert_allclose(J[3:, i], v, atol=1e-6)


def test_spatial_jacobian_column2_is_adjoint_of_xi2(paper):
    th = np.array([0.8, -0.4])
    xi = paper.twists()
    col = adjoint(exp_twist(xi[0], th[0])) @ xi[1]
    np.testing.assert_allclose(paper.spatial_jacobian(th)[:, 1], col, atol=1e-13)
    np.testing.assert_allclose(paper.spatial_jacobian(th)[:, 0], xi[0], atol=0)


@pytest.mark.parametrize("seed", SEEDS)
def test_aim_jacobian_eq22_matches_finite_differences(seed):
    rng = np.random.default_rng(seed)
    theo = random_instrument(rng)
    th = rng.uniform(-np.pi, np.pi, 2)
    T = rng.normal(size=3) * 3000.0
    J = theo.aim_jacobian(th, T)
    h = 1e-6
    for i in range(2):
        e = np.zeros(2)
        e[i] = h
        dr = (aim_residual(theo, th + e, T) - aim_residual(theo, th - e, T)) / (2 * h)
        # paper's sign: r0 = J dtheta, i.e. J = -dr/dtheta; |r| ~ 5e3 mm: FD error ~1e-5 mm
        np.testing.assert_allclose(J[:, i], -dr, rtol=0, atol=1e-5)


def test_aim_jacobian_equals_paper_matrix_form_eq22(paper):
    # J = A [[-V0^, 0], [-P0^, I]] S with A = -dr/d(V, P) = [hat(T - P), -hat(V)]... built explicitly
    th = np.array([1.1, 0.6])
    T = np.array([1200.0, 3400.0, -500.0])
    P, V = paper.forward(th)
    # r = (T - P) x V: dr = -dP x V + (T - P) x dV = hat(V) dP + hat(T - P) dV
    A = -np.hstack([hat(T - P), hat(V)])
    M = np.block([[-hat(V), np.zeros((3, 3))], [-hat(P), np.eye(3)]])
    J = A @ M @ paper.spatial_jacobian(th)
    np.testing.assert_allclose(paper.aim_jacobian(th, T), J, atol=1e-9)


def test_beam_range_and_residual_on_the_beam(paper):
    th = np.array([0.2, 1.3])
    P, V = paper.forward(th)
    T = P + 5000.0 * V
    assert abs(beam_range(paper, th, T) - 5000.0) < 1e-9
    assert np.linalg.norm(aim_residual(paper, th, T)) < 1e-9


def test_wrap_angle_range():
    a = np.array([-np.pi, np.pi, 3 * np.pi, -3 * np.pi, 0.5, 7.0])
    w = wrap_angle(a)
    assert np.all(w > -np.pi)
    assert np.all(w <= np.pi)
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-15)
    assert w[0] == np.pi
    assert w[1] == np.pi


def test_swap_twist_order():
    x = np.arange(12.0).reshape(6, 2)
    np.testing.assert_array_equal(swap_twist_order(x)[:3], x[3:])
    np.testing.assert_array_equal(swap_twist_order(swap_twist_order(x)), x)
