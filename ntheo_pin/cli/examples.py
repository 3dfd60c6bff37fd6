"""``ntheo examples DIR``: write the sample input files that the README and the guide use.

The files ship inside the package (``ntheo_pin/data/examples/``, plus the paper
instrument and the default error model of ``ntheo_pin/data/``), so a pip user
can run every example of the documentation from any directory.
"""

from __future__ import annotations

import argparse
import os

from ..errors import NTheoError
from ..files.atomic import atomic_write_bytes
from ..files.inputs import package_data
from .common import EXIT_OK

__all__ = ["register", "run", "example_files"]

#: Files of ``ntheo_pin/data/`` written under another name: destination -> resource.
RENAMED = {"instruments/paper-table1.json": "paper-table1.json", "error-model.json": "error-model-paper.json"}


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``examples`` parser."""
    p = sub.add_parser(
        "examples",
        help="write the sample input files of the documentation into a folder",
        description="Write the sample inputs (targets in mm for the paper's instrument, "
        "example instruments, the default error model, calibration observations and station "
        "files, TIAGo head targets in metres) into DIR, creating it if needed. Existing files "
        "are never replaced without --force. Exit codes: 0 success; 2 unusable input (a file "
        "would be replaced, or DIR is not a folder; nothing is written); 1 internal error. "
        "Never 3: no row of its output can fail.",
    )
    p.add_argument("folder", metavar="DIR", help="folder to write into (created if missing)")
    p.add_argument("--force", action="store_true", help="replace files that already exist (default: refuse, exit 2)")
    p.set_defaults(func=run)


def example_files() -> dict[str, bytes]:
    """The sample files: relative path (``/``-separated) -> content, sorted by path."""
    return package_data("examples", RENAMED)


def _listing(names: list[str]) -> list[str]:
    """One line per folder: ``  folder/: a b c``."""
    groups: dict[str, list[str]] = {}
    for rel in names:
        folder, _, name = rel.rpartition("/")
        groups.setdefault(folder, []).append(name)
    return [f"  {folder + '/' if folder else './'}: {' '.join(v)}" for folder, v in groups.items()]


def run(args: argparse.Namespace) -> int:
    """Write every sample file into ``args.folder``; the exit code."""
    root = args.folder
    if os.path.exists(root) and not os.path.isdir(root):
        raise NTheoError(f"{root}: exists and is not a folder")
    content = example_files()
    targets = {rel: os.path.join(root, *rel.split("/")) for rel in content}
    if not args.force:
        there = [rel for rel, path in targets.items() if os.path.lexists(path)]
        if there:
            raise NTheoError(
                f"{root}: {len(there)} of the example files exist already "
                f"({', '.join(there[:3])}{', ...' if len(there) > 3 else ''}); "
                "nothing written; use --force to replace them"
            )
    for rel, path in targets.items():
        os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
        atomic_write_bytes(path, content[rel])
    print(f"wrote {len(content)} example files to {root}:")
    print("\n".join(_listing(list(content))))
    return EXIT_OK
