"""Smoke-run the thin scripts in scripts/ so they cannot rot."""

from __future__ import annotations

import importlib.util
from pathlib import Path

SCRIPTS = Path(__file__).resolve().parent.parent / "scripts"


def load(name):
    spec = importlib.util.spec_from_file_location(name, SCRIPTS / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_reproduce_table2_script(capsys):
    rc = load("reproduce_table2").main(["--method", "linear"])
    out = capsys.readouterr().out
    assert rc == 0
    assert "3060/3060 ok" in out
