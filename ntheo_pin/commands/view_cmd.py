"""``ntheo view``: meshcat view of the instrument aimed at targets.

::

    ntheo view TARGETS.csv [--instrument FILE.json | --urdf ROBOT.urdf --joints PAN TILT
                            --frame FRAME --axis AX] [--html OUT.html] [--face 1|2]
                            [--exaggerate F]

With ``--html`` the self-contained page is written (atomically) and its path
printed; without it a meshcat server is started on 127.0.0.1, its URL printed
on stdout, and the scene served until Ctrl-C.  Exit code 0 when every target is
reached (status ``ok``), 3 when some is not, 2 for unusable input.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

__all__ = ["register", "run"]


def register(subparsers) -> None:
    """Add the ``view`` parser."""
    from ..cli import add_instrument_arg
    p = subparsers.add_parser(
        "view", help="meshcat view of the aimed laser (live server or self-contained page)",
        description="Aim at the targets and show instrument, axis lines, beams and targets "
        "in meshcat: a live server on 127.0.0.1 (default) or a self-contained HTML page.")
    p.add_argument("targets", metavar="TARGETS",
                   help="CSV with header x,y,z (or .npy); instrument unit, or metres with --urdf")
    add_instrument_arg(p)
    p.add_argument("--html", metavar="OUT.html", default=None,
                   help="write a self-contained page instead of serving")
    p.add_argument("--face", choices=["1", "2"], default="1",
                   help="1: beam on the positive side of the plane of the vertical and the moved horizontal axis (theta2 in (0, pi) for a usual instrument); 2: the other side")
    p.add_argument("--exaggerate", type=float, default=1.0, metavar="F",
                   help="display factor for the deviations from the orthogonal, intersecting "
                   "instrument (angles and offsets; default 1 = true scale)")
    g = p.add_argument_group("URDF chain (targets in metres, URDF root frame)")
    g.add_argument("--urdf", metavar="ROBOT.urdf")
    g.add_argument("--joints", nargs=2, metavar=("PAN", "TILT"))
    g.add_argument("--frame", metavar="FRAME", help="frame carrying the ray")
    g.add_argument("--axis", default="x", choices=["x", "y", "z", "-x", "-y", "-z"],
                   help="ray direction in FRAME (default x)")
    p.set_defaults(func=run)


def _aim_urdf(args, T: np.ndarray, face: int):
    """(instrument, AimResult) for the ``--urdf`` form."""
    from ..errors import NTheoError
    if args.instrument:
        raise NTheoError("--instrument and --urdf are exclusive")
    if not args.joints or not args.frame:
        raise NTheoError("--urdf needs --joints PAN TILT and --frame FRAME")
    try:
        from ..chain import ChainAimer
    except ImportError as exc:
        raise NTheoError(f"--urdf is not available in this build ({exc})") from exc
    chain = ChainAimer.from_urdf(args.urdf, joints=tuple(args.joints), frame=args.frame,
                                 axis=args.axis, q0=None)
    res = chain.aim(T, face=face)
    theo = chain.lines           # pan axis, tilt axis and ray at theta = 0, metres
    return theo, res


def run(args: argparse.Namespace) -> int:
    """Aim, then write the page or serve; return the exit code."""
    from ..cli import EXIT_NOT_OK, EXIT_OK, load_instrument
    from ..errors import NTheoError
    from ..io import read_table
    from .. import viewer

    face = int(args.face)
    if (args.joints or args.frame) and not args.urdf:
        raise NTheoError("--joints/--frame need --urdf")
    cols = read_table(args.targets, ["x", "y", "z"])
    T = np.stack([cols["x"], cols["y"], cols["z"]], axis=1)
    if T.shape[0] == 0:
        raise NTheoError(f"{args.targets}: no targets")
    if args.urdf:
        theo, res = _aim_urdf(args, T, face)
    else:
        theo = load_instrument(args.instrument)
        res = theo.aim(T, face=face, method="linear")
    viewer.exaggerated_instrument(theo, args.exaggerate)     # validate before any output
    n_ok = int(np.count_nonzero(res.status == "ok"))
    print(f"ntheo view: {n_ok}/{len(res)} targets reached (face {face}, "
          f"exaggerate {args.exaggerate:g})", file=sys.stderr)
    if args.html:
        viewer.write_page(args.html, theo, res, face=face, exaggerate=args.exaggerate)
        print(args.html)
    else:
        def announce(url: str) -> None:
            print(url, flush=True)
            print("ntheo view: serving on 127.0.0.1 only; press Ctrl-C to stop",
                  file=sys.stderr, flush=True)
        viewer.serve(theo, res, face=face, exaggerate=args.exaggerate, announce=announce)
    return EXIT_OK if n_ok == len(res) else EXIT_NOT_OK
