"""What every ``ntheo`` command shares: exit codes, option definitions, reading inputs.

Exit codes (every command): 0 success, 3 output written but some row not
``ok`` (or a result with warnings), 2 unusable input (the message names file,
line and field; nothing is written), 1 unexpected internal error, 141 the
reader of standard output went away (as a process killed by SIGPIPE).
"""

from __future__ import annotations

import argparse

import numpy as np

from ..errors import InputFileError, NTheoError
from ..files.jsonfile import read_json
from ..files.tables import read_table
from ..robot.urdf import BEAM_AXES
from ..solve.dispatch import METHODS
from ..solve.result import MAX_TARGET_COORD, first_out_of_range
from ..theodolite import Theodolite

__all__ = [
    "EXIT_OK", "EXIT_INTERNAL", "EXIT_INPUT", "EXIT_NOT_OK", "EXIT_BROKEN_PIPE",
    "exit_codes", "add_instrument_arg", "add_face_arg", "add_method_arg", "add_output_arg",
    "add_degrees_arg", "add_urdf_chain_args", "check_chain_options", "load_instrument",
    "read_targets", "read_q0", "angle_out", "face_value",
]

EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_INPUT = 2
EXIT_NOT_OK = 3
EXIT_BROKEN_PIPE = 141

FACE_HELP = ("1: beam on the positive side of the plane of the vertical and the moved "
             "horizontal axis (theta2 in (0, pi) for a usual instrument); 2: the other side")


def exit_codes(not_ok: str) -> str:
    """The ``Exit codes`` paragraph of a command's help; ``not_ok`` says what exit 3 means."""
    return (f"Exit codes: 0 success; 3 {not_ok}; 2 unusable input (the message names file, "
            "line and field; nothing is written); 1 internal error.")


def add_instrument_arg(p: argparse.ArgumentParser) -> None:
    """Add ``--instrument FILE.json`` (default: the embedded paper instrument)."""
    p.add_argument("--instrument", metavar="FILE.json",
                   help="instrument description (default: the paper's Table 1 instrument)")


def add_face_arg(p: argparse.ArgumentParser, *, allow_all: bool = False) -> None:
    """Add ``--face 1|2`` (and ``all`` when ``allow_all``), default 1."""
    choices = ["1", "2"] + (["all"] if allow_all else [])
    extra = "; all: every front solution" if allow_all else ""
    p.add_argument("--face", choices=choices, default="1",
                   help=f"{FACE_HELP}{extra} (default 1)")


def add_method_arg(p: argparse.ArgumentParser) -> None:
    """Add ``--method exact|linear`` (default: exact)."""
    p.add_argument("--method", choices=list(METHODS), default=None,
                   help="aiming solver: exact (all-branch, closed form) or linear (the paper's "
                   "model, eqs. 11-24) (default exact)")


def add_output_arg(p: argparse.ArgumentParser, what: str = "output CSV or .npy") -> None:
    """Add ``-o/--output`` (default: standard output; ``-`` is standard output too)."""
    p.add_argument("-o", "--output", metavar="OUT",
                   help=f"{what} (default: standard output, also '-')")


def add_degrees_arg(p: argparse.ArgumentParser, verb: str = "write") -> None:
    """Add ``--degrees`` (angles in degrees instead of radians)."""
    p.add_argument("--degrees", action="store_true",
                   help=f"{verb} angles in degrees (default radians)")


def add_urdf_chain_args(p: argparse.ArgumentParser) -> None:
    """Add the URDF chain options ``--urdf --joints --frame --axis --q0`` (aim, view)."""
    g = p.add_argument_group("URDF chain (targets in metres, URDF root frame)")
    g.add_argument("--urdf", metavar="ROBOT.urdf",
                   help="aim a pan-tilt chain of this URDF instead of an instrument (default: none)")
    g.add_argument("--joints", nargs=2, metavar=("PAN", "TILT"),
                   help="the two revolute joints, the one nearer the root first (no default; needed "
                   "with --urdf)")
    g.add_argument("--frame", metavar="FRAME", help="frame carrying the ray (no default; needed with --urdf)")
    g.add_argument("--axis", default="x", choices=sorted(BEAM_AXES),
                   help="ray direction in FRAME (default x)")
    g.add_argument("--q0", metavar="FILE.json",
                   help="JSON map joint name -> value for the other joints (default: neutral)")


def check_chain_options(args: argparse.Namespace) -> None:
    """Refuse contradictory instrument / URDF chain options (one message per conflict).

    Raises:
        NTheoError: ``--urdf`` without ``--joints``/``--frame``, with
            ``--instrument`` or an explicit ``--method``; chain options without ``--urdf``.
    """
    if getattr(args, "urdf", None):
        if not args.joints or len(args.joints) != 2 or not args.frame:
            raise NTheoError("--urdf needs --joints PAN TILT and --frame FRAME")
        if args.instrument:
            raise NTheoError("--instrument and --urdf exclude each other")
        if getattr(args, "method", None) is not None:
            raise NTheoError("--method applies to the instrument form; a URDF chain is aimed "
                             "by the linear model with Pinocchio's Jacobians")
    elif getattr(args, "joints", None) or getattr(args, "frame", None) or getattr(args, "q0", None):
        raise NTheoError("--joints/--frame/--q0 need --urdf")


def load_instrument(path: str | None) -> Theodolite:
    """The instrument of ``--instrument`` or the embedded default."""
    return Theodolite.paper() if path is None else Theodolite.from_json(path)


def read_targets(path: str, unit: str) -> np.ndarray:
    """Targets ``(N, 3)`` from a CSV (header x,y,z) or ``.npy``, checked for absurd coordinates.

    Raises:
        InputFileError: unreadable table, or a coordinate beyond
            :data:`~ntheo_pin.solve.result.MAX_TARGET_COORD`, naming the file,
            the data row and the column.
    """
    cols = read_table(path, ["x", "y", "z"])
    T = np.stack([cols["x"], cols["y"], cols["z"]], axis=1)
    bad = first_out_of_range(T)
    if bad is not None:
        i, j = bad
        raise InputFileError(f"data row {i + 1}: {float(T[i, j])!r} is out of range "
                             f"(|coordinate| <= {MAX_TARGET_COORD:g} {unit})",
                             file=path, column="xyz"[j])
    return T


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


def angle_out(a: np.ndarray, degrees: bool) -> np.ndarray:
    """Angles for output: radians, or degrees with ``--degrees``."""
    return np.rad2deg(a) if degrees else a


def face_value(text: str) -> int | str:
    """``--face`` as the API takes it: 1, 2 or ``"all"``."""
    return text if text == "all" else int(text)
