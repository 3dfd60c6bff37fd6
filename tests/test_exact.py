"""Exact all-branch aiming (ntheo_pin.solve.exact): validity, completeness, statuses, backends.

Every check of a returned solution uses the forward kinematics of
ntheo_pin.core.kinematics (eqs. 9-12), not the solver's own arithmetic; completeness
is checked by dense sampling of (theta1, theta2) with scipy refinement, which
knows nothing of the solver's reduction to one scalar equation.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import least_squares

from ntheo_pin import SolverError, Theodolite
from ntheo_pin.analysis.paper import table2_grid
from ntheo_pin.core.kinematics import forward, wrap_angle
from ntheo_pin.solve.dispatch import aim
from ntheo_pin.solve.exact import aim_exact
from ntheo_pin.solve.linear import aim_linear
from ntheo_pin.solve.result import STATUSES

BACKENDS = ["numpy", "numba"]


def unit(v):
    return v / np.linalg.norm(v)


def skew_instrument(rng: np.random.Generator, max_dev_deg: float = 10.0, max_radius_mm: float = 100.0) -> Theodolite:
    """Random instrument: w1.w2 and w2.VL each deviate <= max_dev_deg from orthogonal;
    axis points in a ball of radius max_radius_mm (so <= 200 mm apart); random pose."""
    w1 = unit(rng.normal(size=3))
    n = unit(np.cross(w1, rng.normal(size=3)))
    d1, d2 = np.deg2rad(rng.uniform(-max_dev_deg, max_dev_deg, 2))
    w2 = np.cos(d1) * n + np.sin(d1) * w1
    m = unit(np.cross(w2, rng.normal(size=3)))
    vl = np.cos(d2) * m + np.sin(d2) * w2

    def pt():
        return unit(rng.normal(size=3)) * max_radius_mm * rng.uniform() ** (1 / 3)

    return Theodolite.from_axes(w1, pt(), w2, pt(), vl, pt(), unit="mm", name="skew")


def log_targets(rng, n, centre, lo_mm=50.0, hi_mm=1e6):
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    return centre + d * np.exp(rng.uniform(np.log(lo_mm), np.log(hi_mm), n))[:, None]


def rodrigues(w, t, v):
    """Rotate vectors v (N, 3) about unit w (3,) by angles t (N,) [rad] (own construction)."""
    c, s = np.cos(t)[:, None], np.sin(t)[:, None]
    return v * c + np.cross(w, v) * s + w * (v @ w)[:, None] * (1.0 - c)


def face_ref(theo, theta):
    """The general face definition built directly: sign of V . ((R1 w2) x w1), V by forward()."""
    theta = np.atleast_2d(theta)
    _, V = forward(theo, theta)
    w1, w2 = theo.vertical.direction, theo.horizontal.direction
    w2m = rodrigues(w1, theta[:, 0], np.broadcast_to(w2, V.shape))
    s = np.einsum("ij,ij->i", V, np.cross(w2m, w1))
    return np.where(s > 0, 1, np.where(s < 0, 2, 0))


def check_rows(theo, res, rel):
    """Every ok row: residual <= rel * range, range > 0, face by the general definition."""
    ok = res.status == "ok"
    P, V = forward(theo, res.theta[ok])
    D = res.targets[ok] - P
    k = np.einsum("ij,ij->i", D, V)
    r = np.linalg.norm(np.cross(D, V), axis=1)
    assert np.all(k > 0)
    assert np.all(r <= rel * k)
    assert np.array_equal(face_ref(theo, res.theta[ok]), res.face[ok])
    assert np.all(np.isfinite(res.theta))
    assert np.all(np.isfinite(res.residual))


# ----------------------------------------------------------------------------- Table 2
@pytest.mark.parametrize("backend", BACKENDS)
def test_table2_every_target_has_both_faces_to_1e12(paper, backend):
    T, th = table2_grid(paper)
    res = aim_exact(paper, T, face="all", backend=backend)
    assert np.all(res.status == "ok")
    # exactly two front solutions per target, one per face
    assert np.array_equal(np.bincount(res.index, minlength=len(T)), np.full(len(T), 2))
    for f in (1, 2):
        assert np.array_equal(np.sort(res.index[res.face == f]), np.arange(len(T)))
    check_rows(paper, res, 1e-12)  # issue: residual <= 1e-12 of the range
    # face 1 is the generating pose (theta2 in 10..170 deg)
    r1 = aim_exact(paper, T, face=1, backend=backend)
    assert np.abs(wrap_angle(r1.theta - th)).max() <= 1e-12


def test_exact_and_linear_agree_on_table2(paper):
    T, _ = table2_grid(paper)
    for f in (1, 2):
        ex = aim_exact(paper, T, face=f)
        li = aim_linear(paper, T, face=f)
        both = (ex.status == "ok") & (li.status == "ok")
        assert both.all()
        # 1e-12 rad: both are machine-precision solutions of the same equations
        assert np.abs(wrap_angle(ex.theta - li.theta)).max() <= 1e-12


# ----------------------------------------------------------------------------- random instruments
@pytest.mark.parametrize("seed", range(6))
def test_random_skew_instruments_linear_agrees_where_both_succeed(seed):
    rng = np.random.default_rng(500 + seed)
    theo = skew_instrument(rng)
    T = log_targets(rng, 1500, theo.vertical.point)
    for f in (1, 2):
        ex = aim_exact(theo, T, face=f)
        li = aim_linear(theo, T, face=f, diagnose=False)
        check_rows(theo, ex, 1e-9)
        both = (ex.status == "ok") & (li.status == "ok")
        # where the iteration finds a solution on the face, the exact solver has one too
        assert np.all(ex.status[li.status == "ok"] == "ok")
        assert both.sum() >= 300
        # the linear iteration may settle on the other solution of a face that
        # holds two (near the instrument); compare where the face holds one
        one = np.array(
            [
                np.count_nonzero((a.index == i) & (a.face == f)) == 1
                for a in [aim_exact(theo, T[both], face="all")]
                for i in range(both.sum())
            ]
        )
        d = np.abs(wrap_angle(ex.theta[both] - li.theta[both]))[one]
        assert d.max() <= 1e-12


def dense_solutions(theo, T, n1=120, n2=120):
    """Front solutions through T found by sampling theta on a grid and refining
    every local minimum of |(T - P) x V| with scipy (independent of the solver)."""
    t1 = np.linspace(-np.pi, np.pi, n1, endpoint=False)
    t2 = np.linspace(-np.pi, np.pi, n2, endpoint=False)
    G = np.stack(np.meshgrid(t1, t2, indexing="ij"), axis=-1)
    P, V = forward(theo, G)
    R = np.linalg.norm(np.cross(T - P, V), axis=-1)
    nb = np.stack([np.roll(np.roll(R, i, 0), j, 1) for i in (-1, 0, 1) for j in (-1, 0, 1) if (i, j) != (0, 0)])
    mins = np.argwhere(np.all(nb >= R, axis=0))
    scale = max(np.linalg.norm(T - theo.vertical.point), theo.size)
    found = []
    for i, j in mins:

        def fun(th):
            p, v = forward(theo, th)
            return np.cross(T - p, v) / scale

        sol = least_squares(fun, G[i, j], method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15)
        th = np.array([wrap_angle(sol.x[0]), wrap_angle(sol.x[1])])
        p, v = forward(theo, th)
        k = (T - p) @ v
        r = np.linalg.norm(np.cross(T - p, v))
        new = not any(np.abs(wrap_angle(th - x)).max() < 1e-6 for x in found)
        if k > 1e-6 * scale and r <= 1e-10 * max(k, theo.size) and new:
            found.append(th)
    return found


@pytest.mark.parametrize("seed", range(4))
def test_no_front_solution_is_missed_dense_sampling(seed):
    rng = np.random.default_rng(900 + seed)
    theo = skew_instrument(rng)
    # near targets (where a face can hold 0, 1 or 2 solutions) and far ones
    T = np.concatenate(
        [log_targets(rng, 14, theo.vertical.point, 50.0, 400.0), log_targets(rng, 6, theo.vertical.point, 400.0, 1e6)]
    )
    res = aim_exact(theo, T, face="all")
    check_rows(theo, res, 1e-9)
    for i, t in enumerate(T):
        mine = res.theta[(res.index == i) & (res.status == "ok")]
        for th in dense_solutions(theo, t):
            d = np.abs(wrap_angle(mine - th)).max(axis=1) if len(mine) else np.array([np.inf])
            assert d.min() <= 1e-7, (i, t, th, mine)
        # face 1 / face 2 selection agrees with the set
        for f in (1, 2):
            r = aim_exact(theo, t[None], face=f)
            has = np.any(face_ref(theo, mine) == f) if len(mine) else False
            assert (r.status[0] == "ok") == has


@pytest.mark.parametrize("backend", BACKENDS)
def test_every_returned_solution_is_valid_random_instruments(backend):
    rng = np.random.default_rng(77)
    for _ in range(5):
        theo = skew_instrument(rng)
        T = log_targets(rng, 4000, theo.vertical.point)
        res = aim_exact(theo, T, face="all", backend=backend)
        check_rows(theo, res, 1e-9)  # issue: residual <= 1e-9 of the range, in front
        assert set(np.unique(res.status)) <= {"ok", "unreachable", "singular"}
        # index: nondecreasing, every target present
        assert np.all(np.diff(res.index) >= 0)
        assert np.array_equal(np.unique(res.index), np.arange(len(T)))


def test_numba_and_numpy_backends_agree():
    rng = np.random.default_rng(31)
    for theo in [Theodolite.paper(), skew_instrument(rng), skew_instrument(rng)]:
        T = log_targets(rng, 20000, theo.vertical.point, 5.0, 1e6)
        for f in (1, 2):
            a = aim_exact(theo, T, face=f, backend="numba")
            b = aim_exact(theo, T, face=f, backend="numpy")
            assert np.array_equal(a.status, b.status)
            ok = a.status == "ok"
            # 1e-12 rad: same algorithm, rounding differences only
            assert np.abs(wrap_angle(a.theta[ok] - b.theta[ok])).max() <= 1e-12
            assert np.array_equal(a.extra["n_front"][ok], b.extra["n_front"][ok])


# ----------------------------------------------------------------------------- statuses
def test_statuses_at_instrument_axis_and_unreachable_region(paper):
    w1, p1 = paper.vertical.direction, paper.vertical.point
    p2 = paper.horizontal.point
    y0 = paper.laser.point - p2
    # distance from P2 to the laser line; P2 is on the vertical axis for the paper
    # instrument, so every moved laser line keeps that distance from P2
    dmin = np.linalg.norm(np.cross(y0, paper.laser.direction))
    assert np.linalg.norm(np.cross(p2 - p1, w1)) < 1e-12
    assert dmin > 19.0
    rng = np.random.default_rng(5)
    inner = p2 + log_targets(rng, 200, np.zeros(3), 1.0, 0.95 * dmin)
    # the beam direction V satisfies (R1 w2).V = w2.VL = c, and R1 w2 is
    # perpendicular to w1, so V stays >= asin(c) ~ 0.235 deg from w1: a far
    # target within 0.1 deg of the axis is never hit
    perp = np.array([1.0, 0.0, 0.0])
    cone = np.array([p1 + 1e5 * (np.cos(a) * w1 + np.sin(a) * perp) for a in np.deg2rad([0.01, 0.05, 0.1])])
    on_axis = np.array([p1, p1 + 5000 * w1, p1 - 3000 * w1, p1 + 5000 * w1 + 1e-7 * perp])
    for method in ("exact", "linear"):
        for f in (1, 2):
            r = aim(paper, inner, face=f, method=method)
            assert np.all(r.status == "unreachable"), method
            r = aim(paper, cone, face=f, method=method)
            assert np.all(r.status == "unreachable"), method
            r = aim(paper, on_axis, face=f, method=method)
            # on the vertical axis no beam of this instrument reaches these: the best pointing
            # at theta1 = 0 (the default hint), its true pointing error
            assert np.all(r.status == "unreachable"), method
            assert np.all(r.axis_distance <= 1e-7 + 1e-12)
            assert np.all(np.isfinite(r.theta))
            assert np.all(r.theta[:, 0] == 0.0)
            assert np.all(r.pointing_error > 1e-3)
    # face="all": one row per such target, with its status
    r = aim_exact(paper, np.concatenate([inner[:3], on_axis[:2]]), face="all")
    assert list(r.index) == [0, 1, 2, 3, 4]
    assert list(r.status) == ["unreachable"] * 5
    assert np.all(r.face == 0)


def test_behind_only_and_far_targets(paper):
    # a target just outside the cone is reachable; reported axis distance is the true one
    w1, p1 = paper.vertical.direction, paper.vertical.point
    T = p1 + 1e5 * (np.cos(0.01) * w1 + np.sin(0.01) * np.array([1.0, 0, 0]))
    r = aim_exact(paper, T[None], face="all")
    assert np.all(r.status == "ok")
    assert len(r) == 2
    np.testing.assert_allclose(r.axis_distance, 1e5 * np.sin(0.01), rtol=1e-12)
    check_rows(paper, r, 1e-12)


def test_face_all_rows_and_index(paper):
    T, _ = table2_grid(paper)
    T = np.concatenate([T[:10], [paper.vertical.point], T[10:20]])
    r = aim(paper, T, face="all")
    assert r.method == "exact"
    assert len(r) == 2 * 20 + 1
    assert np.array_equal(np.bincount(r.index), [2] * 10 + [1] + [2] * 10)
    assert r.status[r.index == 10][0] == "unreachable"  # the vertical axis point: no beam reaches it
    assert np.array_equal(r.targets, T[r.index])
    assert r.extra["n_front"].shape == (len(r),)
    assert r.extra["root_gap"].shape == (len(r),)


def test_default_method_is_exact_and_bad_input(paper):
    assert aim(paper, np.array([[1000.0, 2000.0, 3000.0]])).method == "exact"
    with pytest.raises(SolverError, match="face"):
        aim_exact(paper, np.zeros((1, 3)), face=3)
    with pytest.raises(SolverError, match="backend"):
        aim_exact(paper, np.ones((1, 3)), backend="fortran")
    with pytest.raises(SolverError, match="not finite"):
        aim_exact(paper, np.array([[np.nan, 0.0, 0.0]]))
    with pytest.raises(SolverError, match="shape"):
        aim_exact(paper, np.zeros((2, 2)))


def test_chunked_results_equal_unchunked(paper, monkeypatch):
    import ntheo_pin.solve.exact as ex

    rng = np.random.default_rng(8)
    T = log_targets(rng, 700, paper.vertical.point, 10.0, 1e5)
    whole = aim_exact(paper, T, face="all", backend="numpy")
    monkeypatch.setattr(ex, "CHUNK", 128)
    parts = aim_exact(paper, T, face="all", backend="numpy")
    assert np.array_equal(whole.index, parts.index)
    assert np.array_equal(whole.status, parts.status)
    assert np.array_equal(whole.theta, parts.theta)
    assert np.array_equal(whole.extra["n_lines"], parts.extra["n_lines"])


def test_certified_fast_path_equals_quartic_path():
    # the face kernel's quartic-free fast path (exact._nb_fast_face) against the
    # general quartic + polish path on the same targets
    from ntheo_pin.solve.exact import kernel_params as _params
    from ntheo_pin.solve.kernels.drivers import aim_face_numba as _aim_face_numba
    from ntheo_pin.solve.result import RESIDUAL_TOL, SINGULAR_TOL

    rng = np.random.default_rng(41)
    for theo in [
        Theodolite.paper(),
        skew_instrument(rng),
        skew_instrument(rng),
        skew_instrument(rng, max_dev_deg=0.0),
        skew_instrument(rng, 20.0, 300.0),
        skew_instrument(rng, 30.0, 600.0),
    ]:
        T = log_targets(rng, 20000, theo.vertical.point, 20.0, 1e6)
        for f in (1, 2):
            a = _aim_face_numba(_params(theo), T, f, RESIDUAL_TOL, SINGULAR_TOL, fast=True)
            b = _aim_face_numba(_params(theo), T, f, RESIDUAL_TOL, SINGULAR_TOL, fast=False)
            assert np.array_equal(a[4], b[4])  # status codes
            ok = a[4] == 0
            assert np.abs(wrap_angle(a[0][ok] - b[0][ok])).max() <= 1e-12
            for i in (6, 7):  # n_lines, n_front
                assert np.array_equal(a[i][ok], b[i][ok])
            np.testing.assert_allclose(a[8][ok], b[8][ok], atol=1e-9)  # root_gap
            # no front line on the face (the fast path certifies it too): the same row
            off = a[4] == STATUSES.index("unreachable")
            for i in (0, 1, 2, 3, 6, 7, 8):  # theta (the estimate), residual, range, iterations, lines, gap
                assert np.array_equal(a[i][off], b[i][off]), i


def test_linear_diagnosis_certificate_never_claims_a_false_uniqueness():
    # solve.kernels.linear.face_unique_at (the linear model's cheap diagnosis) against the
    # all-branch exact solver: True only where the given pose is the face's solution:
    # its only front solution, or of two the one face selection takes (aim_exact with
    # that face); a pose 1e-5 rad off, the other face's solution or the face's other
    # solution is never certified.  Near targets and large offsets make the bounds of
    # the other-face proof work (and fail) for real
    import math

    from ntheo_pin.solve.exact import kernel_params as _params
    from ntheo_pin.solve.kernels.linear import face_unique_at
    from ntheo_pin.solve.result import BRANCH_TOL, SINGULAR_TOL, centred

    rng = np.random.default_rng(8)
    sn = math.sin(BRANCH_TOL)
    fired = two = 0
    for theo in [
        Theodolite.paper(),
        skew_instrument(rng),
        skew_instrument(rng, 20.0, 300.0),
        skew_instrument(rng, 30.0, 600.0),
    ]:
        tc, C = centred(theo)
        prm = _params(tc)
        T = log_targets(rng, 1500, theo.vertical.point, 20.0, 1e5)
        ex = aim_exact(theo, T, face="all")
        sel = {f: aim_exact(theo, T, face=f).theta for f in (1, 2)}
        front = (ex.status == "ok") & (ex.range > 0)
        for i in range(len(T)):
            t = T[i] - C
            rows = np.flatnonzero(front & (ex.index == i))
            for r in rows:
                f = int(ex.face[r])
                q1, q2 = ex.theta[r]
                same_face = int(np.count_nonzero(ex.face[rows] == f))

                def cert(a, b, face=f, t=t, prm=prm):
                    return face_unique_at(
                        prm,
                        t[0],
                        t[1],
                        t[2],
                        face,
                        math.cos(a),
                        math.sin(a),
                        math.cos(b),
                        math.sin(b),
                        SINGULAR_TOL,
                        sn,
                    )

                chosen = np.abs(wrap_angle(ex.theta[r] - sel[f][i])).max() <= 1e-12
                if cert(q1, q2):
                    fired += 1
                    assert same_face == 1 or (same_face == 2 and chosen), (theo.name, i)
                    two += same_face == 2
                assert not cert(q1 + 1e-5, q2)
                assert not cert(q1, q2 - 1e-5)
                assert not cert(q1, q2, 3 - f)
                for o in rows:
                    if ex.face[o] != f:
                        assert not cert(*ex.theta[o])
    assert fired > 5000, (fired, two)
    assert two > 20, (fired, two)


@pytest.mark.parametrize("backend", BACKENDS)
def test_exactly_orthogonal_laser_c_zero(backend):
    # w2.VL = 0 exactly: the two branch roots coincide in theta1 (double quartic
    # roots); both lines must still be found, one per face
    # laser along the vertical axis at home (as in the paper), offset from both axes
    theo = Theodolite.from_axes([0, 0, 1], [0, 0, 0], [1, 0, 0], [0, 0, 50.0], [0, 0, 1], [0, 30.0, 60.0], unit="mm")
    assert theo.horizontal.direction @ theo.laser.direction == 0.0
    rng = np.random.default_rng(12)
    th = np.stack([rng.uniform(-np.pi, np.pi, 300), rng.uniform(0.2, np.pi - 0.2, 300)], axis=1)
    P, V = theo.forward(th)
    T = P + rng.uniform(500, 50000, 300)[:, None] * V
    res = aim_exact(theo, T, face="all", backend=backend)
    check_rows(theo, res, 1e-12)
    assert np.array_equal(np.bincount(res.index, minlength=300), np.full(300, 2))
    assert np.array_equal(np.sort(res.index[res.face == 1]), np.arange(300))
    # the generating pose is among the returned rows
    d = np.abs(wrap_angle(res.theta - th[res.index])).max(axis=1)
    assert np.array_equal(np.unique(res.index[d <= 1e-12]), np.arange(300))
    r1 = aim_exact(theo, T, face=1, backend=backend)
    assert np.all(r1.status == "ok")
    assert np.abs(wrap_angle(r1.theta - th)).max() <= 1e-12


def test_cli_aim_face_all_npy(tmp_path, paper):
    from ntheo_pin.cli import main

    T, _ = table2_grid(paper)
    src, dst = tmp_path / "t.npy", tmp_path / "o.npy"
    np.save(src, T[:50])
    assert main(["aim", str(src), "--face", "all", "-o", str(dst)]) == 0
    out = np.load(dst)
    assert out.shape == (100,)
    assert sorted(set(out["face"].tolist())) == [1, 2]
    assert np.all(out["status"] == "ok")
    assert np.all(out["residual"] <= 1e-12 * out["range"])


def test_linear_reports_the_exact_statuses():
    rng = np.random.default_rng(64)
    theo = skew_instrument(rng)
    T = np.concatenate(
        [
            log_targets(rng, 3000, theo.vertical.point, 5.0, 1e6),
            theo.vertical.point + np.outer([0.0, 10.0, 1e4], theo.vertical.direction),
        ]
    )
    for f in (1, 2):
        ex = aim_exact(theo, T, face=f)
        li = aim_linear(theo, T, face=f)
        assert set(np.unique(ex.status)) >= {"ok", "unreachable"}
        bad = ex.status != "ok"
        assert np.array_equal(li.status[bad], ex.status[bad])
        assert np.all(np.isin(li.status[~bad], ["ok", "not_converged"]))
        assert np.all(np.isfinite(li.theta))
        check_rows(theo, li, 1e-9)  # a linear 'ok' is a valid front solution on its face


def test_counted_lines_near_strongly_skewed_instruments_equal_the_quartic_path():
    # targets as near as the axis offsets, on instruments skewed 20-45 deg: where the
    # usual certificate fails, the fast path counts the lines (discriminant) and finds
    # them by Newton and deflation, or certifies refined arcs; every field against the
    # quartic path, the numpy reference and the generating poses
    from ntheo_pin.solve.exact import kernel_params as _params
    from ntheo_pin.solve.kernels.drivers import aim_face_numba as _aim_face_numba
    from ntheo_pin.solve.result import RESIDUAL_TOL, SINGULAR_TOL

    rng = np.random.default_rng(77)
    for dev, rad in ((10.0, 100.0), (20.0, 300.0), (30.0, 300.0), (45.0, 500.0)):
        theo = skew_instrument(rng, dev, rad)
        n = 6000
        th = np.stack([rng.uniform(-np.pi, np.pi, n), rng.uniform(0.05, np.pi - 0.05, n)], axis=1)
        P, V = forward(theo, th)
        k = np.exp(rng.uniform(np.log(50.0), np.log(1000.0), n))
        T = np.concatenate([P + k[:, None] * V, log_targets(rng, 2000, theo.vertical.point, 20.0, 2000.0)])
        for f in (1, 2):
            a = _aim_face_numba(_params(theo), T, f, RESIDUAL_TOL, SINGULAR_TOL, fast=True)
            b = _aim_face_numba(_params(theo), T, f, RESIDUAL_TOL, SINGULAR_TOL, fast=False)
            assert np.array_equal(a[4], b[4])
            ok = a[4] == 0
            assert ok.mean() > 0.15
            # to 1e-12 rad, or less where two solutions nearly merge (root_gap, ill-conditioned)
            tol = 1e-12 + 1e-14 / b[8][ok]
            assert (np.abs(wrap_angle(a[0][ok] - b[0][ok])).max(axis=1) <= tol).all()
            for i in (6, 7):
                assert np.array_equal(a[i], b[i]), i
            np.testing.assert_allclose(a[8][ok], b[8][ok], atol=1e-9)
            off = a[4] == STATUSES.index("unreachable")
            for i in (0, 1, 2, 6, 7, 8):
                assert np.array_equal(a[i][off], b[i][off]), i
        res = aim_exact(theo, T[:n], face="all")
        hit = np.zeros(n, bool)
        for row in np.flatnonzero(res.status == "ok"):  # the generating pose is among the rows
            i = res.index[row]  # to 1e-12 rad, or less where two solutions nearly merge (root_gap)
            tol = 1e-12 + 1e-14 / res.extra["root_gap"][row]
            hit[i] |= np.abs(wrap_angle(res.theta[row] - th[i])).max() <= tol
        assert hit.all()
        c = aim_exact(theo, T, face="all", backend="numpy")
        d = aim_exact(theo, T, face="all", backend="numba")
        assert np.array_equal(c.index, d.index)
        assert np.array_equal(c.status, d.status)
        tol = 1e-12 + 1e-14 / c.extra["root_gap"]
        assert (np.abs(wrap_angle(c.theta - d.theta)).max(axis=1) <= tol).all()
        for key in ("n_lines", "n_front"):
            assert np.array_equal(c.extra[key], d.extra[key]), key


def test_statuses_agree_at_the_edge_of_the_reachable_region():
    # where two lines merge and vanish, the counted fast path must say what the quartic path
    # and the numpy reference say: just outside the edge, lines that pass within the residual
    # tolerance still count (found by a review: the count alone said "unreachable" there)
    from ntheo_pin.solve.exact import kernel_params as _params
    from ntheo_pin.solve.exact import solve_lines
    from ntheo_pin.solve.kernels.drivers import aim_face_numba as _aim_face_numba
    from ntheo_pin.solve.result import RESIDUAL_TOL, SINGULAR_TOL, centred

    rng = np.random.default_rng(3)
    checked = 0
    for dev, rad in ((5.0, 50.0), (10.0, 100.0), (20.0, 300.0)):
        theo = skew_instrument(rng, dev, rad)
        tc, C = centred(theo)
        T = []
        for _ in range(12):  # rays through random near points: bisect where n_lines changes
            p0 = log_targets(rng, 1, theo.vertical.point, 50.0, 3000.0)[0]
            d = unit(rng.normal(size=3)) * np.linalg.norm(p0 - theo.vertical.point)
            s_ = np.linspace(-1.0, 1.0, 17)
            n = solve_lines(theo, p0 + s_[:, None] * d, backend="numpy")[0]["valid"].sum(axis=1)
            for j in np.flatnonzero(np.diff(n)):
                lo, hi = s_[j], s_[j + 1]
                for _ in range(50):
                    mid = 0.5 * (lo + hi)
                    nm = solve_lines(theo, (p0 + mid * d)[None], backend="numpy")[0]["valid"].sum()
                    lo, hi = (mid, hi) if nm == n[j] else (lo, mid)
                for dl in (0.0, 1e-13, 1e-11, 1e-9, 1e-7):
                    T += [(p0 + (lo + sg * dl) * d, dl) for sg in (-1, 1)]
        far = np.array([dl >= 1e-9 for _, dl in T])
        T = np.array([t for t, _ in T])
        for f in (1, 2):
            a = _aim_face_numba(_params(tc), T - C, f, RESIDUAL_TOL, SINGULAR_TOL, fast=True)
            b = _aim_face_numba(_params(tc), T - C, f, RESIDUAL_TOL, SINGULAR_TOL, fast=False)
            assert np.array_equal(a[4], b[4]), (dev, f, np.flatnonzero(a[4] != b[4]))
            # the numpy reference polishes the quartic's roots its own way: within 1e-11 of a
            # double root its count may differ (3 lines, say); beyond 1e-9 it must agree
            c = aim_exact(theo, T[far], face=f, backend="numpy")
            assert np.array_equal(np.array(STATUSES)[a[4][far]], c.status), (dev, f)
            checked += len(T)
    assert checked >= 400


def test_closed_form_real_quartic_roots():
    # solve.kernels.roots.quartic_real (Ferrari in real numbers, used where the lines are counted)
    # against quartics built from their roots, and np.roots
    from ntheo_pin.solve.kernels.roots import quartic_real

    rng = np.random.default_rng(5)
    for _ in range(300):
        a = rng.uniform(0.1, 10.0) * rng.choice([-1.0, 1.0])
        for kind in ("4 real", "2 real", "0 real", "biquadratic", "biquadratic 2"):
            if kind == "4 real":
                r = np.sort(rng.uniform(-5.0, 5.0, 4))
                while np.diff(r).min() < 1e-2:
                    r = np.sort(rng.uniform(-5.0, 5.0, 4))
                coef = a * np.poly(r)
            elif kind == "2 real":
                r = np.sort(rng.uniform(-5.0, 5.0, 2))
                w = complex(rng.uniform(-5, 5), rng.uniform(0.1, 5))
                coef = a * np.real(np.poly([r[0], r[1], w, np.conj(w)]))
            elif kind == "0 real":
                w, v = (complex(rng.uniform(-5, 5), rng.uniform(0.1, 5)) for _ in range(2))
                coef = a * np.real(np.poly([w, np.conj(w), v, np.conj(v)]))
                r = np.array([])
            else:  # t^4 + p t^2 + q exactly (r1 = 0: the resolvent's largest root may be p / 2)
                y = np.sort(rng.uniform(0.1, 3.0, 2))
                while y[1] - y[0] < 1e-2:
                    y = np.sort(rng.uniform(0.1, 3.0, 2))
                r = np.sort(np.concatenate([y, -y]))
                coef = a * np.array([1.0, 0.0, -(y @ y), 0.0, (y[0] * y[1]) ** 2])
                if kind == "biquadratic 2":  # roots +-y and +-i w: (t^2 - y^2) (t^2 + w^2)
                    w = rng.uniform(0.1, 3.0)
                    r = np.array([-y[0], y[0]])
                    coef = a * np.array([1.0, 0.0, w * w - y[0] ** 2, 0.0, -((y[0] * w) ** 2)])
            n, *t = quartic_real(*coef)
            assert n == len(r), (kind, n, coef)
            got = np.sort(np.array(t[:n]))
            np.testing.assert_allclose(got, r, atol=1e-6 * (1 + np.abs(r).max(initial=0)))
            if n:  # as close as np.roots (both before polishing)
                ref = np.sort(np.roots(coef).real[np.abs(np.roots(coef).imag) < 1e-6])
                assert np.abs(got - ref).max() <= 1e-6


def test_face_all_numba_fast_path_numpy_agree():
    # face="all": numba (certified fast path + quartic fallback) vs numpy (quartic only)
    rng = np.random.default_rng(52)
    for theo in [Theodolite.paper(), skew_instrument(rng), skew_instrument(rng)]:
        T = log_targets(rng, 5000, theo.vertical.point, 5.0, 1e6)
        a = aim_exact(theo, T, face="all", backend="numba")
        b = aim_exact(theo, T, face="all", backend="numpy")
        assert np.array_equal(a.index, b.index)
        assert np.array_equal(a.status, b.status)
        assert np.array_equal(a.face, b.face)
        assert np.abs(wrap_angle(a.theta - b.theta)).max() <= 1e-12
        for key in ("n_lines", "n_front"):
            assert np.array_equal(a.extra[key], b.extra[key]), key
        np.testing.assert_allclose(a.extra["root_gap"], b.extra["root_gap"], atol=1e-9)


# ----------------------------------------------------------------------------- general face definition
def test_face_of_is_the_general_definition():
    # face_of (two instrument constants) against the direct construction
    # V . ((R1 w2) x w1) on random poses of random skew instruments
    from ntheo_pin.core.kinematics import face_of

    rng = np.random.default_rng(3)
    for theo in [Theodolite.paper()] + [skew_instrument(rng) for _ in range(4)]:
        th = rng.uniform(-np.pi, np.pi, (5000, 2))
        assert np.array_equal(face_of(theo, th), face_ref(theo, th))


@pytest.mark.parametrize("backend", BACKENDS)
def test_far_near_zenith_solutions_are_on_different_faces(paper, backend):
    # Table 1 near the zenith (generating theta2 within 0.03 deg of 0), targets 1 km away:
    # the two solutions have theta2 of the same sign for about half the targets (the
    # literal theta2 rule fails), while the general rule puts one on each face
    rng = np.random.default_rng(14)
    th = np.stack([rng.uniform(-np.pi, np.pi, 400), rng.uniform(-5e-4, 5e-4, 400)], axis=1)
    P, V = paper.forward(th)
    T = P + 1e6 * V
    res = aim_exact(paper, T, face="all", backend=backend)
    assert np.all(res.status == "ok")
    assert np.array_equal(np.bincount(res.index), [2] * 400)
    check_rows(paper, res, 1e-12)
    for f in (1, 2):
        assert np.array_equal(np.sort(res.index[res.face == f]), np.arange(400))
    pos = np.zeros(400, int)
    np.add.at(pos, res.index, res.theta[:, 1] > 0)
    assert np.mean(pos != 1) > 0.3  # the literal rule would not separate these
    for f in (1, 2):
        r = aim_exact(paper, T, face=f, backend=backend)
        assert np.all(r.status == "ok")
        assert np.all(face_ref(paper, r.theta) == f)
        # the paper's iteration, started from the zero-offset estimate, sometimes lands
        # on the other face's solution here (about 1 degree away): not_converged, honestly
        li = aim_linear(paper, T, face=f)
        ok = li.status == "ok"
        assert ok.mean() > 0.9
        assert set(np.unique(li.status)) <= {"ok", "not_converged"}
        assert np.all(face_ref(paper, li.theta[ok]) == f)
        assert np.abs(wrap_angle(li.theta[ok] - r.theta[ok])).max() <= 1e-9


def horizontal_laser() -> Theodolite:
    """An instrument with the laser horizontal at home (docs/example/instruments/horizontal-laser.json)."""
    return Theodolite.from_axes(
        [0, 0, 1], [0, 0, 0], [1, 0, 0], [0, 0, 0], [0, 1, 0], [0, 0, 20.0], unit="mm", name="horizontal-laser"
    )


def test_horizontal_laser_face_all_cli_labels_1_and_2(tmp_path):
    from ntheo_pin.cli import main

    theo = horizontal_laser()
    inst = tmp_path / "hl.json"
    theo.to_json(inst)
    rng = np.random.default_rng(4)
    th = rng.uniform(-np.pi, np.pi, (40, 2))
    th[:, 1] = np.clip(th[:, 1], -1.4, 1.4)  # 10 deg off the face boundary (vertical beam)
    P, V = theo.forward(th)
    T = P + rng.uniform(500.0, 50000.0, 40)[:, None] * V
    src, dst = tmp_path / "t.npy", tmp_path / "o.npy"
    np.save(src, T)
    assert main(["aim", str(src), "--instrument", str(inst), "--face", "all", "-o", str(dst)]) == 0
    out = np.load(dst)
    assert out.shape == (80,)
    assert np.all(out["status"] == "ok")
    for i in range(40):
        assert sorted(out["face"][out["target"] == i].tolist()) == [1, 2]
    theta = np.stack([out["theta1"], out["theta2"]], axis=1)
    assert np.array_equal(face_ref(theo, theta), out["face"])


# ----------------------------------------------------------------------------- origin invariance
def moved(theo, R, shift, unit):
    """The instrument with every axis rotated by R and translated by shift (in ``unit``)."""
    f = theo.metres_per_unit / {"mm": 1e-3, "m": 1.0}[unit]
    ax = [(R @ a.direction, R @ (a.point * f) + shift) for a in (theo.vertical, theo.horizontal, theo.laser)]
    return Theodolite.from_axes(*ax[0], *ax[1], *ax[2], unit=unit, name="moved")


@pytest.mark.parametrize(
    ("unit", "shift", "rotate", "lo_mm", "ad_mm"), [("m", 5e6, False, 2e4, 1e4), ("mm", 1e7, True, 500.0, 100.0)]
)
def test_results_do_not_depend_on_the_origin(unit, shift, rotate, lo_mm, ad_mm):
    # the same instrument and targets, once near the origin and once 5e6 m (unit m) or
    # 1e7 mm away (and rotated): same statuses, angles equal to the input rounding
    rng = np.random.default_rng(71)
    theo0 = skew_instrument(rng)
    if rotate:
        Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        R = Q * np.sign(np.linalg.det(Q))
    else:
        R = np.eye(3)
    s = shift * unit_vec(rng)
    f = 1e-3 if unit == "m" else 1.0  # mm -> unit
    near = moved(theo0, R, np.zeros(3), unit)
    far = moved(theo0, R, s, unit)
    # targets lo_mm .. 1 km from the instrument, >= ad_mm from the vertical axis
    T0 = log_targets(rng, 3000, theo0.vertical.point, lo_mm, 1e6) * f
    Tn, Tf = T0 @ R.T, T0 @ R.T + s
    ad = np.linalg.norm(np.cross(Tn - near.vertical.point, near.vertical.direction), axis=1)
    keep = ad >= ad_mm * f
    Tn, Tf = Tn[keep], Tf[keep]
    # input rounding: |error of Tf and of the far axis points| ~ ulp(shift); theta1's
    # sensitivity ~ 1 / axis distance: <= 1e-10 rad; 1e-9 rad leaves a margin of 10
    assert np.spacing(shift) / (ad_mm * f) <= 1e-10
    for method in ("exact", "linear"):
        for face in (1, 2, "all") if method == "exact" else (1, 2):
            a = aim(near, Tn, face=face, method=method)
            b = aim(far, Tf, face=face, method=method)
            assert np.array_equal(a.status, b.status), (method, face, a.counts(), b.counts())
            assert np.array_equal(a.index, b.index)
            assert np.array_equal(a.face, b.face)
            ok = a.status == "ok"
            assert ok.mean() > 0.9, (method, face, a.counts())
            assert np.abs(wrap_angle(a.theta[ok] - b.theta[ok])).max() <= 1e-9
            assert np.array_equal(b.targets, Tf[b.index])
            # the far solution, checked on the near instrument (forward kinematics, no
            # large coordinates): a valid front solution to the input rounding
            P, V = forward(near, b.theta[ok])
            D = Tn[b.index[ok]] - P
            k = np.einsum("ij,ij->i", D, V)
            assert np.all(k > 0)
            assert np.all(np.linalg.norm(np.cross(D, V), axis=1) <= 1e-9 * k)
            # the reported range and residual are consistent to the rounding of 5e6 m
            np.testing.assert_allclose(b.range[ok], k, rtol=0, atol=1e3 * np.spacing(shift))
            assert np.all(b.residual[ok] <= 1e-9 * b.range[ok])


def unit_vec(rng):
    return unit(rng.normal(size=3))


# ----------------------------------------------------------------------------- nearly parallel axes
@pytest.mark.parametrize("angle", [2e-9, 1e-8, 1e-7, 1e-6, 1e-5])
@pytest.mark.parametrize("backend", BACKENDS)
def test_nearly_parallel_axes_never_nan(angle, backend):
    # docs/example/instruments/near-parallel.json (the validator rejects only < 1e-9 rad)
    theo = Theodolite.from_axes(
        [0, 0, 1], [0, 0, 0], [angle, 0, 1], [0, 0, 10.0], [1, 0, 0.3], [0, 5.0, 10.0], unit="mm"
    )
    from ntheo_pin.core.geometry import instrument_centre

    C = instrument_centre(theo)
    assert np.all(np.isfinite(C))
    assert np.linalg.norm(C) <= 10 * theo.size
    rng = np.random.default_rng(2)
    th = rng.uniform(-np.pi, np.pi, (300, 2))
    P, V = theo.forward(th)
    T = np.concatenate(
        [
            P + rng.uniform(100.0, 1e5, 300)[:, None] * V,  # on a beam
            log_targets(rng, 300, np.zeros(3), 10.0, 1e5),  # anywhere
            [[2000.0, 1500.0, 3000.0], [-4000.0, 2500.0, 1000.0], [0, 0, 500.0]],
        ]
    )
    for face in (1, 2, "all"):
        r = aim_exact(theo, T, face=face, backend=backend)
        for a in (r.theta, r.residual, r.range, r.axis_distance):
            assert np.all(np.isfinite(a))
        assert set(np.unique(r.status)) <= {"ok", "unreachable", "singular"}
        check_rows(theo, r, 1e-9)
        if face == "all":  # a target on a beam has a front solution (the rho ~ 0 quartic kept it)
            assert np.isin(np.arange(300), r.index[r.status == "ok"]).all()
            other = aim_exact(theo, T, face="all", backend="numba" if backend == "numpy" else "numpy")
            assert np.array_equal(r.index, other.index)
            assert np.array_equal(r.status, other.status)
            assert np.array_equal(r.extra["n_lines"], other.extra["n_lines"])
    for face in (1, 2):
        r = aim_linear(theo, T, face=face)
        for a in (r.theta, r.residual, r.range):
            assert np.all(np.isfinite(a))
        check_rows(theo, r, 1e-9)


# ----------------------------------------------------------------------------- horizontal limits
def limited(lo, hi):
    d = Theodolite.paper().to_dict()
    d["horizontal_limits"] = [lo, hi]
    return Theodolite.from_dict(d)


@pytest.mark.parametrize("method", ["exact", "linear"])
def test_horizontal_limits_give_out_of_limits(method):
    # docs/example/instruments/table1-limited.json: Table 1 with horizontal_limits [0.2, 2.0] rad
    lim = limited(0.2, 2.0)
    paper = Theodolite.paper()
    rng = np.random.default_rng(6)
    th = np.stack([rng.uniform(-np.pi, np.pi, 600), rng.uniform(0.05, 3.1, 600)], axis=1)
    P, V = paper.forward(th)
    T = P + rng.uniform(1000.0, 1e5, 600)[:, None] * V
    free = {f: aim(paper, T, face=f, method=method) for f in (1, 2)}
    for f in (1, 2):
        assert np.all(free[f].status == "ok")  # default limits never trigger
        r = aim(lim, T, face=f, method=method)
        t2 = free[f].theta[:, 1]
        inside = (t2 >= 0.2) & (t2 <= 2.0)
        assert np.array_equal(r.status, np.where(inside, "ok", "out_of_limits"))
        # both methods: the best in-limit pointing, face 0, checked against a grid
        assert np.array_equal(r.theta[inside], free[f].theta[inside])
        assert np.array_equal(r.face, np.where(inside, f, 0))
        out = ~inside
        assert np.all((r.theta[out, 1] >= 0.2) & (r.theta[out, 1] <= 2.0))
        assert np.all(r.pointing_error[inside] <= 1e-12)  # the FK angle of an exact hit
        # face 2 lies wholly outside these limits: the best in-limit pointing is then on
        # face 1 (the face-1 solution itself when that is inside: error ~0)
        assert np.all(r.pointing_error[out] > 0) if f == 1 else np.all(r.pointing_error[out] >= 0)
        _check_best_effort_against_grid(lim, T[out][:20], r.theta[out][:20], r.pointing_error[out][:20], (0.2, 2.0))
        if f == 1:
            assert inside.sum() > 100
            assert (~inside).sum() > 100
        else:
            assert not inside.any()
    if method == "exact":
        # "all": the in-limit solutions; one out_of_limits row (best pointing, face 0) for a
        # target without any, as the URDF chain's face="all"
        a = aim(lim, T, face="all")
        every = aim(paper, T, face="all")
        assert np.array_equal(np.bincount(every.index), [2] * 600)
        t2 = every.theta[:, 1]
        n_in = np.bincount(every.index, weights=(t2 >= 0.2) & (t2 <= 2.0), minlength=600)
        assert np.array_equal(np.bincount(a.index, minlength=600), np.maximum(n_in, 1))
        ok = a.status == "ok"
        assert np.all((a.theta[ok, 1] >= 0.2) & (a.theta[ok, 1] <= 2.0))
        out = a.status == "out_of_limits"
        assert np.array_equal(np.sort(a.index[out]), np.flatnonzero(n_in == 0))
        assert np.all(a.face[out] == 0)
        assert np.all(a.pointing_error[out] > 0)
        assert np.all((a.theta[out, 1] >= 0.2) & (a.theta[out, 1] <= 2.0))
        assert set(a.status.tolist()) == {"ok", "out_of_limits"}


def _check_best_effort_against_grid(theo, T, theta, err, lim):
    """Pointing error recomputed by the forward kinematics; no 361 x 201 grid node does better."""
    P, V = theo.forward(theta)
    D = T - P
    e = np.arctan2(np.linalg.norm(np.cross(D, V), axis=1), np.einsum("ij,ij->i", D, V))
    np.testing.assert_allclose(e, err, rtol=0, atol=1e-12)
    g = np.stack(np.meshgrid(np.linspace(-np.pi, np.pi, 361), np.linspace(*lim, 201), indexing="ij"), axis=-1).reshape(
        -1, 2
    )
    Pg, Vg = theo.forward(g)
    for t, ek in zip(T, err):
        Dg = t - Pg
        eg = np.arctan2(np.linalg.norm(np.cross(Dg, Vg), axis=1), np.einsum("ij,ij->i", Dg, Vg))
        assert ek <= eg.min() + 1e-9


def test_limits_beyond_pi_report_theta2_inside():
    # limits (-0.5, 5.5): a face-2 solution theta2 = -1 is reported as 2 pi - 1, still ok
    lim = limited(-0.5, 5.5)
    paper = Theodolite.paper()
    rng = np.random.default_rng(8)
    th = np.stack([rng.uniform(-np.pi, np.pi, 300), rng.uniform(0.3, 2.8, 300)], axis=1)
    P, V = paper.forward(th)
    T = P + 5000.0 * V
    for method in ("exact", "linear"):
        free = aim(paper, T, face=2, method=method)
        r = aim(lim, T, face=2, method=method)
        t2 = free.theta[:, 1]
        want = np.where(t2 < -0.5, t2 + 2 * np.pi, t2)
        inside = want <= 5.5
        assert np.array_equal(r.status, np.where(inside, "ok", "out_of_limits"))
        # out of limits (both methods): the best in-limit pointing (limits.py), face 0
        np.testing.assert_array_equal(r.theta[inside, 1], want[inside])
        assert np.all((r.theta[~inside, 1] >= -0.5) & (r.theta[~inside, 1] <= 5.5))
        assert np.all(r.face[~inside] == 0)
        assert inside.sum() > 100
        assert (~inside).sum() > 10
        assert np.any(r.theta[:, 1] > np.pi)


def test_limits_take_the_faces_other_solution_inside():
    # near the instrument a face can hold two solutions; when the one face=1 picks is
    # outside the limits and the other inside, the other is returned
    paper = Theodolite.paper()
    rng = np.random.default_rng(10)
    T = log_targets(rng, 4000, paper.horizontal.point, 20.0, 60.0)
    a = aim_exact(paper, T, face="all")
    two = [i for i in range(len(T)) if np.count_nonzero((a.index == i) & (a.face == 1)) == 2]
    assert len(two) >= 1
    i = two[0]
    r1 = aim_exact(paper, T[i : i + 1], face=1)
    rows = a.theta[(a.index == i) & (a.face == 1)]
    other = rows[np.abs(wrap_angle(rows[:, 1] - r1.theta[0, 1])).argmax()]
    assert abs(other[1] - r1.theta[0, 1]) > 2e-3
    lim = limited(other[1] - 1e-3, other[1] + 1e-3)
    r = aim_exact(lim, T[i : i + 1], face=1)
    assert r.status[0] == "ok"
    assert np.abs(wrap_angle(r.theta[0] - other)).max() <= 1e-12


def test_non_finite_rows_get_a_status_and_finite_values(paper, monkeypatch):
    # the safety net of aim_exact: whatever a kernel returns, no NaN leaves the solver
    import ntheo_pin.solve.exact as ex

    orig = ex.aim_exact_centred

    def broken(*a, **kw):
        r = orig(*a, **kw)
        r.theta[0] = np.nan
        r.residual[1] = np.inf
        return r

    monkeypatch.setattr(ex, "aim_exact_centred", broken)
    T, _ = table2_grid(paper)
    r = aim_exact(paper, T[:5], face=1)
    assert list(r.status) == ["unreachable"] * 2 + ["ok"] * 3
    assert np.all(np.isfinite(r.theta))
    assert np.all(np.isfinite(r.residual))
    assert np.all(np.isfinite(r.range))
    assert list(r.face) == [0, 0, 1, 1, 1]


# ----------------------------------------------------------------------------- hostile arguments, threads, backends
@pytest.mark.parametrize("method", ["exact", "linear"])
@pytest.mark.parametrize(
    "bad",
    [
        np.array([[1000 + 1j, 2000, 500]]),
        np.array([[True, False, True]]),
        np.array([["1000", "2000", "500"]]),
        np.array([[1000, None, 500]], dtype=object),
        [[1000, "x", 500]],
    ],
    ids=["complex", "bool", "strings", "objects", "mixed_list"],
)
def test_targets_that_are_not_real_numbers_are_refused(paper, method, bad):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a ComplexWarning is not a refusal
        with pytest.raises(SolverError, match="real numbers"):
            paper.aim(bad, method=method)


@pytest.mark.parametrize("method", ["exact", "linear"])
@pytest.mark.parametrize("face", [True, 1.0, np.float64(2.0), "1"])
def test_face_must_be_an_int_or_all(paper, method, face):
    with pytest.raises(SolverError, match="face"):
        paper.aim([[1000.0, 2000.0, 500.0]], face=face, method=method)


@pytest.mark.parametrize("threads", [0, -1, 1.5, True, "2"])
def test_bad_thread_counts_are_refused(paper, threads):
    with pytest.raises(SolverError, match="threads"):
        paper.aim([[1000.0, 2000.0, 500.0]], threads=threads)


def _same(a, b):
    for key in ("theta", "residual", "range", "iterations", "status", "face", "index", "axis_distance", "targets"):
        assert np.array_equal(getattr(a, key), getattr(b, key)), key
    assert a.extra.keys() == b.extra.keys()
    for key in a.extra:
        assert np.array_equal(a.extra[key], b.extra[key]), key


@pytest.mark.parametrize(
    ("method", "face"), [("exact", 1), ("exact", 2), ("exact", "all"), ("linear", 1), ("linear", 2)]
)
def test_results_are_bit_identical_for_any_thread_count(method, face):
    rng = np.random.default_rng(77)
    for theo in [Theodolite.paper(), skew_instrument(rng)]:
        T = log_targets(rng, 9000, theo.vertical.point, 5.0, 1e6)  # several parallel chunks
        one = theo.aim(T, face=face, method=method, threads=1)
        _same(one, theo.aim(T, face=face, method=method, threads=2))
        _same(one, theo.aim(T, face=face, method=method))  # default: every core


def test_compiled_linear_model_equals_the_numpy_reference():
    # same statuses and diagnosis; angles, residuals, ranges to rounding.  Rows that ran
    # into the iteration limit (chaotic iterations far from any solution) may end either
    # way: they are counted, and must be rare
    rng = np.random.default_rng(5)
    limit_rows = 0
    for theo in [
        Theodolite.paper(),
        skew_instrument(rng),
        skew_instrument(rng),
        skew_instrument(rng),
        skew_instrument(rng, 20.0, 300.0),
    ]:
        T = log_targets(rng, 6000, theo.vertical.point, 5.0, 1e6)
        for f in (1, 2):
            a = aim_linear(theo, T, face=f)
            b = aim_linear(theo, T, face=f, backend="numpy")
            wild = (a.iterations >= 40) | (b.iterations >= 40)
            limit_rows += int(np.count_nonzero(wild & (a.status != b.status)))
            same = ~wild
            assert np.array_equal(a.status[same], b.status[same])
            assert np.array_equal(a.face[same], b.face[same])
            assert np.array_equal(a.extra["exact_status"], b.extra["exact_status"])
            assert np.array_equal(a.extra["other_branch"][same], b.extra["other_branch"][same])
            ok = same & (b.status == "ok")
            assert ok.sum() > 1000
            assert np.abs(wrap_angle(a.theta[ok] - b.theta[ok])).max() <= 1e-12
            scale = np.maximum(np.abs(b.range[ok]), theo.size)  # rounding of coordinates ~ size
            assert np.all(np.abs(a.range[ok] - b.range[ok]) <= 1e-12 * scale)
            assert np.all(np.abs(a.residual[ok] - b.residual[ok]) <= 1e-12 * scale)
            assert np.array_equal(a.axis_distance, b.axis_distance) or np.allclose(
                a.axis_distance, b.axis_distance, rtol=1e-13, atol=0
            )
            # without the diagnosis, the iteration's own statuses agree too
            a2 = aim_linear(theo, T, face=f, diagnose=False)
            b2 = aim_linear(theo, T, face=f, diagnose=False, backend="numpy")
            assert np.array_equal(a2.status[same], b2.status[same])
    assert limit_rows <= 10


def test_linear_theta0_and_limits_through_the_compiled_path(paper):
    T, _ = table2_grid(paper)
    start = aim_exact(paper, T).theta + 1e-4
    a = aim_linear(paper, T, theta0=start)
    b = aim_linear(paper, T, theta0=start, backend="numpy")
    assert np.array_equal(a.status, b.status)
    assert np.all(a.status == "ok")
    assert np.abs(wrap_angle(a.theta - b.theta)).max() <= 1e-12


def test_small_calls_return_the_same_as_big_ones(paper):
    T, _ = table2_grid(paper)
    big = paper.aim(T[:10])
    for i in range(10):
        one = paper.aim(T[i])
        assert one.theta.shape == (1, 2)
        assert np.array_equal(one.theta[0], big.theta[i])
        assert one.status[0] == big.status[i]
        assert one.extra["root_gap"][0] == big.extra["root_gap"][i]


def test_the_two_packings_of_the_kernel_constants_agree():
    # solve.exact.kernel_params (numpy, instruments) and solve.lines.line_params (numba, robot
    # chains) pack the same PRM_SIZE constants; the kernels read them without index checks
    from ntheo_pin.solve.exact import kernel_params as _params
    from ntheo_pin.solve.kernels.drivers import aim_face_numba
    from ntheo_pin.solve.kernels.layout import PRM_SIZE
    from ntheo_pin.solve.lines import line_params
    from ntheo_pin.solve.result import RESIDUAL_TOL, SINGULAR_TOL, centred

    rng = np.random.default_rng(15)
    for theo in [Theodolite.paper(), skew_instrument(rng), skew_instrument(rng, 20.0, 300.0)]:
        L = np.array(
            [
                theo.vertical.direction,
                theo.vertical.point,
                theo.horizontal.direction,
                theo.horizontal.point,
                theo.laser.direction,
                theo.laser.point,
            ]
        )
        a, Ca = _params(centred(theo)[0]), centred(theo)[1]
        b, Cb = line_params(L)
        assert a.shape == b.shape == (PRM_SIZE,)
        np.testing.assert_allclose(Cb, Ca, rtol=0, atol=1e-9 * theo.size)
        np.testing.assert_allclose(b, a, rtol=1e-12, atol=1e-12 * theo.size)
    with pytest.raises(ValueError, match="packed constants"):
        aim_face_numba(a[:32].copy(), np.ones((1, 3)), 1, RESIDUAL_TOL, SINGULAR_TOL)
