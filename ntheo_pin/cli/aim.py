"""``ntheo aim``: angles that aim the laser (or a URDF chain's ray) at target points."""

from __future__ import annotations

import argparse

import numpy as np

from ..files.atomic import check_output_path
from ..files.tables import TableWriter
from .common import (
    EXIT_NOT_OK,
    EXIT_OK,
    add_degrees_arg,
    add_face_arg,
    add_instrument_arg,
    add_method_arg,
    add_output_arg,
    add_urdf_chain_args,
    angle_out,
    chain_from_args,
    check_chain_options,
    exit_codes,
    face_value,
    load_instrument,
    read_targets,
)

__all__ = ["register", "run", "AIM_COLUMNS", "CHUNK_ROWS"]

#: Rows processed per chunk (bounds memory on big inputs).
CHUNK_ROWS = 262144

AIM_COLUMNS = ["target", "x", "y", "z", "face", "theta1", "theta2", "residual", "range",
               "iterations", "status", "axis_distance", "pointing_error"]


def register(sub) -> None:
    """Add the ``aim`` parser."""
    p = sub.add_parser(
        "aim", help="angles that aim the laser at target points",
        description="Angles (theta1, theta2) that put the beam through each target, with the "
        "residual, range, iterations and status of every row (columns: "
        + ",".join(AIM_COLUMNS) + "). " + exit_codes("output written but some target not ok"))
    p.add_argument("targets", metavar="TARGETS", help="CSV with header x,y,z (or .npy)")
    add_instrument_arg(p)
    add_face_arg(p, allow_all=True)
    add_method_arg(p)
    add_degrees_arg(p)
    add_output_arg(p)
    add_urdf_chain_args(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Aim at every target in chunks, stream the rows out; the exit code."""
    check_chain_options(args)
    check_output_path(args.output or "-")    # before any work (TableWriter checks it again)
    face = face_value(args.face)
    T = read_targets(args.targets, "metres" if args.urdf else "instrument units")
    if args.urdf:
        chain = chain_from_args(args)
        aimer = lambda chunk: chain.aim(chunk, face=face,  # noqa: E731
                                        method=args.method or "exact")
    else:
        theo = load_instrument(args.instrument)
        aimer = lambda chunk: theo.aim(chunk, face=face, method=args.method)  # noqa: E731
    all_ok = True
    with TableWriter(args.output, AIM_COLUMNS) as out:
        for start in range(0, T.shape[0], CHUNK_ROWS):
            res = aimer(T[start:start + CHUNK_ROWS])
            res.index = res.index + start
            all_ok &= bool(np.all(res.status == "ok"))
            out.write({
                "target": res.index.astype(np.int64),
                "x": res.targets[:, 0], "y": res.targets[:, 1], "z": res.targets[:, 2],
                "face": res.face.astype(np.int64),
                "theta1": angle_out(res.theta[:, 0], args.degrees),
                "theta2": angle_out(res.theta[:, 1], args.degrees),
                "residual": res.residual, "range": res.range,
                "iterations": res.iterations.astype(np.int64), "status": res.status,
                "axis_distance": res.axis_distance,
                "pointing_error": angle_out(res.pointing_error, args.degrees),
            })
    return EXIT_OK if all_ok else EXIT_NOT_OK
