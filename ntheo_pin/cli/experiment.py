"""``ntheo experiment``: the paper's experiment (section 5, Table 3) simulated.

Random targets within 10 m, a calibrated instrument perturbed by the axis
uncertainty, tracker/PSD-measured spots, turntable readings with their error;
computed angles minus readings, mean and RMSE per angle beside Table 3, and the
budget (each error source alone, same seed).  See :mod:`ntheo_pin.analysis.accuracy` and
:mod:`ntheo_pin.analysis.error_model`.
"""

from __future__ import annotations

import argparse
import json
import sys

from ..analysis.error_model import SOURCES, ErrorModel
from ..analysis.paper import experiment_report
from .common import EXIT_NOT_OK, EXIT_OK, add_instrument_arg, exit_codes, load_instrument
from .report import add_quiet_arg, report_summary

__all__ = ["register", "run", "MAX_TARGETS"]

#: Most simulated targets: the run holds them all (about 7 kB each with the budget
#: runs; 100000 take about 0.7 GB and half a minute).
MAX_TARGETS = 100_000


def _positive_int(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {n}")
    if n > MAX_TARGETS:
        raise argparse.ArgumentTypeError(f"at most {MAX_TARGETS} targets (every one is held in memory), got {n}")
    return n


def seed_int(text: str) -> int:
    """A random seed: an integer >= 0 (numpy's generators refuse negative seeds)."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if n < 0:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, got {n}")
    return n


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``experiment`` sub-command."""
    p = subparsers.add_parser(
        "experiment",
        help="simulate the paper's experiment (Table 3) with an error budget",
        description="Simulate section 5 of the paper: computed angles minus turntable "
        "readings (mrad) beside Table 3, and the budget with each error source alone. "
        + exit_codes("some target could not be computed on the readings' branch"),
    )
    add_instrument_arg(p)
    p.add_argument("--seed", type=seed_int, default=0, help="seed of every random draw, >= 0 (default 0)")
    p.add_argument(
        "--targets",
        type=_positive_int,
        default=100,
        metavar="N",
        help=f"number of random targets within 10 m, at most {MAX_TARGETS} (default 100)",
    )
    p.add_argument(
        "--error-model",
        metavar="FILE.json",
        default=None,
        help="error model (default: the paper's figures, data/error-model-paper.json)",
    )
    p.add_argument("--json", action="store_true", help="print the result as JSON (default: tables)")
    add_quiet_arg(p)
    p.set_defaults(func=run)


def _f(x) -> str:
    return "-" if x is None else f"{x:.4f}"


def _not_ok_lines(rep: dict) -> list[str]:
    """One line per run (full or budget) with rows that could not be computed."""
    lines = []
    runs = [("all sources", rep)] + [(f"{src} alone", b) for src, b in rep["budget"].items()]
    for what, r in runs:
        if r["ok"] != rep["n"]:
            bad = {k: v for k, v in r["status_counts"].items() if k != "ok"}
            lines.append(
                f"run with {what}: {rep['n'] - r['ok']} of {rep['n']} targets could not "
                f"be computed on the turntable's solution branch {bad}; its statistics "
                f"use the other {r['ok']}"
            )
    return lines


def run(args: argparse.Namespace) -> int:
    """Run the simulation and print the table (or JSON); 0 if every target was computed, else 3.

    Targets that could not be computed on the readings' branch (any run) are
    named on stderr as warnings and give exit 3.
    """
    model = ErrorModel.paper() if args.error_model is None else ErrorModel.from_json(args.error_model)
    theo = load_instrument(args.instrument)
    rep = experiment_report(theo, model, n_targets=args.targets, seed=args.seed)
    if args.json:
        print(json.dumps(rep, indent=2))
    else:
        p = rep["paper_table3"]
        print(
            f"Experiment (section 5) simulated on '{theo.name}': {rep['ok']}/{rep['n']} targets, "
            f"seed {rep['seed']}; computed angles minus turntable readings [mrad]"
        )
        print(f"{'':30s}{'theta1':>10s}{'theta2':>10s}")
        print(f"{'paper Table 3, mean error':30s}{p['theta1']['mean_mrad']:10.4f}{p['theta2']['mean_mrad']:10.4f}")
        print(f"{'paper Table 3, RMSE':30s}{p['theta1']['rmse_mrad']:10.4f}{p['theta2']['rmse_mrad']:10.4f}")
        for key, name in (
            ("mean_mrad", "ours, mean e"),
            ("mean_abs_mrad", "ours, mean |e|"),
            ("rmse_mrad", "ours, RMSE"),
            ("max_abs_mrad", "ours, max |e|"),
            ("predicted_rmse_mrad", "first-order RMSE (expected)"),
        ):
            print(f"{name:30s}{_f(rep['theta1'][key]):>10s}{_f(rep['theta2'][key]):>10s}")
        print("\nbudget, each source alone (RMSE this run / first-order expected) [mrad]")
        print(f"{'source':18s}{'theta1':>10s}{'expected':>10s}{'theta2':>10s}{'expected':>10s}")
        for src in SOURCES:
            b = rep["budget"][src]
            print(
                f"{src:18s}{_f(b['theta1_rmse_mrad']):>10s}{_f(b['theta1_predicted_rmse_mrad']):>10s}"
                f"{_f(b['theta2_rmse_mrad']):>10s}{_f(b['theta2_predicted_rmse_mrad']):>10s}"
            )
    for line in _not_ok_lines(rep):
        print(f"ntheo: warning: {line}", file=sys.stderr)
    if rep["all_ok"]:
        return EXIT_OK
    report_summary(
        args,
        "experiment",
        f"{rep['n'] - rep['ok']} of {rep['n']} targets not computed on the readings' branch (warnings above)",
    )
    return EXIT_NOT_OK
