"""The ``ntheo`` command line: outputs, exit codes and malformed input."""

from __future__ import annotations

import csv
import io
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from ntheo_pin import Theodolite
from ntheo_pin.cli import main


def run(argv, capsys):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def parse_csv(text):
    rows = list(csv.DictReader(io.StringIO(text)))
    assert rows, text
    return rows


@pytest.fixture
def targets_csv(tmp_path):
    p = tmp_path / "targets.csv"
    p.write_text("x,y,z\n1000,2000,3000\n-2500.5,800,1200\n4000,-300,-6000\n")
    return p


def test_aim_writes_required_columns_with_round_trip_floats(tmp_path, targets_csv, capsys):
    rc, out, err = run(["aim", targets_csv, "--method", "linear"], capsys)
    assert rc == 0, err
    rows = parse_csv(out)
    for c in ["x", "y", "z", "theta1", "theta2", "residual", "range", "iterations", "status"]:
        assert c in rows[0]
    T = np.array([[float(r[c]) for c in "xyz"] for r in rows])
    ref = Theodolite.paper().aim(T, method="linear")  # --backend auto (interpreted kernels): the compiled results
    th = np.array([[float(r["theta1"]), float(r["theta2"])] for r in rows])
    np.testing.assert_array_equal(th, ref.theta)  # repr floats: bit-exact round trip
    assert [r["status"] for r in rows] == ["ok"] * 3


def test_aim_output_file_and_degrees(tmp_path, targets_csv, capsys):
    out_rad = tmp_path / "rad.csv"
    out_deg = tmp_path / "deg.csv"
    assert run(["aim", targets_csv, "-o", out_rad, "--method", "linear"], capsys)[0] == 0
    assert run(["aim", targets_csv, "-o", out_deg, "--degrees", "--method", "linear"], capsys)[0] == 0
    r = parse_csv(out_rad.read_text())
    d = parse_csv(out_deg.read_text())
    for a, b in zip(r, d, strict=True):
        assert abs(np.rad2deg(float(a["theta1"])) - float(b["theta1"])) < 1e-12


def test_aim_exit_3_when_some_target_not_ok(tmp_path, capsys):
    p = tmp_path / "t.csv"
    p.write_text("x,y,z\n1000,2000,3000\n0,5000,0\n")  # second: on the vertical axis, no beam there
    o = tmp_path / "o.csv"
    rc, out, err = run(["aim", p, "-o", o, "--method", "linear"], capsys)
    assert rc == 3
    rows = parse_csv(o.read_text())
    assert [r["status"] for r in rows] == ["ok", "unreachable"]
    assert all(np.isfinite(float(r["theta1"])) for r in rows)


@pytest.mark.parametrize(
    ("content", "line", "words"),
    [
        ("x,y\n1,2\n", 1, "missing column"),
        ("x,y,z\n1,2,3\n4,five,6\n", 3, "'five' is not a number"),
        ("", 1, "empty"),
        ("x,y,z\n", 2, "no data rows"),
        ("x,y,z\n1,2,3\n4,5\n", 3, "fields"),
        ("x,y,z\n1,2,nan\n", 2, "not a finite number"),
    ],
)
def test_malformed_csv_exits_2_naming_the_line_and_writes_nothing(tmp_path, capsys, content, line, words):
    p = tmp_path / "bad.csv"
    p.write_text(content)
    o = tmp_path / "out.csv"
    rc, out, err = run(["aim", p, "-o", o], capsys)
    assert rc == 2
    assert f"{p}:{line}:" in err
    assert words in err
    assert not o.exists()
    assert out == ""
    assert [f for f in os.listdir(tmp_path) if f.startswith(".tmp")] == []


def test_bad_instrument_exits_2_naming_field(tmp_path, targets_csv, capsys):
    d = Theodolite.paper().to_dict()
    d["laser_axis"]["direction"] = [0, 0, 0]
    inst = tmp_path / "i.json"
    inst.write_text(json.dumps(d, indent=1))
    o = tmp_path / "o.csv"
    rc, out, err = run(["aim", targets_csv, "--instrument", inst, "-o", o], capsys)
    assert rc == 2
    assert "laser_axis.direction" in err
    assert str(inst) in err
    assert not o.exists()


def test_forward_command_matches_api(tmp_path, capsys):
    p = tmp_path / "a.csv"
    p.write_text("theta1,theta2\n0,0\n0.5,1.2\n-3,-0.4\n")
    rc, out, err = run(["forward", p], capsys)
    assert rc == 0, err
    rows = parse_csv(out)
    th = np.array([[float(r["theta1"]), float(r["theta2"])] for r in rows])
    P, V = Theodolite.paper().forward(th)
    got_P = np.array([[float(r[c]) for c in ("px", "py", "pz")] for r in rows])
    got_V = np.array([[float(r[c]) for c in ("vx", "vy", "vz")] for r in rows])
    np.testing.assert_array_equal(got_P, P)
    np.testing.assert_array_equal(got_V, V)


def test_forward_degrees(tmp_path, capsys):
    p = tmp_path / "a.csv"
    p.write_text("theta1,theta2\n90,45\n")
    rc, out, _ = run(["forward", p, "--degrees"], capsys)
    rows = parse_csv(out)
    P, V = Theodolite.paper().forward(np.deg2rad([90.0, 45.0]))
    assert float(rows[0]["theta1"]) == 90.0
    np.testing.assert_allclose(float(rows[0]["vx"]), V[0], atol=1e-15)


def test_npy_in_and_out(tmp_path, capsys):
    rng = np.random.default_rng(0)
    T = rng.normal(size=(50, 3)) * 3000 + [0, 0, 5000]
    src = tmp_path / "t.npy"
    np.save(src, T)
    dst = tmp_path / "o.npy"
    rc, _, err = run(["aim", src, "-o", dst, "--method", "linear"], capsys)
    assert rc in (0, 3), err
    out = np.load(dst)
    np.testing.assert_array_equal(out["x"], T[:, 0])
    ref = Theodolite.paper().aim(T, method="linear")  # --backend auto (interpreted kernels): the compiled results
    np.testing.assert_array_equal(out["theta2"], ref.theta[:, 1])
    assert list(out["status"]) == list(ref.status)


def test_reproduce_prints_paper_and_ours(capsys):
    rc, out, err = run(["reproduce", "--method", "linear"], capsys)
    assert rc == 0, err
    assert "paper (Table 2)" in out
    assert "5.95e-11" in out
    assert "ours, linear" in out


def test_console_script_entry_point(targets_csv):
    exe = os.path.join(os.path.dirname(sys.executable), "ntheo")
    if not os.path.exists(exe):
        pytest.skip("console script not installed in this environment")
    p = subprocess.run(
        [exe, "aim", str(targets_csv), "--method", "linear"], capture_output=True, text=True, timeout=120
    )
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith("target,x,y,z,")
    p = subprocess.run([exe, "aim", "/nonexistent.csv"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2
    assert "/nonexistent.csv" in p.stderr
