"""Accuracy simulation: error model, analytic derivatives, first order vs Monte Carlo, experiment, map."""

from __future__ import annotations

import csv
import io
import json
import math
import subprocess
import sys

import numpy as np
import pytest
from helpers import random_instrument

from ntheo_pin import Theodolite
from ntheo_pin.analysis import accuracy as A
from ntheo_pin.analysis import errormap as M
from ntheo_pin.analysis import paper as PAPER
from ntheo_pin.analysis.error_model import SOURCES, ErrorModel, ErrorModelError
from ntheo_pin.cli import main
from ntheo_pin.core.geometry import instrument_centre, line_foot
from ntheo_pin.core.kinematics import aim_residual, wrap_angle
from ntheo_pin.errors import SolverError, line_of
from ntheo_pin.viz.plots import plot_error_map

# Targets at 2..9 m in different directions, away from the zenith singularity [mm].
TARGETS_MM = np.array(
    [
        [2000.0, 1500.0, 3000.0],
        [-4000.0, 2500.0, 1000.0],
        [500.0, 8000.0, -2500.0],
        [-1500.0, -1000.0, -6000.0],
        [7000.0, 300.0, 0.0],
    ]
)


def run(argv, capsys):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


# ----------------------------------------------------------------------------- error model
def test_paper_model_holds_the_papers_figures_and_converts_units():
    m = ErrorModel.paper()
    assert m.turntable_arcsec == (3.0, 3.0)
    assert m.turntable_distribution == "uniform"
    assert (m.tracker_a_um, m.tracker_b_um_per_m) == (7.5, 3.0)
    # uniform +-a -> sigma a / sqrt(3); exact arithmetic up to rounding (1e-15 relative)
    assert np.allclose(m.turntable_sigma(), 3.0 * math.pi / 648000 / math.sqrt(3), rtol=1e-15)
    assert np.isclose(m.point_sigma("tracker", 2.0), (7.5 + 6.0) * 1e-6 / math.sqrt(3), rtol=1e-15)
    s = m.axis_sigma(1e-3)  # mm instrument: 15 um -> 0.015 mm; gaussian: sigma = value
    assert np.isclose(s[10], 0.015, rtol=1e-15)
    assert np.isclose(s[8], 2.5e-6, rtol=1e-15)


def test_error_model_round_trips_through_its_dict():
    m = ErrorModel.paper()
    assert ErrorModel.from_dict(json.loads(json.dumps(m.to_dict()))) == m


def test_only_keeps_one_source():
    m = ErrorModel.paper()
    t = m.only("laser_axis")
    assert t.turntable_arcsec == (0.0, 0.0)
    assert t.tracker_a_um == 0.0
    assert t.psd_a_um == 0.0
    assert t.axis_direction_urad == (0.0, 0.0, 2.5)
    assert t.axis_point_um == (0.0, 0.0, 15.0)
    with pytest.raises(ErrorModelError, match="unknown error source"):
        m.only("wind")


@pytest.mark.parametrize(
    ("text", "field", "words"),
    [
        ('{"turntable": {"theta1_arcsec": 3}, "wind": 1}', "wind", "unknown key"),
        ('{"tracker": {"a_um": 7.5, "c_um": 1}}', "tracker.c_um", "unknown key"),
        ('{"axes": {"laser_axis": {"direction_urad": 1, "pointum": 2}}}', "axes.laser_axis.pointum", "unknown key"),
        ('{"tracker": {"a_um": -7.5}}', "tracker.a_um", ">= 0"),
        ('{"axes": {"vertical_axis": {"point_um": -1e-9}}}', "axes.vertical_axis.point_um", ">= 0"),
        ('{"turntable": {"theta2_arcsec": "3"}}', "turntable.theta2_arcsec", "must be a number"),
        ('{"turntable": {"theta2_arcsec": true}}', "turntable.theta2_arcsec", "must be a number"),
        ('{"psd": {"a_um": [1]}}', "psd.a_um", "must be a number"),
        ('{"psd": {"a_um": NaN}}', "psd.a_um", "NaN"),
        ('{"psd": {"distribution": "triangular"}}', "psd.distribution", "unknown distribution"),
        ('{"tracker": 7.5}', "tracker", "JSON object"),
        ('{"comment": 3}', "comment", "string"),
    ],
)
def test_bad_error_model_is_rejected_naming_field_and_file(tmp_path, text, field, words):
    p = write(tmp_path, "model.json", "\n" + text + "\n")
    with pytest.raises(ErrorModelError) as ei:
        ErrorModel.from_json(p)
    msg = str(ei.value)
    assert ei.value.field == field
    assert f"'{field}'" in msg
    assert str(p) in msg
    assert words in msg
    assert ei.value.line == 2  # the text starts on line 2 of the file


def test_invalid_json_and_top_level_type_are_rejected(tmp_path):
    with pytest.raises(ErrorModelError, match=r"model.json:2: invalid JSON"):
        ErrorModel.from_json(write(tmp_path, "model.json", '{\n "tracker": }'))
    with pytest.raises(ErrorModelError, match="must be a JSON object"):
        ErrorModel.from_json(write(tmp_path, "list.json", "[1, 2]"))
    with pytest.raises(ErrorModelError, match="cannot read"):
        ErrorModel.from_json(tmp_path / "missing.json")


# JSON text with known line numbers for the line_of tests: "a_um" stands under both
# sections, so the search must start at the parent key; "bxum" precedes "b.um",
# so an unescaped "." would match the wrong key.
_LINE_TEXT = """{
  "comment": "tracker and psd",
  "tracker": {
    "a_um": 7.5
  },
  "psd": {"distribution": "uniform",
    "a_um": 10.0,
    "bxum": 0.0,
    "b.um": 1.0
  }
}"""


@pytest.mark.parametrize(
    ("path", "line"),
    [
        ([], 1),  # top level
        (["tracker"], 3),
        (["tracker", "a_um"], 4),
        (["psd", "a_um"], 7),  # the second "a_um", not the tracker's
        (["psd", "b.um"], 9),  # regex metacharacters are taken literally
        (["psd", "distribution"], 6),
        (["psd", "missing"], 6),  # missing key: the deepest present one
        (["missing", "a_um"], 1),  # missing section: the top level
        (["comment"], 2),
    ],
)
def test_line_of_finds_keys_and_falls_back_to_the_deepest_present(path, line):
    assert line_of(_LINE_TEXT, path) == line
    assert line_of(_LINE_TEXT, tuple(path)) == line
    assert line_of("", path) is None
    assert line_of(None, path) is None


def test_top_level_error_model_error_gives_line_1(tmp_path):
    # line_of's top-level fallback (as in instrument.py): a non-object file is at line 1
    with pytest.raises(ErrorModelError) as ei:
        ErrorModel.from_json(write(tmp_path, "list.json", "\n[1, 2]"))
    assert ei.value.line == 1
    assert ei.value.field is None
    assert "list.json:1:" in str(ei.value)


# ----------------------------------------------------------------------------- module layout
def test_importing_the_package_and_errormap_does_not_import_matplotlib():
    code = (
        "import sys, ntheo_pin, ntheo_pin.analysis.errormap, ntheo_pin.analysis.accuracy as a; "
        "print(sorted(m for m in sys.modules if m.split('.')[0] == 'matplotlib'))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


# ----------------------------------------------------------------------------- derivatives
def _instruments():
    return [Theodolite.paper(), random_instrument(np.random.default_rng(7), 10.0, 80.0)]


def _shift_axis(theo, i, kind, n, h):
    """theo with axis i turned about its point (direction + h n) or moved by h n."""
    axes = [theo.vertical, theo.horizontal, theo.laser]
    args = []
    for j, ax in enumerate(axes):
        d, p = ax.direction.copy(), ax.point.copy()
        if j == i:
            if kind == "dir":
                d = d + h * n
            else:
                p = p + h * n
        args += [d, p]
    return Theodolite.from_axes(*args, unit=theo.unit)


@pytest.mark.parametrize("theo", _instruments(), ids=["paper", "random"])
def test_residual_derivatives_match_central_differences(theo):
    T = TARGETS_MM
    th = theo.aim(T).theta
    s = A.sensitivities(theo, th, T)
    # dr/dT: step 1e-3 mm; r is linear in T so the difference is exact up to rounding
    for k in range(3):
        e = np.zeros(3)
        e[k] = 1e-3
        fd = (aim_residual(theo, th, T + e) - aim_residual(theo, th, T - e)) / 2e-3
        np.testing.assert_allclose(s.M_T[:, :, k], fd, atol=1e-9)
    # dr/dp: directions stepped 1e-6 rad, points 1e-4 mm.  Truncation error of the
    # central difference ~ h^2 |r'''| with |r'''| ~ range: 1e-12 * 1e4 = 1e-8 (direction);
    # rounding ~ 1e-16 * 1e4 / 1e-6 = 1e-6 mm/rad against columns of size ~1e4.
    for i, (n1, n2) in enumerate(A.axis_bases(theo)):
        for j, n in enumerate((n1, n2)):
            for kind, h, col in (("dir", 1e-6, 4 * i + j), ("pt", 1e-4, 4 * i + 2 + j)):
                rp = aim_residual(_shift_axis(theo, i, kind, n, h), th, T)
                rm = aim_residual(_shift_axis(theo, i, kind, n, -h), th, T)
                fd = (rp - rm) / (2 * h)
                scale = max(1.0, float(np.abs(fd).max()))
                np.testing.assert_allclose(s.M_p[:, :, col], fd, atol=1e-8 * scale, err_msg=f"axis {i} {kind} {j}")


@pytest.mark.parametrize("theo", _instruments(), ids=["paper", "random"])
def test_implicit_function_theorem_matches_re_aiming(theo):
    """J^+ dr/dp and J^+ dr/dT against central differences of the solved angles (theo.aim)."""
    T = TARGETS_MM
    th = theo.aim(T).theta
    s = A.sensitivities(theo, th, T)
    H = s.J_pinv @ s.M_p
    G = s.J_pinv @ s.M_T
    # aim converges to ~1e-15 rad; with h = 1e-6 the difference quotient carries ~1e-9
    # rounding, truncation h^2 ~ 1e-12: compare at 1e-7 of the largest entry.
    for i, (n1, _) in enumerate(A.axis_bases(theo)):
        for kind, h, col in (("dir", 1e-6, 4 * i), ("pt", 1e-3, 4 * i + 2)):
            tp = _shift_axis(theo, i, kind, n1, h).aim(T).theta
            tm = _shift_axis(theo, i, kind, n1, -h).aim(T).theta
            fd = (tp - tm) / (2 * h)
            np.testing.assert_allclose(H[:, :, col], fd, atol=1e-6 * max(1e-3, np.abs(fd).max()))
    for k in range(3):
        e = np.zeros(3)
        e[k] = 1e-2
        fd = (theo.aim(T + e).theta - theo.aim(T - e).theta) / 2e-2
        np.testing.assert_allclose(G[:, :, k], fd, atol=1e-6 * np.abs(fd).max())


def test_batched_solver_matches_aim_on_a_perturbed_instrument():
    theo = Theodolite.paper()
    cal = A.perturbed_instrument(theo, ErrorModel.paper(), seed=5)
    T = TARGETS_MM
    th = A.solve_params(A.nominal_params(cal), T, theo.aim(T).theta)
    np.testing.assert_allclose(wrap_angle(th), cal.aim(T).theta, atol=1e-13)  # both converged


# ----------------------------------------------------------------------------- first order vs MC
SAMPLES = 10_000
# Sampling error of a standard deviation from n = 1e4 samples is ~1/sqrt(2n) = 0.7 %
# (less for uniform draws); the 5 % band of the issue is > 6 of those.
TOL = 0.05


@pytest.mark.parametrize("source", SOURCES + ("all",))
def test_first_order_angle_std_matches_monte_carlo(source):
    theo = Theodolite.paper()
    m = ErrorModel.paper() if source == "all" else ErrorModel.paper().only(source)
    cov = A.angle_covariance(theo, m, TARGETS_MM)["all"]
    fo = np.sqrt(cov[:, [0, 1], [0, 1]])
    mc = A.monte_carlo_angles(theo, m, TARGETS_MM, SAMPLES, seed=12345).std(axis=0)
    assert np.all(fo > 0)
    np.testing.assert_allclose(mc / fo, 1.0, atol=TOL)


@pytest.mark.parametrize("source", [s for s in SOURCES if s != "psd"] + ["all"])
def test_first_order_miss_distance_matches_monte_carlo(source):
    theo = Theodolite.paper()
    m = ErrorModel.paper() if source == "all" else ErrorModel.paper().only(source)
    cov = A.pointing_covariance(theo, m, TARGETS_MM)["all"]
    fo = np.sqrt(np.trace(cov, axis1=1, axis2=2))
    miss = A.monte_carlo_pointing(theo, m, TARGETS_MM, SAMPLES, seed=777)
    mc = np.sqrt(((miss - miss.mean(axis=0)) ** 2).sum(-1).mean(axis=0))
    np.testing.assert_allclose(mc / fo, 1.0, atol=TOL)


def test_psd_does_not_enter_pointing_and_sources_add_up():
    theo = Theodolite.paper()
    pc = A.pointing_covariance(theo, ErrorModel.paper(), TARGETS_MM)
    assert np.all(pc["psd"] == 0.0)
    np.testing.assert_allclose(pc["all"], sum(pc[s] for s in SOURCES), rtol=1e-14)


def test_vertical_axis_error_vanishes_at_theta1_zero():
    """Rotation by theta1 = 0 about any axis is the identity: its calibration cannot matter."""
    theo = Theodolite.paper()
    P, V = theo.forward(np.array([[0.0, 1.2]]))
    T = P + 5000.0 * V
    out = M.error_map(theo, ErrorModel.paper(), T)
    assert out["status"][0] == "ok"
    assert out["miss_um_vertical_axis"][0] < 1e-6  # 1e-6 um: rounding only
    assert out["miss_um_horizontal_axis"][0] > 10.0  # the other axis still matters


# ----------------------------------------------------------------------------- experiment
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_experiment_with_zero_errors_reproduces_the_readings(seed):
    r = PAPER.simulate_experiment(Theodolite.paper(), ErrorModel.zero(), 300, seed)
    assert np.all(r.status == "ok")
    # 1e-12 mrad = 1e-15 rad: a few ulp of pi (4.4e-16 rad); the solver converges quadratically
    assert np.abs(r.error_mrad).max() <= 1e-12


def test_experiment_with_the_papers_figures_is_of_the_order_of_table_3():
    theo = Theodolite.paper()
    rep = PAPER.experiment_report(theo, ErrorModel.paper(), n_targets=100, seed=0)
    assert rep["ok"] == rep["n"] == 100
    for i, paper_rmse in ((1, 0.021), (2, 0.016)):
        rmse = rep[f"theta{i}"]["rmse_mrad"]
        # honest broad band: a factor 10 either way of Table 3
        assert paper_rmse / 10 < rmse < paper_rmse * 10, rmse
        assert paper_rmse / 10 < rep[f"theta{i}"]["predicted_rmse_mrad"] < paper_rmse * 10
    # turntable alone: computed minus reading is minus the reading error, uniform +-3"
    # -> RMSE 3"/sqrt(3) = 0.0084 mrad; 100 samples give ~5 % scatter, 20 % band
    for i in (1, 2):
        assert rep["budget"]["turntable"][f"theta{i}_rmse_mrad"] == pytest.approx(
            3 * math.pi / 648000 / math.sqrt(3) * 1e3, rel=0.2
        )
    assert set(rep["budget"]) == set(SOURCES)


def test_experiment_errors_are_the_sum_of_the_single_source_errors():
    """Same seeded streams per source and a linear model: e_all = sum of e_source to 2nd order."""
    theo = Theodolite.paper()
    m = ErrorModel.paper()
    full = PAPER.simulate_experiment(theo, m, 50, seed=9).error_mrad
    parts = sum(PAPER.simulate_experiment(theo, m.only(s), 50, seed=9).error_mrad for s in SOURCES)
    # second-order terms ~ (1e-5 rad)^2 relative: 1e-3 of the largest error is generous
    np.testing.assert_allclose(full, parts, atol=1e-3 * np.abs(full).max())


def test_experiment_rejects_bad_arguments():
    with pytest.raises(ErrorModelError, match=">= 1"):
        PAPER.simulate_experiment(Theodolite.paper(), ErrorModel.zero(), 0)


# ----------------------------------------------------------------------------- grids and plot
def test_sphere_grid_geometry():
    theo = Theodolite.paper()
    T, az, el = M.sphere_grid(theo, 5000.0, (-180, 180, -60, 60), (13, 7))
    d = T - instrument_centre(theo)
    np.testing.assert_allclose(np.linalg.norm(d, axis=-1), 5000.0, rtol=1e-14)
    elev = np.degrees(np.arcsin(d @ theo.vertical.direction / 5000.0))
    np.testing.assert_allclose(elev, np.broadcast_to(el[:, None], elev.shape), atol=1e-9)


def test_plot_returns_png_with_masked_cells():
    u = np.linspace(0, 1, 5)
    v = np.linspace(0, 2, 4)
    vals = np.outer(v, u)
    vals[0, 0] = np.nan
    png = plot_error_map(
        u, v, vals, quantity="miss_um", xlabel="x [mm]", ylabel="z [mm]", title="t", instrument_uv=(0.5, 1.0)
    )
    assert png[:8] == b"\x89PNG\r\n\x1a\n"


# ----------------------------------------------------------------------------- CLI
def test_cli_experiment_json_shape(capsys):
    rc, out, err = run(["experiment", "--targets", "20", "--seed", "3", "--json"], capsys)
    assert rc == 0, err
    d = json.loads(out)
    for k in ("theta1", "theta2"):
        assert set(d[k]) >= {"mean_mrad", "rmse_mrad"}
        assert all(isinstance(d[k][x], float) for x in ("mean_mrad", "rmse_mrad"))
    assert set(d["budget"]) == set(SOURCES)
    for b in d["budget"].values():
        assert set(b) >= {"theta1_rmse_mrad", "theta2_rmse_mrad"}
    # same seed -> same numbers
    rc2, out2, _ = run(["experiment", "--targets", "20", "--seed", "3", "--json"], capsys)
    assert json.loads(out2)["theta1"] == d["theta1"]


def test_cli_experiment_text_table(capsys):
    rc, out, err = run(["experiment", "--targets", "10"], capsys)
    assert rc == 0, err
    assert "paper Table 3, RMSE" in out
    assert "turntable" in out
    assert "laser_axis" in out


@pytest.mark.parametrize("text", ['{"tracker": {"a_um": -1}}', '{"foo": 1}', "{"])
def test_cli_experiment_bad_model_exits_2(tmp_path, capsys, text):
    p = write(tmp_path, "m.json", text)
    rc, out, err = run(["experiment", "--error-model", p], capsys)
    assert rc == 2
    assert out == ""
    assert "ntheo: error:" in err
    assert "m.json" in err


def test_cli_experiment_bad_targets_exit_2(capsys):
    with pytest.raises(SystemExit) as ei:
        main(["experiment", "--targets", "0"])
    assert ei.value.code == 2


def test_cli_error_map_writes_png_and_csv(tmp_path, capsys):
    png, out_csv = tmp_path / "map.png", tmp_path / "map.csv"
    rc, out, err = run(
        [
            "error-map",
            "--plane",
            "z=5000",
            "--resolution",
            "9",
            "7",
            "--mc-check",
            "2",
            "--mc-samples",
            "400",
            "-o",
            png,
            "--csv",
            out_csv,
        ],
        capsys,
    )
    assert rc == 0, err
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rows = list(csv.DictReader(io.StringIO(out_csv.read_text())))
    assert len(rows) == 63
    assert {r["status"] for r in rows} == {"ok"}
    assert all(float(r["z"]) == 5000.0 and float(r["miss_um"]) > 0 for r in rows)
    assert out.count("MC check") == 2
    # 400 samples: ~4 % scatter of an RMS; the spot checks must agree within 20 %
    ratios = [float(line.rsplit("ratio", 1)[1]) for line in out.splitlines() if "ratio" in line]
    assert all(abs(r - 1) < 0.2 for r in ratios)


def test_cli_error_map_sphere_default(tmp_path, capsys):
    png = tmp_path / "s.png"
    rc, out, err = run(["error-map", "--resolution", "12", "6", "--mc-check", "0", "-o", png], capsys)
    assert rc == 0, err
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "sphere of radius 5000 mm" in out


@pytest.mark.parametrize(
    "extra",
    [
        ["--plane", "w=3"],
        ["--plane", "z=abc"],
        ["--plane", "z=5000", "--extent", "1", "0", "0", "1"],
        ["--plane", "z=5000", "--resolution", "1"],
        ["--sphere", "-5"],
        ["--error-model", "BAD"],
    ],
)
def test_cli_error_map_bad_input_exits_2_and_writes_nothing(tmp_path, capsys, extra):
    bad = write(tmp_path, "bad.json", '{"axes": {"vertical_axis": {"direction_urad": -3}}}')
    extra = [str(bad) if x == "BAD" else x for x in extra]
    png, out_csv = tmp_path / "map.png", tmp_path / "map.csv"
    rc, out, err = run(["error-map", *extra, "-o", png, "--csv", out_csv], capsys)
    assert rc == 2
    assert "ntheo: error:" in err
    assert not png.exists()
    assert not out_csv.exists()


def test_cli_error_map_missing_output_directory_exits_2(tmp_path, capsys):
    rc, out, err = run(["error-map", "-o", tmp_path / "nope" / "map.png"], capsys)
    assert rc == 2
    assert "does not exist" in err


# ----------------------------------------------------------------------------- QA fixes
def _moved(theo, R, t):
    """theo after the rigid motion x -> R x + t (independent construction from the axes)."""
    ax = [theo.vertical, theo.horizontal, theo.laser]
    return Theodolite.from_axes(
        *(v for a in ax for v in (R @ a.direction, R @ a.point + t)), unit=theo.unit, name=theo.name
    )


def _rotation(rotvec):
    from scipy.spatial.transform import Rotation

    return Rotation.from_rotvec(rotvec).as_matrix()


def test_line_foot_matches_least_squares_and_survives_near_parallel_lines():
    rng = np.random.default_rng(3)
    for _ in range(20):
        wa, wb = (v / np.linalg.norm(v) for v in rng.normal(size=(2, 3)))
        pa, pb = rng.normal(scale=100.0, size=(2, 3))
        # independent: minimise |pa + s wa - pb - t wb| by least squares in (s, t)
        s, _t = np.linalg.lstsq(np.column_stack([wa, -wb]), pb - pa, rcond=None)[0]
        np.testing.assert_allclose(line_foot(wa, pa, wb, pb), pa + s * wa, atol=1e-9)
    # 1e-8 rad apart: 1 - c*c rounds to 0 (the QA ZeroDivisionError); |wb x wa|^2 does not.
    # Lines through a common point: the foot is that point (1e-6 mm: 1e-16 / 1e-8 rounding
    # amplification on a 10 mm offset).
    wa = np.array([1e-8, 0.0, 1.0]) / math.hypot(1e-8, 1.0)
    foot = line_foot(wa, np.array([0.0, 0.0, 10.0]), np.array([0.0, 0.0, 1.0]), np.zeros(3))
    assert np.all(np.isfinite(foot))
    assert abs(foot[0]) < 1e-6
    assert abs(foot[1]) < 1e-6


def _nearpar(angle):
    return Theodolite.from_axes(
        [0, 0, 1], [0, 0, 0], [angle, 0, 1], [0, 0, 10], [1, 0, 0.3], [0, 5, 10], unit="mm", name="qa"
    )


def test_nearly_parallel_axes_raise_a_clear_instrument_error():
    from ntheo_pin.errors import InstrumentError

    theo = _nearpar(1e-8)  # the QA file nearpar_1e-08.json
    for call in (
        lambda: PAPER.simulate_experiment(theo, ErrorModel.paper(), 5),
        lambda: M.error_map(theo, ErrorModel.paper(), TARGETS_MM),
        lambda: A.distance_m(theo, TARGETS_MM),
    ):
        with pytest.raises(InstrumentError, match="parallel") as ei:
            call()
        assert ei.value.field == "horizontal_axis.direction"
    # just above the limit the centre is finite (no exception)
    assert np.all(np.isfinite(A.distance_m(_nearpar(1e-5), TARGETS_MM)))


def test_cli_nearly_parallel_axes_exit_2_without_traceback(tmp_path, capsys):
    inst = tmp_path / "np.json"
    _nearpar(1e-8).to_json(inst)
    rc, out, err = run(["experiment", "--instrument", inst, "--targets", "5"], capsys)
    assert rc == 2
    assert "parallel" in err
    assert "Traceback" not in err
    png = tmp_path / "np.png"
    rc, out, err = run(["error-map", "--instrument", inst, "-o", png, "--resolution", "5", "--mc-check", "0"], capsys)
    assert rc == 2
    assert "parallel" in err
    assert "Traceback" not in err
    assert not png.exists()


def test_results_are_invariant_under_a_rigid_motion_of_the_set_up():
    """Rotate and shift instrument and targets together: budget and map unchanged.

    QA: a 1e4 mm shift changed the predicted tracker RMSE 0.0042 -> 0.0121 mrad.
    Tolerance: coordinates ~1e4 mm carry ~1e-12 mm rounding against errors of
    ~1e-2 mm, so 1e-7 relative is far above rounding and far below any effect.
    """
    theo = Theodolite.paper()
    R = _rotation([0.4, -1.1, 0.7])
    t = np.array([1e4, -3e3, 5e3])
    moved = _moved(theo, R, t)
    model = ErrorModel.paper()
    a = PAPER.experiment_report(theo, model, n_targets=30, seed=4)
    b = PAPER.experiment_report(moved, model, n_targets=30, seed=4)
    assert a["ok"] == b["ok"] == 30
    for key in ("theta1", "theta2"):
        for stat in ("mean_mrad", "rmse_mrad", "predicted_rmse_mrad"):
            assert b[key][stat] == pytest.approx(a[key][stat], rel=1e-7, abs=1e-12), (key, stat)
    for src in SOURCES:
        for k, v in a["budget"][src].items():
            if isinstance(v, float):
                assert b["budget"][src][k] == pytest.approx(v, rel=1e-7, abs=1e-12), (src, k)
    # the tracker term alone, for a pure shift (the QA case)
    shifted = _moved(theo, np.eye(3), np.array([1e4, 0.0, 0.0]))
    ca = A.angle_covariance(theo, model.only("tracker"), TARGETS_MM)["all"]
    cb = A.angle_covariance(shifted, model.only("tracker"), TARGETS_MM + [1e4, 0, 0])["all"]
    np.testing.assert_allclose(cb, ca, rtol=1e-7)
    ma = M.error_map(theo, model, TARGETS_MM)
    mb = M.error_map(moved, model, TARGETS_MM @ R.T + t)
    for k in ("miss_um", "theta1_urad", "theta2_urad", "miss_um_tracker"):
        np.testing.assert_allclose(mb[k], ma[k], rtol=1e-7)


def test_tracker_distance_is_measured_from_the_instrument_centre():
    """sigma(d) = a + b d with d from C: an independent recomputation of one target."""
    theo = _moved(Theodolite.paper(), np.eye(3), np.array([0.0, 0.0, 2e4]))
    model = ErrorModel(tracker_a_um=0.0, tracker_b_um_per_m=10.0, tracker_distribution="gaussian")
    T = TARGETS_MM[:1] + [0.0, 0.0, 2e4]
    C = theo.horizontal.point  # paper: horizontal axis through 0 meets the vertical
    d_m = np.linalg.norm(T[0] - C) * 1e-3  # within 0.081 mm of the vertical axis
    s = A.sensitivities(theo, theo.aim(T).theta, T)
    G = s.J_pinv[0] @ s.M_T[0]
    expect = G @ G.T * (10.0 * d_m * 1e-6 / 1e-3) ** 2
    got = A.angle_covariance(theo, model, T)["tracker"][0]
    np.testing.assert_allclose(got, expect, rtol=1e-3)  # C vs the 0.081 mm-off foot: 1e-5 of d


HLASER = dict(v1=[0, 0, 1], p1=[0, 0, 0], v2=[1, 0, 0], p2=[0, 0, 0], vl=[0, 1, 0], pl=[0, 0, 20])


def _hlaser():
    h = HLASER
    return Theodolite.from_axes(
        h["v1"], h["p1"], h["v2"], h["p2"], h["vl"], h["pl"], unit="mm", name="horizontal-laser"
    )


def test_experiment_on_a_horizontal_laser_compares_angles_on_the_same_branch():
    """QA: laser horizontal at home gave RMSE 2084 mrad (other branch); now the readings' branch."""
    theo = _hlaser()
    r0 = PAPER.simulate_experiment(theo, ErrorModel.zero(), 100, seed=0)
    assert np.all(r0.status == "ok")
    assert np.abs(r0.error_mrad).max() <= 1e-12  # a few ulp, as for the paper
    r = PAPER.simulate_experiment(theo, ErrorModel.paper(), 100, seed=0)
    assert np.all(r.status == "ok")
    st = r.stats()
    for i in (1, 2):
        # same order as the first-order prediction (factor 3: 100 targets, a few near the
        # zenith dominate theta1), nowhere near the 1e3 mrad of a branch mix-up
        pred = st[f"theta{i}"]["predicted_rmse_mrad"]
        assert pred / 3 < st[f"theta{i}"]["rmse_mrad"] < 3 * pred
    # independent: every front solution (exact all-branch solver); ours is the one
    # nearest the readings, to solver precision
    ex = r.calibrated.aim(r.measured, face="all", method="exact")
    for n in range(len(r.targets)):
        rows = np.flatnonzero((ex.index == n) & ex.ok)
        d = np.abs(wrap_angle(ex.theta[rows] - r.readings[n])).max(axis=1)
        best = ex.theta[rows[int(np.argmin(d))]]
        assert np.abs(wrap_angle(best - r.computed[n])).max() < 1e-9


def test_solve_rows_flags_back_solutions_and_jumps_and_solve_params_raises():
    theo = Theodolite.paper()
    th = theo.aim(TARGETS_MM).theta
    P, V = theo.forward(th)
    prm = A.nominal_params(theo)
    # the same beam line, point 3 m behind the laser: residual 0 at th, but k < 0
    behind = P - 3000.0 * V
    _, st = A.solve_rows(prm, behind, th)
    assert list(st) == ["behind"] * len(th)
    with pytest.raises(SolverError, match="behind"):
        A.solve_params(prm, behind, th)
    # a start 0.5 rad off: the iteration ends > max_jump from it -> not counted
    start = th + 0.5
    sol, st = A.solve_rows(prm, TARGETS_MM, start)
    assert np.all(st != "ok")
    sol, st = A.solve_rows(prm, TARGETS_MM, start, max_jump=10.0)
    ok = st == "ok"
    # where accepted it is a true solution (residual ~0, in front): independent check
    r = aim_residual(theo, sol[ok], TARGETS_MM[ok])
    assert np.abs(r).max() < 1e-6
    _, st = A.solve_rows(prm, TARGETS_MM, th + 1e-4)  # near start: ok, same branch
    assert np.all(st == "ok")


def test_cli_experiment_with_unaimable_targets_says_so_and_exits_3(tmp_path, capsys):
    # a 3 m PSD error on spots 2-10 m away: many spots land where the readings' branch
    # has no front solution nearby
    m = write(tmp_path, "huge.json", '{"psd": {"distribution": "gaussian", "a_um": 3e6}}')
    rc, out, err = run(["experiment", "--error-model", m, "--targets", "10", "--json"], capsys)
    assert rc == 3
    d = json.loads(out)
    assert d["ok"] < d["n"]
    assert not d["all_ok"]
    assert sum(v for k, v in d["status_counts"].items() if k != "ok") == d["n"] - d["ok"]
    assert "ntheo: warning: run with all sources:" in err
    assert "could not be computed" in err


def test_source_covariance_reads_by_name_and_sums_the_sources():
    theo = Theodolite.paper()
    cov = A.angle_covariance(theo, ErrorModel.paper(), TARGETS_MM)
    assert list(cov) == list(SOURCES) + ["all"]
    assert cov["all"] is cov.total
    parts = sum(getattr(cov, k) for k in SOURCES)
    np.testing.assert_allclose(cov.total, parts, rtol=1e-15, atol=0)
    with pytest.raises(KeyError, match="unknown error source 'laser'"):
        cov["laser"]
