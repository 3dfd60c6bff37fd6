"""Compiled (numba) kernels of the paper's linear model, :func:`ntheo_pin.solve.linear.aim_linear`.

Per target, in one pass: the orthogonal estimate (eq. 14), the Gauss-Newton
iteration of eq. 24 with J of eq. 22 and ``r0 = (T - P) x V`` (eq. 12), the
statuses of :func:`ntheo_pin.solve.linear.finish_rows` and, optionally, the
exact diagnosis of :func:`ntheo_pin.solve.linear.exact_diagnosis` (the exact
face kernel of :mod:`._kernels` on the same target).  The numpy functions of
:mod:`ntheo_pin.solve.linear` stay the reference (``backend="numpy"``); the
tests compare the two (same statuses, angles equal to rounding).

Frame of the arithmetic.  The residual and J are evaluated in the alidade
frame (the base frame turned back by theta1 about the vertical axis): there
the horizontal axis does not move, the laser line is ``X = R2 (PL - P2) + P2``,
``V' = R2 VL`` and the target is ``T' = R1^T (T - P1) + P1``.  The base-frame
quantities of eqs. 12 and 22 are ``r = R1 r'`` and ``J = R1 J'`` with

    J'_1 = (w1 x (X - P1)) x V' - D' x (w1 x V'),
    J'_2 = (w2 x (X - P2)) x V' - D' x (w2 x V'),   D' = T' - X,

(the twists of eq. 17 seen from the alidade), so ``J^T J = J'^T J'`` and
``J^T r = J'^T r'``: the same normal equations and the same step, with one
rotation of the target per iteration instead of six rotations.  cos and sin
of the angles are carried along by the angle-addition formulas (short series
for small steps) instead of being recomputed, and the final statuses,
residual and range use those values (a few ulps from cos and sin of the
returned angles); on a converged row the residual and range are not
re-evaluated but taken from the last iteration (:func:`_finish`).

The diagnosis on an ``ok`` row is first tried by the certificate of
:func:`ntheo_pin.solve._kernels.face_unique_at` (the face has one front
solution, and it is this one): it costs two polished roots instead of a full
exact solve; where it proves nothing the exact face kernel runs.

Units, frames: the instrument-centred frame (:func:`ntheo_pin.solve.result.centred`),
instrument unit, radians.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ._kernels import (
    OK_CODE,
    PAR_CHUNK,
    SINGULAR_CODE,
    UNREACHABLE_CODE,
    estimate_cs_one,
    face_one,
    face_solve_one,
    face_unique_at,
    rotate_one,
    run_kernel,
    wrap_one,
)
from .result import STATUSES

__all__ = ["aim_linear_numba", "NOT_CONVERGED_CODE"]

NOT_CONVERGED_CODE = STATUSES.index("not_converged")

_njit = numba.njit(cache=True, nogil=True, error_model="numpy")
_njit_par = numba.njit(cache=True, nogil=True, error_model="numpy", parallel=True)


@_njit
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@_njit
def _turn(c, s, d):
    """(cos, sin) of ``q + d`` from those of q (short series for |d| < 1e-3)."""
    if abs(d) < 1e-3:
        e = d * d
        cd, sd = 1.0 - 0.5 * e + e * e / 24.0, d * (1.0 - e / 6.0 + e * e / 120.0)
    else:
        cd, sd = math.cos(d), math.sin(d)
    return c * cd - s * sd, s * cd + c * sd


@_njit
def _wrap_near(a):
    """``a`` wrapped to (-pi, pi] [rad]; no arithmetic when it is already there (the usual case)."""
    if -math.pi < a <= math.pi:
        return a
    return wrap_one(a)


@_njit
def _alidade(prm, t0, t1, t2, c1, s1, c2, s2):
    """``D' = T' - X`` and ``V'`` in the alidade frame (module docstring), and X - P1, X - P2."""
    q0, q1, q2 = rotate_one(prm[0], prm[1], prm[2], c1, -s1, t0 - prm[3], t1 - prm[4], t2 - prm[5])
    x0, x1, x2 = rotate_one(prm[6], prm[7], prm[8], c2, s2, prm[15] - prm[9], prm[16] - prm[10],
                            prm[17] - prm[11])
    v0, v1, v2 = rotate_one(prm[6], prm[7], prm[8], c2, s2, prm[12], prm[13], prm[14])
    # X - P1 = x + P2 - P1; D' = (q + P1) - (x + P2)
    a0, a1, a2 = x0 + prm[9] - prm[3], x1 + prm[10] - prm[4], x2 + prm[11] - prm[5]
    return q0 - a0, q1 - a1, q2 - a2, v0, v1, v2, a0, a1, a2, x0, x1, x2


@_njit
def _column(w0, w1, w2, a0, a1, a2, D0, D1, D2, v0, v1, v2):
    """``(w x a) x V' - D' x (w x V')``: one column of J' (eq. 22 in the alidade frame)."""
    p0, p1, p2 = _cross(w0, w1, w2, a0, a1, a2)
    x0, x1, x2 = _cross(p0, p1, p2, v0, v1, v2)
    d0, d1, d2 = _cross(w0, w1, w2, v0, v1, v2)
    y0, y1, y2 = _cross(D0, D1, D2, d0, d1, d2)
    return x0 - y0, x1 - y1, x2 - y2


@_njit
def _gauss_newton(prm, t0, t1, t2, q1, q2, c1, s1, c2, s2, step_tol, max_iter):
    """Eq. 24 iterated from ``(q1, q2)`` (cos, sin ``c1 .. s2``), :func:`ntheo_pin.solve.linear.gauss_newton`'s rules.

    Stops when the largest step component is <= ``step_tol`` (converged), when
    ``J^T J`` is singular or not finite, when the step is not finite, or after
    ``max_iter`` steps.  Returns ``(q1, q2 not wrapped, iterations, converged,
    cos q1, sin q1, cos q2, sin q2, rr, k)`` (cos, sin carried by the
    addition formulas; ``k = D . V`` of the last evaluation, at the pose before
    the last step; ``rr = |r0|^2`` there, or on convergence ``|r0 - J d|^2``, the
    residual after the last step to first order, see :func:`_finish`).
    """
    iters = 0
    rr, k = math.nan, math.nan
    for _ in range(max_iter):
        D0, D1, D2, v0, v1, v2, a0, a1, a2, x0, x1, x2 = _alidade(prm, t0, t1, t2, c1, s1, c2, s2)
        r0, r1, r2 = _cross(D0, D1, D2, v0, v1, v2)
        rr, k = r0 * r0 + r1 * r1 + r2 * r2, D0 * v0 + D1 * v1 + D2 * v2
        J10, J11, J12 = _column(prm[0], prm[1], prm[2], a0, a1, a2, D0, D1, D2, v0, v1, v2)
        J20, J21, J22 = _column(prm[6], prm[7], prm[8], x0, x1, x2, D0, D1, D2, v0, v1, v2)
        a = J10 * J10 + J11 * J11 + J12 * J12
        b = J10 * J20 + J11 * J21 + J12 * J22
        d = J20 * J20 + J21 * J21 + J22 * J22
        g1 = J10 * r0 + J11 * r1 + J12 * r2
        g2 = J20 * r0 + J21 * r1 + J22 * r2
        det = a * d - b * b
        iters += 1
        if not (math.isfinite(det) and det > 0.0):
            return q1, q2, iters, False, c1, s1, c2, s2, rr, k
        d1 = (d * g1 - b * g2) / det
        d2 = (a * g2 - b * g1) / det
        q1, q2 = q1 + d1, q2 + d2
        step = max(abs(d1), abs(d2))
        if not math.isfinite(step):
            return q1, q2, iters, False, c1, s1, c2, s2, rr, k
        c1, s1 = _turn(c1, s1, d1)
        c2, s2 = _turn(c2, s2, d2)
        if step <= step_tol:  # the residual at the new pose, to first order (error ~ |J| step^2)
            r0, r1, r2 = r0 - J10 * d1 - J20 * d2, r1 - J11 * d1 - J21 * d2, r2 - J12 * d1 - J22 * d2
            return q1, q2, iters, True, c1, s1, c2, s2, r0 * r0 + r1 * r1 + r2 * r2, k
    return q1, q2, iters, False, c1, s1, c2, s2, rr, k


@_njit
def _finish(prm, t0, t1, t2, c1, s1, c2, s2, conv, face, residual_tol, singular_tol, rr, k):
    """Statuses of :func:`ntheo_pin.solve.linear.finish_rows` at the angles of cos, sin ``c1 .. s2``.

    On a converged row ``rr`` and ``k`` come from the iteration's last
    evaluation: ``rr = |r0 - J d|^2``, the residual at the returned angles to
    first order (error ~ ``|J| |d|^2``, d <= ``step_tol``: below rounding), and
    ``k`` at the pose before the last step (off by ~ ``size |d|``); otherwise
    they are evaluated here, at the returned angles.
    Returns ``(code, residual, range, axis distance, face)``.
    """
    if not conv:
        D0, D1, D2, v0, v1, v2, a0, a1, a2, x0, x1, x2 = _alidade(prm, t0, t1, t2, c1, s1, c2, s2)
        k = D0 * v0 + D1 * v1 + D2 * v2
        r0, r1, r2 = _cross(D0, D1, D2, v0, v1, v2)
        rr = r0 * r0 + r1 * r1 + r2 * r2
    res = math.sqrt(rr)
    size = prm[18]
    d0, d1, d2 = t0 - prm[3], t1 - prm[4], t2 - prm[5]
    e0, e1, e2 = _cross(d0, d1, d2, prm[0], prm[1], prm[2])
    ad = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
    dist = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    f = face_one(prm, c2, s2)
    fits = res <= residual_tol * max(abs(k), size)
    code = NOT_CONVERGED_CODE
    if conv and fits and k > residual_tol * size and f == face:
        code = OK_CODE
    if conv and not fits:
        code = UNREACHABLE_CODE
    if ad <= singular_tol * max(dist, size):
        code = SINGULAR_CODE
    return code, res, k, ad, f


@_njit
def _linear_range(prm, T, shift, theta0, face, step_tol, max_iter, residual_tol, singular_tol,
                  diagnose, branch_tol, th, it, code, res, rng, ad, fc, ecode, other, eth, ef, ei, lo, hi):
    # long: estimate, iteration, statuses and the exact diagnosis of one target, in one pass
    """Targets ``T[lo:hi] - shift``: the linear model's rows (and the diagnosis) into the outputs."""
    z = np.empty(4, np.complex128)
    tn = np.empty(3)
    bt1, bt2, bk, br = np.empty(8), np.empty(8), np.empty(8), np.empty(8)
    bv, bi = np.empty(8, np.bool_), np.empty(8, np.int64)
    cand = np.empty((4, 8))
    sin_tol = math.sin(branch_tol)
    er, ek, ead, egap = ef[0], ef[1], ef[2], ef[3]
    eit, enl, enf = ei[0], ei[1], ei[2]
    for n in range(lo, hi):
        t0, t1, t2 = T[n, 0] - shift[0], T[n, 1] - shift[1], T[n, 2] - shift[2]
        if theta0.shape[0] > 0:
            e1, e2 = theta0[n, 0], theta0[n, 1]
            c1, s1, c2, s2 = math.cos(e1), math.sin(e1), math.cos(e2), math.sin(e2)
        else:  # atan2 values (no wrap needed to iterate), cos and sin from the same vectors
            e1, e2, c1, s1, c2, s2 = estimate_cs_one(prm, t0, t1, t2, face)
        q1, q2, iters, conv, c1, s1, c2, s2, rr, kk = _gauss_newton(prm, t0, t1, t2, e1, e2, c1, s1, c2,
                                                                    s2, step_tol, max_iter)
        if not (math.isfinite(q1) and math.isfinite(q2) and math.isfinite(c1 + s1 + c2 + s2)):
            q1, q2, conv = e1, e2, False
            c1, s1, c2, s2 = math.cos(q1), math.sin(q1), math.cos(q2), math.sin(q2)
        q1, q2 = _wrap_near(q1), _wrap_near(q2)
        st, r_, k_, a_, f = _finish(prm, t0, t1, t2, c1, s1, c2, s2, conv, face, residual_tol,
                                    singular_tol, rr, kk)
        th[n, 0], th[n, 1], it[n], res[n], rng[n], ad[n] = q1, q2, iters, r_, k_, a_
        other[n] = False
        if diagnose and st == OK_CODE and face_unique_at(prm, t0, t1, t2, face, c1, s1, c2, s2,
                                                         singular_tol, sin_tol):
            ecode[n] = OK_CODE  # certified: the exact solution of the face is this one
        elif diagnose:
            tn[0], tn[1], tn[2] = t0, t1, t2
            face_solve_one(prm, tn, face, residual_tol, singular_tol, eth, er, ek, eit, ecode, ead, enl,
                           enf, egap, n, z, bt1, bt2, bk, br, bv, bi, cand)
            if ecode[n] != OK_CODE:
                st = ecode[n]
            elif st != OK_CODE:
                st = NOT_CONVERGED_CODE
            elif max(abs(wrap_one(q1 - eth[n, 0])), abs(wrap_one(q2 - eth[n, 1]))) > branch_tol:
                st = NOT_CONVERGED_CODE
                other[n] = True
        code[n] = st
        fc[n] = f if st == OK_CODE else 0


@_njit
def _linear_serial(prm, T, shift, theta0, face, step_tol, max_iter, residual_tol, singular_tol,
                   diagnose, branch_tol, th, it, code, res, rng, ad, fc, ecode, other, eth, ef, ei):
    _linear_range(prm, T, shift, theta0, face, step_tol, max_iter, residual_tol, singular_tol, diagnose,
                  branch_tol, th, it, code, res, rng, ad, fc, ecode, other, eth, ef, ei, 0, T.shape[0])


@_njit_par
def _linear_parallel(prm, T, shift, theta0, face, step_tol, max_iter, residual_tol, singular_tol,
                     diagnose, branch_tol, th, it, code, res, rng, ad, fc, ecode, other, eth, ef, ei):
    N = T.shape[0]
    for ci in numba.prange((N + PAR_CHUNK - 1) // PAR_CHUNK):
        _linear_range(prm, T, shift, theta0, face, step_tol, max_iter, residual_tol, singular_tol,
                      diagnose, branch_tol, th, it, code, res, rng, ad, fc, ecode, other, eth, ef, ei,
                      ci * PAR_CHUNK, min(N, ci * PAR_CHUNK + PAR_CHUNK))


def aim_linear_numba(prm, T, shift, face, *, step_tol, max_iter, residual_tol, singular_tol, diagnose,
                     branch_tol, theta0=None, threads=1) -> dict:
    """The linear model on targets ``T - shift`` (N, 3), centred instrument constants ``prm``.

    Returns a dict of ``(N,)`` arrays ``theta (N, 2)`` (wrapped), ``iterations``,
    ``code`` (index into :data:`STATUSES`, after the diagnosis when ``diagnose``),
    ``residual``, ``range``, ``axis_distance``, ``face`` (0 unless ok),
    ``exact_code`` and ``other_branch`` (the diagnosis; zeros without it).
    """
    N = T.shape[0]
    th = np.empty((N, 2))
    fl = np.empty((3, N))
    it, fc = np.empty(N, np.int64), np.empty(N, np.int64)
    codes = np.zeros((2, N), np.int64)  # status codes
    other = np.zeros(N, np.bool_)
    M = N if diagnose else 0  # the diagnosis's exact rows (scratch)
    eth, ef, ei = np.empty((M, 2)), np.empty((4, M)), np.empty((3, M), np.int64)
    t0 = np.empty((0, 2)) if theta0 is None else np.ascontiguousarray(theta0, dtype=float).reshape(N, 2)
    run_kernel(_linear_serial, _linear_parallel, N, threads, prm, np.ascontiguousarray(T, dtype=float),
               np.asarray(shift, dtype=float), t0, int(face), float(step_tol), int(max_iter),
               float(residual_tol), float(singular_tol), bool(diagnose), float(branch_tol), th, it,
               codes[0], fl[0], fl[1], fl[2], fc, codes[1], other, eth, ef, ei)
    return {"theta": th, "iterations": it, "code": codes[0], "residual": fl[0], "range": fl[1],
            "axis_distance": fl[2], "face": fc, "exact_code": codes[1], "other_branch": other}
