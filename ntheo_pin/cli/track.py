"""``ntheo track`` and ``ntheo trace``.

Joint trajectories that follow moving targets or trace a path within the joints' velocity,
acceleration (and, for ``track``, jerk) limits.

::

    ntheo track TARGETS.csv (t,x,y,z) [--instrument FILE.json | --urdf ... --joints P T --frame F]
                --v-max V [V2] --a-max A [A2] --j-max J [J2] [--face 1|2|nearest] [-o OUT]
    ntheo trace PATH.csv (x,y,z) --speed V [--dt S] [--spacing D] (same aimer and limit options)

Output columns: ``t, theta1, theta2, dtheta1, dtheta2, pointing_error, status`` (radians,
rad/s, seconds; CSV or ``.npy`` by extension).  Velocity limits default to the URDF's;
an instrument needs all of them.  Exit codes: 0 every sample ``tracking``; 3 output
written but some sample not; 2 unusable input (file, line and field named; nothing written).
"""

from __future__ import annotations

import argparse
import re
import sys

import numpy as np

from ..errors import InputFileError, NTheoError, SolverError
from ..files.atomic import check_output_path
from ..files.tables import TableWriter, read_table
from .common import (
    EXIT_NOT_OK,
    EXIT_OK,
    add_instrument_arg,
    add_output_arg,
    add_urdf_chain_args,
    chain_from_args,
    check_chain_options,
    check_target_rows,
    exit_codes,
    load_instrument,
)
from .report import StatusCounts, add_quiet_arg, report_summary

__all__ = ["register", "register_trace", "run_track", "run_trace", "COLUMNS"]

COLUMNS = ["t", "theta1", "theta2", "dtheta1", "dtheta2", "pointing_error", "status"]
#: The options that give the Python parameters named in the messages of track and trace.
_OPTIONS = {"v_max": "--v-max", "a_max": "--a-max", "j_max": "--j-max", "beam_speed": "--speed"}
#: Parameters whose names are ordinary words: translated only where they open the message.
_LEADING = {"dt": "--dt", "spacing": "--spacing"}
_NAMES = re.compile(r"(?<![\w-])(" + "|".join(_OPTIONS) + r")\b")


def _limit_args(p: argparse.ArgumentParser, jerk: bool) -> None:
    g = p.add_argument_group("joint limits (one value for both joints, or pan tilt)")
    g.add_argument(
        "--v-max",
        nargs="+",
        type=float,
        metavar="V",
        help="velocity limit [rad/s] (default: the URDF's <limit velocity>; required for an instrument)",
    )
    g.add_argument(
        "--a-max", nargs="+", type=float, metavar="A", help="acceleration limit [rad/s^2] (no default: required)"
    )
    if jerk:
        g.add_argument(
            "--j-max", nargs="+", type=float, metavar="J", help="jerk limit [rad/s^3] (no default: required)"
        )
    p.add_argument(
        "--face",
        choices=["1", "2", "nearest"],
        default="nearest",
        help="solutions of face 1 or 2 only, or the one reachable soonest of either (default nearest)",
    )


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``track`` parser."""
    p = sub.add_parser(
        "track",
        help="follow moving targets within velocity, acceleration and jerk limits",
        description="Joint trajectory following targets given at times (columns t,x,y,z): each "
        "sample the exact solution reachable soonest, one jerk-limited step towards it (ruckig). "
        "Columns: " + ",".join(COLUMNS) + ". " + exit_codes("some sample not tracking"),
    )
    p.add_argument("targets", metavar="TARGETS", help="CSV with header t,x,y,z (or .npy)")
    _common(p, jerk=True)
    p.set_defaults(func=run_track)


def register_trace(sub: argparse._SubParsersAction) -> None:
    """Add the ``trace`` parser."""
    p = sub.add_parser(
        "trace",
        help="move the spot along a polyline at a given speed (time-optimal)",
        description="Joint trajectory moving the spot along the polyline of PATH (columns x,y,z) "
        "at --speed, on one continuous branch of exact solutions, time-optimal within the "
        "velocity and acceleration limits (toppra). Columns: "
        + ",".join(COLUMNS)
        + ". "
        + exit_codes("some sample not tracking"),
    )
    p.add_argument("path", metavar="PATH", help="CSV with header x,y,z (or .npy): the vertices")
    p.add_argument(
        "--speed",
        type=float,
        required=True,
        metavar="V",
        help="spot speed along the path [instrument unit/s, or m/s with --urdf]",
    )
    p.add_argument("--dt", type=float, default=0.01, metavar="S", help="sample period [s] (default 0.01)")
    p.add_argument(
        "--spacing",
        type=float,
        default=None,
        metavar="D",
        help="distance between the path samples solved (default speed x 0.002 s)",
    )
    _common(p, jerk=False)
    p.set_defaults(func=run_trace)


def _common(p: argparse.ArgumentParser, jerk: bool) -> None:
    add_instrument_arg(p)
    _limit_args(p, jerk)
    add_output_arg(p, "trajectory CSV or .npy")
    add_urdf_chain_args(p)
    add_quiet_arg(p)


def _aimer(args: argparse.Namespace):
    check_chain_options(args)
    check_output_path(args.output or "-")
    return chain_from_args(args) if args.urdf else load_instrument(args.instrument)


def _per_joint(values, name: str):
    if values is None:
        return None
    if len(values) not in (1, 2):
        raise NTheoError(f"{name} takes one value or two (pan tilt), got {len(values)}")
    return values[0] if len(values) == 1 else values


def _in_option_words(exc: SolverError) -> SolverError:
    """``exc`` with the parameter names it says replaced by the command line's options.

    ``exc`` comes from :func:`~ntheo_pin.track.track` or :func:`~ntheo_pin.track.trace`; ``v_max``
    becomes ``--v-max``.
    """
    if type(exc) is not SolverError:  # a subclass carries its own fields: as it is
        return exc
    msg = _NAMES.sub(lambda m: _OPTIONS[m.group(1)], str(exc))
    head = msg.split(" ", 1)[0]
    if head in _LEADING:
        msg = _LEADING[head] + msg[len(head) :]
    return SolverError(msg)


def _face(text: str):
    return text if text == "nearest" else int(text)


def _read_timed_targets(path: str, unit: str) -> tuple[np.ndarray, np.ndarray]:
    cols = read_table(path, ["t", "x", "y", "z"])
    t = cols["t"]
    T = np.stack([cols["x"], cols["y"], cols["z"]], axis=1)
    check_target_rows(T, path, unit)
    back = np.flatnonzero(np.diff(t) <= 0)
    if back.size:
        i = int(back[0]) + 1
        raise InputFileError(
            f"t = {float(t[i])!r} is not after the previous row's {float(t[i - 1])!r}",
            file=path,
            column="t",
            line=None if str(path).lower().endswith(".npy") else i + 2,
        )
    return t, T


def _write(args, traj) -> int:
    with TableWriter(args.output, COLUMNS) as out:
        out.write(traj.columns())
    counts = StatusCounts(traj.status)
    bad = int(np.count_nonzero(traj.status != "tracking"))
    if bad:
        report_summary(args, args.command, f"{bad} of {len(traj)} samples not tracking (" + counts.text() + ")")
    return EXIT_NOT_OK if bad else EXIT_OK


def run_track(args: argparse.Namespace) -> int:
    """Read, track, write; the exit code."""
    from ..track import track

    aimer = _aimer(args)
    unit = "metres" if args.urdf else "instrument units"
    t, T = _read_timed_targets(args.targets, unit)
    try:
        traj = track(
            aimer,
            t,
            T,
            v_max=_per_joint(args.v_max, "--v-max"),
            a_max=_per_joint(args.a_max, "--a-max"),
            j_max=_per_joint(args.j_max, "--j-max"),
            face=_face(args.face),
        )
    except SolverError as exc:
        raise _in_option_words(exc) from exc
    return _write(args, traj)


def run_trace(args: argparse.Namespace) -> int:
    """Read the path, trace it, write; the slow stretches on stderr; the exit code."""
    from ..track import trace

    aimer = _aimer(args)
    unit = "metres" if args.urdf else "instrument units"
    cols = read_table(args.path, ["x", "y", "z"])
    P = np.stack([cols["x"], cols["y"], cols["z"]], axis=1)
    check_target_rows(P, args.path, unit)
    try:
        traj = trace(
            aimer,
            P,
            args.speed,
            v_max=_per_joint(args.v_max, "--v-max"),
            a_max=_per_joint(args.a_max, "--a-max"),
            face=_face(args.face),
            dt=args.dt,
            spacing=args.spacing,
        )
    except SolverError as exc:
        raise _in_option_words(exc) from exc
    for seg, s0, s1, v in traj.extra["slow"]:
        print(
            f"ntheo trace: segment {seg}, path length {s0:.6g} to {s1:.6g}: the velocity "
            f"limits allow at most {v:.6g} per second there (requested {args.speed:g})",
            file=sys.stderr,
        )
    return _write(args, traj)
