"""Save the C functions of :mod:`ntheo_pin.solve.kernels.native` as machine code, each checked first.

``ntheo warmup`` calls :func:`save_checked`: each function's object code is written to the
kernels' cache folder (``native/NAME.o`` and its description ``NAME.json``), loaded back as a
new process would load it (:func:`ntheo_pin.files.native.load_file`, llvmlite alone), and kept
only if it gives, bit for bit, what its reference gives: numba's own face kernel for the face
kernel (:func:`same_rows`), ``repr`` for the float formatter (:func:`same_reprs`), the CSV
writer's pyarrow path for the row writer (:func:`same_csv`).  It uses numba's private handle of
a compiled function (``_library``; the numba version is pinned by the package's constraints).
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np

from ..files import native as saved
from ..files.atomic import atomic_write_bytes
from ..files.tables import REPR_MAX_CHARS, REPRS_ARGTYPES, ROWS_ARGTYPES, pyarrow_csv_rows, saved_csv_rows
from .kernels.snapshot import ARGTYPES, NativeFace

__all__ = ["EDGE_VALUES", "check_table", "check_values", "save", "save_checked", "same_csv", "same_reprs", "same_rows"]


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
    from .kernels import drivers

    for prm, T, shift in cases:
        for f in (1, 2):
            ref = drivers.aim_face_numba(prm, T, f, residual_tol, singular_tol, shift=shift, threads=1)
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
    out = np.empty(values.size * REPR_MAX_CHARS, np.uint8)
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
    if saved.jit_disabled():
        return []  # numba's kernels run as Python: nothing compiled to save
    try:
        from .kernels.native import FUNCTIONS  # compiles the three C functions (a few seconds)
    except Exception:  # numba cannot compile them here: the numba kernels and pyarrow serve
        return []

    kept: list[str] = []
    signatures = {
        "face": (None, ARGTYPES),
        "reprs": (ctypes.c_int64, REPRS_ARGTYPES),
        "rows": (ctypes.c_int64, ROWS_ARGTYPES),
    }
    for name, fn in FUNCTIONS.items():
        restype, argtypes = signatures[name]
        if not hasattr(fn, "_library"):  # not compiled (NUMBA_DISABLE_JIT): nothing to save
            return kept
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
