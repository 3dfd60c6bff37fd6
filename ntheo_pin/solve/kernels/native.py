"""The functions ``ntheo warmup`` saves as machine code, compiled by numba as C functions.

Importing numba and loading its cached kernels costs 0.7-1 s per process (numba's import, the
refresh of its typing registries at the first cached call, the kernels' libraries), several times
the aiming of 1e6 targets on two cores.  The face kernel (:func:`face_c`: the loop of
:func:`~.drivers.face_serial`, the same source and numba options) and the CSV writer's float
formatter and row writer (:func:`reprs_c`, :func:`rows_c`: :mod:`.floatrepr`) are compiled here
once more as C-callable functions (``numba.cfunc``, at import); :mod:`ntheo_pin.solve.saving`
writes their object code, :mod:`ntheo_pin.files.native` maps it with llvmlite alone, and
:mod:`.snapshot` / :mod:`ntheo_pin.files.tables` call them with ctypes, which releases the GIL.

The face kernel's C signature (pointers to C-contiguous float64 / int64 arrays)::

    void face(const double *prm, const double *T (N, 3), const double *shift (3,), int64 face,
              double residual_tol, double singular_tol, double *theta (N, 2), double *fl (4, N),
              int64 *ints (4, N), int64 N, int64 fast, int64 lo, int64 hi)

It fills rows ``lo..hi-1`` exactly as :func:`~.drivers.face_serial` fills them (``fl``: residual,
range, axis distance, gap; ``ints``: iterations, code, n_lines, n_front).
"""

from __future__ import annotations

from typing import Any

import numba
from numba import carray, types

from .drivers import face_range, face_rows
from .floatrepr import MAX_CHARS, write_reprs, write_rows
from .layout import PRM_SIZE

__all__ = ["FUNCTIONS", "face_c", "reprs_c", "rows_c"]

_F64P = types.CPointer(types.float64)
_I64P = types.CPointer(types.int64)
_SIGNATURE = types.void(
    _F64P, _F64P, _F64P, types.int64, types.float64, types.float64, _F64P, _F64P, _I64P,
    types.int64, types.int64, types.int64, types.int64,
)  # fmt: skip


@numba.cfunc(_SIGNATURE, nogil=True, error_model="numpy")
def face_c(prm_p: Any, T_p: Any, shift_p: Any, face: int, residual_tol: float, singular_tol: float, th_p: Any,
           fl_p: Any, ints_p: Any, N: int, fast: int, lo: int, hi: int) -> None:  # fmt: skip
    """:func:`~.drivers.face_range` on rows ``lo..hi-1`` of raw arrays (module docstring)."""
    prm = carray(prm_p, (PRM_SIZE,))
    T = carray(T_p, (N, 3))
    shift = carray(shift_p, (3,))
    rows = face_rows(carray(th_p, (N, 2)), carray(fl_p, (4, N)), carray(ints_p, (4, N)))
    face_range(prm, T, shift, face, residual_tol, singular_tol, rows, fast != 0, lo, hi)


@numba.cfunc(
    types.int64(types.CPointer(types.uint64), types.int64, types.CPointer(types.uint8), types.CPointer(types.int32)),
    nogil=True,
    error_model="numpy",
)
def reprs_c(bits_p: Any, n: int, out_p: Any, offsets_p: Any) -> int:
    """:func:`~.floatrepr.write_reprs` of ``n`` doubles (their bits) into raw ``out`` and ``offsets``."""
    return write_reprs(carray(bits_p, (n,)), carray(out_p, (n * MAX_CHARS,)), carray(offsets_p, (n + 1,)))


_U64P = types.CPointer(types.uint64)
_U8P = types.CPointer(types.uint8)
_I64 = types.int64


@numba.cfunc(
    _I64(_I64P, _I64P, _I64, _U64P, _I64, _I64P, _I64, _I64P, _I64, _I64, _U8P, _I64, _I64P, _I64, _U8P, _I64, _I64,
         _I64, _I64),
    nogil=True,
    error_model="numpy",
)  # fmt: skip
def rows_c(kinds_p: Any, index_p: Any, ncols: int, floats_p: Any, nf: int, ints_p: Any, ni: int, codes_p: Any,
           nt: int, N: int, texts_p: Any, n_text: int, starts_p: Any, n_starts: int, out_p: Any, cap: int,
           row_max: int, lo: int, hi: int) -> int:  # fmt: skip
    """:func:`~.floatrepr.write_rows` on raw arrays (the argument list of the CSV writer's ``ROWS_ARGTYPES``)."""
    return write_rows(carray(kinds_p, (ncols,)), carray(index_p, (ncols,)), carray(floats_p, (nf, N)),
                      carray(ints_p, (ni, N)), carray(codes_p, (nt, N)), carray(texts_p, (n_text,)),
                      carray(starts_p, (n_starts,)), carray(out_p, (cap,)), row_max, lo, hi)  # fmt: skip


#: The functions ``ntheo warmup`` saves, by the name of their files (:mod:`ntheo_pin.solve.saving`).
FUNCTIONS = {"face": face_c, "reprs": reprs_c, "rows": rows_c}
