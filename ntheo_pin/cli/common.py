"""What every ``ntheo`` command shares: exit codes, option definitions, reading inputs.

Exit codes (every command): 0 success, 3 output written but some row not
``ok`` (or a result with warnings), 2 unusable input (the message names file,
line and field; nothing is written), 1 unexpected internal error, 141 the
reader of standard output went away (as a process killed by SIGPIPE).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Iterator
from typing import TYPE_CHECKING, cast

import numpy as np

from ..core.instrument import Instrument, as_float, name_problem
from ..core.types import FaceOrAll
from ..errors import InputFileError, InstrumentError, NTheoError, line_of, short_repr
from ..files.jsonfile import read_data_json, read_json
from ..files.tables import iter_table, read_npy_vector, read_table
from ..solve.options import METHODS
from ..solve.result import MAX_TARGET_COORD, first_out_of_range

if TYPE_CHECKING:
    from ..robot.chain import ChainAimer
    from ..theodolite import Theodolite

__all__ = [
    "EXIT_OK",
    "EXIT_INTERNAL",
    "EXIT_INPUT",
    "EXIT_NOT_OK",
    "EXIT_BROKEN_PIPE",
    "exit_codes",
    "cli_words",
    "CLI_WORDS",
    "add_instrument_arg",
    "add_face_arg",
    "add_method_arg",
    "add_output_arg",
    "add_degrees_arg",
    "add_urdf_chain_args",
    "check_chain_options",
    "load_instrument",
    "read_targets",
    "read_q0",
    "chain_from_args",
    "chain_aim_q",
    "angle_out",
    "face_value",
    "add_threads_arg",
    "iter_targets",
    "check_target_rows",
    "load_plain_instrument",
    "BEAM_AXIS_CHOICES",
]

EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_INPUT = 2
EXIT_NOT_OK = 3
EXIT_BROKEN_PIPE = 141

FACE_HELP = (
    "1: beam on the positive side of the plane of the vertical and the moved "
    "horizontal axis (theta2 in (0, pi) for a usual instrument); 2: the other side"
)


#: Library messages in Python spelling and the same words on the command line (:func:`cli_words`).
CLI_WORDS = (("face='all' needs method='exact'", "--face all needs --method exact"),)


def cli_words(message: str) -> str:
    """``message`` of a library error in the command line's words (``--face all``, not ``face='all'``).

    Each Python phrase of :data:`CLI_WORDS` replaced by its option spelling.
    """
    for python, cli in CLI_WORDS:
        message = message.replace(python, cli)
    return message


def exit_codes(not_ok: str | None) -> str:
    """The ``Exit codes`` paragraph of a command's help.

    ``not_ok`` says what exit 3 means (with a one-line summary on stderr, silenced by ``--quiet``),
    None for a command that never exits 3.
    """
    three = f"3 {not_ok} (a one-line summary on stderr, unless --quiet); " if not_ok is not None else ""
    never = "" if not_ok is not None else " Never 3: no row of its output can fail."
    return (
        f"Exit codes: 0 success; {three}2 unusable input (the message names file, "
        f"line and field; nothing is written); 1 internal error.{never}"
    )


class _BeamAxes:
    """The ``--axis`` choices (:data:`ntheo_pin.robot.urdf.BEAM_AXES`, sorted).

    Looked up only when an ``--axis`` is given or a help printed: the URDF module (lxml) stays
    unloaded otherwise.
    """

    def _axes(self) -> list[str]:
        from ..robot.urdf import BEAM_AXES

        return sorted(BEAM_AXES)

    def __contains__(self, value: object) -> bool:
        return value in self._axes()

    def __iter__(self) -> Iterator[str]:
        return iter(self._axes())

    def __len__(self) -> int:
        return len(self._axes())


#: ``--axis`` choices (the beam axes of a URDF frame).
BEAM_AXIS_CHOICES = _BeamAxes()


def add_instrument_arg(p: argparse.ArgumentParser) -> None:
    """Add ``--instrument FILE.json`` (default: the embedded paper instrument)."""
    p.add_argument(
        "--instrument", metavar="FILE.json", help="instrument description (default: the paper's Table 1 instrument)"
    )


def add_face_arg(p: argparse.ArgumentParser, *, allow_all: bool = False) -> None:
    """Add ``--face 1|2`` (and ``all`` when ``allow_all``), default 1."""
    choices = ["1", "2"] + (["all"] if allow_all else [])
    extra = "; all: every front solution" if allow_all else ""
    p.add_argument("--face", choices=choices, default="1", help=f"{FACE_HELP}{extra} (default 1)")


def add_method_arg(p: argparse.ArgumentParser) -> None:
    """Add ``--method exact|linear`` (default: exact)."""
    p.add_argument(
        "--method",
        choices=list(METHODS),
        default=None,
        help="aiming solver: exact (all-branch, closed form) or linear (the paper's model, eqs. 11-24) (default exact)",
    )


def add_output_arg(p: argparse.ArgumentParser, what: str = "output CSV or .npy") -> None:
    """Add ``-o/--output`` (default: standard output; ``-`` is standard output too)."""
    p.add_argument("-o", "--output", metavar="OUT", help=f"{what} (default: standard output, also '-')")


def add_degrees_arg(p: argparse.ArgumentParser, verb: str = "write") -> None:
    """Add ``--degrees`` (angles in degrees instead of radians)."""
    p.add_argument("--degrees", action="store_true", help=f"{verb} angles in degrees (default radians)")


def add_urdf_chain_args(p: argparse.ArgumentParser) -> None:
    """Add the URDF chain options ``--urdf --joints --frame --axis --q0`` (aim, view)."""
    g = p.add_argument_group("URDF chain (targets in metres, URDF root frame)")
    g.add_argument(
        "--urdf",
        metavar="ROBOT.urdf",
        help="aim a pan-tilt chain of this URDF instead of an instrument: a file, a "
        "xacro file (X.xacro, X.urdf.xacro; needs pip install 'ntheo_pin[xacro]'), or "
        "package://PKG/... (found in --package-dir, ROS_PACKAGE_PATH or an installed "
        "example-robot-data) (default: none)",
    )
    g.add_argument(
        "--joints",
        nargs=2,
        metavar=("PAN", "TILT"),
        help="the two revolute joints, the one nearer the root first (no default; needed with --urdf)",
    )
    g.add_argument("--frame", metavar="FRAME", help="frame carrying the ray (no default; needed with --urdf)")
    g.add_argument("--axis", default="x", choices=BEAM_AXIS_CHOICES, help="ray direction in FRAME (default x)")
    g.add_argument(
        "--q0",
        metavar="FILE",
        help="posture of the rest of the robot: a JSON map joint name -> value "
        "(1-dof joints), or a full configuration of length nq as a JSON list or a "
        ".npy (free-flyer x y z qx qy qz qw first with --floating-base; with mimic "
        "joints, of either model: with mimic joints following, or independent); "
        "a full configuration's head joint values are the head's angles in q (the pan "
        "angle for targets on the pan axis, the tie-break between solutions) "
        "(default: neutral)",
    )
    g.add_argument(
        "--floating-base",
        action="store_true",
        help="build the model with a free-flyer root joint (nq += 7) (default: fixed base)",
    )
    g.add_argument(
        "--package-dir",
        metavar="[NAME=]DIR",
        action="append",
        default=None,
        help="ROS package folders for $(find NAME) in xacro and package://NAME/ names: "
        "NAME=DIR (package NAME is DIR) or DIR (a folder holding packages, with or "
        "without package.xml) (repeatable; ROS_PACKAGE_PATH, the URDF's folder and an "
        "installed example-robot-data are also searched) (default: none)",
    )


def add_threads_arg(p: argparse.ArgumentParser) -> None:
    """Add ``--threads N`` (threads of the compiled solvers; default every core)."""

    def positive(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            n = 0
        if n < 1:
            raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}")
        return n

    p.add_argument(
        "--threads",
        metavar="N",
        type=positive,
        default=None,
        help="threads of the compiled solvers (default: every core; the results are the same for any N)",
    )


def check_chain_options(args: argparse.Namespace) -> None:
    """Refuse contradictory instrument / URDF chain options (one message per conflict).

    Raises:
        NTheoError: ``--urdf`` without ``--joints``/``--frame``, with
            ``--instrument``; chain options without ``--urdf``.
    """
    if getattr(args, "urdf", None):
        if not args.joints or len(args.joints) != 2 or not args.frame:
            raise NTheoError("--urdf needs --joints PAN TILT and --frame FRAME")
        if args.instrument:
            raise NTheoError("--instrument and --urdf exclude each other")
    elif (
        getattr(args, "joints", None)
        or getattr(args, "frame", None)
        or getattr(args, "q0", None)
        or getattr(args, "floating_base", False)
        or getattr(args, "package_dir", None)
    ):
        raise NTheoError("--joints/--frame/--q0/--floating-base/--package-dir need --urdf")


def load_instrument(path: str | None) -> Theodolite:
    """The instrument of ``--instrument`` or the embedded default."""
    from ..theodolite import Theodolite

    return Theodolite.paper() if path is None else Theodolite.from_json(path)


def load_plain_instrument(path: str | None) -> Instrument:
    """The instrument of ``--instrument`` or the embedded default, as the core ``Instrument``.

    That is what aiming needs (:class:`~ntheo_pin.core.instrument.Instrument`), read as
    :meth:`ntheo_pin.theodolite.Theodolite.from_json` reads it (same checks and messages) without
    loading the URDF and JSON writers of ``Theodolite``.

    Raises:
        InstrumentError: naming file, line and field for any invalid content.
    """
    if path is None:
        data, text, file = read_data_json("paper-table1.json")
        return Instrument.from_dict(data, file=file, text=text)
    data, text = read_json(path, InstrumentError, "instrument")
    return Instrument.from_dict(data, file=str(path), text=text)


def read_targets(path: str, unit: str) -> np.ndarray:
    """Targets ``(N, 3)`` from a CSV (header x,y,z) or ``.npy``, checked for absurd coordinates.

    Raises:
        InputFileError: unreadable table, or a coordinate beyond
            :data:`~ntheo_pin.solve.result.MAX_TARGET_COORD`, naming the file,
            the data row and the column.
    """
    cols = read_table(path, ["x", "y", "z"])
    T = np.stack([cols["x"], cols["y"], cols["z"]], axis=1)
    check_target_rows(T, path, unit)
    return T


def check_target_rows(T: np.ndarray, path: str, unit: str, first: int = 0) -> None:
    """Refuse a coordinate beyond :data:`MAX_TARGET_COORD` in targets ``T`` whose first row is data row ``first``.

    Raises:
        InputFileError: naming the file, the 1-based data row and the column.
    """
    bad = first_out_of_range(T)
    if bad is not None:
        i, j = bad
        raise InputFileError(
            f"data row {first + i + 1}: {float(T[i, j])!r} is out of range "
            f"(|coordinate| <= {MAX_TARGET_COORD:g} {unit})",
            file=path,
            column="xyz"[j],
        )


def iter_targets(path: str, unit: str) -> Iterator[tuple[int, np.ndarray]]:
    """Targets in chunks, streamed in bounded memory: yields ``(first data row, T (n, 3))``.

    Each chunk is checked as :func:`read_targets` checks the whole table.

    Raises:
        InputFileError: as :func:`read_targets`, when the bad chunk is reached.
    """
    for first, cols in iter_table(path, ["x", "y", "z"]):
        T = np.stack([cols["x"], cols["y"], cols["z"]], axis=1)
        check_target_rows(T, path, unit, first)
        yield first, T


def read_q0(path: str | None) -> dict[str, float] | np.ndarray | None:
    """The ``--q0`` posture (URDF chains).

    A dict joint name -> number, a list/array of numbers (a full configuration), or None without a
    path.

    A ``.npy`` file holds a 1-D float array (:func:`~ntheo_pin.files.tables.read_npy_vector`);
    anything else is read as JSON.  Both are read with the size limit of small inputs
    (:func:`~ntheo_pin.files.inputs.read_input_bytes`: a configuration is a few
    hundred bytes), so a huge or sparse file is refused before it is read.

    Raises:
        InputFileError: unreadable file, invalid JSON, neither an object of
            numbers nor a list of numbers, an array that is not 1-D real.
    """
    if not path:
        return None
    if str(path).lower().endswith(".npy"):
        return read_npy_vector(path, "--q0")
    q0, text = read_json(path, InputFileError, "--q0")
    if isinstance(q0, list):
        return _q0_list(q0, path)
    if not isinstance(q0, dict):
        raise InputFileError(
            "--q0 must be a JSON object mapping joint names to numbers, or a "
            "JSON list of numbers (a full configuration)",
            file=path,
            line=1,
        )
    out = {}
    for name, v in q0.items():
        line = line_of(text, [name])
        problem = name_problem(name)
        if problem:
            raise InputFileError(f"joint name {short_repr(name)}: {problem}", file=path, line=line)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise InputFileError(f"joint {short_repr(name)}: {short_repr(v)} is not a number", file=path, line=line)
        x = as_float(v)
        if not math.isfinite(x):
            raise InputFileError(
                f"joint {short_repr(name)}: not a finite number (NaN, infinity or too large for a float)",
                file=path,
                line=line,
            )
        out[name] = x
    return out


def _q0_list(values: list, path: str) -> np.ndarray:
    """A ``--q0`` JSON list: a full configuration of finite numbers."""
    if not values:
        raise InputFileError("--q0 list is empty (a full configuration of length nq is needed)", file=path, line=1)
    out = []
    for i, v in enumerate(values):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise InputFileError(f"--q0 element {i}: {short_repr(v)} is not a number", file=path)
        x = as_float(v)
        if not math.isfinite(x):
            raise InputFileError(f"--q0 element {i}: not a finite number", file=path)
        out.append(x)
    return np.array(out)


def chain_from_args(args: argparse.Namespace) -> ChainAimer:
    """The :class:`~ntheo_pin.robot.chain.ChainAimer` of the URDF chain options.

    Its warnings (:class:`~ntheo_pin.robot.hints.ChainWarning`) are printed on
    stderr once each, ``ntheo CMD: warning: ...``; with a ``--q0`` vector and
    mimic joints, a note says which model the length selected.
    """
    import warnings

    from ..robot.chain import ChainAimer  # pinocchio: only for --urdf
    from ..robot.hints import ChainWarning

    q0 = read_q0(args.q0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ChainWarning)
        chain = ChainAimer.from_urdf(
            args.urdf,
            joints=tuple(args.joints),
            frame=args.frame,
            axis=args.axis,
            q0=q0,
            q0_file=args.q0,
            floating_base=args.floating_base,
            package_dirs=args.package_dir or [],
        )
    cmd = f"ntheo {args.command}" if getattr(args, "command", None) else "ntheo"
    seen = set()
    for w in caught:
        if issubclass(w.category, ChainWarning) and str(w.message) not in seen:
            seen.add(str(w.message))
            print(f"{cmd}: warning: {w.message}", file=sys.stderr)
        elif not issubclass(w.category, ChainWarning):
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    if chain.model_note and q0 is not None and not isinstance(q0, dict):
        print(f"{cmd}: note: {chain.model_note}", file=sys.stderr)
    return chain


def chain_aim_q(chain: ChainAimer, args: argparse.Namespace) -> np.ndarray:
    """The configuration ``(nq,)`` that ``ntheo aim`` aims from.

    ``chain.q_home``, or a full ``--q0`` vector as given, its head joints' values kept as the head
    angles (the pan-axis hint and the nearest-solution choice, as ``ChainAimer.aim(T, q=q0)``).
    """
    q0 = read_q0(args.q0)
    if q0 is None or isinstance(q0, dict):
        return chain.q_home
    return chain.config(q0)


def angle_out(a: np.ndarray, degrees: bool) -> np.ndarray:
    """Angles for output: radians, or degrees with ``--degrees``."""
    return np.rad2deg(a) if degrees else a


def face_value(text: str) -> FaceOrAll:
    """``--face`` as the API takes it: 1, 2 or ``"all"`` (argparse allowed only these)."""
    return cast(FaceOrAll, text if text == "all" else int(text))
