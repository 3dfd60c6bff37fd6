"""``ntheo view``: meshcat view of the instrument aimed at targets.

::

    ntheo view TARGETS.csv [--instrument FILE.json [--method linear|exact]
                            | --urdf ROBOT.urdf --joints PAN TILT --frame FRAME --axis AX
                              [--q0 FILE.json]]
                           [--html OUT.html] [--face 1|2] [--exaggerate F]

Targets are aimed as ``ntheo aim`` aims them (same solver default: exact; same
URDF chain and ``--q0``), after checking that there are at most
:data:`ntheo_pin.viz.scene.MAX_TARGETS` of them.  With ``--urdf`` the instrument is
drawn from the URDF's own box, cylinder and sphere visuals
(:func:`ntheo_pin.viz.urdf_visuals.urdf_visuals`; meshes are skipped with a note).

With ``--html`` the self-contained page is written (atomically) and its path
printed; without it a meshcat server is started on 127.0.0.1, its URL printed
on stdout, and the scene served until Ctrl-C.  Exit code 0 when every target is
reached (status ``ok``), 3 when some is not, 2 for unusable input.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from ..errors import NTheoError
from ..robot.chain import ChainAimer
from ..viz.page import serve, write_page
from ..viz.scene import MAX_TARGETS, exaggerated_instrument
from ..viz.urdf_visuals import urdf_visuals
from .common import (
    EXIT_NOT_OK,
    EXIT_OK,
    add_face_arg,
    add_instrument_arg,
    add_method_arg,
    add_urdf_chain_args,
    check_chain_options,
    exit_codes,
    load_instrument,
    read_q0,
    read_targets,
)

__all__ = ["register", "run"]


def register(subparsers) -> None:
    """Add the ``view`` parser."""
    p = subparsers.add_parser(
        "view", help="meshcat view of the aimed laser (live server or self-contained page)",
        description="Aim at the targets and show instrument, axis lines, beams and targets "
        "in meshcat: a live server on 127.0.0.1 (default) or a self-contained HTML page. "
        + exit_codes("some target not reached (status not ok)"))
    p.add_argument("targets", metavar="TARGETS",
                   help="CSV with header x,y,z (or .npy); instrument unit, or metres with --urdf")
    add_instrument_arg(p)
    p.add_argument("--html", metavar="OUT.html", default=None,
                   help="write a self-contained page instead of serving (default: serve on "
                   "127.0.0.1 until Ctrl-C)")
    add_face_arg(p)
    add_method_arg(p)
    p.add_argument("--exaggerate", type=float, default=1.0, metavar="F",
                   help="display factor for the deviations from the orthogonal, intersecting "
                   "instrument (angles and offsets; default 1 = true scale)")
    add_urdf_chain_args(p)
    p.set_defaults(func=run)


def _aim_urdf(args, T: np.ndarray, face: int):
    """(instrument lines, AimResult, URDF visuals, notes) for the ``--urdf`` form."""
    chain = ChainAimer.from_urdf(args.urdf, joints=tuple(args.joints), frame=args.frame,
                                 axis=args.axis, q0=read_q0(args.q0), q0_file=args.q0)
    visuals, notes = urdf_visuals(chain, args.urdf)
    res = chain.aim(T, face=face)
    return chain.lines, res, visuals, notes   # lines: pan, tilt axes and ray at theta = 0 [m]


def run(args: argparse.Namespace) -> int:
    """Check the input, aim, then write the page or serve; return the exit code."""
    check_chain_options(args)
    face = int(args.face)
    T = read_targets(args.targets, "metres" if args.urdf else "instrument units")
    if T.shape[0] > MAX_TARGETS:          # before loading or aiming anything
        raise NTheoError(f"{args.targets}: {T.shape[0]} targets: the viewer draws at most "
                         f"{MAX_TARGETS} (one meshcat object each); select a subset")
    visuals, notes = None, []
    if args.urdf:
        theo, res, visuals, notes = _aim_urdf(args, T, face)
    else:
        theo = load_instrument(args.instrument)
        res = theo.aim(T, face=face, method=args.method)
    exaggerated_instrument(theo, args.exaggerate)     # validate before any output
    n_ok = int(np.count_nonzero(res.status == "ok"))
    how = "URDF chain" if args.urdf else f"method {args.method or 'exact'}"
    print(f"ntheo view: {n_ok}/{len(res)} targets reached (face {face}, {how}, "
          f"exaggerate {args.exaggerate:g})", file=sys.stderr)
    kw = dict(face=face, exaggerate=args.exaggerate, visuals=visuals)
    if args.html:
        info = write_page(args.html, theo, res, **kw)
        _print_notes(notes + info.notes)
        print(args.html)
    else:
        def announce(url: str) -> None:
            print(url, flush=True)
            print("ntheo view: serving on 127.0.0.1 only; press Ctrl-C to stop",
                  file=sys.stderr, flush=True)
        info = serve(theo, res, announce=announce, **kw)
        _print_notes(notes + info.notes)
    return EXIT_OK if n_ok == len(res) else EXIT_NOT_OK


def _print_notes(notes: list[str]) -> None:
    for note in notes:
        print(f"ntheo view: note: {note}", file=sys.stderr)
