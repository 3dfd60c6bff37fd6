"""Every ``ntheo`` command's help states its exit codes, and every option its help and default."""

from __future__ import annotations

import argparse

import pytest

from ntheo_pin.cli.main import COMMANDS, build_parser


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


SUB = _subparsers()


def test_every_command_module_has_a_parser():
    assert len(SUB) == len(COMMANDS)


@pytest.mark.parametrize("name", sorted(SUB))
def test_help_states_the_exit_codes(name):
    text = SUB[name].description or ""
    assert "Exit codes: 0 " in text, text
    assert "2 unusable input" in text, text


@pytest.mark.parametrize("name", sorted(SUB))
def test_every_option_has_a_help_text_with_its_default(name):
    missing = []
    for action in SUB[name]._actions:
        if isinstance(action, argparse._HelpAction) or not action.option_strings:
            continue
        text = action.help or ""
        ok = bool(text) if action.required else "default" in text
        if not ok:
            missing.append(f"{'/'.join(action.option_strings)}: {text!r}")
    assert not missing, missing


def test_reproduce_table_rows_line_up_with_the_header(capsys):
    import re

    from ntheo_pin.cli.main import main

    assert main(["reproduce", "--method", "exact"]) == 0
    lines = capsys.readouterr().out.splitlines()
    header = lines[1]
    ends = [m.end() for m in re.finditer(r"theta\d (mean|RMSE)|max \|err\|", header)]
    for row in lines[2:]:
        got = [m.end() for m in re.finditer(r"-?\d\.\d+e[-+]\d+", row)]
        assert got, (row, ends)
        assert set(got) <= set(ends), (row, ends)
    assert lines[-1].endswith("[3060/3060 ok, max 1 iteration]")


def _module_sources(name: str) -> str:
    """The source of the command's module (and of the helper modules it runs, view's trajectory)."""
    import importlib
    import pathlib

    cli_main = importlib.import_module("ntheo_pin.cli.main")
    module = cli_main._SHARED.get(name, (name, ""))[0].replace("-", "_")
    folder = pathlib.Path(cli_main.__file__).parent
    files = [folder / f"{module}.py"] + sorted(folder.glob(f"{module}_*.py"))
    return "".join(f.read_text(encoding="utf-8") for f in files)


def _options(name: str) -> set[str]:
    return {o for a in SUB[name]._actions for o in a.option_strings}


@pytest.mark.parametrize("name", sorted(SUB))
def test_exit_3_is_stated_with_quiet_where_it_can_happen(name):
    text = " ".join((SUB[name].description or "").split())
    can_exit_3 = "EXIT_NOT_OK" in _module_sources(name)  # read from the source, not the help
    if can_exit_3:
        assert "; 3 " in text, text
        assert "unless --quiet" in text, text
        assert "--quiet" in _options(name)
    else:
        assert "; 3 " not in text, text
        assert "Never 3" in text, text
        assert "(not used)" not in text


@pytest.mark.parametrize("name", ["error-map", "experiment", "view", "reproduce", "demo"])
def test_commands_that_gained_quiet_print_their_summary_through_report(name):
    src = _module_sources(name)
    assert "report_summary(" in src or "report_not_ok(" in src
