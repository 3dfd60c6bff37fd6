"""``ntheo gaze``: whole-body gaze, any number of joints pointing a frame axis at targets (pink).

::

    ntheo gaze TARGETS.csv --urdf ROBOT.urdf --frame FRAME --axis AX --joints J1 J2 [J3 ...]
               [--q0 FILE] [--floating-base] [--hold FRAME ...] [--seed PAN TILT]
               [--tol RAD] [--max-iterations N] [-o OUT.csv|.npy] [--html PAGE.html]

The joints named by ``--joints`` move (``root_joint``: the free-flyer of
``--floating-base``); every other joint stays at ``--q0``.  Each target is solved
from ``--q0`` by :class:`ntheo_pin.pink.gaze.GazeSolver` (pink's QP steps on a
:class:`~ntheo_pin.pink.look_at.LookAtTask`, frames of ``--hold`` kept in place,
within the joint limits) to the pointing tolerance ``--tol``.  One row per target:
the status, pink steps, pointing error [rad], held frames' largest displacement,
and the full configuration (one column per coordinate, ``q_<joint>``; multi-coordinate
joints ``q_<joint>_<k>``).  ``--html`` writes a page of the whole robot posed at each
answer (the robot's own meshes).  Needs the extra ``pink`` (``pip install 'ntheo_pin[pink]'``).
"""

from __future__ import annotations

import argparse
import sys
import types
import warnings
from typing import TYPE_CHECKING

import numpy as np

from ..errors import NTheoError
from ..files.atomic import Outputs
from ..files.tables import TableWriter
from ..robot.urdf import BEAM_AXES
from .common import EXIT_NOT_OK, EXIT_OK, add_output_arg, exit_codes, read_q0, read_targets
from .report import StatusCounts, add_quiet_arg, report_not_ok

if TYPE_CHECKING:  # pinocchio: imported only where a URDF is read
    import pinocchio

__all__ = ["register", "run", "GAZE_COLUMNS", "MAX_GAZE_TARGETS"]

#: The columns before the configuration's.
GAZE_COLUMNS = ["target", "x", "y", "z", "status", "iterations", "pointing_error", "hold_error"]
#: Targets per run (each is an iterative whole-body solve; the page draws each).
MAX_GAZE_TARGETS = 2000


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``gaze`` parser."""
    p = sub.add_parser(
        "gaze",
        help="whole-body gaze: chosen joints point a frame axis at targets (pink)",
        description="Point the axis of a frame at each target by moving the chosen joints (any "
        "number: a 3-joint neck, torso and head, the free-flyer and the legs), the others fixed "
        "at --q0, solved with pink to a pointing tolerance within the joint limits. Columns: "
        + ",".join(GAZE_COLUMNS)
        + ", then q_<joint>... "
        + exit_codes("output written but some target not reached within the limits"),
    )
    p.add_argument("targets", metavar="TARGETS", help="CSV with header x,y,z (or .npy), metres, world frame")
    p.add_argument(
        "--urdf", metavar="ROBOT.urdf", required=True, help="the robot: a file or package://PKG/... (as for ntheo aim)"
    )
    p.add_argument("--frame", metavar="FRAME", required=True, help="frame carrying the axis")
    p.add_argument(
        "--axis", default="z", choices=sorted(BEAM_AXES), help="the axis in FRAME (default z, a camera's optical axis)"
    )
    p.add_argument(
        "--joints",
        nargs="+",
        metavar="JOINT",
        required=True,
        help="the joints that may move (root_joint: the free-flyer)",
    )
    p.add_argument(
        "--q0",
        metavar="FILE",
        help="start posture: a JSON map joint name -> value, or a full configuration "
        "(JSON list or .npy) (default: neutral)",
    )
    p.add_argument(
        "--floating-base",
        action="store_true",
        help="build the model with a free-flyer root joint 'root_joint' (default: fixed base)",
    )
    p.add_argument(
        "--package-dir",
        metavar="DIR",
        action="append",
        default=None,
        help="folder of package:// meshes (repeatable) (default: none)",
    )
    p.add_argument(
        "--hold",
        metavar="FRAME",
        action="append",
        default=None,
        help="frame kept at its placement at --q0, e.g. a foot (repeatable) (default: none)",
    )
    p.add_argument(
        "--seed",
        nargs=2,
        metavar=("PAN", "TILT"),
        default=None,
        help="start each solve at the exact in-limit answer of these two joints (ChainAimer) (default: start at --q0)",
    )
    p.add_argument("--tol", type=float, default=1e-6, metavar="RAD", help="pointing tolerance [rad] (default 1e-6)")
    p.add_argument(
        "--max-iterations", type=int, default=200, metavar="N", help="pink steps per target at most (default 200)"
    )
    add_output_arg(p)
    p.add_argument(
        "--html",
        metavar="PAGE.html",
        default=None,
        help="also write a page of the whole robot posed at each answer (default: none)",
    )
    add_quiet_arg(p)
    p.set_defaults(func=run)


def _solver(args: argparse.Namespace):
    try:
        from ..pink import GazeSolver
    except ImportError as exc:
        raise NTheoError(str(exc)) from None
    q0 = read_q0(args.q0)
    return GazeSolver.from_urdf(
        args.urdf,
        args.frame,
        args.axis,
        args.joints,
        q0,
        floating_base=args.floating_base,
        package_dirs=args.package_dir or [],
        hold=args.hold or (),
        seed_joints=args.seed,
        tol=args.tol,
        max_iterations=args.max_iterations,
    )


def q_columns(model: pinocchio.Model) -> list[str]:
    """Column names of a configuration: ``q_<joint>``, or ``q_<joint>_<k>`` per coordinate."""
    out = []
    for j in range(1, model.njoints):
        n, nq = model.names[j], model.joints[j].nq
        out += [f"q_{n}"] if nq == 1 else [f"q_{n}_{k}" for k in range(nq)]
    return out


def run(args: argparse.Namespace) -> int:
    """Read, check and solve every target, write the rows (and the page); the exit code."""
    T = read_targets(args.targets, "metres")
    if T.shape[0] > MAX_GAZE_TARGETS:
        raise NTheoError(f"{args.targets}: {T.shape[0]} targets: at most {MAX_GAZE_TARGETS}")
    if not 0.0 < args.tol < 1.0:
        raise NTheoError(f"--tol must be in (0, 1) rad, got {args.tol!r}")
    if args.max_iterations < 1:
        raise NTheoError(f"--max-iterations must be positive, got {args.max_iterations}")
    with Outputs() as outs:  # every output checked before any work
        table = outs.add(args.output or "-", "-o")
        page = outs.add(args.html, "--html")
        solver = _solver(args)
        res = solver.solve_targets(T)
        qcols = q_columns(solver.full_model)
        with TableWriter(table, GAZE_COLUMNS + qcols) as out:
            cols = {
                "target": np.arange(len(res), dtype=np.int64),
                "x": T[:, 0],
                "y": T[:, 1],
                "z": T[:, 2],
                "status": res.status,
                "iterations": res.iterations.astype(np.int64),
                "pointing_error": res.pointing_error,
                "hold_error": res.hold_error,
            }
            cols.update({c: res.q[:, k] for k, c in enumerate(qcols)})
            out.write(cols)
        if page is not None:
            page.write_text(_page(solver, res, args))
    counts = StatusCounts(res.status)
    print(
        f"ntheo gaze: {counts.total - counts.not_ok}/{counts.total} targets reached "
        f"(joints {' '.join(solver.joints)}; max pointing error "
        f"{float(np.max(res.pointing_error)):.3g} rad)",
        file=sys.stderr,
    )
    if counts.not_ok:
        report_not_ok(args, "gaze", counts)
    return EXIT_NOT_OK if counts.not_ok else EXIT_OK


def _page(solver, res, args) -> str:
    """The whole robot posed at each answer, animated from --q0 (the robot's own meshes)."""
    from ..viz.page import robot_html
    from ..viz.robot import MeshNotFoundWarning, pose_frames, visual_model
    from ..viz.scene import MAX_TARGETS

    if len(res) > MAX_TARGETS:
        raise NTheoError(f"--html: {len(res)} targets: the viewer draws at most {MAX_TARGETS}")
    robot = types.SimpleNamespace(
        model=solver.full_model, data=solver.full_model.createData(), frame_id=solver.frame_id, beam=solver.beam
    )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", MeshNotFoundWarning)
        gmodel, notes = visual_model(robot, solver.file, args.package_dir or [])
    for w in caught:
        if not issubclass(w.category, MeshNotFoundWarning):
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    html, info = robot_html(robot, res, gmodel, poses=pose_frames(solver.full_model, solver.q0, res.q))
    for note in notes + info.notes:
        print(f"ntheo gaze: note: {note}", file=sys.stderr)
    return html
