"""``make docs``: the pdoc API reference builds with no warning and no rendering problem."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

pytest.importorskip("pdoc")
SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "build_api_docs.py"


def _load():
    spec = importlib.util.spec_from_file_location("build_api_docs", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_api_reference_builds_without_problems(tmp_path, capsys):
    mod = _load()
    assert mod.main(["-o", str(tmp_path / "api")]) == 0, capsys.readouterr().out
    out = capsys.readouterr().out
    assert "0 problem(s)" in out
    for page in (
        "ntheo_pin.html",
        "ntheo_pin/theodolite.html",
        "ntheo_pin/solve/exact.html",
        "ntheo_pin/cli/examples.html",
    ):
        assert (tmp_path / "api" / page).is_file(), page
    assert "_kernels" not in {p.stem for p in (tmp_path / "api").rglob("*.html")}


def test_the_check_finds_what_pdoc_renders_silently_wrong(tmp_path, monkeypatch, capsys):
    pkg = tmp_path / "probe"
    pkg.mkdir()
    (pkg / "__init__.py").write_text('''"""Probe.

Example::

    x = 1
"""


def f(a):
    """Sum.

    Args:
        a: ``a very long
            literal`` broken over two lines.
    """


def g():
    """See :func:`probe.missing`."""
''')
    monkeypatch.syspath_prepend(str(tmp_path))
    mod = _load()
    assert mod.main(["-o", str(tmp_path / "api"), "probe"]) == 1
    out = capsys.readouterr().out
    assert "literal-block marker" in out, out
    assert "raw ``" in out, out
    assert "3 problem(s)" in out, out
    sys.modules.pop("probe", None)
