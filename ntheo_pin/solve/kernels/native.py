"""The face kernel and the CSV float formatter as machine code that loads without numba (``ntheo warmup``).

Importing numba and loading its cached kernels costs 0.7-1 s per process (numba's import, the
refresh of its typing registries at the first cached call, the kernels' libraries), several times
the aiming of 1e6 targets on two cores.  :func:`build` compiles :func:`face_range` (the loop of
:func:`~.drivers.face_serial`, the same source and numba options) once more as a C-callable
function (``numba.cfunc``) and writes its object code with the names of the external symbols it
calls; :mod:`.snapshot` loads that file with llvmlite alone (numba's runtime helpers are taken from
numba's own extension modules, loaded without importing numba) and calls it with ctypes, which
releases the GIL, on as many threads as wanted.

The C signature of the function (pointers to C-contiguous float64 / int64 arrays)::

    void face(const double *prm, const double *T (N, 3), const double *shift (3,), int64 face,
              double residual_tol, double singular_tol, double *theta (N, 2), double *fl (4, N),
              int64 *ints (4, N), int64 N, int64 fast, int64 lo, int64 hi)

It fills rows ``lo..hi-1`` exactly as :func:`~.drivers.face_serial` fills them (``fl``: residual,
range, axis distance, gap; ``ints``: iterations, code, n_lines, n_front).  Only this module
imports numba for it; it uses numba's private ``_library`` of the compiled function (the numba
version is pinned by the package's constraints; a failure means no file, not an error).
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import json
from pathlib import Path
from typing import Any

import numba
import numpy as np
from numba import carray, types

from ...files import native as saved
from ...files.atomic import atomic_write_bytes
from ...files.tables import REPRS_ARGTYPES, ROWS_ARGTYPES, pyarrow_csv_rows, saved_csv_rows
from .drivers import aim_face_numba, face_range, face_rows
from .floatrepr import MAX_CHARS, write_reprs, write_rows
from .layout import PRM_SIZE
from .snapshot import ARGTYPES, NativeFace

__all__ = ["save", "save_checked", "face_c", "reprs_c", "rows_c", "same_csv", "same_reprs", "same_rows"]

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


def save(name: str, fn: Any, folder: Path) -> Path:
    """Write the compiled C function ``fn`` (a ``numba.cfunc``) as ``folder/NAME.o`` and ``NAME.json``.

    The description holds the ``format`` (:data:`ntheo_pin.files.native.FORMAT`), the C
    function's ``symbol``, the ``externals`` its code calls, the ``cpu``, ``features``, ``llvm``
    and ``llvmlite`` it was built with (:func:`ntheo_pin.files.native.describe`) and the object's
    ``sha256``.  Each file is written to a temporary name and renamed, the description last, so
    a reader never sees half a file.  Returns the description's path.

    Raises:
        OSError: ``folder`` is not writable.
    """
    lib = fn._library  # numba's private handle of the compiled code (version pinned)
    obj = lib._get_compiled_object()
    module = lib._final_module
    externals = sorted(
        {f.name for f in module.functions if f.is_declaration and not f.name.startswith("llvm.")}
        | {g.name for g in module.global_variables if g.is_declaration}
    )
    meta = {"format": saved.FORMAT, "symbol": fn.native_name, "externals": externals, **saved.describe(),
            "sha256": hashlib.sha256(obj).hexdigest()}  # fmt: skip
    folder.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(folder / f"{name}.o", obj)
    out = folder / f"{name}.json"
    atomic_write_bytes(out, json.dumps(meta, indent=1).encode())
    return out


def same_rows(
    face: NativeFace,
    cases: list[tuple[np.ndarray, np.ndarray, np.ndarray]],
    residual_tol: float,
    singular_tol: float,
) -> bool:
    """True when the loaded ``face`` function fills every row as numba's face kernel, bit for bit.

    ``cases``: ``(prm, T (N, 3), shift (3,))`` each, run for faces 1 and 2, numba on one thread,
    the loaded function on two (NaN equal to NaN).
    """
    for prm, T, shift in cases:
        for f in (1, 2):
            ref = aim_face_numba(prm, T, f, residual_tol, singular_tol, shift=shift, threads=1)
            N = T.shape[0]
            th, fl, ints = np.empty((N, 2)), np.empty((4, N)), np.empty((4, N), np.int64)
            try:
                face.run(prm, T, shift, f, residual_tol, singular_tol, (th, fl, ints), threads=2)
            except RuntimeError:
                return False
            got = (th, fl[0], fl[1], ints[0], ints[1], fl[2], ints[2], ints[3], fl[3])
            if not all(np.array_equal(a, b, equal_nan=a.dtype.kind == "f") for a, b in zip(ref, got)):
                return False
    return True


def same_reprs(fn: Any, values: np.ndarray) -> bool:
    """True when the loaded formatter ``fn`` writes ``repr`` of every float64 of ``values`` (n,)."""
    values = np.ascontiguousarray(values, dtype=np.float64)
    out = np.empty(values.size * MAX_CHARS, np.uint8)
    offsets = np.empty(values.size + 1, np.int32)
    end = fn(values.ctypes.data, values.size, out.ctypes.data, offsets.ctypes.data)
    text = out[:end].tobytes().decode("ascii")
    got = [text[a:b] for a, b in zip(offsets[:-1].tolist(), offsets[1:].tolist())]
    return got == [repr(v) for v in values.tolist()]


#: The formatter's edge cases: signed zeros, specials, the extremes, the notation thresholds, ties.
EDGE_VALUES = (0.0, -0.0, np.nan, np.inf, -np.inf, 5e-324, 2.2250738585072014e-308, 1.7976931348623157e308,
               1e16, 1e15, 9999999999999998.0, 1e-4, 1e-5, 0.1, 0.3, 123.0, 1e22, 1e23,
               2.0**53, 2.0**53 + 2)  # fmt: skip


def check_values(n: int = 20000, seed: int = 5) -> np.ndarray:
    """Values that exercise every branch of the formatter: random bit patterns, magnitudes, edges."""
    rng = np.random.default_rng(seed)
    parts = [
        np.array(EDGE_VALUES),
        rng.integers(0, 2**64, n, dtype=np.uint64).view(np.float64),
        np.exp(rng.uniform(-745, 709, n)),
        rng.uniform(-1e5, 1e5, n),
        rng.integers(-(10**6), 10**6, n) * 1.0,
    ]
    return np.concatenate(parts)


def check_table(n: int = 70000, seed: int = 6) -> list[np.ndarray]:
    """Columns of every kind the row writer takes: floats (edges, random bits), integers, texts, booleans."""
    rng = np.random.default_rng(seed)
    values = check_values(n, seed)[:n]
    return [
        rng.integers(-(2**63), 2**63 - 1, n, dtype=np.int64),
        values,
        rng.permutation(values),
        rng.choice(np.array(["ok", "unreachable", "out_of_limits", "singular"]), n),
        rng.uniform(-1e3, 1e3, n).astype(np.float32),
        rng.integers(0, 5, n).astype(np.uint8),
        rng.random(n) < 0.5,
    ]


def same_csv(fn: Any, columns: list[np.ndarray]) -> bool:
    """True when the loaded row writer ``fn`` writes the bytes of the pyarrow path for ``columns``."""
    parts = saved_csv_rows(columns, fn=fn, threads=2)
    return parts is not None and b"".join(parts) == b"".join(pyarrow_csv_rows(columns))


def save_checked(
    folder: Path,
    cases: list[tuple[np.ndarray, np.ndarray, np.ndarray]],
    residual_tol: float,
    singular_tol: float,
) -> list[str]:
    """Save the face kernel (:func:`save`), load it back as a new process would, keep it if :func:`same_rows`.

    The CSV writer's float formatter (``reprs``) and row writer (``rows``) are saved too, kept if
    :func:`same_reprs` on :func:`check_values` and :func:`same_csv` on :func:`check_table`.

    Returns:
        The names of the functions kept (``["face", "reprs", "rows"]``; one left out was not written,
        could not be loaded, or gave other results than numba's kernels or ``repr``).
    """
    kept: list[str] = []
    functions = (
        ("face", face_c, None, ARGTYPES),
        ("reprs", reprs_c, ctypes.c_int64, REPRS_ARGTYPES),
        ("rows", rows_c, ctypes.c_int64, ROWS_ARGTYPES),
    )
    for name, fn, restype, argtypes in functions:
        try:
            path = save(name, fn, folder)
        except OSError:
            return kept
        loaded = saved.load_file(path, restype, argtypes)
        if loaded is None:
            ok = False
        elif name == "face":
            ok = same_rows(NativeFace(loaded), cases, residual_tol, singular_tol)
        elif name == "reprs":
            ok = same_reprs(loaded, check_values())
        else:
            ok = same_csv(loaded, check_table())
        if ok:
            kept.append(name)
        else:
            _remove(folder, name)
    return kept


def _remove(folder: Path, name: str) -> None:
    """Remove the saved files of ``name`` (description first)."""
    for suffix in (".json", ".o"):
        with contextlib.suppress(OSError):
            (folder / f"{name}{suffix}").unlink()
