"""The face kernel's saved machine code, run on threads (numba-free module).

``ntheo warmup`` saves the face kernel (the loop of :func:`~.drivers.face_serial`, compiled by numba
as a C function: :mod:`.native`) as object code; :func:`ntheo_pin.files.native.load` maps it with
llvmlite alone, 0.05 s instead of the 0.7-1 s of importing numba and loading its cached
dispatchers.  :meth:`NativeFace.run` calls it through ctypes (which releases the GIL) on pieces of
:data:`PIECE` targets taken in turn by each thread.  Each target's row depends on that target
only, so the rows are those of the numba kernels for every thread count (tested bit for bit).

Without a usable file :func:`aim_face` gives None and the caller runs the numba kernels.  A row
the function did not write (its code left at :data:`UNWRITTEN`, e.g. after an exception inside
the compiled code) gives None too.
"""

from __future__ import annotations

import ctypes
import os
import sys
import threading
from typing import Any

import numpy as np

from ...files import native
from . import is_interpreted
from .layout import PAR_CHUNK, PRM_SIZE

__all__ = ["NativeFace", "aim_face", "face_kernel", "thread_limit"]

#: Targets per piece a thread takes at a time (a multiple of :data:`~.layout.PAR_CHUNK`).
PIECE = 16 * PAR_CHUNK
_ZERO3 = np.zeros(3)  # never written
_FACES: dict[int, NativeFace] = {}  # the one NativeFace of each loaded function
#: The code a row keeps when the function did not write it.
UNWRITTEN = -1

ARGTYPES = (
    ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int64, ctypes.c_double, ctypes.c_double,
    ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int64, ctypes.c_int64, ctypes.c_int64,
    ctypes.c_int64,
)  # fmt: skip


class NativeFace:
    """The loaded face kernel (a ctypes function) and how to run it on threads."""

    def __init__(self, fn: Any) -> None:
        self._fn = fn

    def run(
        self,
        prm: np.ndarray,
        T: np.ndarray,
        shift: np.ndarray,
        face: int,
        residual_tol: float,
        singular_tol: float,
        out: tuple[np.ndarray, np.ndarray, np.ndarray],
        threads: int,
        fast: bool = True,
    ) -> None:
        """Fill ``out = (theta (N, 2), fl (4, N), ints (4, N))`` for targets ``T (N, 3) - shift (3,)``.

        As :func:`~.drivers.face_serial` (``fl``: residual, range, axis distance, gap; ``ints``:
        iterations, code, n_lines, n_front), on ``threads`` threads taking :data:`PIECE` targets
        at a time.

        Raises:
            ValueError: an array of the wrong shape, dtype or layout (the code does not check).
            RuntimeError: a row was not written (the caller runs the numba kernels).
        """
        th, fl, ints = out
        N = T.shape[0]
        arrays = ((prm, (PRM_SIZE,), np.float64), (T, (N, 3), np.float64), (shift, (3,), np.float64),
                  (th, (N, 2), np.float64), (fl, (4, N), np.float64), (ints, (4, N), np.int64))  # fmt: skip
        for a, shape, dtype in arrays:
            if a.shape != shape or a.dtype != dtype or not a.flags.c_contiguous:
                raise ValueError(f"native face kernel: an array {a.shape} {a.dtype}, need C-contiguous {shape} {dtype}")
        self._run(prm, T, shift, face, residual_tol, singular_tol, out, threads, fast)

    def _run(self, prm, T, shift, face, residual_tol, singular_tol, out, threads, fast) -> None:  # noqa: ANN001
        """:meth:`run` on arrays known to be right (no checks: the caller made them)."""
        th, fl, ints = out
        N = T.shape[0]
        ints[1] = UNWRITTEN
        head = (_kept_address(prm), _address(T), _kept_address(shift), int(face), float(residual_tol),
                float(singular_tol), _address(th), _address(fl), _address(ints), N, int(bool(fast)))  # fmt: skip
        if N <= PIECE or threads <= 1:  # one piece, or one thread: no pool
            self._fn(*head, 0, N)
        else:
            self._pool(head, N, threads)
        if N and (UNWRITTEN in ints[1].tolist() if N <= 64 else int(ints[1].min()) == UNWRITTEN):
            raise RuntimeError("native face kernel: a row was not written")

    def _pool(self, head: tuple, N: int, threads: int) -> None:
        """Pieces of :data:`PIECE` targets taken in turn by ``threads`` threads (this one among them)."""
        pieces = iter(range(0, N, PIECE))
        take = threading.Lock()

        def work() -> None:
            while True:
                with take:
                    lo = next(pieces, None)
                if lo is None:
                    return
                self._fn(*head, lo, min(N, lo + PIECE))

        nt = max(1, min(int(threads), (N + PIECE - 1) // PIECE))
        helpers = [threading.Thread(target=work, daemon=True) for _ in range(nt - 1)]
        for t in helpers:
            t.start()
        work()
        for t in helpers:
            t.join()


def _address(a: np.ndarray) -> int:
    """The address of a C-contiguous array's first element (cheaper than numpy's ``a.ctypes.data``)."""
    try:
        return ctypes.addressof(ctypes.c_char.from_buffer(a.data))
    except (TypeError, ValueError):  # read-only or empty
        return a.ctypes.data


#: Addresses of the packed constants and centres (kept per instrument by the callers), by id.
_KEPT: dict[int, tuple[np.ndarray, int]] = {}


def _kept_address(a: np.ndarray) -> int:
    """:func:`_address` of an array a caller keeps (the packed constants, a centre), looked up by id.

    The array is held with its address, so its id cannot be reused while the entry lives.
    """
    hit = _KEPT.get(id(a))
    if hit is not None and hit[0] is a:
        return hit[1]
    if len(_KEPT) >= 64:
        _KEPT.clear()
    addr = _address(a)
    _KEPT[id(a)] = (a, addr)
    return addr


_LIMIT: list[int] = []


def thread_limit() -> int:
    """The threads numba would use (``NUMBA_NUM_THREADS``, else the usable cores), without numba.

    Read once per process, as numba reads it.
    """
    if not _LIMIT:
        numba = sys.modules.get("numba")
        if numba is not None:
            _LIMIT.append(int(numba.config.NUMBA_NUM_THREADS))
        else:
            from ...numba_setup import THREADS_ENV, usable_cores

            text = os.environ.get(THREADS_ENV, "").strip()
            _LIMIT.append(int(text) if text.isdigit() and int(text) > 0 else usable_cores())
    return _LIMIT[0]


def aim_face(
    prm: np.ndarray,
    T: np.ndarray,
    face: int,
    residual_tol: float,
    singular_tol: float,
    shift: np.ndarray | None,
    threads: int | None,
) -> tuple[np.ndarray, ...] | None:
    """:func:`~.drivers.aim_face_numba` through the loaded machine code; None where it is not available.

    Same returns (``theta (N, 2)``, residual, range, iterations, code, axis_distance, n_lines,
    n_front, root_gap) for targets ``T (N, 3) - shift``; ``threads`` None: :func:`thread_limit`.
    None also when the function left a row unwritten (the caller runs numba's kernels).
    """
    native = face_kernel()
    if native is None:
        return None
    N = T.shape[0]
    if not (T.dtype == np.float64 and T.flags.c_contiguous):
        T = np.ascontiguousarray(T, dtype=np.float64)
    shift = _ZERO3 if shift is None else np.ascontiguousarray(shift, dtype=np.float64)
    nt = 1 if N <= PAR_CHUNK else (thread_limit() if threads is None else max(1, min(int(threads), thread_limit())))
    block = np.empty(6 * N)  # theta (N, 2) and the floats (4, N) in one allocation
    th, fl, ints = block[: 2 * N].reshape(N, 2), block[2 * N :].reshape(4, N), np.empty((4, N), np.int64)
    if prm.shape != (PRM_SIZE,) or prm.dtype != np.float64:
        raise ValueError(f"packed constants of shape {prm.shape}, need ({PRM_SIZE},)")
    try:
        native._run(prm, T, shift, face, residual_tol, singular_tol, (th, fl, ints), nt, True)
    except RuntimeError:
        return None
    return th, fl[0], fl[1], ints[0], ints[1], fl[2], ints[2], ints[3], fl[3]


def face_kernel() -> NativeFace | None:
    """The face kernel's saved machine code, loaded once per process; None if no usable file.

    Also None inside :func:`ntheo_pin.files.native.bypassed` and :func:`~ntheo_pin.solve.kernels.interpreted`
    (the plain-Python kernels were asked for).
    """
    if is_interpreted():
        return None
    fn = native.load("face", None, ARGTYPES)
    if fn is None:
        return None
    face = _FACES.get(id(fn))
    if face is None or face._fn is not fn:
        face = _FACES[id(fn)] = NativeFace(fn)
    return face
