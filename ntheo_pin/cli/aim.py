"""``ntheo aim``: angles that aim the laser (or a URDF chain's ray) at target points."""

from __future__ import annotations

import argparse
import contextlib
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING, cast

import numpy as np

from ..core.types import Backend
from ..errors import NTheoError
from ..files.atomic import check_output_path
from ..files.tables import TableWriter
from .common import (
    EXIT_NOT_OK,
    EXIT_OK,
    add_degrees_arg,
    add_face_arg,
    add_instrument_arg,
    add_method_arg,
    add_output_arg,
    add_threads_arg,
    add_urdf_chain_args,
    angle_out,
    chain_aim_q,
    chain_from_args,
    check_chain_options,
    exit_codes,
    face_value,
    iter_targets,
    load_plain_instrument,
)
from .report import StatusCounts, add_quiet_arg, progress_bar, report_not_ok

if TYPE_CHECKING:
    from concurrent.futures import Future, ThreadPoolExecutor

__all__ = ["register", "run", "AIM_COLUMNS", "CHUNK_ROWS", "BACKENDS", "SMALL_INPUT_ROWS", "choose_backend"]

#: Rows processed per chunk (bounds memory on big inputs).
CHUNK_ROWS = 262144

#: ``--backend`` values.
BACKENDS = ("auto", "numba", "python", "numpy")
#: ``--backend auto`` aims an input of at most this many rows with the compiled kernels'
#: source run as plain Python (``python``: their results bit for bit, about 0.1 ms a target,
#: nothing compiled or loaded); larger inputs load the compiled (numba) kernels.
SMALL_INPUT_ROWS = 64

AIM_COLUMNS = [
    "target",
    "x",
    "y",
    "z",
    "face",
    "theta1",
    "theta2",
    "residual",
    "range",
    "iterations",
    "status",
    "axis_distance",
    "pointing_error",
]


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``aim`` parser."""
    p = sub.add_parser(
        "aim",
        help="angles that aim the laser at target points",
        description="Angles (theta1, theta2) that put the beam through each target, with the "
        "residual, range, iterations and status of every row (columns: "
        + ",".join(AIM_COLUMNS)
        + "). "
        + exit_codes("output written but some target not ok"),
    )
    p.add_argument("targets", metavar="TARGETS", help="CSV with header x,y,z (or .npy)")
    add_instrument_arg(p)
    add_face_arg(p, allow_all=True)
    add_method_arg(p)
    add_degrees_arg(p)
    add_output_arg(p)
    add_urdf_chain_args(p)
    add_threads_arg(p)
    p.add_argument(
        "--backend",
        choices=BACKENDS,
        default="auto",
        help="solver implementation for an instrument: numba (the compiled kernels), "
        "python (the same kernels run as plain Python: the same results bit for bit, "
        "nothing to compile or load, about 0.1 ms a target: quicker for a few "
        "targets), numpy (the vectorised reference: the same results to rounding), or "
        f"auto: python for an input of at most {SMALL_INPUT_ROWS} rows, else numba "
        "(default auto)",
    )
    add_quiet_arg(p)
    p.set_defaults(func=run)


def choose_backend(backend: str, rows: int | None) -> Backend:
    """The backend of ``--backend`` for an input of ``rows`` rows (None: more than one chunk).

    ``auto``: ``python`` up to :data:`SMALL_INPUT_ROWS` rows, else ``numba``.
    """
    if backend != "auto":
        return cast(Backend, backend)  # argparse allowed only the BACKENDS
    return "python" if rows is not None and rows <= SMALL_INPUT_ROWS else "numba"


def _chunks(path: str, unit: str) -> tuple[int | None, Iterator[tuple[int, np.ndarray]]]:
    """``(rows, chunks)``.

    The targets' chunks, and their row count when the first chunk is the only one (None when more
    follow: a large input).
    """
    it = iter_targets(path, unit)
    first = next(it, None)
    if first is None:
        return 0, iter(())
    second = next(it, None)
    if second is None:
        return first[1].shape[0], iter([first])

    def rest() -> Iterator[tuple[int, np.ndarray]]:
        yield first
        yield second
        yield from it

    return None, rest()


def run(args: argparse.Namespace) -> int:
    """Stream the targets in chunks (read, aim, write), the rows out; the exit code.

    Memory is bounded by one chunk of the input (:func:`~ntheo_pin.cli.common.iter_targets`)
    and two chunks of results (one being written by a worker thread while the next is aimed:
    the kernels and pyarrow release the GIL); a bad row further down the file stops the run
    with nothing written.
    """
    check_chain_options(args)
    check_output_path(args.output or "-")  # before any work (TableWriter checks it again)
    face = face_value(args.face)
    unit = "metres" if args.urdf else "instrument units"
    aimer: Callable
    with contextlib.ExitStack() as stack:
        if args.urdf:
            if args.backend != "auto":
                raise NTheoError("--backend applies to an instrument; a --urdf chain is aimed by the compiled kernels")
            stack.enter_context(_compile_notice())  # the chain's set-up may compile too
            chain = chain_from_args(args)
            q_aim = chain_aim_q(chain, args)
            aimer = lambda chunk: chain.aim(
                chunk,
                face=face,
                q=q_aim,  # noqa: E731
                method=args.method or "exact",
            )
            rows, chunks = None, iter_targets(args.targets, unit)
        else:
            inst = load_plain_instrument(args.instrument)
            rows, chunks = _chunks(args.targets, unit)
            backend = choose_backend(args.backend, rows)
            if backend == "numba" and not _native_face(face, args.method):
                stack.enter_context(_compile_notice())
            from ..solve.dispatch import aim

            aimer = lambda chunk: aim(
                inst,
                chunk,
                face=face,
                method=args.method,  # noqa: E731
                threads=args.threads,
                backend=backend,
            )
        return _aim_rows(args, chunks, aimer, rows is None, face)


def _native_face(face, method: str | None) -> bool:
    """True when the face kernel's saved machine code will aim (nothing to compile, numba not imported).

    ``ntheo warmup`` saves it after compiling every kernel (:mod:`ntheo_pin.solve.kernels.snapshot`).
    """
    if face not in (1, 2) or method not in (None, "exact"):
        return False
    from ..solve.kernels.snapshot import face_kernel

    return face_kernel() is not None


def _compile_notice() -> contextlib.AbstractContextManager:
    """The compile notice of the compiled kernels about to be used.

    At once when none is cached yet, else at the first compile, if any
    (:mod:`ntheo_pin.numba_setup`).
    """
    from ..numba_setup import announce, cache_is_empty, compile_notice

    if cache_is_empty():
        announce()
    return compile_notice()


def _aim_rows(args: argparse.Namespace, chunks, aimer: Callable, overlap: bool, face) -> int:
    """Aim and write the chunks; the exit code."""
    counts = StatusCounts()
    with (
        TableWriter(args.output, AIM_COLUMNS) as out,
        progress_bar(None, "aim", "target") as bar,
        _Writer(overlap) as writer,
    ):  # writes chunk i while chunk i + 1 is aimed
        for first, T in chunks:
            for start in range(0, T.shape[0], CHUNK_ROWS):
                res = aimer(T[start : start + CHUNK_ROWS])
                counts.add(res.status)
                writer.submit(_write_rows, out, res, first + start, args.degrees)
                bar.set(first + start + len(T[start : start + CHUNK_ROWS]))
        writer.wait()
    if counts.not_ok:
        report_not_ok(args, "aim", counts, "rows" if face == "all" else "targets")
    return EXIT_NOT_OK if counts.not_ok else EXIT_OK


class _Writer(contextlib.AbstractContextManager):
    """Writes each chunk in order.

    In one worker thread when ``overlap`` (chunk i written while chunk i + 1 is aimed: the kernels
    and pyarrow release the GIL), else at once (one chunk: no thread started, ``concurrent.futures``
    not imported).
    """

    def __init__(self, overlap: bool) -> None:
        self._pool: ThreadPoolExecutor | None = None
        self._pending: Future | None = None
        if overlap:
            from concurrent.futures import ThreadPoolExecutor

            self._pool = ThreadPoolExecutor(1)

    def submit(self, fn: Callable, *args) -> None:
        """Write one chunk (after the previous one; its write error stops the run here)."""
        if self._pool is None:
            fn(*args)
            return
        self.wait()
        self._pending = self._pool.submit(fn, *args)

    def wait(self) -> None:
        """Wait for the chunk being written (raising its error)."""
        if self._pending is not None:
            pending, self._pending = self._pending, None
            pending.result()

    def __exit__(self, *exc) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)


def _write_rows(out: TableWriter, res, start: int, degrees: bool) -> None:
    """Write the rows of one aimed chunk whose first target is data row ``start`` (0-based)."""
    out.write(
        {
            "target": (res.index + start).astype(np.int64),
            "x": res.targets[:, 0],
            "y": res.targets[:, 1],
            "z": res.targets[:, 2],
            "face": res.face.astype(np.int64),
            "theta1": angle_out(res.theta[:, 0], degrees),
            "theta2": angle_out(res.theta[:, 1], degrees),
            "residual": res.residual,
            "range": res.range,
            "iterations": res.iterations.astype(np.int64),
            "status": res.status,
            "axis_distance": res.axis_distance,
            "pointing_error": angle_out(res.pointing_error, degrees),
        }
    )
