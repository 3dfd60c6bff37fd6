"""``ntheo calibrate``: the three axis lines from laser-tracker points on the beam."""

from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np

from ..analysis.calibration import calibrate
from ..errors import InputFileError, NTheoError
from ..files.atomic import Outputs
from ..files.tables import read_table
from ..theodolite import Theodolite
from .common import EXIT_NOT_OK, EXIT_OK, add_degrees_arg, exit_codes
from .report import add_quiet_arg, report_summary

OBS_COLUMNS = ["theta1", "theta2", "x", "y", "z"]


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``calibrate`` sub-command."""
    p = subparsers.add_parser(
        "calibrate",
        help="calibrate the axis lines from tracker points on the beam",
        description="Estimate the vertical, horizontal and laser axis lines (12 parameters) by "
        "Levenberg-Marquardt from tracker points on the beam at many turntable poses. "
        + exit_codes("written, but not converged or poorly conditioned (see the warnings)"),
    )
    p.add_argument(
        "observations",
        metavar="OBSERVATIONS.csv",
        help="CSV (or .npy) with columns theta1,theta2,x,y,z; rows with equal angles form one pose",
    )
    p.add_argument("--unit", choices=["mm", "m"], default="mm", help="unit of x,y,z and of the result (default mm)")
    p.add_argument(
        "--initial", metavar="FILE.json", help="starting instrument (default: orthogonal instrument fitted to the data)"
    )
    p.add_argument(
        "-o",
        "--output",
        metavar="INSTRUMENT.json",
        required=True,
        help="calibrated instrument JSON ('-': standard output; the summary then goes to stderr)",
    )
    p.add_argument(
        "--report",
        metavar="REPORT.json",
        help="residuals, parameter std, correlations and warnings as JSON ('-': "
        "standard output); written together with -o, or neither (default: no report)",
    )
    add_degrees_arg(p, "read")
    p.add_argument(
        "--sigma",
        metavar="S",
        type=float,
        default=None,
        help="expected tracker noise per coordinate [unit of x,y,z]: warn when the "
        "residuals are implausible for it (chi-square test) (default: no test)",
    )
    p.add_argument("--name", default=None, help="name of the calibrated instrument (default: the output file's stem)")
    add_quiet_arg(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``ntheo calibrate``; returns the exit code.

    Both outputs are checked before the work and written together (or neither);
    when one of them is the standard output (``-``), the summary goes to stderr.
    """
    with Outputs() as outs:
        inst_out = outs.add(args.output, "-o")
        rep_out = outs.add(args.report, "--report")
        assert inst_out is not None
        if args.sigma is not None and not (np.isfinite(args.sigma) and args.sigma > 0):
            raise NTheoError(f"--sigma must be a finite number > 0, got {args.sigma}")
        cols = read_table(args.observations, OBS_COLUMNS)
        theta = np.stack([cols["theta1"], cols["theta2"]], axis=1)
        if args.degrees:
            theta = np.deg2rad(theta)
        X = np.stack([cols["x"], cols["y"], cols["z"]], axis=1)
        initial = Theodolite.from_json(args.initial) if args.initial else None
        stem = "" if inst_out.kind == "stdout" else os.path.splitext(os.path.basename(args.output))[0]
        try:
            res = calibrate(
                theta, X, unit=args.unit, initial=initial, name=args.name or stem or "calibrated", sigma=args.sigma
            )
        except NTheoError as exc:
            raise InputFileError(str(exc), file=args.observations) from exc
        inst_out.write_text(json.dumps(res.instrument.to_dict(), indent=2) + "\n")
        if rep_out is not None:
            rep_out.write_text(json.dumps(res.to_report(), indent=2) + "\n")
    _print_summary(res, args.unit, sys.stderr if outs.uses_stdout else sys.stdout)
    for w in res.warnings:
        print(f"ntheo: warning: {w}", file=sys.stderr)
    if not res.ok:
        report_summary(args, "calibrate", f"{len(res.warnings)} warning(s), converged: {res.converged}")
    return EXIT_OK if res.ok else EXIT_NOT_OK


def _print_summary(res, u: str, fh) -> None:
    """The calibration in a few lines: fit, conditioning, the three axis lines with their std."""
    print(
        f"calibrated '{res.instrument.name}' from {res.n_observations} points at "
        f"{res.n_poses} poses ({res.distinct_theta1} theta1, {res.distinct_theta2} theta2 values)",
        file=fh,
    )
    print(
        f"residual rms {res.rms:.4g} {u}, max {res.max:.4g} {u}; "
        f"{res.iterations} iterations, converged: {res.converged}; "
        f"condition number {res.condition_number:.3g}",
        file=fh,
    )
    print(
        f"points along each beam span {res.spread_median:.3g} of their distance from the "
        "instrument (median over poses)"
        + ("" if res.sigma_ratio is None else f"; sigma0 / --sigma = {res.sigma_ratio:.3g}"),
        file=fh,
    )
    for k, axis in enumerate(("vertical", "horizontal", "laser")):
        a = getattr(res.instrument, axis)
        ds = float(np.hypot(*res.std[4 * k : 4 * k + 2]))
        ps = float(np.hypot(*res.std[4 * k + 2 : 4 * k + 4]))
        print(
            f"  {axis:10s} direction {np.array2string(a.direction, precision=9)} "
            f"(std {ds * 1e6:.3g} urad)  point {np.array2string(a.point, precision=4)} "
            f"(std {ps:.3g} {u})",
            file=fh,
        )
