"""Every shell and Python block of README.md and docs/*.md runs, and prints what the page shows.

One test per page, in page order within the page, in a fresh temporary directory
(pytest's ``tmp_path``, kept for the last 3 runs so a failing page's files can be
looked at).  The conventions (``$ `` commands and their output, ``>>> `` sessions,
``...`` wildcards, ``<!-- doctest: skip | exit=N | timeout=S -->``) are those of
tests/doctest_md.py.  ``ntheo`` on the pages' PATH is a wrapper that runs this
checkout's package with the interpreter running the tests.

    pytest tests/test_docs.py -k aiming        # one page
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import doctest_md  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md"] + sorted((ROOT / "docs").glob("*.md"))


@pytest.fixture(scope="module")
def bin_dir(tmp_path_factory) -> Path:
    return doctest_md.make_bin_dir(tmp_path_factory.mktemp("bin"))


def test_the_pages_are_the_readme_and_the_guide():
    names = {p.relative_to(ROOT).as_posix() for p in PAGES}
    assert {"README.md", "docs/ARCHITECTURE.md", "docs/aiming.md", "docs/instruments.md"} <= names


@pytest.mark.parametrize("page", PAGES, ids=[p.relative_to(ROOT).as_posix() for p in PAGES])
def test_every_block_of_the_page_runs_as_shown(page, tmp_path, bin_dir):
    failure = None
    try:
        result = doctest_md.run_page(page, tmp_path, bin_dir=bin_dir)
    except (doctest_md.BlockFailure, doctest_md.PageError) as e:
        failure = str(e)
    if failure is not None:  # outside the except: no "during handling" chain in the report
        pytest.fail(failure, pytrace=False)
    if page.name != "ARCHITECTURE.md":
        assert result.ran > 0, f"{page}: no block ran"


#: Pages linked from the README that another branch writes (docs/robots.md: the robot work).
PENDING = {"docs/robots.md"}


@pytest.mark.parametrize("page", PAGES, ids=[p.relative_to(ROOT).as_posix() for p in PAGES])
def test_relative_links_point_to_existing_files(page):
    import re

    text = page.read_text(encoding="utf-8")
    missing = []
    for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text):
        if "://" in target:
            continue
        path = (page.parent / target).resolve()
        rel = path.relative_to(ROOT).as_posix() if path.is_relative_to(ROOT) else str(path)
        if not path.exists() and rel not in PENDING:
            missing.append(target)
    assert not missing, missing
