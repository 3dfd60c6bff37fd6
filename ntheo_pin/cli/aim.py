"""``ntheo aim``: angles that aim the laser (or a URDF chain's ray) at target points."""

from __future__ import annotations

import argparse
from concurrent.futures import Future, ThreadPoolExecutor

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
    add_threads_arg,
    add_urdf_chain_args,
    angle_out,
    chain_aim_q,
    chain_from_args,
    check_chain_options,
    exit_codes,
    face_value,
    iter_targets,
    load_instrument,
)
from .report import StatusCounts, add_quiet_arg, progress_bar, report_not_ok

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
    add_threads_arg(p)
    add_quiet_arg(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Stream the targets in chunks (read, aim, write), the rows out; the exit code.

    Memory is bounded by one chunk of the input (:func:`~ntheo_pin.cli.common.iter_targets`)
    and two chunks of results (one being written by a worker thread while the next is aimed:
    the kernels and pyarrow release the GIL); a bad row further down the file stops the run
    with nothing written.
    """
    check_chain_options(args)
    check_output_path(args.output or "-")    # before any work (TableWriter checks it again)
    face = face_value(args.face)
    unit = "metres" if args.urdf else "instrument units"
    if args.urdf:
        chain = chain_from_args(args)
        q_aim = chain_aim_q(chain, args)
        aimer = lambda chunk: chain.aim(chunk, face=face, q=q_aim,  # noqa: E731
                                        method=args.method or "exact")
    else:
        theo = load_instrument(args.instrument)
        aimer = lambda chunk: theo.aim(chunk, face=face, method=args.method,  # noqa: E731
                                       threads=args.threads)
    counts = StatusCounts()
    with TableWriter(args.output, AIM_COLUMNS) as out, progress_bar(None, "aim", "target") as bar, \
            ThreadPoolExecutor(1) as writer:   # writes chunk i while chunk i + 1 is aimed
        pending: Future | None = None
        for first, T in iter_targets(args.targets, unit):
            for start in range(0, T.shape[0], CHUNK_ROWS):
                res = aimer(T[start:start + CHUNK_ROWS])
                counts.add(res.status)
                if pending is not None:
                    pending.result()           # in order; a write error stops the run here
                pending = writer.submit(_write_rows, out, res, first + start, args.degrees)
                bar.set(first + start + len(T[start:start + CHUNK_ROWS]))
        if pending is not None:
            pending.result()
    if counts.not_ok:
        report_not_ok(args, "aim", counts, "rows" if face == "all" else "targets")
    return EXIT_NOT_OK if counts.not_ok else EXIT_OK


def _write_rows(out: TableWriter, res, start: int, degrees: bool) -> None:
    """Write the rows of one aimed chunk whose first target is data row ``start`` (0-based)."""
    out.write({
        "target": (res.index + start).astype(np.int64),
        "x": res.targets[:, 0], "y": res.targets[:, 1], "z": res.targets[:, 2],
        "face": res.face.astype(np.int64),
        "theta1": angle_out(res.theta[:, 0], degrees),
        "theta2": angle_out(res.theta[:, 1], degrees),
        "residual": res.residual, "range": res.range,
        "iterations": res.iterations.astype(np.int64), "status": res.status,
        "axis_distance": res.axis_distance,
        "pointing_error": angle_out(res.pointing_error, degrees),
    })
