"""Smoke-run scripts/bench_gaze.py --quick so the benchmark cannot rot (times are not asserted)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

pytest.importorskip("pink")
SCRIPT = Path(__file__).resolve().parent.parent / "scripts" / "bench_gaze.py"


def test_bench_gaze_quick_prints_both_tables(capsys):
    spec = importlib.util.spec_from_file_location("bench_gaze", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.main(["--quick"]) == 0
    out = capsys.readouterr().out
    assert "shared" in out
    for robot in ("talos", "tiago"):
        rows = [ln for ln in out.splitlines() if ln.startswith(robot) and "steps median" in ln]
        assert len(rows) == 2, out
        assert all(" 4/4 " in ln for ln in rows), rows  # every target reached
    for label in (
        "pink step, LookAtTask + feet",
        "pink step, FrameTask + feet",
        "LookAtTask error + Jacobian",
        "FrameTask error + Jacobian",
    ):
        assert label in out
