"""Entry points of the exact solver's kernels.

Loops over targets (serial, and parallel over fixed chunks of :data:`~.layout.PAR_CHUNK` targets, so
that results are bit-identical for any thread count), the per-target bodies other kernels call, and
the Python functions that allocate the outputs and run them (:func:`aim_face_numba`,
:func:`aim_all_serial_numba`, :func:`aim_all_numba`, :func:`solve_numba`).

Face "all" on several threads (:func:`aim_all_numba`): one contiguous part of the targets per
thread, written straight into the row arrays at two rows per target (:func:`all_parts`); when
the parts' row counts are not exactly that, the rows are moved in place (:func:`move_rows`) and
the targets a part had no room for are solved after, so the rows are always the serial pass's.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from .fast import all_fast, fast_one
from .general import all_one, face_general, face_scratch, lines_one
from .geometry import check_pose, estimate
from .jit import INTERPRETED, get_num_threads, njit, njit_par, prange, set_num_threads, thread_limit
from .layout import (
    HINT_ALL,
    OK_CODE,
    PAR_CHUNK,
    PRM_SIZE,
    SINGULAR_CODE,
    UNREACHABLE_CODE,
)

# fmt: off
# (the formatter leaves this module as written: its loops pass 15 to 28 arrays to each kernel,
# which one parameter per line would spread over twice the lines of the module)

__all__ = ["face_row", "face_range", "face_rows", "face_serial", "face_parallel", "lines_range",
           "all_rows",
           "lines_serial", "face_scalars",
           "lines_solve_one", "thread_count", "check_prm", "run_kernel", "solve_numba",
           "aim_face_numba", "runs_serially", "aim_all_serial_numba", "all_parts",
           "move_rows", "aim_all_numba", "status_range", "status_serial",
           "status_rows", "status_names"]

_ZERO3 = np.zeros(3)  # never written (a writable array: one compiled signature for every call)

#: Row arrays of face "all": name, dtype, extra shape.
_ALL_ROWS = (("theta", np.float64, (2,)), ("residual", np.float64, ()), ("range", np.float64, ()),
             ("iterations", np.int64, ()), ("code", np.int64, ()), ("face", np.int64, ()),
             ("index", np.int64, ()), ("axis_distance", np.float64, ()), ("n_lines", np.int64, ()),
             ("n_front", np.int64, ()), ("root_gap", np.float64, ()), ("targets", np.float64, (3,)))


@njit
def face_row(prm: np.ndarray, tn: np.ndarray, face: int, residual_tol: float, singular_tol: float,
             rows: tuple[np.ndarray, ...], n: int, fast: bool, scratch: tuple[np.ndarray, ...]) -> None:
    """Exact face ``face`` solution of one centred target ``tn`` (3,) into row ``n`` of ``rows``.

    The per-target body of the face kernel: the fused fast path (:func:`~.fast.fast_one`,
    when ``fast``), then the general path (:func:`~.general.face_general`, with the fast
    path's hint).  ``rows``, ``scratch``: as :func:`~.general.face_general`.  Also called by
    the linear model's diagnosis (:mod:`.linear`).
    """
    hint = HINT_ALL
    if fast:
        ok, a1, a2, rr, kk, nit, adn, g, nlines, cd = fast_one(prm, tn[0], tn[1], tn[2], face, residual_tol,
                                                               singular_tol)
        if ok:  # both sigma = +1 lines in front: n_front 2
            th, res, k, it, code, ad, nl, nf, gap = rows
            th[n, 0], th[n, 1], res[n], k[n], it[n], code[n], ad[n], nl[n], nf[n], gap[n] = (
                a1, a2, rr, kk, nit, cd, adn, nlines, 2, g)
            return
        hint = cd
    face_general(prm, tn, face, residual_tol, singular_tol, rows, n, fast, hint, scratch)


@njit
def face_range(prm: np.ndarray, T: np.ndarray, shift: np.ndarray, face: int, residual_tol: float,
               singular_tol: float, rows: tuple[np.ndarray, ...], fast: bool, lo: int, hi: int) -> None:
    """Face 1/2 solution of targets ``T[lo:hi] - shift`` (shift: the centre, so no shifted copy)."""
    scratch = face_scratch()
    th, res, k, it, code, ad, nl, nf, gap = rows
    tn = np.empty(3)
    for n in range(lo, hi):
        tn[0], tn[1], tn[2] = T[n, 0] - shift[0], T[n, 1] - shift[1], T[n, 2] - shift[2]
        hint = HINT_ALL
        if fast:  # face_row's body, written in the loop as before (no call per target)
            ok, a1, a2, rr, kk, nit, adn, g, nlines, cd = fast_one(prm, tn[0], tn[1], tn[2], face,
                                                                   residual_tol, singular_tol)
            if ok:  # both sigma = +1 lines in front: n_front 2
                th[n, 0], th[n, 1], res[n], k[n], it[n], code[n], ad[n], nl[n], nf[n], gap[n] = (
                    a1, a2, rr, kk, nit, cd, adn, nlines, 2, g)
                continue
            hint = cd
        face_general(prm, tn, face, residual_tol, singular_tol, rows, n, fast, hint, scratch)


@njit
def face_rows(th: np.ndarray, fl: np.ndarray, ints: np.ndarray) -> tuple[np.ndarray, ...]:
    """The output arrays of :func:`face_row` from ``th (N, 2)``, ``fl (4, N)`` and ``ints (4, N)``.

    ``fl``: residual, range, axis distance, gap; ``ints``: iterations, code, n_lines, n_front.
    """
    return th, fl[0], fl[1], ints[0], ints[1], fl[2], ints[2], ints[3], fl[3]


@njit
def face_serial(prm: np.ndarray, T: np.ndarray, shift: np.ndarray, face: int, residual_tol: float,
                singular_tol: float, th: np.ndarray, fl: np.ndarray, ints: np.ndarray, fast: bool) -> None:
    """Face kernel on every target; ``fl`` (4, N).

    Residual, range, axis distance, gap; ``ints`` (4, N): iterations, code, n_lines, n_front.
    """
    face_range(prm, T, shift, face, residual_tol, singular_tol, face_rows(th, fl, ints), fast, 0, T.shape[0])


@njit_par
def face_parallel(prm: np.ndarray, T: np.ndarray, shift: np.ndarray, face: int, residual_tol: float,
                  singular_tol: float, th: np.ndarray, fl: np.ndarray, ints: np.ndarray, fast: bool) -> None:
    """:func:`face_serial` over fixed chunks of :data:`PAR_CHUNK` targets in parallel."""
    N = T.shape[0]
    for ci in prange((N + PAR_CHUNK - 1) // PAR_CHUNK):
        face_range(prm, T, shift, face, residual_tol, singular_tol, face_rows(th, fl, ints), fast,
                   ci * PAR_CHUNK, min(N, ci * PAR_CHUNK + PAR_CHUNK))


@njit
def lines_range(prm: np.ndarray, T: np.ndarray, residual_tol: float, singular_tol: float, t1: np.ndarray,
                t2: np.ndarray, k: np.ndarray, res: np.ndarray, val: np.ndarray, it: np.ndarray, ad: np.ndarray,
                sing: np.ndarray, gap: np.ndarray, nl: np.ndarray, fast: bool, lo: int, hi: int) -> None:
    """Every line through targets ``lo..hi-1`` of ``T`` into their candidate slots (:func:`lines_solve_one` each)."""
    z = np.empty(4, np.complex128)
    cand = np.empty((4, 8))
    for n in range(lo, hi):
        ad[n], sing[n], nl[n] = lines_one(prm, T[n], residual_tol, singular_tol, fast, t1[n], t2[n],
                                              k[n], res[n], val[n], it[n], gap[n], z, cand)


@njit
def all_rows(prm: np.ndarray, T: np.ndarray, shift: np.ndarray, start: int, residual_tol: float,
             singular_tol: float, fast: bool, lo: int, hi: int, r0: int, rend: int, th: np.ndarray,
             res: np.ndarray, k: np.ndarray, it: np.ndarray, code: np.ndarray, face: np.ndarray,
             index: np.ndarray, oad: np.ndarray, onl: np.ndarray, onf: np.ndarray, ogap: np.ndarray,
             tg: np.ndarray) -> tuple[int, int]:
    # long: face "all" in one pass (solve, sort, rows), the same values as pass 1 + pass 2
    """Face "all" of targets ``T[lo:hi] - shift`` straight into rows ``r0..rend-1`` (serial, one pass).

    Stops before the first target whose rows do not fit: returns the next target and the
    next row; the caller grows the arrays (or places the rest elsewhere) and calls again.
    ``tg`` receives each row's target ``T[n]`` (uncentred).
    """
    z = np.empty(4, np.complex128)
    cand = np.empty((4, 8))
    tn = np.empty(3)
    t1, t2, kk, rr, gap = np.empty(8), np.empty(8), np.empty(8), np.empty(8), np.empty(8)
    val, itv = np.empty(8, np.bool_), np.empty(8, np.int64)
    order = np.empty(8, np.int64)
    fc = np.empty(8, np.int64)
    r = r0
    for n in range(lo, hi):
        tight = r + 8 > rend  # a target has at most 8 rows: else no need to count them first
        tn[0], tn[1], tn[2] = T[n, 0] - shift[0], T[n, 1] - shift[1], T[n, 2] - shift[2]
        if fast:
            okf, a, g, nlf, l0, l1 = all_fast(prm, tn[0], tn[1], tn[2], residual_tol, singular_tol)
            if okf:
                if tight and r + 2 > rend:
                    return n, r
                for p in range(2):
                    ln = l0 if p == 0 else l1
                    th[r, 0], th[r, 1], k[r], res[r], it[r], face[r] = ln
                    code[r], ogap[r], index[r] = OK_CODE, g, start + n
                    oad[r], onl[r], onf[r] = a, nlf, 2
                    tg[r, 0], tg[r, 1], tg[r, 2] = T[n, 0], T[n, 1], T[n, 2]
                    r += 1
                continue
        m, a, sg, nlines = all_one(prm, tn, residual_tol, singular_tol, fast, t1, t2, kk, rr, val,
                                       itv, gap, z, cand, order, fc)
        if tight and r + max(m, 1) > rend:
            return n, r
        if m == 0:
            e1, e2 = estimate(prm, tn[0], tn[1], tn[2], 1)
            th[r, 0], th[r, 1] = e1, e2
            k[r], res[r] = check_pose(prm, tn[0], tn[1], tn[2], math.cos(e1), math.sin(e1),
                                     math.cos(e2), math.sin(e2))
            it[r], code[r], face[r], ogap[r] = 0, SINGULAR_CODE if sg else UNREACHABLE_CODE, 0, math.pi
            index[r], oad[r], onl[r], onf[r] = start + n, a, nlines, 0
            tg[r, 0], tg[r, 1], tg[r, 2] = T[n, 0], T[n, 1], T[n, 2]
            r += 1
            continue
        for p in range(m):
            i = order[p]
            th[r, 0], th[r, 1] = t1[i], t2[i]
            k[r], res[r], it[r], code[r] = kk[i], rr[i], itv[i], OK_CODE
            face[r], ogap[r], index[r] = fc[i], gap[i], start + n
            oad[r], onl[r], onf[r] = a, nlines, m
            tg[r, 0], tg[r, 1], tg[r, 2] = T[n, 0], T[n, 1], T[n, 2]
            r += 1
    return hi, r


@njit_par
def all_parts(prm: np.ndarray, T: np.ndarray, shift: np.ndarray, residual_tol: float, singular_tol: float,
              fast: bool, bounds: np.ndarray, rbase: np.ndarray, done: np.ndarray, th: np.ndarray,
              res: np.ndarray, k: np.ndarray, it: np.ndarray, code: np.ndarray, face: np.ndarray,
              index: np.ndarray, oad: np.ndarray, onl: np.ndarray, onf: np.ndarray, ogap: np.ndarray,
              tg: np.ndarray) -> None:
    """:func:`all_rows` of the parts ``bounds[p]..bounds[p+1]-1`` of ``T`` in parallel, each into its own rows.

    Part ``p`` (one per thread: ``bounds``, ``rbase`` of ``P + 1``) writes from row ``rbase[p]``
    and stops before a target whose rows would pass ``rbase[p + 1]``; ``done (2, P)``
    receives its next target and next row.  The caller closes the gaps and places the rows
    of the targets left (:func:`aim_all_numba`).
    """
    for p in prange(bounds.shape[0] - 1):
        done[0, p], done[1, p] = all_rows(prm, T, shift, 0, residual_tol, singular_tol, fast, bounds[p],
                                          bounds[p + 1], rbase[p], rbase[p + 1], th, res, k, it, code, face,
                                          index, oad, onl, onf, ogap, tg)


@njit
def move_rows(src: int, dst: int, n: int, th: np.ndarray, res: np.ndarray, k: np.ndarray, it: np.ndarray,
              code: np.ndarray, face: np.ndarray, index: np.ndarray, oad: np.ndarray, onl: np.ndarray,
              onf: np.ndarray, ogap: np.ndarray, tg: np.ndarray) -> None:
    """Move rows ``src..src+n-1`` of the face-"all" row arrays to ``dst..`` in place (they may overlap)."""
    step, i0 = (1, 0) if dst < src else (-1, n - 1)
    for j in range(n):
        a, b = src + i0 + step * j, dst + i0 + step * j
        th[b, 0], th[b, 1], res[b], k[b], it[b], code[b] = th[a, 0], th[a, 1], res[a], k[a], it[a], code[a]
        face[b], index[b], oad[b], onl[b], onf[b], ogap[b] = face[a], index[a], oad[a], onl[a], onf[a], ogap[a]
        tg[b, 0], tg[b, 1], tg[b, 2] = tg[a, 0], tg[a, 1], tg[a, 2]


@njit
def status_range(code: np.ndarray, names: np.ndarray, out: np.ndarray, lo: int, hi: int) -> None:
    """``out[r] = names[code[r]]`` for rows ``lo..hi-1``.

    ``names (S, W)``, ``out (M, W)``: the status strings as their UCS-4 code units (``uint32``
    views of ``<UW`` arrays); a code outside ``0..S-1`` is taken as ``S - 1``.
    """
    W, top = names.shape[1], names.shape[0] - 1
    for r in range(lo, hi):
        c = min(max(code[r], 0), top)
        for j in range(W):
            out[r, j] = names[c, j]


@njit
def status_serial(code: np.ndarray, names: np.ndarray, out: np.ndarray) -> None:
    """:func:`status_range` of every row on the calling thread."""
    status_range(code, names, out, 0, code.shape[0])


@njit_par
def status_rows(code: np.ndarray, names: np.ndarray, out: np.ndarray) -> None:
    """:func:`status_range` over fixed chunks of :data:`PAR_CHUNK` rows in parallel."""
    M = code.shape[0]
    for ci in prange((M + PAR_CHUNK - 1) // PAR_CHUNK):
        status_range(code, names, out, ci * PAR_CHUNK, min(M, ci * PAR_CHUNK + PAR_CHUNK))


@njit
def lines_serial(prm: np.ndarray, T: np.ndarray, residual_tol: float, singular_tol: float, t1: np.ndarray,
                 t2: np.ndarray, k: np.ndarray, res: np.ndarray, val: np.ndarray, it: np.ndarray, ad: np.ndarray,
                 sing: np.ndarray, gap: np.ndarray, nl: np.ndarray, fast: bool) -> None:
    """Every line through every target of ``T`` on one thread (:func:`lines_range`)."""
    lines_range(prm, T, residual_tol, singular_tol, t1, t2, k, res, val, it, ad, sing, gap, nl,
                    fast, 0, T.shape[0])


@njit
def face_scalars(prm: np.ndarray, tn: np.ndarray, face: int, residual_tol: float, singular_tol: float,
                 th: np.ndarray, fl: np.ndarray, ints: np.ndarray, scratch: tuple[np.ndarray, ...]
                ) -> tuple[float, float, float, float, int, int, float, int]:
    """:func:`face_row` of one centred target ``tn`` (3,) returned as scalars.

    ``(theta1, theta2, residual, range, iterations, code, axis distance, n_front)``.

    The fused fast path returns straight away; the general path writes row 0 of the
    scratch ``th (1, 2)``, ``fl (4, 1)``, ``ints (4, 1)`` (:func:`face_rows`) first.
    """
    ok, a1, a2, rr, kk, nit, adn, g, nlines, cd = fast_one(prm, tn[0], tn[1], tn[2], face, residual_tol,
                                                           singular_tol)
    if ok:
        return a1, a2, rr, kk, nit, cd, adn, 2
    face_general(prm, tn, face, residual_tol, singular_tol, face_rows(th, fl, ints), 0, True, cd, scratch)
    return th[0, 0], th[0, 1], fl[0, 0], fl[1, 0], ints[0, 0], ints[1, 0], fl[2, 0], ints[3, 0]


@njit
def lines_solve_one(prm: np.ndarray, tn: np.ndarray, residual_tol: float, singular_tol: float, t1: np.ndarray,
                    t2: np.ndarray, k: np.ndarray, res: np.ndarray, val: np.ndarray, it: np.ndarray,
                    gap: np.ndarray, z: np.ndarray, cand: np.ndarray) -> tuple[float, bool, int]:
    """Every line through one centred target ``tn`` (3,) into 8 candidate slots.

    The per-target body of :func:`solve_numba` (certified fast lines, else the quartic path);
    returns ``(axis distance, singular, n_lines)``.  ``z (4,) complex``, ``cand (4, 8)``: scratch.
    """
    return lines_one(prm, tn, residual_tol, singular_tol, True, t1, t2, k, res, val, it, gap, z, cand)


def thread_count(threads: int | None) -> int:
    """Threads to use: ``None`` -> every core numba may use, else ``threads`` capped at that.

    Raises:
        ValueError: ``threads`` not a positive integer (checked by the API layer as SolverError).
    """
    top = thread_limit()
    if threads is None:
        return top
    return max(1, min(int(threads), top))


def check_prm(prm: np.ndarray) -> None:
    """Refuse packed constants of any length but :data:`PRM_SIZE` (the kernels do not check indices).

    Raises:
        ValueError: the shape is not ``(PRM_SIZE,)``.
    """
    if prm.shape != (PRM_SIZE,):
        raise ValueError(f"packed constants of shape {prm.shape}, need ({PRM_SIZE},)")


def run_kernel(serial: Callable[..., None], parallel: Callable[..., None], n: int, threads: int | None,
               *args: Any) -> None:
    """Run ``serial(*args)`` on one thread, else ``parallel(*args)`` on ``threads`` numba threads.

    Inputs of at most one :data:`PAR_CHUNK` always run serially.  The thread
    count is set for this call and restored afterwards.  ``args[0]`` is the
    packed constants ``prm``: anything but :data:`PRM_SIZE` floats is refused
    (the kernels do not check their indices).
    """
    check_prm(args[0])
    if n <= PAR_CHUNK or threads == 1 or thread_count(threads) == 1:
        serial(*args)
        return
    nt = thread_count(threads)
    old = get_num_threads()
    set_num_threads(nt)
    try:
        parallel(*args)
    finally:
        set_num_threads(old)


def solve_numba(prm: np.ndarray, T: np.ndarray, residual_tol: float, singular_tol: float, fast: bool = True
               ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
    """Every line through each target of ``T`` (N, 3) (centred): ``(out, ad (N,), singular (N,))``.

    ``out`` maps ``t1 t2 k res gap`` (N, 8) floats, ``valid`` (N, 8) bool,
    ``it`` (N, 8) and ``n_lines`` (N,) ints (see :func:`ntheo_pin.solve.exact.solve_lines`).
    """
    check_prm(prm)
    N = T.shape[0]
    out: dict[str, np.ndarray] = {n: np.zeros((N, 8)) for n in ("t1", "t2", "k", "res", "gap")}
    out["valid"] = np.zeros((N, 8), bool)
    out["it"] = np.zeros((N, 8), np.int64)
    out["n_lines"] = np.zeros(N, np.int64)
    ad = np.empty(N)
    sing = np.empty(N, bool)
    lines_serial(prm, np.ascontiguousarray(T), float(residual_tol), float(singular_tol),
                     out["t1"], out["t2"], out["k"], out["res"], out["valid"], out["it"], ad, sing,
                     out["gap"], out["n_lines"], bool(fast))
    return out, ad, sing


def aim_face_numba(prm: np.ndarray, T: np.ndarray, face: int, residual_tol: float, singular_tol: float,
                   fast: bool = True, shift: np.ndarray | None = None, threads: int | None = 1,
                   out: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> tuple[np.ndarray, ...]:
    """Face kernel on targets ``T - shift`` (``shift`` (3,), default 0).

    Returns ``(theta (N, 2), residual, range, iterations, code, axis_distance, n_lines, n_front, root_gap)``;
    ``code`` indexes :data:`STATUSES`.  ``out``:
    optional preallocated ``(theta, floats (4, N), ints (4, N))`` (floats:
    residual, range, axis distance, gap; ints: iterations, code, n_lines, n_front).
    """
    N = T.shape[0]
    shift = _ZERO3 if shift is None else shift
    if out is None:
        out = (np.empty((N, 2)), np.empty((4, N)), np.empty((4, N), np.int64))
    th, fl, ints = out
    if not (T.dtype == np.float64 and T.flags.c_contiguous):
        T = np.ascontiguousarray(T, dtype=np.float64)
    run_kernel(face_serial, face_parallel, N, threads, prm, T, shift, int(face), float(residual_tol),
               float(singular_tol), th, fl, ints, bool(fast))
    return th, fl[0], fl[1], ints[0], ints[1], fl[2], ints[2], ints[3], fl[3]


def runs_serially(n: int, threads: int | None) -> bool:
    """True when :func:`run_kernel` would run ``n`` targets on ``threads`` on the calling thread only."""
    return n <= PAR_CHUNK or threads == 1 or thread_count(threads) == 1


def _all_arrays(cap: int, lead: tuple[int, ...] = ()) -> dict[str, np.ndarray]:
    """Uninitialised face-"all" row arrays of ``cap`` rows (after the leading shape ``lead``)."""
    return {name: np.empty(lead + (cap,) + shp, dt) for name, dt, shp in _ALL_ROWS}


def _grown(arrs: dict[str, np.ndarray], r: int, cap: int, left: int) -> tuple[dict[str, np.ndarray], int]:
    """The row arrays grown for ``left`` more targets (their first ``r`` rows kept), and the new capacity."""
    cap = cap + max(cap // 2, 8 * left // 4 + 16)
    grown = _all_arrays(cap)
    for name in arrs:
        grown[name][:r] = arrs[name][:r]
    return grown, cap


def _trimmed(arrs: dict[str, np.ndarray], r: int, cap: int) -> dict[str, np.ndarray]:
    """The first ``r`` rows; copied when the arrays were grown by more than needed (no slack kept alive)."""
    if 4 * r < 3 * cap:
        return {name: a[:r].copy() for name, a in arrs.items()}
    return {name: a[:r] for name, a in arrs.items()}


def _check_all_input(prm: np.ndarray, T: np.ndarray, shift: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """``T`` as C-contiguous floats and ``shift`` (3,) floats (None: 0); refuses a wrong ``prm``."""
    check_prm(prm)
    if not (T.dtype == np.float64 and T.flags.c_contiguous):
        T = np.ascontiguousarray(T, dtype=np.float64)
    return T, (_ZERO3 if shift is None else np.asarray(shift, dtype=np.float64))


def _serial_rows(prm: np.ndarray, T: np.ndarray, shift: np.ndarray, tols: tuple[float, float], fast: bool, lo: int,
                 hi: int) -> tuple[dict[str, np.ndarray], int, int]:
    """Rows of targets ``lo..hi-1`` in one serial pass: ``(arrays, rows, capacity)``.

    The arrays start at two rows per target and grow when the targets have more.
    """
    cap = 2 * (hi - lo) + 16
    arrs = _all_arrays(cap)
    n, r = lo, 0
    while True:
        n, r = all_rows(prm, T, shift, 0, tols[0], tols[1], fast, n, hi, r, cap,
                            *(arrs[name] for name, _, _ in _ALL_ROWS))
        if n >= hi:
            return arrs, r, cap
        arrs, cap = _grown(arrs, r, cap, hi - n)


def aim_all_serial_numba(prm: np.ndarray, T: np.ndarray, shift: np.ndarray | None, residual_tol: float,
                         singular_tol: float, fast: bool = True) -> dict[str, np.ndarray]:
    """Face "all" on targets ``T - shift`` (N, 3) in one serial pass, no per-target slot arrays.

    Returns a dict of row arrays: ``theta (M, 2)``, ``residual``, ``range``, ``iterations``,
    ``code``, ``face``, ``index`` (from 0), ``axis_distance``, ``n_lines``, ``n_front``,
    ``root_gap`` and ``targets (M, 3)``, the rows of ``T``, ordered by target, face, theta1
    (a target without a front solution gets one row: its status, face 0, the face-1
    orthogonal estimate as theta).  Rows are written in place;
    the arrays start at two rows per target (the usual count) and grow when a target has more.
    """
    T, shift = _check_all_input(prm, T, shift)
    arrs, r, cap = _serial_rows(prm, T, shift, (float(residual_tol), float(singular_tol)), bool(fast), 0,
                                T.shape[0])
    return _trimmed(arrs, r, cap)


def aim_all_numba(prm: np.ndarray, T: np.ndarray, shift: np.ndarray | None, residual_tol: float,
                  singular_tol: float, fast: bool = True, threads: int | None = 1) -> dict[str, np.ndarray]:
    """Face "all" on targets ``T - shift`` (N, 3) on ``threads`` numba threads (None: every core).

    The rows of :func:`aim_all_serial_numba`, bit-identical for any thread count: that one
    serial pass on one thread and for inputs of at most one :data:`PAR_CHUNK`, else
    :func:`_parallel_rows`.
    """
    N = T.shape[0]
    if runs_serially(N, threads):
        return aim_all_serial_numba(prm, T, shift, residual_tol, singular_tol, fast)
    T, shift = _check_all_input(prm, T, shift)
    nt = thread_count(threads)
    old = get_num_threads()
    set_num_threads(nt)
    try:
        arrs, r, cap = _parallel_rows(prm, T, shift, (float(residual_tol), float(singular_tol)), bool(fast), 0, N,
                                      nt)
    finally:
        set_num_threads(old)
    return _trimmed(arrs, r, cap)


def _parallel_rows(prm: np.ndarray, T: np.ndarray, shift: np.ndarray, tols: tuple[float, float], fast: bool,
                   lo: int, hi: int, nt: int) -> tuple[dict[str, np.ndarray], int, int]:
    # long: one parallel pass, then the layout of the rows: in place, or in grown arrays
    """Rows of targets ``lo..hi-1`` on ``nt`` threads: ``(arrays, rows, capacity)``.

    :func:`all_parts`: ``nt`` contiguous parts, part ``p`` written straight into the row
    arrays from row ``2 bounds[p]`` (two rows per target, the usual count: then the parts
    join with nothing to move).  A part with fewer rows leaves a gap, closed by moving the
    later parts' rows down (:func:`move_rows`); the targets of a part that ran out of rows
    are solved after (this function again, on their range) and their rows placed behind
    the part's (the later parts moved up, in place when the arrays hold every row, else
    all copied into grown arrays).  The rows are those of the serial pass, in its order.
    """
    n = hi - lo
    if nt == 1 or n <= PAR_CHUNK:
        return _serial_rows(prm, T, shift, tols, fast, lo, hi)
    cap = 2 * n + 16
    arrs = _all_arrays(cap)
    cols = [arrs[name] for name, _, _ in _ALL_ROWS]
    bounds = np.array([lo + n * p // nt for p in range(nt + 1)], np.int64)
    rbase = 2 * (bounds - lo)
    rbase[-1] = cap
    done = np.empty((2, nt), np.int64)
    all_parts(prm, T, shift, tols[0], tols[1], fast, bounds, rbase, done, *cols)
    size = done[1] - rbase[:-1]
    rest = [_parallel_rows(prm, T, shift, tols, fast, int(done[0, p]), int(bounds[p + 1]), nt)
            if done[0, p] < bounds[p + 1] else None for p in range(nt)]
    more = np.array([0 if x is None else x[1] for x in rest], np.int64)
    dst = np.concatenate([[0], np.cumsum(size + more)])
    total = int(dst[-1])
    if total > cap:  # more than the arrays hold: every row copied into grown ones
        grown = _all_arrays(total)
        for p in range(nt):
            for name in grown:
                grown[name][dst[p]:dst[p] + size[p]] = arrs[name][rbase[p]:rbase[p] + size[p]]
        arrs, cap = grown, total
    else:  # in place: parts moving up from the last, then parts moving down from the first
        for p in [q for q in range(nt - 1, -1, -1) if dst[q] > rbase[q]] + [q for q in range(nt) if dst[q] < rbase[q]]:
            move_rows(int(rbase[p]), int(dst[p]), int(size[p]), *cols)
    for p, x in enumerate(rest):
        if x is not None:
            a = dst[p] + size[p]
            for name in arrs:
                arrs[name][a:a + more[p]] = x[0][name][:more[p]]
    return arrs, total, cap


def status_names(code: np.ndarray, names: np.ndarray, threads: int | None = 1) -> np.ndarray:
    """``names[code]`` (``names``: a ``<UW`` array of status strings), on ``threads`` numba threads.

    At most one :data:`PAR_CHUNK` of codes (or interpreted kernels): numpy's take; else
    :func:`status_serial` (one thread) or :func:`status_rows`: the same bytes, written in
    order (numpy's take of ``<U13`` items into a fresh array of millions of rows measured
    up to several times slower).  ``code`` must index ``names``.
    """
    M = code.shape[0]
    if M <= PAR_CHUNK or INTERPRETED or names.dtype.kind != "U":
        return names[code]
    out = np.empty(M, names.dtype)
    W = names.dtype.itemsize // 4
    args = (np.ascontiguousarray(code, dtype=np.int64), np.ascontiguousarray(names).view(np.uint32).reshape(-1, W),
            out.view(np.uint32).reshape(M, W))
    if runs_serially(M, threads):
        status_serial(*args)
        return out
    old = get_num_threads()
    set_num_threads(thread_count(threads))
    try:
        status_rows(*args)
    finally:
        set_num_threads(old)
    return out
