"""Smoke-run scripts/bench.py --quick so the benchmark cannot rot (numbers are not asserted)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

SCRIPT = Path(__file__).resolve().parent.parent / "scripts" / "bench.py"


def load():
    spec = importlib.util.spec_from_file_location("bench", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_bench_quick_prints_the_table(capsys):
    rc = load().main(["--quick", "-n", "300", "--pin-subset", "5", "--no-cli"])
    out = capsys.readouterr().out
    assert rc == 0
    for label in ("exact (theo.aim)", "exact numpy backend", "linear (eq. 24)", "pinocchio loop", "ikpy"):
        assert sum(ln[8:30].strip() == label for ln in out.splitlines()) == 2, label
    # fixed-width table: method [8:30], targets [30:40], failures [75:85]
    rows = [ln for ln in out.splitlines() if ln.startswith(("table2", "random"))]
    solved = [ln for ln in rows if "skipped" not in ln]
    # 4 methods x 2 data sets, plus ikpy's 2 rows when it is installed (else "skipped")
    assert len(solved) == (10 if load().ikpy_available() else 8)
    for ln in solved:  # on-beam targets at 0.5..100 m: no solver may fail
        assert int(ln[30:40]) > 0, ln
        assert int(ln[75:85]) == 0, ln


def test_pinocchio_loop_matches_exact(paper):
    bench = load()
    from ntheo_pin.robot.model import InstrumentModel

    T, th = bench.random_targets(paper, 8, seed=3)
    im = InstrumentModel.from_theodolite(paper)
    pth, pst = bench.pinocchio_loop(paper, im, T)
    ex = paper.aim(T, face=1, method="exact")
    assert np.all(pst == "ok")
    assert np.all(ex.status == "ok")
    # independent Gauss-Newton through Pinocchio's kinematics: 1e-10 rad (both at machine precision,
    # Pinocchio's model is the URDF text round trip of the instrument)
    assert np.abs(bench.wrap_angle(pth - ex.theta)).max() <= 1e-10
    assert np.abs(bench.wrap_angle(pth - th)).max() <= 1e-10


def test_cli_seconds_runs_ntheo_aim_on_npy():
    bench = load()
    T = np.array([[1000.0, 2000.0, 3000.0], [-500.0, 100.0, 4000.0]])
    assert bench.cli_seconds(T, 1) > 0


def test_ikpy_loop_matches_exact(paper):
    # ikpy's orientation-only IK iterated to the fixed point T on the beam (scripts/bench.py)
    pytest.importorskip("ikpy")
    bench = load()
    T, th = bench.random_targets(paper, 6, seed=4)
    ith, ist = bench.ikpy_loop(paper, bench.ikpy_chain(paper), T)
    ex = paper.aim(T, face=1, method="exact")
    assert np.all(ist == "ok")
    assert np.all(ex.status == "ok")
    # ikpy's forward kinematics is its own (URDF text, metres): 1e-10 rad as for Pinocchio
    assert np.abs(bench.wrap_angle(ith - ex.theta)).max() <= 1e-10
    assert np.abs(bench.wrap_angle(ith - th)).max() <= 1e-10


def test_bench_sweep_prints_every_instrument_and_target_set(capsys):
    spec = importlib.util.spec_from_file_location("bench_sweep", SCRIPT.parent / "bench_sweep.py")
    sweep = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(sweep)
    assert sweep.main(["-n", "300", "--rounds", "1"]) == 0
    rows = [ln.split() for ln in capsys.readouterr().out.splitlines()[2:]]
    assert len(rows) == len(sweep.INSTRUMENTS) * len(sweep.TARGET_SETS)
    assert {r[2] for r in rows} == {name for name, _, _ in sweep.TARGET_SETS}
    for r in rows:  # the paper's instrument and the skewed ones: most rows reach their target
        assert float(r[-1].rstrip("%")) > 50.0, r
    # the skewed instruments are what they say: axes sin(tilt) from orthogonal, points offset apart
    theo = sweep.skewed(20.0, 300.0)
    assert abs(theo.vertical.direction @ theo.horizontal.direction) == pytest.approx(np.sin(np.deg2rad(20.0)), rel=0.02)
    assert np.linalg.norm(theo.horizontal.point - sweep.skewed(0.0, 0.0).horizontal.point) == pytest.approx(300.0)
