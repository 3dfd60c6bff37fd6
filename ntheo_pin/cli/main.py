"""The ``ntheo`` command line: the parser with every command, and the entry point.

Parses arguments, calls the library, formats output; no math here.  Each
command is one module of this package with ``register(subparsers)`` and
``run(args) -> int``; :data:`COMMANDS` lists them in help order.  Exit codes:
:mod:`.common`.
"""

from __future__ import annotations

import argparse
import os
import sys
from importlib.metadata import version
from typing import Sequence

from ..errors import NTheoError
from ..robot.urdf import BEAM_AXES
from . import aim, calibrate, demo, error_map, examples, experiment, forward, guide, intersect, reproduce, urdf, view
from .common import EXIT_BROKEN_PIPE, EXIT_INPUT

__all__ = ["main", "build_parser", "COMMANDS"]

#: The command modules, in help order.
COMMANDS = (aim, forward, reproduce, demo, urdf, view, experiment, error_map, calibrate, guide,
            intersect, examples)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every command of :data:`COMMANDS`."""
    parser = argparse.ArgumentParser(
        prog="ntheo", description="Non-orthogonal shafting laser theodolite: aim, "
        "forward kinematics, URDF/Pinocchio, meshcat.")
    parser.add_argument("--version", action="version", version=f"ntheo {version('ntheo_pin')}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for module in COMMANDS:
        module.register(sub)
    return parser


def _join_axis_values(argv: list[str]) -> list[str]:
    """``--axis -x`` as ``--axis=-x``: argparse takes a value starting with '-' for an option."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        if argv[i] == "--axis" and i + 1 < len(argv) and argv[i + 1] in BEAM_AXES:
            out.append(f"--axis={argv[i + 1]}")
            i += 2
            continue
        out.append(argv[i])
        i += 1
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ntheo`` console script; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(_join_axis_values(list(sys.argv[1:] if argv is None else argv)))
    try:
        return int(args.func(args))
    except NTheoError as exc:
        print(f"ntheo: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except BrokenPipeError:
        # the reader went away (e.g. `| head`): stop quietly, without a second
        # error when Python flushes stdout at exit; the output was not all
        # delivered, so exit as a process killed by SIGPIPE would (128 + 13)
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_BROKEN_PIPE
