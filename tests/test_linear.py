"""The paper's linear model (eqs. 11-24): accuracy, robustness, statuses."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import random_instrument
from test_exact import face_ref, horizontal_laser

from ntheo_pin import SolverError, Theodolite
from ntheo_pin.analysis.paper import table2_errors, table2_grid
from ntheo_pin.core.kinematics import wrap_angle
from ntheo_pin.solve.estimate import orthogonal_estimate
from ntheo_pin.solve.linear import aim_linear


def test_table2_grid_is_the_papers(paper):
    T, th = table2_grid(paper)
    assert T.shape == (36 * 17 * 5, 3)
    assert np.isclose(np.rad2deg(th[:, 1]).min(), 10)
    assert np.isclose(np.rad2deg(th[:, 1]).max(), 170)
    P, V = paper.forward(th)
    k = np.einsum("ij,ij->i", T - P, V)
    np.testing.assert_allclose(np.unique(np.round(k)), [2000, 4000, 6000, 8000, 10000])


def test_table2_floors_linear(paper):
    # issue floor: RMSE <= 1e-12 mrad and max <= 1e-11 mrad for both angles
    s = table2_errors(paper, method="linear")
    assert s["ok"] == s["n"] == 3060
    assert s["theta1_rmse"] <= 1e-12
    assert s["theta2_rmse"] <= 1e-12
    assert s["max_abs"] <= 1e-11


@pytest.mark.parametrize("seed", range(12))
def test_random_instruments_reach_every_target(seed):
    # 5 deg tilts, 50 mm offsets, targets 0.5..100 m, theta2 15..165 deg (issue 2)
    rng = np.random.default_rng(100 + seed)
    theo = random_instrument(rng, max_tilt_deg=5.0, max_offset_mm=50.0)
    n = 400
    th = np.stack([rng.uniform(-np.pi, np.pi, n), np.deg2rad(rng.uniform(15, 165, n))], axis=1)
    P, V = theo.forward(th)
    k = np.exp(rng.uniform(np.log(500.0), np.log(100000.0), n))
    T = P + k[:, None] * V
    res = theo.aim(T, face=1, method="linear")
    assert np.all(res.status == "ok"), res.counts()
    err = np.abs(wrap_angle(res.theta - th))
    assert err.max() <= 1e-9
    assert np.all(res.residual <= 1e-9 * res.range)
    assert np.all(res.range > 0)
    np.testing.assert_allclose(res.range, k, rtol=1e-9)


def test_face2_is_the_other_solution(paper):
    rng = np.random.default_rng(5)
    th = np.stack([rng.uniform(-np.pi, np.pi, 200), rng.uniform(0.3, 2.8, 200)], axis=1)
    P, V = paper.forward(th)
    T = P + 5000.0 * V
    r1 = paper.aim(T, face=1, method="linear")
    r2 = paper.aim(T, face=2, method="linear")
    assert np.all(r1.status == "ok")
    assert np.all(r2.status == "ok")
    # general face definition: sign of V . ((R1 w2) x w1), built directly; for Table 1
    # it is theta2 in (-0.031, 179.969) deg, so here also the sign of theta2
    assert np.all(face_ref(paper, r1.theta) == 1)
    assert np.all(face_ref(paper, r2.theta) == 2)
    assert np.all(r1.theta[:, 1] > 0)
    assert np.all(r2.theta[:, 1] < 0)
    assert np.all(r1.face == 1)
    assert np.all(r2.face == 2)
    # the face-2 beam also passes through the target, in front
    P2, V2 = paper.forward(r2.theta)
    D = T - P2
    assert np.all(np.linalg.norm(np.cross(D, V2), axis=1) <= 1e-9 * 5000)
    assert np.all(np.einsum("ij,ij->i", D, V2) > 0)
    # for a near-orthogonal instrument the two faces differ by ~pi in theta1
    d1 = np.abs(wrap_angle(r1.theta[:, 0] - r2.theta[:, 0]))
    assert np.all(d1 > np.pi - 0.05)


@pytest.mark.parametrize("method", ["linear", "exact"])
def test_horizontal_laser_both_faces_for_every_reachable_target(method):
    # An instrument with the laser horizontal at home: every target on a beam is
    # reachable on both faces (with theta2 > 0 for face 1 half of them were "unreachable")
    theo = horizontal_laser()
    rng = np.random.default_rng(33)
    n = 1000
    th = rng.uniform(-np.pi, np.pi, (n, 2))
    # the face boundary is the vertical beam (theta2 = +-pi/2); within the parallax of
    # the 20 mm laser offset (<= 2.3 deg at 500 mm) of it both solutions can lie on the
    # same face (as for Table 1 near the zenith), so poses within 6 deg are left out
    th = th[np.abs(np.cos(th[:, 1])) >= np.sin(np.deg2rad(6.0))]
    n = th.shape[0]
    P, V = theo.forward(th)
    k = np.exp(rng.uniform(np.log(500.0), np.log(1e5), n))
    T = P + k[:, None] * V
    gen = face_ref(theo, th)
    for face in (1, 2):
        res = theo.aim(T, face=face, method=method)
        assert np.all(res.status == "ok"), res.counts()
        assert np.all(res.face == face)
        assert np.all(face_ref(theo, res.theta) == face)
        P2, V2 = theo.forward(res.theta)
        D = T - P2
        assert np.all(np.einsum("ij,ij->i", D, V2) > 0)
        assert np.all(np.linalg.norm(np.cross(D, V2), axis=1) <= 1e-9 * k)
        # on the generating pose's face, the generating pose (1e-9 rad: machine precision)
        same = gen == face
        assert same.sum() > 300
        assert np.abs(wrap_angle(res.theta[same] - th[same])).max() <= 1e-9


def test_theta1_wrapped(paper):
    T = np.array([[-3000.0, 100.0, -1.0], [-3000.0, 100.0, 1.0]])
    res = paper.aim(T, method="linear")
    assert np.all(res.theta[:, 0] > -np.pi)
    assert np.all(res.theta[:, 0] <= np.pi)


def test_orthogonal_estimate_solves_direction_problem_exactly():
    # With zero offsets the estimate is the exact answer: R1 R2 VL = unit(T - C)
    rng = np.random.default_rng(7)
    theo0 = random_instrument(rng, max_tilt_deg=8.0, max_offset_mm=0.0)
    theo = Theodolite.from_axes(
        theo0.vertical.direction, [0, 0, 0], theo0.horizontal.direction, [0, 0, 0], theo0.laser.direction, [0, 0, 0]
    )
    th = np.stack([rng.uniform(-np.pi, np.pi, 100), rng.uniform(0.3, 2.8, 100)], axis=1)
    _, V = theo.forward(th)
    T = 1000.0 * V
    est, exact = orthogonal_estimate(theo, T, face=1)
    assert exact.all()
    _, Ve = theo.forward(est)
    np.testing.assert_allclose(Ve, V, atol=1e-12)


def test_target_on_vertical_axis_gets_the_exact_solvers_row(paper):
    # the iteration's Jacobian is singular there; the rows are the exact solver's (theta1 from
    # the hint; the paper's beam reaches none of these: best pointing, its true error)
    T = np.array([[0.0, 5000.0, 0.0], [0.0, -3000.0, 0.0], [1e-9, 8000.0, 0.0]])
    res = paper.aim(T, method="linear", theta1_hint=0.3)
    ex = paper.aim(T, theta1_hint=0.3)
    assert list(res.status) == ["unreachable"] * 3 == list(ex.status)
    assert np.array_equal(res.theta, ex.theta)
    assert np.all(res.theta[:, 0] == 0.3)
    assert np.all(np.isfinite(res.theta))
    assert np.all(res.axis_distance < 1e-8)
    P, V = paper.forward(res.theta)
    D = T - P
    np.testing.assert_allclose(
        res.pointing_error, np.arctan2(np.linalg.norm(np.cross(D, V), axis=1), np.einsum("ij,ij->i", D, V)), atol=1e-12
    )


def test_target_at_laser_point_gives_valid_answer_or_status(paper):
    # at the laser's own point: either a genuine front solution or a non-ok status, never NaN
    res = paper.aim(paper.laser.point[None, :], method="linear")
    assert np.all(np.isfinite(res.theta))
    if res.status[0] == "ok":
        assert res.range[0] > 0
        assert res.residual[0] <= 1e-9 * paper.size


def test_never_ok_behind_the_laser():
    # many random targets near and far: every ok row has k > 0 and a small residual
    rng = np.random.default_rng(9)
    theo = random_instrument(rng, max_tilt_deg=5.0, max_offset_mm=50.0)
    u = rng.normal(size=(3000, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    T = u * np.exp(rng.uniform(np.log(500.0), np.log(2e5), 3000))[:, None]
    for face in (1, 2):
        res = theo.aim(T, face=face, method="linear")
        ok = res.status == "ok"
        # a few targets lie in the unreachable cones around the vertical axis
        assert ok.mean() > 0.97, res.counts()
        assert np.all(res.range[ok] > 0)
        assert np.all(res.residual[ok] <= 1e-9 * np.maximum(res.range[ok], theo.size))
        assert np.all(np.isfinite(res.theta))
        assert set(np.unique(res.status)) <= {"ok", "not_converged", "unreachable", "singular"}
        # the general face definition (tilted axes: not the sign of theta2)
        assert np.all(face_ref(theo, res.theta[ok]) == face)


def test_bad_targets_raise(paper):
    with pytest.raises(SolverError, match="shape"):
        paper.aim(np.zeros((3, 2)), method="linear")
    with pytest.raises(SolverError, match="not finite"):
        paper.aim([[1.0, np.nan, 2.0]], method="linear")
    with pytest.raises(SolverError, match="face"):
        aim_linear(paper, [[1.0, 2.0, 3.0]], face=3)
    with pytest.raises(SolverError, match="method"):
        paper.aim([[1.0, 2.0, 3.0]], method="magic")
