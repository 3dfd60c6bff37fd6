"""``ntheo urdf [--instrument FILE.json] -o FILE.urdf``: write the instrument's URDF.

The URDF (skewed revolute joints, metres; structure in :mod:`ntheo_pin.robot.urdf`)
is written atomically: on any error nothing is left at the destination.
"""

from __future__ import annotations

import argparse

from ..errors import InputFileError
from ..robot.urdf import instrument_to_urdf
from .common import EXIT_OK, add_instrument_arg, exit_codes, load_instrument

__all__ = ["register", "run"]


def register(subparsers) -> None:
    """Add the ``urdf`` sub-command."""
    p = subparsers.add_parser(
        "urdf", help="write the instrument as a URDF (skewed revolute joints, metres)",
        description="Write the instrument as a URDF: base -> vertical (continuous) -> alidade "
        "-> horizontal (revolute) -> telescope -> laser_joint (fixed) -> laser (+x = beam). "
        "Lengths in metres. " + exit_codes("(not used)"))
    add_instrument_arg(p)
    p.add_argument("-o", "--output", metavar="FILE.urdf", required=True,
                   help="output URDF file (written atomically)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Write the URDF of ``--instrument`` (default: the paper's) to ``--output``; exit code."""
    theo = load_instrument(args.instrument)
    try:
        instrument_to_urdf(theo, args.output)
    except OSError as exc:
        raise InputFileError(f"cannot write the URDF: {exc.strerror or exc}",
                             file=args.output) from exc
    return EXIT_OK
