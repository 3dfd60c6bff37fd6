"""``ntheo view --trajectory TRAJ.csv [TARGETS] [--plot OUT.png]``.

Play a trajectory of ``ntheo track`` / ``ntheo trace`` in meshcat (page or live server) and plot it.
"""

from __future__ import annotations

import argparse
import warnings
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from ..errors import NTheoError
from ..files.atomic import Outputs
from ..files.tables import read_table
from .common import EXIT_NOT_OK, EXIT_OK, chain_from_args, load_instrument
from .report import report_summary

if TYPE_CHECKING:
    from ..core.instrument import Instrument
    from ..robot.chain import ChainAimer

__all__ = ["run_trajectory", "TRAJECTORY_INPUT"]

#: Columns read from a trajectory file (the status is given by the pointing error).
TRAJECTORY_INPUT = ["t", "theta1", "theta2", "dtheta1", "dtheta2", "pointing_error"]


def run_trajectory(
    args: argparse.Namespace,
    emit_html: Callable[[str, str], None],
    announce: Callable[[str], None],
    print_notes: Callable[[list[str]], None],
) -> int:
    """Read the trajectory (and the target path), plot and show it.

    Exit 3 when some sample misses its target by more than 1e-9 rad.
    """
    from ..track.tracker import TRACKING_TOL
    from ..viz.trajectory import plot_trajectory, serve_trajectory, trajectory_html

    if not args.trajectory:
        raise NTheoError("--plot needs --trajectory")
    cols = read_table(args.trajectory, TRAJECTORY_INPUT)
    t = cols["t"]
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        raise NTheoError(f"{args.trajectory}: data row {bad[0] + 2}: t is not after the previous row's")
    theta = np.stack([cols["theta1"], cols["theta2"]], axis=1)
    dtheta = np.stack([cols["dtheta1"], cols["dtheta2"]], axis=1)
    path = None
    if args.targets:
        pc = read_table(args.targets, ["x", "y", "z"])
        path = np.stack([pc["x"], pc["y"], pc["z"]], axis=1)
    gmodel, notes = None, list[str]()
    aimer: ChainAimer | Instrument
    if args.urdf:
        from ..viz.robot import MeshNotFoundWarning, visual_model

        aimer = chain_from_args(args)
        assert aimer.file is not None  # from_urdf sets it
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", MeshNotFoundWarning)
            gmodel, notes = visual_model(aimer, aimer.file, args.package_dir or [])
    else:
        aimer = load_instrument(args.instrument)
    if args.plot:
        png = plot_trajectory(t, dtheta, cols["pointing_error"], title=f"{args.trajectory}: {len(t)} samples")
        with Outputs() as outs:
            out = outs.add(args.plot, "--plot", suffix=".png", binary=True)
            assert out is not None
            out.write(png)
        print(args.plot)
    if args.html:
        html, info = trajectory_html(aimer, t, theta, path, gmodel=gmodel)
        print_notes(notes + info.notes)
        emit_html(args.html, html)
    elif not args.plot:
        info = serve_trajectory(aimer, t, theta, path, gmodel=gmodel, announce=announce)
        print_notes(notes + info.notes)
    miss = int(np.count_nonzero(cols["pointing_error"] > TRACKING_TOL))
    if miss:
        report_summary(args, "view", f"{miss} of {len(t)} samples miss their target by more than {TRACKING_TOL:g} rad")
    return EXIT_NOT_OK if miss else EXIT_OK
