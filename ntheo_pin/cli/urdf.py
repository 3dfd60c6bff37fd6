"""``ntheo urdf [--instrument FILE.json] -o FILE.urdf``: write the instrument's URDF.

The URDF (skewed revolute joints, metres; structure in :mod:`ntheo_pin.robot.urdf`)
is written atomically (:mod:`ntheo_pin.files.atomic`): on any error nothing is
left at the destination; ``-o -`` writes it to the standard output.
"""

from __future__ import annotations

import argparse

from ..files.atomic import Outputs
from ..robot.urdf import instrument_to_urdf
from .common import EXIT_OK, add_instrument_arg, exit_codes, load_instrument

__all__ = ["register", "run"]


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``urdf`` sub-command."""
    p = subparsers.add_parser(
        "urdf",
        help="write the instrument as a URDF (skewed revolute joints, metres)",
        description="Write the instrument as a URDF: base -> vertical (continuous) -> alidade "
        "-> horizontal (revolute) -> telescope -> laser_joint (fixed) -> laser (+x = beam). "
        "Lengths in metres. " + exit_codes(None),
    )
    add_instrument_arg(p)
    p.add_argument(
        "-o",
        "--output",
        metavar="FILE.urdf",
        required=True,
        help="output URDF file (written atomically; '-': standard output)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Write the URDF of ``--instrument`` (default: the paper's) to ``--output``; exit code."""
    with Outputs() as outs:
        out = outs.add(args.output, "-o")
        assert out is not None
        out.write_text(instrument_to_urdf(load_instrument(args.instrument)))
    return EXIT_OK
