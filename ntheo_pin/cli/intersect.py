"""``ntheo intersect``: measure points by intersecting the beams of two or more stations."""

from __future__ import annotations

import argparse
import math

import numpy as np

from ..analysis.intersection import check_stations, intersect
from ..core.units import ARCSEC
from ..errors import InputFileError, NTheoError
from ..files.tables import TableWriter, read_table, table_layout
from ..theodolite import Theodolite
from .common import EXIT_NOT_OK, EXIT_OK, add_degrees_arg, add_output_arg, exit_codes
from .report import StatusCounts, add_quiet_arg, report_not_ok

OUT_COLUMNS = ["x", "y", "z", "miss", "separation", "std_x", "std_y", "std_z", "std", "separation_sigmas", "status"]


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``intersect`` sub-command."""
    p = subparsers.add_parser(
        "intersect",
        help="points from the angles of two or more stations",
        description="Least-squares point nearest the beams of the stations (instrument JSON "
        "files in one common frame and unit). Input columns theta1_1,theta2_1,theta1_2,"
        "theta2_2,... in station order. Output x,y,z,miss (largest distance of the point from "
        "any beam), separation (largest common perpendicular of two beams), first-order "
        "std_x,std_y,std_z,std from the angle errors, separation_sigmas (largest pair "
        "separation over its first-order std from --angle-sigma), status (ok, ill_conditioned, "
        "behind, inconsistent: separation_sigmas above --max-sigmas). " + exit_codes("some rows not ok"),
    )
    p.add_argument("angles", metavar="ANGLES.csv", help="CSV (or .npy) of station angles")
    p.add_argument(
        "--station",
        metavar="A.json",
        action="append",
        required=True,
        help="station instrument JSON (repeat, in column order; at least 2)",
    )
    add_output_arg(p)
    add_degrees_arg(p, "read")
    p.add_argument(
        "--angle-sigma",
        metavar="ARCSEC",
        type=float,
        default=1.0,
        help="standard deviation of every angle reading [arcsec] (default 1); "
        "include calibration errors here, it sets the consistency test",
    )
    p.add_argument(
        "--max-sigmas",
        metavar="N",
        type=float,
        default=5.0,
        help="rows whose beams are more than N first-order standard deviations of "
        "their separation apart are 'inconsistent' (default 5)",
    )
    add_quiet_arg(p)
    p.set_defaults(func=run)


def _station_columns(k: int) -> list[str]:
    return [f"theta1_{k}", f"theta2_{k}"]


def check_angle_columns(path: str, n_stations: int) -> None:
    """Reject angle files whose theta columns do not match the number of stations.

    Raises:
        InputFileError: the file has theta1_k/theta2_k columns for k > n_stations
            (CSV header, structured .npy), or a plain .npy has other than 2K columns.
    """
    names, shape = table_layout(path)
    if names is None and shape is not None and len(shape) == 2 and shape[1] != 2 * n_stations:
        raise InputFileError(
            f"a plain array needs {2 * n_stations} columns for {n_stations} stations, got shape {shape}", file=path
        )
    if not names:
        return
    extra = []
    for n in names:
        for pre in ("theta1_", "theta2_"):
            if n.startswith(pre) and n[len(pre) :].isdigit() and int(n[len(pre) :]) > n_stations:
                extra.append(n)
    if extra:
        raise InputFileError(
            f"the file has angle columns {extra} but only {n_stations} --station given",
            file=path,
            line=1,
            column=extra[0],
        )


def run(args: argparse.Namespace) -> int:
    """Run ``ntheo intersect``; returns the exit code."""
    with TableWriter(args.output, OUT_COLUMNS) as out:  # the output checked before any work
        stations = [Theodolite.from_json(s) for s in args.station]
        check_stations(stations)
        if not (math.isfinite(args.angle_sigma) and args.angle_sigma >= 0):
            raise NTheoError(f"--angle-sigma must be finite and >= 0, got {args.angle_sigma}")
        if not (math.isfinite(args.max_sigmas) and args.max_sigmas > 0):
            raise NTheoError(f"--max-sigmas must be a finite number > 0, got {args.max_sigmas}")
        K = len(stations)
        check_angle_columns(args.angles, K)
        names = [c for k in range(1, K + 1) for c in _station_columns(k)]
        cols = read_table(args.angles, names)
        th = np.stack([np.stack([cols[f"theta1_{k}"], cols[f"theta2_{k}"]], axis=1) for k in range(1, K + 1)], axis=1)
        if args.degrees:
            th = np.deg2rad(th)
        res = intersect(stations, th, angle_sigma=args.angle_sigma * ARCSEC, max_sigmas=args.max_sigmas)
        out.write(
            {
                "x": res.point[:, 0],
                "y": res.point[:, 1],
                "z": res.point[:, 2],
                "miss": res.miss,
                "separation": res.separation,
                "std_x": res.std[:, 0],
                "std_y": res.std[:, 1],
                "std_z": res.std[:, 2],
                "std": res.std_total,
                "separation_sigmas": res.separation_sigmas,
                "status": res.status,
            }
        )
    if not bool(np.all(res.ok)):
        report_not_ok(args, "intersect", StatusCounts(res.status), "points")
    return EXIT_OK if bool(np.all(res.ok)) else EXIT_NOT_OK
