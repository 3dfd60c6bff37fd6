"""``ntheo demo``: the main job on the embedded instrument (aim, Table 2, meshcat page)."""

from __future__ import annotations

import argparse
import contextlib
import os
import sys

import numpy as np

from ..files.atomic import Outputs
from ..theodolite import Theodolite
from ..viz.page import scene_html
from ..viz.scene import DEMO_EXAGGERATE
from .common import EXIT_NOT_OK, exit_codes
from .report import add_quiet_arg, report_summary
from .reproduce import NOT_OK_SUMMARY, print_table2

__all__ = ["register", "run", "DEMO_TARGETS_MM", "write_demo_page"]

#: The demo's targets [mm], base frame of the paper's instrument.
DEMO_TARGETS_MM = np.array(
    [
        [2000.0, 1500.0, 3000.0],
        [-4000.0, 2500.0, 1000.0],
        [500.0, 8000.0, -2500.0],
        [-1500.0, -1000.0, -6000.0],
        [7000.0, 300.0, 0.0],
    ]
)


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``demo`` parser."""
    p = sub.add_parser(
        "demo",
        help="the main job on the embedded instrument",
        description="Aim the paper's Table 1 instrument at five targets, print the angles and "
        "the Table 2 comparison, and write a self-contained meshcat page of the aimed "
        "instrument. " + exit_codes("some target not ok"),
    )
    p.add_argument(
        "--html",
        metavar="OUT.html",
        default=None,
        help="where to write the meshcat page (default: ntheo-demo.html; '-': "
        "standard output, the tables then go to stderr)",
    )
    add_quiet_arg(p)
    p.set_defaults(func=run)


def write_demo_page(path: str | os.PathLike | None = None) -> str:
    """Page of the paper's instrument aimed (face 1) at :data:`DEMO_TARGETS_MM`.

    Drawn with :data:`~ntheo_pin.viz.scene.DEMO_EXAGGERATE` so the deviations
    are visible.

    Args:
        path: Output file (default ``ntheo-demo.html`` in the current directory;
            ``-``: the standard output).

    Returns:
        The path written.
    """
    out = os.fspath(path) if path is not None else "ntheo-demo.html"
    with Outputs() as outs:
        page = outs.add(out, "--html")
        assert page is not None
        page.write_text(_demo_html())
    return out


def _demo_html() -> str:
    theo = Theodolite.paper()
    res = theo.aim(DEMO_TARGETS_MM, face=1)
    return scene_html(theo, res, face=1, exaggerate=DEMO_EXAGGERATE)[0]


def run(args: argparse.Namespace) -> int:
    """Aim, print, compare with Table 2 and write the page; the exit code.

    With ``--html -`` the page goes to the standard output and the tables to stderr.
    """
    theo = Theodolite.paper()
    page = args.html if args.html is not None else "ntheo-demo.html"
    with Outputs() as outs:  # checked before any work
        html = outs.add(page, "--html")
        assert html is not None
        html.write_text(_demo_html())
    fh = sys.stderr if outs.uses_stdout else sys.stdout
    print(f"ntheo demo: instrument '{theo.name}' (paper Table 1, unit {theo.unit})", file=fh)
    res = theo.aim(DEMO_TARGETS_MM, face=1)
    print(
        f"{'x':>9s}{'y':>9s}{'z':>9s}{'theta1 deg':>16s}{'theta2 deg':>16s}{'residual':>11s}{'range':>10s}  status",
        file=fh,
    )
    for i in range(len(res)):
        x, y, z = res.targets[i]
        t1, t2 = np.rad2deg(res.theta[i])
        print(
            f"{x:9.1f}{y:9.1f}{z:9.1f}{t1:16.10f}{t2:16.10f}{res.residual[i]:11.2e}"
            f"{res.range[i]:10.1f}  {res.status[i]}",
            file=fh,
        )
    print(file=fh)
    with contextlib.redirect_stdout(fh):
        rc = print_table2(theo, ["linear", "exact"])
    print(f"\nmeshcat page: {page}", file=fh)
    if rc == EXIT_NOT_OK:
        report_summary(args, "demo", NOT_OK_SUMMARY)
    return rc
