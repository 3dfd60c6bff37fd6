"""A small ``ntheo aim``: the interpreted kernels for small inputs, and nothing loaded that it does not need.

``--backend auto`` aims an input of at most ``SMALL_INPUT_ROWS`` rows with the compiled
kernels' source run as plain Python and a larger one with the compiled kernels; both must
print the same rows byte for byte, and the angles are checked here against a forward
kinematics written in this file (Rodrigues about each axis line).  The
small CSV reader and writer (plain Python, no pyarrow) must give the bytes and values of
the pyarrow paths.
"""

from __future__ import annotations

import csv
import io
import json
import os
import subprocess
import sys
from importlib.resources import files

import numpy as np
import pytest

from ntheo_pin.cli import aim as cli_aim
from ntheo_pin.cli import main
from ntheo_pin.files import _readers, tables
from ntheo_pin.files.inputs import input_limit, max_input_bytes

#: The paper's Table 1 instrument, as shipped.
PAPER = json.loads((files("ntheo_pin") / "data" / "paper-table1.json").read_text())


def _run(argv, capsys):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def _rows(text: str) -> list[dict]:
    return list(csv.DictReader(io.StringIO(text)))


def _rotate(v: np.ndarray, axis: np.ndarray, point: np.ndarray, angle: float, *, is_point: bool):
    """Rodrigues' rotation of a point (about the line through ``point``) or a direction."""
    k = axis / np.linalg.norm(axis)
    x = v - point if is_point else v
    c, s = np.cos(angle), np.sin(angle)
    y = x * c + np.cross(k, x) * s + k * np.dot(k, x) * (1 - c)
    return y + point if is_point else y


def _miss(theta1: float, theta2: float, target: np.ndarray) -> float:
    """Distance from ``target`` to the beam at (theta1, theta2), and its range sign (> 0 in front)."""
    ax = {
        k: (np.array(PAPER[k]["direction"], float), np.array(PAPER[k]["point"], float))
        for k in ("vertical_axis", "horizontal_axis", "laser_axis")
    }
    (v1, p1), (v2, p2), (vl, pl) = ax["vertical_axis"], ax["horizontal_axis"], ax["laser_axis"]
    # the laser turns about the horizontal axis by theta2, then everything about the vertical
    p = _rotate(_rotate(pl, v2, p2, theta2, is_point=True), v1, p1, theta1, is_point=True)
    d = _rotate(_rotate(vl, v2, p2, theta2, is_point=False), v1, p1, theta1, is_point=False)
    d = d / np.linalg.norm(d)
    w = target - p
    assert np.dot(w, d) > 0, "target behind the beam"
    return float(np.linalg.norm(w - np.dot(w, d) * d))


@pytest.fixture
def targets():
    rng = np.random.default_rng(24)
    return rng.normal(size=(200, 3)) * 3000 + [0, 0, 2000]


def _write_csv(path, T):
    path.write_text("x,y,z\n" + "".join(f"{x!r},{y!r},{z!r}\n" for x, y, z in T.tolist()))
    return path


def test_auto_uses_the_interpreted_kernels_up_to_the_small_size_and_numba_above():
    assert cli_aim.choose_backend("auto", 1) == "python"
    assert cli_aim.choose_backend("auto", cli_aim.SMALL_INPUT_ROWS) == "python"
    assert cli_aim.choose_backend("auto", cli_aim.SMALL_INPUT_ROWS + 1) == "numba"
    assert cli_aim.choose_backend("auto", None) == "numba"  # more than one chunk
    assert cli_aim.choose_backend("numba", 1) == "numba"
    assert cli_aim.choose_backend("numpy", None) == "numpy"


def test_small_and_large_inputs_give_the_same_angles_and_hit_the_targets(tmp_path, targets, capsys, monkeypatch):
    from ntheo_pin.solve import dispatch

    used = []
    real = dispatch.aim
    monkeypatch.setattr(dispatch, "aim", lambda *a, **kw: used.append(kw["backend"]) or real(*a, **kw))
    small = _write_csv(tmp_path / "small.csv", targets[:10])
    large = _write_csv(tmp_path / "large.csv", targets)
    rc1, out1, err1 = _run(["aim", small], capsys)
    rc2, out2, err2 = _run(["aim", large], capsys)
    assert (rc1, rc2) == (0, 0), err1 + err2
    assert used == ["python", "numba"]
    a, b = _rows(out1), _rows(out2)[:10]
    assert a == b  # every column, as printed: the same kernels
    for ra in a:
        assert ra["status"] == "ok"
    for r in a + _rows(out2):
        T = np.array([float(r[c]) for c in "xyz"])
        # 1e-9 mm at ~5 m: a few hundred ulps of the target's coordinates
        assert _miss(float(r["theta1"]), float(r["theta2"]), T) < 1e-9, r


def test_backend_is_refused_for_a_urdf_chain(tmp_path, capsys):
    t = _write_csv(tmp_path / "t.csv", np.array([[1.0, 0.2, 0.3]]))
    rc, _, err = _run(
        ["aim", t, "--urdf", "none.urdf", "--joints", "a", "b", "--frame", "f", "--backend", "numpy"], capsys
    )
    assert rc == 2, err
    assert "--backend" in err, err


def _imports_of_a_one_row_aim(tmp_path) -> set[str]:
    one = _write_csv(tmp_path / "one.csv", np.array([[1000.0, 200.0, 300.0]]))
    code = (
        "import sys; from ntheo_pin.cli.main import main; rc = main(['aim', sys.argv[1], "
        "'-o', sys.argv[2]]); print(' '.join(sorted(sys.modules))); sys.exit(rc)"
    )
    p = subprocess.run(
        [sys.executable, "-c", code, str(one), str(tmp_path / "out.csv")], capture_output=True, text=True, timeout=120
    )
    assert p.returncode == 0, p.stderr
    return set(p.stdout.split())


def test_a_one_row_aim_loads_no_pyarrow_thread_pool_or_urdf_module(tmp_path):
    loaded = _imports_of_a_one_row_aim(tmp_path)
    for name in (
        "pyarrow",
        "concurrent.futures",
        "ntheo_pin.robot.urdf",
        "ntheo_pin.robot.urdf_read",
        "lxml",
        "ntheo_pin.theodolite",
        "yourdfpy",
        "pinocchio",
    ):
        assert name not in loaded, name


def _solver_imports_numba() -> bool:
    p = subprocess.run(
        [sys.executable, "-c", "import sys, ntheo_pin.solve.exact; print('numba' in sys.modules)"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    return p.stdout.strip() == "True"


def test_a_one_row_aim_loads_no_numba(tmp_path):
    assert not _solver_imports_numba()
    loaded = _imports_of_a_one_row_aim(tmp_path)
    assert "numba" not in loaded
    assert "scipy" not in loaded


SPECIAL = np.array(
    [
        np.nan,
        np.inf,
        -np.inf,
        -0.0,
        0.0,
        1e-7,
        1e22,
        1.5,
        1e16,
        1e15,
        123456789.0,
        1e-4,
        3.14e-5,
        2.5e10,
        -1e-300,
        5e-324,
        1.7976931348623157e308,
        0.1,
        1e-10,
        9.999999999999999e9,
        1e10,
        -123.456,
        2.0**53,
        1 / 3,
    ]
)


@pytest.mark.parametrize("zeros", [False, True])
def test_the_small_and_pyarrow_csv_writers_give_the_same_bytes(tmp_path, monkeypatch, zeros):
    x = np.zeros(SPECIAL.size) if zeros else SPECIAL
    cols = {
        "a": x,
        "n": np.arange(x.size) - 5,
        "status": np.array(["ok", "unreachable", "behind"] * 8),
        "b": x[::-1].copy(),
        "flag": np.arange(x.size) % 2 == 0,
    }
    out = {}
    for name, rows in (("small", 10**6), ("pyarrow", 0)):
        monkeypatch.setattr(tables, "SMALL_CSV_ROWS", rows)
        path = tmp_path / f"{name}.csv"
        with tables.TableWriter(path, list(cols)) as w:
            w.write(cols)
        out[name] = path.read_bytes()
    assert out["small"] == out["pyarrow"]
    lines = out["small"].decode().splitlines()
    assert lines[0] == "a,n,status,b,flag"
    assert len(lines) == x.size + 1
    if not zeros:  # every float as repr writes it (independent of both writers)
        assert [ln.split(",")[0] for ln in lines[1:]] == [repr(float(v)) for v in SPECIAL]


def test_the_small_csv_reader_gives_the_values_of_the_pyarrow_path(tmp_path, targets, monkeypatch):
    path = _write_csv(tmp_path / "t.csv", targets)
    assert os.path.getsize(path) <= 64 << 10
    got = {}
    for name, limit in (("exact", 1 << 30), ("pyarrow", 0)):
        monkeypatch.setattr(_readers, "SMALL_BLOCK", limit)
        got[name] = tables.read_table(path, ["x", "y", "z"])
    for c in "xyz":
        np.testing.assert_array_equal(got["exact"][c], got["pyarrow"][c])
        np.testing.assert_array_equal(got["exact"][c], targets[:, "xyz".index(c)])


def test_the_input_limit_is_scoped_not_put_in_the_environment(monkeypatch):
    monkeypatch.delenv("NTHEO_MAX_INPUT_BYTES", raising=False)
    before = max_input_bytes()
    with input_limit(4096):
        assert max_input_bytes() == 4096
        assert "NTHEO_MAX_INPUT_BYTES" not in os.environ
    assert max_input_bytes() == before


def test_max_input_size_limits_a_urdf(tmp_path, capsys):
    from ntheo_pin import Theodolite

    urdf = tmp_path / "t.urdf"
    Theodolite.paper().to_urdf(urdf)
    t = _write_csv(tmp_path / "t.csv", np.array([[1.0, 0.2, 0.3]]))
    size = os.path.getsize(urdf)
    rc, _, err = _run(
        [
            "--max-input-size",
            str(size - 1),
            "aim",
            t,
            "--urdf",
            urdf,
            "--joints",
            "vertical",
            "horizontal",
            "--frame",
            "laser",
        ],
        capsys,
    )
    assert rc == 2, err
    assert "t.urdf" in err, err
    assert "larger than the limit" in err, err
    rc, _, err = _run(
        [
            "--max-input-size",
            str(size),
            "aim",
            t,
            "--urdf",
            urdf,
            "--joints",
            "vertical",
            "horizontal",
            "--frame",
            "laser",
        ],
        capsys,
    )
    assert rc == 0, err


def test_a_one_row_aim_on_an_empty_kernel_cache_compiles_nothing_and_says_nothing(tmp_path):
    one = _write_csv(tmp_path / "one.csv", np.array([[1000.0, 200.0, 300.0]]))
    env = {k: v for k, v in os.environ.items() if not k.startswith("_NTHEO_PIN_")}
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "empty-cache")
    p = subprocess.run(
        [sys.executable, "-m", "ntheo_pin.cli", "aim", str(one)], capture_output=True, text=True, env=env, timeout=120
    )
    assert p.returncode == 0, p.stderr
    assert p.stderr == "", p.stderr
    assert not list((tmp_path / "empty-cache").rglob("*.nbi"))  # no kernel compiled
    assert _rows(p.stdout)[0]["status"] == "ok"


def _console(tmp_path, argv: list[str], prelude: str = "") -> subprocess.CompletedProcess:
    code = (
        f"import atexit, sys, threading, time\n{prelude}\n"
        "atexit.register(lambda: print('exit handler ran', file=sys.stderr))\n"
        f"sys.argv = ['ntheo'] + {argv!r}\n"
        "from ntheo_pin.cli.main import console_main\nconsole_main()\n"
    )
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, timeout=120)


def test_the_console_script_keeps_exit_codes_output_and_exit_handlers(tmp_path):
    _write_csv(tmp_path / "one.csv", np.array([[1000.0, 200.0, 300.0]]))
    p = _console(tmp_path, ["aim", "one.csv"])
    assert p.returncode == 0, p.stderr
    assert len(_rows(p.stdout)) == 1, p.stderr
    assert p.stderr.strip().endswith("exit handler ran"), p.stderr
    p = _console(tmp_path, ["aim", "missing.csv"])
    assert p.returncode == 2, p.stderr
    assert "missing.csv" in p.stderr, p.stderr
    assert "exit handler ran" in p.stderr, p.stderr
    p = _console(tmp_path, ["--help"])
    assert p.returncode == 0, p.stderr
    assert "usage: ntheo" in p.stdout, p.stderr


def test_the_console_script_waits_for_a_thread_still_running(tmp_path):
    _write_csv(tmp_path / "one.csv", np.array([[1000.0, 200.0, 300.0]]))
    late = (
        "def late():\n    time.sleep(0.5)\n    open('late.txt', 'w').write('done')\n"
        "threading.Thread(target=late).start()"
    )
    p = _console(tmp_path, ["aim", "one.csv"], late)
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "late.txt").read_text() == "done"
