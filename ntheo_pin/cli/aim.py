"""``ntheo aim``: angles that aim the laser (or a URDF chain's ray) at target points."""

from __future__ import annotations

import argparse

import numpy as np

from ..files.tables import TableWriter
from ..robot.chain import ChainAimer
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
    check_chain_options,
    exit_codes,
    face_value,
    load_instrument,
    read_q0,
    read_targets,
)
from .report import StatusCounts, add_quiet_arg, progress_bar, report_not_ok

__all__ = ["register", "run", "AIM_COLUMNS", "CHUNK_ROWS"]

#: Rows processed per chunk (bounds memory on big inputs).
CHUNK_ROWS = 262144

AIM_COLUMNS = ["target", "x", "y", "z", "face", "theta1", "theta2", "residual", "range",
               "iterations", "status", "axis_distance"]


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
    add_quiet_arg(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Aim at every target in chunks, stream the rows out; the exit code."""
    check_chain_options(args)
    face = face_value(args.face)
    T = read_targets(args.targets, "metres" if args.urdf else "instrument units")
    if args.urdf:
        chain = ChainAimer.from_urdf(args.urdf, joints=tuple(args.joints), frame=args.frame,
                                     axis=args.axis, q0=read_q0(args.q0), q0_file=args.q0)
        aimer = lambda chunk: chain.aim(chunk, face=face)  # noqa: E731
    else:
        theo = load_instrument(args.instrument)
        aimer = lambda chunk: theo.aim(chunk, face=face, method=args.method)  # noqa: E731
    counts = StatusCounts()
    with TableWriter(args.output, AIM_COLUMNS) as out, progress_bar(len(T), "aim", "target") as bar:
        for start in range(0, T.shape[0], CHUNK_ROWS):
            res = aimer(T[start:start + CHUNK_ROWS])
            res.index = res.index + start
            counts.add(res.status)
            bar.set(start + len(res.targets))
            out.write({
                "target": res.index.astype(np.int64),
                "x": res.targets[:, 0], "y": res.targets[:, 1], "z": res.targets[:, 2],
                "face": res.face.astype(np.int64),
                "theta1": angle_out(res.theta[:, 0], args.degrees),
                "theta2": angle_out(res.theta[:, 1], args.degrees),
                "residual": res.residual, "range": res.range,
                "iterations": res.iterations.astype(np.int64), "status": res.status,
                "axis_distance": res.axis_distance,
            })
    if counts.not_ok:
        report_not_ok(args, "aim", counts, "rows" if face == "all" else "targets")
    return EXIT_NOT_OK if counts.not_ok else EXIT_OK
