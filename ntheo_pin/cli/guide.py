"""``ntheo guide``: aim every station at each nominal point (automatic guidance)."""

from __future__ import annotations

import argparse

import numpy as np

from ..analysis.intersection import check_stations, guide
from ..core.types import Face
from ..files.atomic import Outputs
from ..files.tables import TableWriter, read_table
from ..theodolite import Theodolite
from .common import EXIT_NOT_OK, EXIT_OK, add_degrees_arg, add_face_arg, add_method_arg, add_output_arg, exit_codes
from .report import StatusCounts, add_quiet_arg, report_not_ok


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``guide`` sub-command."""
    p = subparsers.add_parser(
        "guide",
        help="aim every station at each nominal point",
        description="For each nominal point (columns x,y,z) the angles of every station "
        "(instrument JSON files in one common frame and unit). Output x,y,z, then "
        "theta1_k,theta2_k,status_k per station k, then status (ok when every station is ok); "
        "the angle columns are the input format of 'ntheo intersect'. " + exit_codes("some rows not ok"),
    )
    p.add_argument("nominal", metavar="NOMINAL.csv", help="CSV (or .npy) with columns x,y,z")
    p.add_argument(
        "--station", metavar="A.json", action="append", required=True, help="station instrument JSON (repeat)"
    )
    add_face_arg(p)
    add_method_arg(p)
    add_degrees_arg(p)
    add_output_arg(p)
    add_quiet_arg(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``ntheo guide``; returns the exit code."""
    with Outputs() as outs:  # the output checked before any work
        dest = outs.add("-" if args.output is None else args.output, "-o")
        stations = [Theodolite.from_json(s) for s in args.station]
        check_stations(stations, minimum=1)
        cols = read_table(args.nominal, ["x", "y", "z"])
        T = np.stack([cols["x"], cols["y"], cols["z"]], axis=1)
        face: Face = 1 if args.face == "1" else 2  # --face choices: 1, 2
        res = guide(stations, T, face=face, method=args.method or "exact")
        names = ["x", "y", "z"]
        data = {"x": T[:, 0], "y": T[:, 1], "z": T[:, 2]}
        for k in range(len(stations)):
            t = np.rad2deg(res.theta[:, k]) if args.degrees else res.theta[:, k]
            n = k + 1
            names += [f"theta1_{n}", f"theta2_{n}", f"status_{n}"]
            data[f"theta1_{n}"] = t[:, 0]
            data[f"theta2_{n}"] = t[:, 1]
            data[f"status_{n}"] = res.status[:, k]
        ok = res.ok
        first_bad = np.array([next((s for s in row if s != "ok"), "ok") for row in res.status])
        names.append("status")
        data["status"] = np.where(ok, "ok", first_bad)
        with TableWriter(dest, names) as out:
            out.write(data)
    if not bool(np.all(ok)):
        report_not_ok(args, "guide", StatusCounts(data["status"]), "points")
    return EXIT_OK if bool(np.all(ok)) else EXIT_NOT_OK
