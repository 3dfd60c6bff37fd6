"""The general (quartic) path of the exact solver's kernels and the per-target bodies that fall back to it.

:func:`quartic_lines` (every line from the quartic's roots, polished by Newton's method on the
unsquared branch functions), face selection over its candidate slots (:func:`face_general`, step for
step as the numpy reference's ``select_numpy``), every line of a target (:func:`lines_one`) and the
sorted front lines of face "all" (:func:`all_one`).
"""

from __future__ import annotations

import math

import numpy as np

from .atan2 import atan2
from .fast import fast_face, fast_lines
from .geometry import accepted, check_pose, estimate, face_of, line_at, newton_step, on_axis, reduce_target, wrap
from .jit import njit
from .layout import (
    AMBIGUOUS,
    CT_HI,
    CT_LO,
    DEDUP_TOL,
    LEAD_TINY,
    NEWTON_MAX,
    NEWTON_TOL,
    OK_CODE,
    P_C,
    P_SIZE,
    SINGULAR_CODE,
    SLOTS,
    UNREACHABLE_CODE,
)
from .roots import degree1_starts, quartic_complex

__all__ = ["face_scratch", "quartic_lines", "face_general", "lines_one", "all_one"]


@njit
def quartic_lines(
    prm: np.ndarray,
    T: np.ndarray,
    residual_tol: float,
    singular_tol: float,
    o_t1: np.ndarray,
    o_t2: np.ndarray,
    o_k: np.ndarray,
    o_res: np.ndarray,
    o_val: np.ndarray,
    o_it: np.ndarray,
    z: np.ndarray,
) -> tuple[float, bool]:
    """The lines of one centred target by the quartic in z; ``(axis distance, singular)``.

    Newton on both branches from each root, each line checked and deduplicated.
    """
    size, c = prm[P_SIZE], prm[P_C]
    for j in range(SLOTS):
        o_val[j] = False
        o_it[j] = 0
    r = reduce_target(prm, T[0], T[1], T[2])
    if on_axis(prm, r, singular_tol):
        return r.ad, True
    ad, rho, alpha, Q0, qc, qs = r.ad, r.rho, r.alpha, r.Q0, r.qc, r.qs
    K0 = alpha * alpha + 0.5 * rho * rho - c * c * Q0
    K1 = 2.0 * alpha * rho - c * c * qc
    K2 = -c * c * qs
    if 0.5 * rho * rho < LEAD_TINY * max(abs(K0), abs(K1), abs(K2)):
        degree1_starts(K0, K1, K2, z)
    else:
        beta = (2.0 * K1 - 2.0j * K2) / (rho * rho)
        a2 = 4.0 * K0 / (rho * rho) + 0.0j
        quartic_complex(beta, a2, np.conj(beta), 1.0 + 0.0j, z)
    scale = abs(alpha) + rho
    for slot in range(8):
        zi = z[slot % 4]
        az2 = zi.real * zi.real + zi.imag * zi.imag
        if not (CT_LO <= az2 <= CT_HI):
            continue
        az = math.sqrt(az2)
        ct, st = zi.real / az, zi.imag / az
        Qv = max(Q0 + qc * ct + qs * st, 0.0)
        sig = 1.0 if (alpha + rho * ct) * c >= 0 else -1.0
        if slot >= 4:
            if abs(c) * math.sqrt(Qv) > AMBIGUOUS * scale:
                continue
            sig = -sig
        it = 0
        for _ in range(NEWTON_MAX):
            it += 1
            good, d, ct, st = newton_step(alpha, rho, c, Q0, qc, qs, sig, ct, st)
            if not good or abs(d) <= NEWTON_TOL:
                break
        nr = math.sqrt(ct * ct + st * st)
        ct, st = ct / nr, st / nr
        s, c1, s1, X, Y = line_at(prm, r, sig, ct, st)
        t1 = atan2(s1, c1)
        t2 = atan2(Y, X)
        r2 = math.hypot(X, Y)
        c2, s2 = (X / r2, Y / r2) if r2 > 0 else (1.0, 0.0)
        k, res = check_pose(prm, T[0], T[1], T[2], c1, s1, c2, s2)
        o_it[slot] = it
        if not accepted(res, k, residual_tol, size):
            continue  # not through the target, or through it at the laser point (k ~ 0)
        dup = False
        for i in range(slot):
            if o_val[i] and abs(wrap(o_t1[i] - t1)) <= DEDUP_TOL and abs(wrap(o_t2[i] - t2)) <= DEDUP_TOL:
                dup = True
        o_t1[slot], o_t2[slot], o_k[slot], o_res[slot] = t1, t2, k, res
        o_val[slot] = not dup
    return ad, False


@njit
def face_scratch() -> tuple[
    np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray
]:
    """Scratch arrays of one target's face solution.

    ``(z (4,) complex, t1, t2, k, res (8,), valid (8,) bool, iterations (8,) int, cand (4, 8))``
    (:func:`face_general`).
    """
    return (
        np.empty(4, np.complex128),
        np.empty(SLOTS),
        np.empty(SLOTS),
        np.empty(SLOTS),
        np.empty(SLOTS),
        np.empty(SLOTS, np.bool_),
        np.empty(SLOTS, np.int64),
        np.empty((4, SLOTS)),
    )


@njit
def face_general(
    prm: np.ndarray,
    tn: np.ndarray,
    face: int,
    residual_tol: float,
    singular_tol: float,
    rows: tuple[np.ndarray, ...],
    n: int,
    fast: bool,
    hint: int,
    scratch: tuple[np.ndarray, ...],
) -> None:
    # long: face selection over the candidate slots of the quartic path, step for step as select_numpy
    """Face ``face`` solution of target ``tn`` (centred) into row n: fast path, else the quartic path.

    ``hint``: that of :func:`fast_lines` (:data:`~.layout.HINT_ALL` when unknown).  ``rows``:
    the output arrays
    ``(theta (N, 2), residual, range, iterations, code, axis distance, n_lines, n_front, root_gap)``; ``scratch``:
    :func:`face_scratch`.
    """
    th, res, k, it, code, ad, nl, nf, gap = rows
    z, bt1, bt2, bk, br, bv, bi, cand = scratch
    if fast and fast_face(prm, tn[0], tn[1], tn[2], face, residual_tol, singular_tol, rows, n, cand, hint):
        return
    a, sg = quartic_lines(prm, tn, residual_tol, singular_tol, bt1, bt2, bk, br, bv, bi, z)
    ad[n] = a
    nlines = 0
    nfront = 0
    cnt = 0
    j = -1
    for i in range(8):
        if bv[i]:
            nlines += 1
            if bk[i] > 0:
                nfront += 1
                if face_of(prm, math.cos(bt2[i]), math.sin(bt2[i])) == face:
                    cnt += 1
                    if j < 0:
                        j = i
    if cnt > 1:
        e1, e2 = estimate(prm, tn[0], tn[1], tn[2], face)
        best = np.inf
        for i in range(8):
            if bv[i] and bk[i] > 0 and face_of(prm, math.cos(bt2[i]), math.sin(bt2[i])) == face:
                d1, d2 = wrap(bt1[i] - e1), wrap(bt2[i] - e2)
                dd = d1 * d1 + d2 * d2
                if dd < best:
                    best = dd
                    j = i
    nl[n] = nlines
    nf[n] = nfront
    if j >= 0:
        th[n, 0], th[n, 1] = bt1[j], bt2[j]
        res[n], k[n], it[n], code[n] = br[j], bk[j], bi[j], OK_CODE
        g = math.pi
        for i in range(8):
            if bv[i] and bk[i] > 0 and i != j:
                d = abs(bt1[i] - bt1[j])
                g = min(g, d, 2.0 * math.pi - d)
        gap[n] = g
    else:
        e1, e2 = estimate(prm, tn[0], tn[1], tn[2], face)
        th[n, 0], th[n, 1] = e1, e2
        k[n], res[n] = check_pose(prm, tn[0], tn[1], tn[2], math.cos(e1), math.sin(e1), math.cos(e2), math.sin(e2))
        it[n] = 0
        code[n] = SINGULAR_CODE if sg else UNREACHABLE_CODE
        gap[n] = math.pi


@njit
def lines_one(
    prm: np.ndarray,
    tn: np.ndarray,
    residual_tol: float,
    singular_tol: float,
    fast: bool,
    t1: np.ndarray,
    t2: np.ndarray,
    k: np.ndarray,
    res: np.ndarray,
    val: np.ndarray,
    it: np.ndarray,
    gap: np.ndarray,
    z: np.ndarray,
    cand: np.ndarray,
) -> tuple[float, bool, int]:
    # long: certified fast lines with their checks, else the quartic path, then the gaps
    """Every line through target ``tn`` (centred) into 8 candidate slots; ``(axis distance, singular, n_lines)``."""
    size = prm[P_SIZE]
    done = False
    adn, sing, nl = 0.0, False, 0
    if fast:
        okf, ncand, nsig, adf, nlf = fast_lines(prm, tn[0], tn[1], tn[2], singular_tol, cand, -1)
        if okf:
            done = True
            for i in range(8):
                val[i] = False
                it[i] = 0
            for i in range(ncand):
                c1, s1, X, Y = cand[i, 1], cand[i, 2], cand[i, 3], cand[i, 4]
                r2 = math.sqrt(X * X + Y * Y)
                if not r2 > 0:
                    done = False
                    break
                kk, rr = check_pose(prm, tn[0], tn[1], tn[2], c1, s1, X / r2, Y / r2)
                if not accepted(rr, kk, residual_tol, size):
                    done = False
                    break
                t1[i], t2[i] = atan2(s1, c1), atan2(Y, X)
                k[i], res[i], val[i], it[i] = kk, rr, True, int(cand[i, 5])
            if done:
                adn, sing, nl = adf, False, nlf
    if not done:
        adn, sing = quartic_lines(prm, tn, residual_tol, singular_tol, t1, t2, k, res, val, it, z)
        nl = 0
        for i in range(8):
            if val[i]:
                nl += 1
    for i in range(8):  # distance in theta1 to the nearest other front solution
        g = math.pi
        if val[i] and k[i] > 0:
            for j in range(8):
                if j != i and val[j] and k[j] > 0:
                    d = abs(t1[i] - t1[j])
                    g = min(g, d, 2.0 * math.pi - d)
        gap[i] = g
    return adn, sing, nl


@njit
def all_one(
    prm: np.ndarray,
    tn: np.ndarray,
    residual_tol: float,
    singular_tol: float,
    fast: bool,
    t1: np.ndarray,
    t2: np.ndarray,
    k: np.ndarray,
    res: np.ndarray,
    val: np.ndarray,
    it: np.ndarray,
    gap: np.ndarray,
    z: np.ndarray,
    cand: np.ndarray,
    order: np.ndarray,
    fc: np.ndarray,
) -> tuple[int, float, bool, int]:
    """Front lines of target ``tn`` (centred), sorted (face, theta1) (stable, as the numpy lexsort).

    Slots ``order[:m]`` of the 8-slot scratch ``t1 .. gap`` hold them, ``fc`` their faces.
    Returns ``(m, axis distance, singular, n_lines)``.
    """
    a, sg, nlines = lines_one(prm, tn, residual_tol, singular_tol, fast, t1, t2, k, res, val, it, gap, z, cand)
    m = 0
    for i in range(8):
        if val[i] and k[i] > 0:
            f = face_of(prm, math.cos(t2[i]), math.sin(t2[i]))
            # insertion into the sorted list (stable: after equal keys)
            p = m
            while p > 0 and (fc[order[p - 1]] > f or (fc[order[p - 1]] == f and t1[order[p - 1]] > t1[i])):
                order[p] = order[p - 1]
                p -= 1
            order[p] = i
            fc[i] = f
            m += 1
    return m, a, sg, nlines
