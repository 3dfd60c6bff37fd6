"""The ``ntheo`` command line.

Parses arguments, calls the library, formats output; no math here.

Exit codes: 0 success (every target ``ok``), 3 output written but some target
not ``ok``, 2 unusable input (the message names file, line and field; nothing
is written), 1 unexpected internal error.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
from typing import Sequence

import numpy as np

from . import __version__
from ._jsonutil import read_json
from .errors import InputFileError, NTheoError
from .instrument import Theodolite
from .io import TableWriter, read_table

__all__ = ["main", "build_parser", "load_instrument", "add_instrument_arg", "add_urdf_chain_args",
           "read_q0",
           "EXIT_OK", "EXIT_INPUT", "EXIT_NOT_OK"]

EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_INPUT = 2
EXIT_NOT_OK = 3
EXIT_BROKEN_PIPE = 141

#: Rows processed per chunk by ``ntheo aim`` (bounds memory on big inputs).
CHUNK_ROWS = 262144

AIM_COLUMNS = ["target", "x", "y", "z", "face", "theta1", "theta2", "residual", "range",
               "iterations", "status", "axis_distance"]


def add_instrument_arg(p: argparse.ArgumentParser) -> None:
    """Add ``--instrument FILE.json`` (default: the embedded paper instrument)."""
    p.add_argument("--instrument", metavar="FILE.json",
                   help="instrument description (default: the paper's Table 1 instrument)")


def add_urdf_chain_args(p: argparse.ArgumentParser) -> None:
    """Add the URDF chain options ``--urdf --joints --frame --axis --q0`` (aim, view)."""
    g = p.add_argument_group("URDF chain (targets in metres, URDF root frame)")
    g.add_argument("--urdf", metavar="ROBOT.urdf")
    g.add_argument("--joints", nargs=2, metavar=("PAN", "TILT"))
    g.add_argument("--frame", metavar="FRAME", help="frame carrying the ray")
    g.add_argument("--axis", default="x", choices=["x", "y", "z", "-x", "-y", "-z"],
                   help="ray direction in FRAME (default x)")
    g.add_argument("--q0", metavar="FILE.json", help="JSON map joint name -> value for other joints")


def load_instrument(path: str | None) -> Theodolite:
    """The instrument of ``--instrument`` or the embedded default."""
    return Theodolite.paper() if path is None else Theodolite.from_json(path)


def _angle_out(a: np.ndarray, degrees: bool) -> np.ndarray:
    return np.rad2deg(a) if degrees else a


# --------------------------------------------------------------------- aim
def _aim_chunks(aimer, T: np.ndarray, args):
    """Yield (targets, AimResult) per chunk."""
    for start in range(0, T.shape[0], CHUNK_ROWS):
        chunk = T[start:start + CHUNK_ROWS]
        res = aimer(chunk)
        res.index = res.index + start
        yield res


def read_q0(path: str | None) -> dict | None:
    """The ``--q0`` JSON map joint name -> number (URDF chains), or None without a path.

    Raises:
        InputFileError: unreadable file, invalid JSON, not an object of numbers.
    """
    if not path:
        return None
    q0, _ = read_json(path, InputFileError, "--q0")
    if not isinstance(q0, dict) or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in q0.values()):
        raise InputFileError("--q0 must be a JSON object mapping joint names to numbers", file=path)
    return q0


def _check_range(T: np.ndarray, path: str, unit: str) -> None:
    """Refuse absurd coordinates up front, naming the file, the data row and the column."""
    from .aiming import MAX_TARGET_COORD, first_out_of_range
    bad = first_out_of_range(T)
    if bad is not None:
        i, j = bad
        raise InputFileError(f"data row {i + 1}: {float(T[i, j])!r} is out of range "
                             f"(|coordinate| <= {MAX_TARGET_COORD:g} {unit})",
                             file=path, column="xyz"[j])


def cmd_aim(args) -> int:
    face = args.face if args.face == "all" else int(args.face)
    cols = read_table(args.targets, ["x", "y", "z"])
    T = np.stack([cols["x"], cols["y"], cols["z"]], axis=1)
    _check_range(T, args.targets, "metres" if args.urdf else "instrument units")
    if args.urdf:
        if not args.joints or len(args.joints) != 2 or not args.frame:
            raise NTheoError("--urdf needs --joints PAN TILT and --frame FRAME")
        if args.instrument:
            raise NTheoError("--instrument and --urdf exclude each other")
        if args.method_given:
            raise NTheoError("--method applies to the instrument form; a URDF chain is aimed "
                             "by the linear model with Pinocchio's Jacobians")
        from .chain import ChainAimer
        q0 = read_q0(args.q0)
        chain = ChainAimer.from_urdf(args.urdf, joints=tuple(args.joints), frame=args.frame,
                                     axis=args.axis, q0=q0, q0_file=args.q0)
        aimer = lambda chunk: chain.aim(chunk, face=face)  # noqa: E731
    else:
        if args.joints or args.frame or args.q0:
            raise NTheoError("--joints/--frame/--q0 need --urdf")
        theo = load_instrument(args.instrument)
        method = args.method
        aimer = lambda chunk: theo.aim(chunk, face=face, method=method)  # noqa: E731
    all_ok = True
    with TableWriter(args.output, AIM_COLUMNS) as out:
        for res in _aim_chunks(aimer, T, args):
            all_ok &= bool(np.all(res.status == "ok"))
            out.write({
                "target": res.index.astype(np.int64),
                "x": res.targets[:, 0], "y": res.targets[:, 1], "z": res.targets[:, 2],
                "face": res.face.astype(np.int64),
                "theta1": _angle_out(res.theta[:, 0], args.degrees),
                "theta2": _angle_out(res.theta[:, 1], args.degrees),
                "residual": res.residual, "range": res.range,
                "iterations": res.iterations.astype(np.int64), "status": res.status,
                "axis_distance": res.axis_distance,
            })
    return EXIT_OK if all_ok else EXIT_NOT_OK


# --------------------------------------------------------------------- forward
def cmd_forward(args) -> int:
    theo = load_instrument(args.instrument)
    cols = read_table(args.angles, ["theta1", "theta2"])
    th = np.stack([cols["theta1"], cols["theta2"]], axis=1)
    thr = np.deg2rad(th) if args.degrees else th
    P, V = theo.forward(thr)
    names = ["theta1", "theta2", "px", "py", "pz", "vx", "vy", "vz"]
    with TableWriter(args.output, names) as out:
        out.write({"theta1": th[:, 0], "theta2": th[:, 1],
                   "px": P[:, 0], "py": P[:, 1], "pz": P[:, 2],
                   "vx": V[:, 0], "vy": V[:, 1], "vz": V[:, 2]})
    return EXIT_OK


# --------------------------------------------------------------------- reproduce
def cmd_reproduce(args) -> int:
    from .reproduce import PAPER_TABLE2, table2_errors
    theo = load_instrument(args.instrument)
    methods = ["linear", "exact"] if args.method == "both" else [args.method]
    print(f"Table 2 simulation on instrument '{theo.name}': theta1 0..350 deg, "
          "theta2 10..170 deg in 10 deg steps, targets at 2, 4, 6, 8, 10 m on the beam")
    print(f"{'':22s}{'theta1 mean':>14s}{'theta1 RMSE':>14s}{'theta2 mean':>14s}"
          f"{'theta2 RMSE':>14s}{'max |err|':>12s}  (mrad)")
    p = PAPER_TABLE2
    print(f"{'paper (Table 2)':22s}{p['theta1_mean']:14.3g}{p['theta1_rmse']:14.3g}"
          f"{p['theta2_mean']:14.3g}{p['theta2_rmse']:14.3g}{'':>12s}")
    worst = 0
    for m in methods:
        try:
            s = table2_errors(theo, method=m)
        except ImportError:
            continue
        print(f"{'ours, ' + m + ' (mean |e|)':22s}{s['theta1_mean_abs']:14.3g}{s['theta1_rmse']:14.3g}"
              f"{s['theta2_mean_abs']:14.3g}{s['theta2_rmse']:14.3g}{s['max_abs']:12.3g}")
        print(f"{'ours, ' + m + ' (mean e)':22s}{s['theta1_mean']:14.3g}{'':14s}"
              f"{s['theta2_mean']:14.3g}{'':14s}{'':12s}  "
              f"[{s['ok']}/{s['n']} ok, max {s['max_iterations']} iterations"
              + (f"; {s['other_solution']} reached by another same-face solution, not counted"
                 if s["other_solution"] else "") + "]")
        worst = max(worst, s["n"] - s["ok"])
    return EXIT_OK if worst == 0 else EXIT_NOT_OK


# --------------------------------------------------------------------- demo
DEMO_TARGETS_MM = np.array([
    [2000.0, 1500.0, 3000.0],
    [-4000.0, 2500.0, 1000.0],
    [500.0, 8000.0, -2500.0],
    [-1500.0, -1000.0, -6000.0],
    [7000.0, 300.0, 0.0],
])


def cmd_demo(args) -> int:
    theo = Theodolite.paper()
    try:
        from .viewer import write_demo_page
    except ImportError:  # pragma: no cover - the viewer ships with the package
        write_demo_page = None
    page = write_demo_page(args.html) if write_demo_page else None
    print(f"ntheo demo: instrument '{theo.name}' (paper Table 1, unit {theo.unit})")
    res = theo.aim(DEMO_TARGETS_MM, face=1)
    print(f"{'x':>9s}{'y':>9s}{'z':>9s}{'theta1 deg':>16s}{'theta2 deg':>16s}"
          f"{'residual':>11s}{'range':>10s}  status")
    for i in range(len(res)):
        x, y, z = res.targets[i]
        t1, t2 = np.rad2deg(res.theta[i])
        print(f"{x:9.1f}{y:9.1f}{z:9.1f}{t1:16.10f}{t2:16.10f}{res.residual[i]:11.2e}"
              f"{res.range[i]:10.1f}  {res.status[i]}")
    print()
    rc = cmd_reproduce(argparse.Namespace(instrument=None, method="both"))
    if page:
        print(f"\nmeshcat page: {page}")
    return rc


# --------------------------------------------------------------------- parser
def build_parser() -> argparse.ArgumentParser:
    """The argument parser with the core and the discovered sub-commands."""
    parser = argparse.ArgumentParser(
        prog="ntheo", description="Non-orthogonal shafting laser theodolite: aim, "
        "forward kinematics, URDF/Pinocchio, meshcat.")
    parser.add_argument("--version", action="version", version=f"ntheo {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    p = sub.add_parser("aim", help="angles that aim the laser at target points")
    p.add_argument("targets", metavar="TARGETS", help="CSV with header x,y,z (or .npy)")
    add_instrument_arg(p)
    p.add_argument("--face", choices=["1", "2", "all"], default="1",
                   help="1: beam on the positive side of the plane of the vertical and the moved horizontal axis (theta2 in (0, pi) for a usual instrument); 2: the other side; all: every front solution")
    p.add_argument("--method", choices=["linear", "exact"], default=None,
                   help="solver (default: exact; --face all needs exact; not for --urdf, "
                   "whose chains are aimed by the linear model with Pinocchio's Jacobians)")
    p.add_argument("--degrees", action="store_true", help="write angles in degrees")
    p.add_argument("-o", "--output", metavar="OUT", help="output CSV or .npy (default: stdout)")
    add_urdf_chain_args(p)
    p.set_defaults(func=cmd_aim)

    p = sub.add_parser("forward", help="moved laser line at given angles (eqs. 9-10)")
    p.add_argument("angles", metavar="ANGLES", help="CSV with header theta1,theta2 (or .npy)")
    add_instrument_arg(p)
    p.add_argument("--degrees", action="store_true", help="angles are in degrees")
    p.add_argument("-o", "--output", metavar="OUT", help="output CSV or .npy (default: stdout)")
    p.set_defaults(func=cmd_forward)

    p = sub.add_parser("reproduce", help="the paper's Table 2 simulation")
    add_instrument_arg(p)
    p.add_argument("--method", choices=["linear", "exact", "both"], default="both")
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser("demo", help="the main job on the embedded instrument")
    p.add_argument("--html", metavar="OUT.html", default=None,
                   help="where to write the meshcat page (default: ntheo-demo.html)")
    p.set_defaults(func=cmd_demo)

    from . import commands
    for mod in sorted(m.name for m in pkgutil.iter_modules(commands.__path__)):
        importlib.import_module(f"{commands.__name__}.{mod}").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ntheo`` console script; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    args.method_given = getattr(args, "method", None) is not None
    if getattr(args, "method", "x") is None:
        args.method = _default_method()
    try:
        return int(args.func(args))
    except NTheoError as exc:
        print(f"ntheo: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except BrokenPipeError:
        # the reader went away (e.g. `| head`): stop quietly, without a second
        # error when Python flushes stdout at exit; the output was not all
        # delivered, so exit as a process killed by SIGPIPE would (128 + 13)
        import os
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_BROKEN_PIPE


def _default_method() -> str:
    try:
        importlib.import_module(".exact", __package__)
    except ImportError:
        return "linear"
    return "exact"


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
