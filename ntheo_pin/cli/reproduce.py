"""``ntheo reproduce``: the paper's Table 2 simulation, beside the paper's numbers."""

from __future__ import annotations

import argparse
from typing import cast

from ..analysis.paper import PAPER_TABLE2, table2_errors
from ..core.instrument import Instrument
from ..core.types import Method
from .common import EXIT_NOT_OK, EXIT_OK, add_instrument_arg, exit_codes, load_instrument
from .report import add_quiet_arg, report_summary

__all__ = ["register", "run", "print_table2"]

#: Width of the row labels (the longest is "ours, linear (mean |e|)").
LABEL = 25


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``reproduce`` parser."""
    p = sub.add_parser(
        "reproduce",
        help="the paper's Table 2 simulation",
        description="Aim at targets on the beam at 2..10 m over theta1 0..350 deg and theta2 "
        "10..170 deg (10 deg steps) and compare the computed angles with the generating ones "
        "(mrad), beside the paper's Table 2. " + exit_codes("some target not ok"),
    )
    add_instrument_arg(p)
    p.add_argument(
        "--method", choices=["linear", "exact", "both"], default="both", help="which solver to compare (default both)"
    )
    add_quiet_arg(p)
    p.set_defaults(func=run)


#: The exit-3 summary of ``reproduce`` and ``demo`` (the counts are in the table's [ok/n] column).
NOT_OK_SUMMARY = "some Table 2 target not ok (the [ok/n] column counts them)"


def print_table2(theo: Instrument, methods: list[Method]) -> int:
    """Print the Table 2 comparison for ``methods``; the exit code."""
    print(
        f"Table 2 simulation on instrument '{theo.name}': theta1 0..350 deg, "
        "theta2 10..170 deg in 10 deg steps, targets at 2, 4, 6, 8, 10 m on the beam"
    )
    print(
        f"{'':{LABEL}s}{'theta1 mean':>14s}{'theta1 RMSE':>14s}{'theta2 mean':>14s}"
        f"{'theta2 RMSE':>14s}{'max |err|':>12s}  (mrad)"
    )
    p = PAPER_TABLE2
    print(
        f"{'paper (Table 2)':{LABEL}s}{p['theta1_mean']:14.3g}{p['theta1_rmse']:14.3g}"
        f"{p['theta2_mean']:14.3g}{p['theta2_rmse']:14.3g}{'':>12s}"
    )
    worst = 0
    for m in methods:
        s = table2_errors(theo, method=m)
        print(
            f"{'ours, ' + m + ' (mean |e|)':{LABEL}s}{s['theta1_mean_abs']:14.3g}{s['theta1_rmse']:14.3g}"
            f"{s['theta2_mean_abs']:14.3g}{s['theta2_rmse']:14.3g}{s['max_abs']:12.3g}"
        )
        print(
            f"{'ours, ' + m + ' (mean e)':{LABEL}s}{s['theta1_mean']:14.3g}{'':14s}"
            f"{s['theta2_mean']:14.3g}{'':14s}{'':12s}  "
            f"[{s['ok']}/{s['n']} ok, max {s['max_iterations']} "
            f"iteration{'' if s['max_iterations'] == 1 else 's'}"
            + (
                f"; {s['other_solution']} reached by another same-face solution, not counted"
                if s["other_solution"]
                else ""
            )
            + "]"
        )
        worst = max(worst, s["n"] - s["ok"])
    return EXIT_OK if worst == 0 else EXIT_NOT_OK


def run(args: argparse.Namespace) -> int:
    """Print the Table 2 comparison; the exit code."""
    theo = load_instrument(args.instrument)
    methods: list[Method] = ["linear", "exact"] if args.method == "both" else [cast(Method, args.method)]
    rc = print_table2(theo, methods)
    if rc == EXIT_NOT_OK:
        report_summary(args, "reproduce", NOT_OK_SUMMARY)
    return rc
