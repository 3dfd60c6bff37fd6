"""``ntheo track`` / ``ntheo trace``: columns, exit codes, located errors, nothing half-written."""

from __future__ import annotations

import csv
import os

import numpy as np
import pytest

from ntheo_pin.cli import main
from ntheo_pin.viz.robot import example_robot_data_share

pytest.importorskip("ruckig")
pytest.importorskip("toppra")

COLUMNS = ["t", "theta1", "theta2", "dtheta1", "dtheta2", "pointing_error", "status"]
LIMITS = ["--v-max", "1", "--a-max", "2", "--j-max", "20"]


def write_rows(path, header, rows):
    with open(path, "w", newline="") as f:
        f.write(",".join(header) + "\n")
        for r in rows:
            f.write(",".join(repr(float(x)) for x in r) + "\n")


def read_rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def targets(tmp_path, n=200, dt=0.01):
    t = np.arange(n) * dt
    T = np.stack([5000 * np.cos(0.3 * t), 1000 + 0 * t, 5000 * np.sin(0.3 * t)], axis=1)
    p = tmp_path / "targets.csv"
    write_rows(p, ["t", "x", "y", "z"], np.column_stack([t, T]))
    return p, t, T


def test_track_writes_the_columns_and_exits_3_while_slewing(tmp_path, capsys):
    p, t, _ = targets(tmp_path)
    out = tmp_path / "traj.csv"
    assert main(["track", str(p), *LIMITS, "-o", str(out)]) == 3  # starts at rest, away from it
    rows = read_rows(out)
    assert list(rows[0]) == COLUMNS
    assert len(rows) == len(t)
    assert {r["status"] for r in rows} == {"slewing", "tracking"}
    assert rows[-1]["status"] == "tracking"
    assert float(rows[-1]["pointing_error"]) <= 1e-9
    assert "samples not tracking" in capsys.readouterr().err
    np.testing.assert_array_equal([float(r["t"]) for r in rows], t)  # round-trip floats


def test_track_of_an_urdf_chain_and_npy_output(tmp_path):
    share = example_robot_data_share()
    if share is None:
        pytest.skip("example-robot-data is not installed")
    urdf = os.path.join(share, "example-robot-data", "robots", "tiago_description", "robots", "tiago.urdf")
    t = np.arange(150) * 0.01
    T = np.stack([2.0 + 0 * t, 0.3 * np.sin(t), 1.0 + 0 * t], axis=1)
    p = tmp_path / "t.csv"
    write_rows(p, ["t", "x", "y", "z"], np.column_stack([t, T]))
    out = tmp_path / "traj.npy"
    code = main(
        [
            "track",
            str(p),
            "--urdf",
            urdf,
            "--joints",
            "head_1_joint",
            "head_2_joint",
            "--frame",
            "xtion_rgb_optical_frame",
            "--axis",
            "z",
            "--a-max",
            "3",
            "--j-max",
            "30",
            "-o",
            str(out),
        ]
    )
    assert code in (0, 3)
    a = np.load(out)
    assert list(a.dtype.names) == COLUMNS
    assert len(a) == len(t)
    assert np.abs(a["dtheta1"]).max() <= 3.0 * (1 + 1e-6)  # the URDF's velocity limit
    assert a["status"][-1] == "tracking"


def test_trace_of_a_path_exits_0_when_every_sample_is_on_it(tmp_path):
    p = tmp_path / "path.csv"
    write_rows(p, ["x", "y", "z"], [[-500, 500, 5000], [500, 500, 5000], [500, 1500, 5000]])
    out = tmp_path / "traj.csv"
    assert main(["trace", str(p), "--speed", "500", "--v-max", "1", "--a-max", "2", "-o", str(out)]) == 0
    rows = read_rows(out)
    assert {r["status"] for r in rows} == {"tracking"}
    assert float(rows[0]["t"]) == 0.0
    assert float(rows[-1]["dtheta1"]) == pytest.approx(0, abs=1e-9)


@pytest.mark.parametrize(
    ("content", "match"),
    [
        ("t,x,y,z\n0,1000,0,0\n0,1000,0,1\n", r"targets\.csv:3: column 't': t = 0\.0 is not after"),
        ("t,x,y,z\n0,1000,0,0\n1,1000,zero,1\n", r"targets\.csv:3: column 'y'"),
        ("t,x,y\n0,1000,0\n", r"targets\.csv.*'z'"),
    ],
)
def test_track_errors_name_file_line_and_field_and_write_nothing(tmp_path, capsys, content, match):
    p = tmp_path / "targets.csv"
    p.write_text(content)
    out = tmp_path / "traj.csv"
    assert main(["track", str(p), *LIMITS, "-o", str(out)]) == 2
    assert not out.exists()
    import re

    assert re.search(match, capsys.readouterr().err)


def test_missing_limits_are_a_clear_error(tmp_path, capsys):
    p, _, _ = targets(tmp_path, n=5)
    assert main(["track", str(p), "--a-max", "2", "--j-max", "20"]) == 2
    assert "--v-max is required for an instrument" in capsys.readouterr().err
    assert main(["track", str(p), "--v-max", "1", "2", "3", "--a-max", "2", "--j-max", "20"]) == 2
    assert "--v-max takes one value or two" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("command", "options", "said"),
    [
        ("track", ["--v-max", "1"], "--a-max is required for an instrument"),
        ("track", ["--v-max", "1", "--a-max", "2"], "--j-max is required for an instrument"),
        (
            "track",
            ["--v-max", "-1", "--a-max", "2", "--j-max", "20"],
            "--v-max must be positive and finite, got [-1.0, -1.0]",
        ),
        ("track", ["--v-max", "1", "2", "--a-max", "0", "--j-max", "20"], "--a-max must be positive"),
        ("trace", ["--speed", "0", "--v-max", "1", "--a-max", "2"], "--speed must be a positive number"),
        ("trace", ["--speed", "10", "--v-max", "1", "--a-max", "2", "--dt", "0"], "--dt must be a positive number"),
        (
            "trace",
            ["--speed", "10", "--v-max", "1", "--a-max", "2", "--spacing", "-1"],
            "--spacing must be a positive length",
        ),
    ],
)
def test_limit_and_speed_errors_name_the_options(tmp_path, capsys, command, options, said):
    """The command line's messages say its options, not the Python parameters."""
    if command == "track":
        p, _, _ = targets(tmp_path, n=5)
    else:
        p = tmp_path / "wall.csv"
        write_rows(p, ["x", "y", "z"], [[1000.0, 0.0, 0.0], [1000.0, 0.0, 100.0]])
    out = tmp_path / "traj.csv"
    assert main([command, str(p), *options, "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert said in err, err
    for python_name in ("v_max", "a_max", "j_max", "beam_speed"):
        assert python_name not in err, err
    assert not out.exists()


def test_the_python_api_keeps_its_parameter_names():
    from ntheo_pin import Theodolite
    from ntheo_pin.errors import SolverError
    from ntheo_pin.track import trace, track

    with pytest.raises(SolverError, match=r"^a_max is required"):
        track(Theodolite.paper(), [0.0, 0.01], [[1000.0, 0, 0], [1000.0, 0, 1]], v_max=1.0)
    with pytest.raises(SolverError, match=r"^beam_speed must be a positive number"):
        trace(Theodolite.paper(), [[1000.0, 0, 0], [1000.0, 0, 100]], 0.0, v_max=1.0, a_max=2.0)


def test_bench_track_quick_runs(capsys):
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location(
        "bench_track", Path(__file__).resolve().parent.parent / "scripts" / "bench_track.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.main(["--quick"]) in (0, 3)  # numbers are not asserted on shared machines
    out = capsys.readouterr().out
    assert "paper instrument: Tracker.update" in out
    assert "machine load after" in out
    assert "trace, 1 m square" in out
