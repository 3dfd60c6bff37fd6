"""``ntheo view``: meshcat view of the instrument aimed at targets.

::

    ntheo view TARGETS.csv [--instrument FILE.json [--method linear|exact]
                            | --urdf ROBOT.urdf --joints PAN TILT --frame FRAME --axis AX
                              [--q0 FILE.json]]
                           [--html OUT.html] [--face 1|2] [--exaggerate F]

Targets are aimed as ``ntheo aim`` aims them (same solver default: exact; same
URDF chain options), after checking that there are at most
:data:`ntheo_pin.viz.scene.MAX_TARGETS` of them.  With ``--urdf`` the robot's own
visual geometry is drawn (meshes included, :mod:`ntheo_pin.viz.robot`), posed at
each aimed configuration in the URDF root frame, with the beams from the ray's
frame and the head turning from target to target; a mesh that cannot be found
is a note naming it.

With ``--html`` the self-contained page is written (atomically) and its path
printed; without it a meshcat server is started on 127.0.0.1, its URL printed
on stdout, and the scene served until Ctrl-C.  Exit code 0 when every target is
reached (status ``ok``), 3 when some is not, 2 for unusable input.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from typing import TYPE_CHECKING

import numpy as np

from ..core.types import Face
from ..errors import NTheoError
from ..files.atomic import atomic_write_text
from ..viz.page import robot_html, scene_html, serve, serve_robot
from ..viz.robot import MeshNotFoundWarning, visual_model
from ..viz.scene import MAX_TARGETS, exaggerated_instrument
from .common import (
    EXIT_NOT_OK,
    EXIT_OK,
    add_face_arg,
    add_instrument_arg,
    add_method_arg,
    add_urdf_chain_args,
    chain_from_args,
    check_chain_options,
    exit_codes,
    load_instrument,
    read_targets,
)
from .report import StatusCounts, add_quiet_arg, report_not_ok

if TYPE_CHECKING:
    from ..solve.result import AimResult

__all__ = ["register", "run"]


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``view`` parser."""
    p = subparsers.add_parser(
        "view",
        help="meshcat view of the aimed laser (live server or self-contained page)",
        description="Aim at the targets and show instrument, axis lines, beams and targets "
        "in meshcat: a live server on 127.0.0.1 (default) or a self-contained HTML page. "
        + exit_codes("some target not reached (status not ok)"),
    )
    p.add_argument(
        "targets",
        metavar="TARGETS",
        nargs="?",
        help="CSV with header x,y,z (or .npy); instrument unit, or metres with --urdf "
        "(with --trajectory: the target path drawn, optional)",
    )
    add_instrument_arg(p)
    p.add_argument(
        "--html",
        metavar="OUT.html",
        default=None,
        help="write a self-contained page instead of serving ('-': standard output) "
        "(default: serve on 127.0.0.1 until Ctrl-C)",
    )
    add_face_arg(p)
    add_method_arg(p)
    p.add_argument(
        "--exaggerate",
        type=float,
        default=1.0,
        metavar="F",
        help="display factor for the deviations from the orthogonal, intersecting "
        "instrument (angles and offsets; default 1 = true scale)",
    )
    add_urdf_chain_args(p)
    g = p.add_argument_group("trajectories (ntheo track / ntheo trace output)")
    g.add_argument(
        "--trajectory",
        metavar="TRAJ.csv",
        default=None,
        help="play this trajectory (columns t,theta1,theta2,dtheta1,dtheta2,"
        "pointing_error) instead of aiming at the targets (default: none)",
    )
    g.add_argument(
        "--plot",
        metavar="OUT.png",
        default=None,
        help="with --trajectory: also write the pointing error and joint velocities "
        "against time as a PNG (default: none)",
    )
    p.add_argument(
        "--allow-mesh-outside",
        action="store_true",
        help="with --urdf, also draw meshes outside their package:// folder or the "
        "URDF's folder tree (default: such a mesh is a warning and not drawn; "
        "absolute paths are always read)",
    )
    add_quiet_arg(p)
    p.set_defaults(func=run)


def _emit_html(path: str, html: str) -> None:
    """Write the page atomically, or to standard output for ``-``; the path is printed (stderr for -)."""
    if path == "-":
        sys.stdout.write(html)
        sys.stdout.flush()
        return
    try:
        atomic_write_text(path, html)
    except OSError as exc:
        raise NTheoError(f"cannot write {path}: {exc.strerror or exc}") from exc
    print(path)


def _announce(url: str) -> None:
    print(url, flush=True)
    print("ntheo view: serving on 127.0.0.1 only; press Ctrl-C to stop", file=sys.stderr, flush=True)


def _run_robot(args: argparse.Namespace, T: np.ndarray, face: Face) -> int:
    """``--urdf``: the robot's own meshes, posed at each aimed configuration (root frame)."""
    chain = chain_from_args(args)
    assert chain.file is not None  # from_urdf sets it
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", MeshNotFoundWarning)
        gmodel, notes = visual_model(chain, chain.file, args.package_dir or [], allow_outside=args.allow_mesh_outside)
    for w in caught:
        if not issubclass(w.category, MeshNotFoundWarning):
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    res = chain.aim(T, face=face, method=args.method or "exact")
    n_ok = int(np.count_nonzero(res.status == "ok"))
    print(
        f"ntheo view: {n_ok}/{len(res)} targets reached ({faces_text(res)}, URDF chain "
        f"{chain.joints[0]}, {chain.joints[1]}; {gmodel.ngeoms} visual geometries)",
        file=sys.stderr,
    )
    if args.exaggerate != 1.0:
        notes.append("--exaggerate applies to the instrument view; the robot is drawn as it is")
    if args.html:
        html, info = robot_html(chain, res, gmodel)
        _print_notes(notes + info.notes)
        _emit_html(args.html, html)
    else:
        info = serve_robot(chain, res, gmodel, announce=_announce)
        _print_notes(notes + info.notes)
    return _exit(args, res)


def run(args: argparse.Namespace) -> int:
    """Check the input, aim, then write the page or serve; return the exit code."""
    check_chain_options(args)
    if args.trajectory or args.plot:
        from .view_trajectory import run_trajectory

        return run_trajectory(args, _emit_html, _announce, _print_notes)
    if not args.targets:
        raise NTheoError("TARGETS is required (or --trajectory)")
    face: Face = 1 if args.face == "1" else 2
    T = read_targets(args.targets, "metres" if args.urdf else "instrument units")
    if T.shape[0] > MAX_TARGETS:  # before loading or aiming anything
        raise NTheoError(
            f"{args.targets}: {T.shape[0]} targets: the viewer draws at most "
            f"{MAX_TARGETS} (one meshcat object each); select a subset"
        )
    if args.urdf:
        return _run_robot(args, T, face)
    theo = load_instrument(args.instrument)
    from .aim import choose_backend  # the backend ntheo aim takes for these rows: the same angles

    res = theo.aim(T, face=face, method=args.method, backend=choose_backend("auto", T.shape[0]))
    exaggerated_instrument(theo, args.exaggerate)  # validate before any output
    n_ok = int(np.count_nonzero(res.status == "ok"))
    print(
        f"ntheo view: {n_ok}/{len(res)} targets reached ({faces_text(res)}, method "
        f"{args.method or 'exact'}, exaggerate {args.exaggerate:g})",
        file=sys.stderr,
    )
    kw = dict(face=face, exaggerate=args.exaggerate)
    if args.html:
        html, info = scene_html(theo, res, **kw)
        _print_notes(info.notes)
        _emit_html(args.html, html)
    else:
        info = serve(theo, res, announce=_announce, **kw)
        _print_notes(info.notes)
    return _exit(args, res)


def faces_text(res: AimResult) -> str:
    """The faces of the result's ``ok`` rows, for the summary line.

    ``face 2``, ``faces 1 and 2``, or ``no face`` (no row reached; a row's face may differ from
    ``--face``, e.g. TIAGo's head, whose tilt limits lie on face 2).
    """
    faces = sorted({int(f) for f in res.face[res.status == "ok"]})
    if not faces:
        return "no face"
    return f"face {faces[0]}" if len(faces) == 1 else "faces " + " and ".join(map(str, faces))


def _exit(args: argparse.Namespace, res) -> int:
    """0 when every row is ``ok``, else the exit-3 summary (unless ``--quiet``) and 3."""
    counts = StatusCounts(res.status)
    if counts.not_ok == 0:
        return EXIT_OK
    report_not_ok(args, "view", counts)
    return EXIT_NOT_OK


def _print_notes(notes: list[str]) -> None:
    for note in notes:
        print(f"ntheo view: note: {note}", file=sys.stderr)
