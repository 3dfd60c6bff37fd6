"""``ntheo forward``: the moved laser line at given angles (eqs. 9-10)."""

from __future__ import annotations

import argparse

import numpy as np

from ..files.tables import TableWriter, read_table
from .aim import CHUNK_ROWS
from .common import EXIT_OK, add_degrees_arg, add_instrument_arg, add_output_arg, exit_codes, load_instrument

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``forward`` parser."""
    p = sub.add_parser(
        "forward",
        help="moved laser line at given angles (eqs. 9-10)",
        description="The laser point P and unit beam direction V at each (theta1, theta2), in "
        "the instrument's base frame and unit (columns theta1,theta2,px,py,pz,vx,vy,vz). " + exit_codes(None),
    )
    p.add_argument("angles", metavar="ANGLES", help="CSV with header theta1,theta2 (or .npy)")
    add_instrument_arg(p)
    add_degrees_arg(p, "read")
    add_output_arg(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Write P and V for every row of angles, in chunks; the exit code."""
    names = ["theta1", "theta2", "px", "py", "pz", "vx", "vy", "vz"]
    with TableWriter(args.output, names) as out:  # the output checked before any work
        theo = load_instrument(args.instrument)
        cols = read_table(args.angles, ["theta1", "theta2"])
        th = np.stack([cols.pop("theta1"), cols.pop("theta2")], axis=1)
        for start in range(0, th.shape[0], CHUNK_ROWS):
            t = th[start : start + CHUNK_ROWS]
            P, V = theo.forward(np.deg2rad(t) if args.degrees else t)
            out.write(
                {
                    "theta1": t[:, 0],
                    "theta2": t[:, 1],
                    "px": P[:, 0],
                    "py": P[:, 1],
                    "pz": P[:, 2],
                    "vx": V[:, 0],
                    "vy": V[:, 1],
                    "vz": V[:, 2],
                }
            )
    return EXIT_OK
