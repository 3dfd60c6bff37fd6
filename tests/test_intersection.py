"""Intersection of beams from 2+ stations, its first-order uncertainty, and guidance."""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest
from helpers import random_instrument
from scipy.spatial.transform import Rotation

from ntheo_pin import Theodolite
from ntheo_pin.analysis.intersection import guide, intersect
from ntheo_pin.cli import main
from ntheo_pin.core.units import ARCSEC
from ntheo_pin.errors import SolverError


def station(seed: int, position_mm, unit: str = "mm") -> Theodolite:
    """A random non-orthogonal instrument turned at random and placed at ``position_mm``."""
    rng = np.random.default_rng(seed)
    theo = random_instrument(rng)
    R = Rotation.from_rotvec(rng.normal(scale=0.2, size=3)).as_matrix()  # roughly upright
    t = np.asarray(position_mm, dtype=float)
    ax = [theo.vertical, theo.horizontal, theo.laser]
    s = Theodolite.from_axes(
        *(v for a in ax for v in (R @ a.direction, R @ a.point + t)), unit="mm", name=f"station-{seed}"
    )
    return s if unit == "mm" else s.in_unit(unit)


STATIONS = [station(1, [0, 0, 0]), station(2, [6000, 0, 500]), station(3, [3000, 200, 7000])]


def targets(rng, n):
    """Points in front of all three stations, 3-9 m away, off the vertical axes."""
    return np.column_stack([rng.uniform(1000, 5000, n), rng.uniform(2000, 6000, n), rng.uniform(1500, 5500, n)])


def beam_of(theo, theta):
    P, V = theo.forward(theta)
    return P, V


def dist_to_line(X, P, V):
    D = X - P
    return np.linalg.norm(D - (D * V).sum(-1)[..., None] * V, axis=-1)


def aim_all(stations, T):
    res = guide(stations, T)
    assert res.ok.all()
    return res.theta


# ----------------------------------------------------------------- noise-free
@pytest.mark.parametrize("k", [2, 3])
def test_noise_free_angles_give_the_point_to_1e_9_m(k):
    rng = np.random.default_rng(k)
    st = STATIONS[:k]
    T = targets(rng, 200)
    res = intersect(st, aim_all(st, T))
    assert (res.status == "ok").all()
    err_m = np.linalg.norm(res.point - T, axis=1) * 1e-3
    assert err_m.max() < 1e-9, err_m.max()
    assert res.miss.max() * 1e-3 < 1e-9
    assert res.separation.max() * 1e-3 < 1e-9
    # the same in metres
    st_m = [s.in_unit("m") for s in st]
    res_m = intersect(st_m, aim_all(st_m, T * 1e-3))
    assert np.abs(res_m.point - T * 1e-3).max() < 1e-9


def test_two_skew_beams_give_midpoint_of_common_perpendicular():
    """Independent closest-point formula: miss is half, separation all of the perpendicular."""
    rng = np.random.default_rng(4)
    st = STATIONS[:2]
    th = aim_all(st, targets(rng, 50)) + rng.normal(scale=1e-3, size=(50, 2, 2))
    res = intersect(st, th)
    P1, V1 = beam_of(st[0], th[:, 0])
    P2, V2 = beam_of(st[1], th[:, 1])
    # minimise |P1 + s V1 - P2 - t V2|: 2x2 normal equations solved per row
    for n in range(50):
        M = np.array([[1.0, -V1[n] @ V2[n]], [V1[n] @ V2[n], -1.0]])
        rhs = np.array([(P2[n] - P1[n]) @ V1[n], (P2[n] - P1[n]) @ V2[n]])
        s, t = np.linalg.solve(M, rhs)
        A, B = P1[n] + s * V1[n], P2[n] + t * V2[n]
        np.testing.assert_allclose(res.point[n], (A + B) / 2, atol=1e-8)  # [mm], rounding at 1e4
        assert res.separation[n] == pytest.approx(np.linalg.norm(A - B), rel=1e-9)
        assert res.miss[n] == pytest.approx(np.linalg.norm(A - B) / 2, rel=1e-9)


def test_miss_is_the_largest_distance_from_any_beam_for_three_stations():
    rng = np.random.default_rng(5)
    th = aim_all(STATIONS, targets(rng, 30)) + rng.normal(scale=1e-4, size=(30, 3, 2))
    res = intersect(STATIONS, th)
    d = np.stack([dist_to_line(res.point, *beam_of(s, th[:, k])) for k, s in enumerate(STATIONS)], 1)
    np.testing.assert_allclose(res.miss, d.max(axis=1), rtol=0, atol=1e-9)  # [mm] rounding at 1e4 mm
    # least squares: moving the point increases the sum of squared distances
    for e in np.eye(3):
        for h in (1e-3, -1e-3):
            d2 = np.stack([dist_to_line(res.point + h * e, *beam_of(s, th[:, k])) for k, s in enumerate(STATIONS)], 1)
            assert np.all((d2**2).sum(1) >= (d**2).sum(1))


# ----------------------------------------------------------------- uncertainty
def test_first_order_sensitivity_matches_finite_differences():
    rng = np.random.default_rng(6)
    th = aim_all(STATIONS, targets(rng, 5)) + rng.normal(scale=1e-4, size=(5, 3, 2))
    res = intersect(STATIONS, th, angle_sigma=1.0)
    h = 1e-6  # [rad]
    G = np.empty((5, 3, 6))
    for k in range(3):
        for c in range(2):
            d = np.zeros_like(th)
            d[:, k, c] = h
            G[:, :, 2 * k + c] = (intersect(STATIONS, th + d).point - intersect(STATIONS, th - d).point) / (2 * h)
    cov = np.einsum("nik,njk->nij", G, G)
    # central differences: O(h^2) truncation, rounding ~1e-12 mm / 1e-6 rad relative to ~1e4
    np.testing.assert_allclose(res.covariance, cov, rtol=1e-5, atol=1e-3)


@pytest.mark.parametrize("k", [2, 3])
def test_first_order_std_agrees_with_monte_carlo_within_5_percent(k):
    rng = np.random.default_rng(10 + k)
    st = STATIONS[:k]
    T = targets(rng, 4)
    th = aim_all(st, T)
    sigma = 5 * ARCSEC
    res = intersect(st, th, angle_sigma=sigma)
    n_mc = 20000  # sample std error 1/sqrt(2 n) = 0.5%, well inside 5%
    for i in range(len(T)):
        noisy = th[i][None] + rng.normal(scale=sigma, size=(n_mc, k, 2))
        pts = intersect(st, noisy).point
        mc = pts.std(axis=0)
        np.testing.assert_allclose(res.std[i], mc, rtol=0.05)
        assert res.std_total[i] == pytest.approx(np.sqrt((mc**2).sum()), rel=0.05)


# ----------------------------------------------------------------- conditioning and statuses
def test_parallel_and_nearly_parallel_beams_are_ill_conditioned():
    a = STATIONS[0]
    shifted = Theodolite.from_axes(
        a.vertical.direction,
        a.vertical.point + [1000, 0, 0],
        a.horizontal.direction,
        a.horizontal.point + [1000, 0, 0],
        a.laser.direction,
        a.laser.point + [1000, 0, 0],
        unit="mm",
        name="shifted",
    )
    th = np.array(
        [
            [[0.3, 1.0], [0.3, 1.0]],  # exactly parallel
            [[0.3, 1.0], [0.3 + 2e-4, 1.0]],  # 0.2 mrad apart: below the 1 mrad limit
            [[0.3, 1.0], [0.3 + 0.2, 1.0]],
        ]
    )  # clearly crossing
    res = intersect([a, shifted], th)
    assert list(res.status[:2]) == ["ill_conditioned"] * 2
    assert np.isnan(res.point[:2]).all()
    assert np.isnan(res.std[:2]).all()
    assert np.isfinite(res.separation).all()  # still the distance of the two beams
    assert res.status[2] in ("ok", "behind")


def test_point_behind_a_laser_is_reported():
    rng = np.random.default_rng(7)
    st = STATIONS[:2]
    th = aim_all(st, targets(rng, 3))
    P, V = beam_of(st[1], th[:, 1])
    # station 2 aims at the mirror point behind itself: its beam line still passes the point
    back = guide([st[1]], 2 * P - targets(np.random.default_rng(7), 3))
    th2 = th.copy()
    th2[:, 1] = back.theta[:, 0]
    res = intersect(st, th2)
    assert (res.status == "behind").all()
    assert (res.range[:, 1] < 0).all()


def test_bad_arguments_raise():
    th = np.zeros((2, 2, 2))
    with pytest.raises(SolverError, match="at least 2"):
        intersect(STATIONS[:1], th[:, :1])
    with pytest.raises(SolverError, match="one unit"):
        intersect([STATIONS[0], STATIONS[1].in_unit("m")], th)
    with pytest.raises(SolverError, match="shape"):
        intersect(STATIONS, th)
    th[1, 0, 0] = np.nan
    with pytest.raises(SolverError, match="row 1"):
        intersect(STATIONS[:2], th)


# ----------------------------------------------------------------- command line
def write_station(tmp_path, s, name):
    p = tmp_path / f"{name}.json"
    s.to_json(p)
    return p


def rows(text):
    return list(csv.DictReader(io.StringIO(text)))


def test_cli_guide_then_intersect_round_trip(tmp_path, capsys):
    rng = np.random.default_rng(8)
    T = targets(rng, 6)
    nom = tmp_path / "nominal.csv"
    nom.write_text("x,y,z\n" + "\n".join(",".join(repr(float(v)) for v in t) for t in T) + "\n")
    files = [write_station(tmp_path, s, n) for s, n in zip(STATIONS, "ABC", strict=True)]
    sargs = [a for f in files for a in ("--station", str(f))]
    ang = tmp_path / "angles.csv"
    assert main(["guide", str(nom), *sargs, "-o", str(ang), "--method", "linear"]) == 0
    g = rows(ang.read_text())
    assert [r["status"] for r in g] == ["ok"] * 6
    assert {"theta1_1", "theta2_1", "theta1_3", "theta2_3", "status_2"} <= set(g[0])
    rc = main(["intersect", str(ang), *sargs])
    out = capsys.readouterr().out
    assert rc == 0
    r = rows(out)
    assert list(r[0]) == [
        "x",
        "y",
        "z",
        "miss",
        "separation",
        "std_x",
        "std_y",
        "std_z",
        "std",
        "separation_sigmas",
        "status",
    ]
    P = np.array([[float(x[c]) for c in "xyz"] for x in r])
    assert np.abs(P - T).max() * 1e-3 < 1e-9  # [m]
    # std scales linearly with --angle-sigma; degrees input gives the same points
    deg = tmp_path / "deg.csv"
    assert main(["guide", str(nom), *sargs, "-o", str(deg), "--degrees", "--method", "linear"]) == 0
    out2 = tmp_path / "pts.csv"
    assert main(["intersect", str(deg), *sargs, "--degrees", "--angle-sigma", "2", "-o", str(out2)]) == 0
    r2 = rows(out2.read_text())
    P2 = np.array([[float(x[c]) for c in "xyz"] for x in r2])
    assert np.abs(P2 - T).max() * 1e-3 < 1e-9
    s1 = np.array([float(x["std"]) for x in r])
    s2 = np.array([float(x["std"]) for x in r2])
    np.testing.assert_allclose(s2, 2 * s1, rtol=1e-6)  # first order: exactly linear in sigma


def test_cli_ill_conditioned_rows_exit_3(tmp_path, capsys):
    files = [write_station(tmp_path, STATIONS[0], "A"), write_station(tmp_path, STATIONS[0], "B")]
    ang = tmp_path / "a.csv"
    ang.write_text("theta1_1,theta2_1,theta1_2,theta2_2\n0.3,1.0,0.3,1.0\n")
    out = tmp_path / "o.csv"
    rc = main(["intersect", str(ang), "--station", str(files[0]), "--station", str(files[1]), "-o", str(out)])
    assert rc == 3
    assert rows(out.read_text())[0]["status"] == "ill_conditioned"


def test_cli_guide_singular_target_exit_3(tmp_path, capsys):
    a = STATIONS[0]
    f = write_station(tmp_path, a, "A")
    on_axis = a.vertical.point + 5000.0 * a.vertical.direction
    nom = tmp_path / "n.csv"
    x, y, z = map(float, on_axis)
    nom.write_text(f"x,y,z\n{x!r},{y!r},{z!r}\n3000,4000,3000\n")
    rc = main(["guide", str(nom), "--station", str(f), "--method", "linear"])
    out = capsys.readouterr().out
    assert rc == 3
    assert [r["status"] for r in rows(out)] == ["unreachable", "ok"]  # on the vertical axis: no beam


@pytest.mark.parametrize(
    "kind", ["missing_station_columns", "extra_station_columns", "nan_row", "mixed_units", "one_station", "bad_json"]
)
def test_cli_intersect_bad_input_exit_2_nothing_written(tmp_path, capsys, kind):
    A = write_station(tmp_path, STATIONS[0], "A")
    B = write_station(tmp_path, STATIONS[1], "B")
    C = write_station(tmp_path, STATIONS[2], "C")
    ang = tmp_path / "angles.csv"
    ang.write_text("theta1_1,theta2_1,theta1_2,theta2_2\n0.1,1.0,0.2,1.1\n0.3,1.2,0.4,1.3\n")
    st = [A, B]
    needle = ""
    if kind == "missing_station_columns":
        st = [A, B, C]
        needle = "column 'theta1_3'"
    elif kind == "extra_station_columns":
        ang.write_text("theta1_1,theta2_1,theta1_2,theta2_2,theta1_3,theta2_3\n0.1,1,0.2,1,0.3,1\n")
        needle = "only 2 --station"
    elif kind == "nan_row":
        ang.write_text("theta1_1,theta2_1,theta1_2,theta2_2\n0.1,1.0,0.2,1.1\n0.3,nan,0.4,1.3\n")
        needle = ":3: column 'theta2_1'"
    elif kind == "mixed_units":
        B = tmp_path / "Bm.json"
        STATIONS[1].in_unit("m").to_json(B)
        st = [A, B]
        needle = "one unit"
    elif kind == "one_station":
        st = [A]
        needle = "at least 2"
    elif kind == "bad_json":
        B.write_text('{"name": "b", "unit": "mm"')
        needle = "invalid JSON"
    before = sorted(p.name for p in tmp_path.iterdir())
    out = tmp_path / "out.csv"
    rc = main(["intersect", str(ang), *[a for f in st for a in ("--station", str(f))], "-o", str(out)])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert err.startswith("ntheo: error:"), err
    assert needle in err, err
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_cli_guide_bad_input_exit_2(tmp_path, capsys):
    A = write_station(tmp_path, STATIONS[0], "A")
    Bm = tmp_path / "Bm.json"
    STATIONS[1].in_unit("m").to_json(Bm)
    nom = tmp_path / "n.csv"
    nom.write_text("x,y\n1,2\n")
    out = tmp_path / "o.csv"
    assert main(["guide", str(nom), "--station", str(A), "-o", str(out)]) == 2
    nom.write_text("x,y,z\n1,2,3\n")
    assert main(["guide", str(nom), "--station", str(A), "--station", str(Bm), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "one unit" in err
    assert not out.exists()


# ----------------------------------------------------------------- consistency (QA: beams 1.7 m apart were ok)
def _signed_separation(P1, V1, P2, V2):
    """Independent: closest points by least squares, then (X2 - X1) . unit(V1 x V2)."""
    s, t = np.linalg.lstsq(np.column_stack([V1, -V2]), P2 - P1, rcond=None)[0]
    n = np.cross(V1, V2)
    return float((P2 + t * V2 - P1 - s * V1) @ n / np.linalg.norm(n))


def test_separation_sigma_matches_finite_differences_of_an_independent_separation():
    rng = np.random.default_rng(31)
    st = STATIONS[:2]
    th = aim_all(st, targets(rng, 4)) + rng.normal(scale=2e-5, size=(4, 2, 2))  # skew ~0.1 mm
    sigma = 2 * ARCSEC
    res = intersect(st, th, angle_sigma=sigma, max_sigmas=1e9)
    h = 1e-6  # [rad]; separation is smooth: truncation h^2, rounding 1e-12 mm / 1e-6
    for n in range(4):
        d0 = _signed_separation(*beam_of(st[0], th[n, 0]), *beam_of(st[1], th[n, 1]))
        g = []
        for k in range(2):
            for c in range(2):
                e = np.zeros((2, 2))
                e[k, c] = h
                sp = _signed_separation(*beam_of(st[0], (th[n] + e)[0]), *beam_of(st[1], (th[n] + e)[1]))
                sm = _signed_separation(*beam_of(st[0], (th[n] - e)[0]), *beam_of(st[1], (th[n] - e)[1]))
                g.append((sp - sm) / (2 * h))
        sd = sigma * np.linalg.norm(g)
        assert res.separation_sigmas[n] == pytest.approx(abs(d0) / sd, rel=1e-5)
        assert res.separation[n] == pytest.approx(abs(d0), rel=1e-9)


@pytest.mark.parametrize("k", [2, 3])
def test_separation_sigmas_of_noisy_consistent_angles_are_standard_normal(k):
    """Angles with the stated noise: |d|/sigma_d ~ |N(0,1)| per pair, so few rows exceed 5."""
    rng = np.random.default_rng(40 + k)
    st = STATIONS[:k]
    sigma = 3 * ARCSEC
    T = targets(rng, 1000)
    th = aim_all(st, T) + rng.normal(scale=sigma, size=(1000, k, 2))
    res = intersect(st, th, angle_sigma=sigma)
    z = res.separation_sigmas
    if k == 2:
        # one pair: E z^2 = 1; the sample mean of z^2 over 1000 rows scatters by sqrt(2/1000) = 4.5 %
        assert np.mean(z**2) == pytest.approx(1.0, abs=0.2)
    # P(|N| > 5) = 5.7e-7 per pair: no row of 1000 should be flagged
    assert (res.status == "ok").all()
    # a 20-sigma offset of one beam is flagged
    bad = th.copy()
    bad[:, 1, 1] += 20 * sigma * 3  # several sigma_d on every pair that contains station 2
    assert (intersect(st, bad, angle_sigma=sigma).status == "inconsistent").mean() > 0.9


def test_cli_beams_that_do_not_meet_are_inconsistent_and_exit_3(tmp_path, capsys):
    A = write_station(tmp_path, STATIONS[0], "A")
    B = write_station(tmp_path, STATIONS[1], "B")
    T = np.array([[3000.0, 4000.0, 3000.0], [3000.0, 4000.0, 3000.0]])
    th = aim_all(STATIONS[:2], T)
    # row 2: station B aims at a point 1.7 m away (the QA mismatch)
    th[1, 1] = aim_all(STATIONS[1:2], T[1:2] + [1700.0, 0.0, 0.0])[0, 0]
    ang = tmp_path / "a.csv"
    ang.write_text(
        "theta1_1,theta2_1,theta1_2,theta2_2\n"
        + "".join(",".join(repr(float(x)) for x in row.ravel()) + "\n" for row in th)
    )
    rc = main(["intersect", str(ang), "--station", str(A), "--station", str(B)])
    r = rows(capsys.readouterr().out)
    assert rc == 3
    assert [x["status"] for x in r] == ["ok", "inconsistent"]
    assert float(r[1]["separation_sigmas"]) > 1e3
    assert float(r[0]["separation_sigmas"]) < 1e-3
    # a threshold above the offset lets it through; a bad threshold is exit 2
    assert main(["intersect", str(ang), "--station", str(A), "--station", str(B), "--max-sigmas", "1e9"]) == 0
    capsys.readouterr()
    assert main(["intersect", str(ang), "--station", str(A), "--station", str(B), "--max-sigmas", "0"]) == 2
