"""The documentation's pictures come from the commands their pages show (scripts/make_pictures.py).

No picture is made here (Chromium and the robot pages take minutes): the test checks
that every ``docs/*.png`` has a maker, that every command the maker runs is written
on the picture's page, and that the pictures stay small.
"""

from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def load_maker():
    spec = importlib.util.spec_from_file_location("make_pictures", ROOT / "scripts" / "make_pictures.py")
    assert spec is not None
    assert spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


PICTURES = load_maker().PICTURES


def flat(text: str) -> str:
    """Shell continuations joined and runs of white space made one space."""
    return re.sub(r"\s+", " ", text.replace("\\\n", " "))


def shown(command: str) -> str:
    """The part of a maker's command that the page shows."""
    command = command.removesuffix(" || test $? -eq 3")
    m = re.fullmatch(r"python -c '(.*)'", command, re.S)
    return flat(m.group(1)).strip() if m else flat(command)


def test_every_picture_of_the_docs_has_a_maker():
    assert sorted(p.stem for p in (ROOT / "docs").glob("*.png")) == sorted(PICTURES)


@pytest.mark.parametrize("name", sorted(PICTURES))
def test_every_command_of_a_picture_is_on_its_page(name):
    pic = PICTURES[name]
    page = flat((ROOT / pic.page).read_text(encoding="utf-8"))
    assert f"{name}.png" in page, f"{pic.page} does not name {name}.png"
    for command in pic.commands:
        if command.startswith("ntheo examples "):  # the sample files every page starts from
            continue
        assert shown(command) in page, f"{pic.page} does not show: {command}"
    assert re.search(rf"make_pictures\.py [\w ]*\b{name}\b", page), (
        f"{pic.page} does not say which command makes {name}.png"
    )


@pytest.mark.parametrize("name", sorted(PICTURES))
def test_pictures_are_small(name):
    assert (ROOT / "docs" / f"{name}.png").stat().st_size < 300_000
