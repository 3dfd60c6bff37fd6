"""``ntheo examples DIR``: the sample inputs of the documentation, shipped in the package."""

from __future__ import annotations

from pathlib import Path

import pytest

from ntheo_pin.cli.examples import example_files
from ntheo_pin.cli.main import main

ROOT = Path(__file__).resolve().parents[1]


def test_examples_writes_every_sample_file_with_the_shipped_content(tmp_path, capsys):
    assert main(["examples", str(tmp_path / "x")]) == 0
    content = example_files()
    written = {
        p.relative_to(tmp_path / "x").as_posix(): p.read_bytes() for p in (tmp_path / "x").rglob("*") if p.is_file()
    }
    assert written == content
    assert {
        "targets.csv",
        "angles.csv",
        "error-model.json",
        "instruments/paper-table1.json",
        "calibration/obs_A.csv",
        "robot/tiago-head-targets.csv",
    } <= set(content)
    assert f"wrote {len(content)} example files" in capsys.readouterr().out


def test_examples_refuses_to_replace_a_file_unless_forced(tmp_path, capsys):
    (tmp_path / "targets.csv").write_text("mine\n")
    assert main(["examples", str(tmp_path)]) == 2
    assert "exist already" in capsys.readouterr().err
    assert (tmp_path / "targets.csv").read_text() == "mine\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["targets.csv"]  # nothing written
    assert main(["examples", str(tmp_path), "--force"]) == 0
    assert (tmp_path / "targets.csv").read_bytes() == example_files()["targets.csv"]


def test_examples_refuses_a_file_as_the_folder(tmp_path, capsys):
    (tmp_path / "f").write_text("")
    assert main(["examples", str(tmp_path / "f")]) == 2
    assert "not a folder" in capsys.readouterr().err


@pytest.mark.parametrize(
    "rel",
    sorted(
        p.relative_to(ROOT / "docs" / "example").as_posix()
        for p in (ROOT / "docs" / "example").rglob("*")
        if p.is_file()
    ),
)
def test_shipped_copies_equal_the_repository_examples(rel):
    """docs/example (written by scripts/make_calibration_example.py) and the package data agree."""
    content = example_files()
    shipped = rel if rel.startswith("instruments/") else "calibration/" + rel
    assert content[shipped] == (ROOT / "docs" / "example" / rel).read_bytes()


def test_shipped_paper_instrument_and_error_model_are_the_embedded_ones():
    content = example_files()
    assert content["instruments/paper-table1.json"] == (ROOT / "ntheo_pin/data/paper-table1.json").read_bytes()
    assert content["error-model.json"] == (ROOT / "ntheo_pin/data/error-model-paper.json").read_bytes()


def test_default_error_model_comment_agrees_with_the_code_and_links_existing_pages():
    import json
    import re

    comment = json.loads((ROOT / "ntheo_pin/data/error-model-paper.json").read_text())["comment"]
    assert "from the instrument centre" in comment
    assert "never from the base origin" in comment
    pages = re.findall(r"docs/[\w./-]+\.md", comment)
    assert pages, pages
    assert all((ROOT / p).is_file() for p in pages), pages
