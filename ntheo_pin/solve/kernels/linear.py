"""Compiled (numba) kernels of the paper's linear model, :func:`ntheo_pin.solve.linear.aim_linear`.

Per target, in one pass: the orthogonal estimate (eq. 14), the Gauss-Newton
iteration of eq. 24 with J of eq. 22 and ``r0 = (T - P) x V`` (eq. 12), the
statuses of :func:`ntheo_pin.solve.linear.finish_rows` and, optionally, the
exact diagnosis of :func:`ntheo_pin.solve.linear.exact_diagnosis` (the exact
face kernel of :mod:`.drivers` on the same target).  The numpy functions of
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
:func:`face_unique_at` (the face has one front
solution, and it is this one): it costs two polished roots instead of a full
exact solve; where it proves nothing the exact face kernel runs.

Units, frames: the instrument-centred frame (:func:`ntheo_pin.solve.result.centred`),
instrument unit, radians.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from .certificates import branch_newton, front_cert
from .drivers import face_row, run_kernel
from .general import face_scratch
from .geometry import (
    estimate_cs,
    face_of,
    line_at,
    newton_step,
    on_axis,
    pick_key,
    reduce_target,
    rotate,
    wrap,
)
from .jit import njit, njit_par, prange
from .layout import (
    CASE_CERTIFIED,
    CASE_REFINED,
    EPS,
    FACE_1,
    FACE_2,
    FACE_CLEAR_SQ,
    FACE_ROUNDING,
    HALF_ANGLE_MIN,
    HM_ROUNDING,
    LIP_SLACK,
    NEWTON_MAX,
    NOT_CONVERGED_CODE,
    OK_CODE,
    OTHER_NEWTON_TOL,
    OTHER_STEP,
    P_B,
    P_C,
    P_FACE_A,
    P_FACE_B,
    P_P1,
    P_P2,
    P_PL,
    P_SIZE,
    P_VL,
    P_W1,
    P_W2,
    P_Y0_LEN,
    PAR_CHUNK,
    PHI_ROUNDING,
    PICK_MARGIN,
    PICK_SLACK,
    Q_POSITIVE,
    RANGE_ROUNDING,
    ROOT_ERROR,
    ROOT_POLISHED,
    ROOTS_APART,
    SERIES_STEP,
    SHRINK,
    SIDE_OTHER,
    SIDE_SAME,
    SIDE_UNPROVED,
    SINGULAR_CODE,
    SIZE_ROUNDING,
    UNREACHABLE_CODE,
)
from .roots import cubic_real, line_count, pair_off_axis, turn_cs

# fmt: off
# (the formatter leaves this module as written: its loops pass 15 to 28 arrays to each kernel,
# which one parameter per line would spread over twice the lines of the module)

if TYPE_CHECKING:  # annotations only (numba ignores them)
    from .geometry import Reduced

__all__ = ["aim_linear_numba", "face_unique_at"]

@njit
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit
def _turn(c, s, d):
    """(cos, sin) of ``q + d`` from those of q (short series for |d| < 1e-3)."""
    if abs(d) < SERIES_STEP:
        e = d * d
        cd, sd = 1.0 - 0.5 * e + e * e / 24.0, d * (1.0 - e / 6.0 + e * e / 120.0)
    else:
        cd, sd = math.cos(d), math.sin(d)
    return c * cd - s * sd, s * cd + c * sd


@njit
def _wrap_near(a):
    """``a`` wrapped to (-pi, pi] [rad]; no arithmetic when it is already there (the usual case)."""
    if -math.pi < a <= math.pi:
        return a
    return wrap(a)


@njit
def _alidade(prm, t0, t1, t2, c1, s1, c2, s2):
    """``D' = T' - X`` and ``V'`` in the alidade frame (module docstring), and X - P1, X - P2."""
    q0, q1, q2 = rotate(prm[P_W1], prm[P_W1 + 1], prm[P_W1 + 2], c1, -s1, t0 - prm[P_P1], t1 - prm[P_P1 + 1],
                        t2 - prm[P_P1 + 2])
    x0, x1, x2 = rotate(prm[P_W2], prm[P_W2 + 1], prm[P_W2 + 2], c2, s2, prm[P_PL] - prm[P_P2],
                        prm[P_PL + 1] - prm[P_P2 + 1], prm[P_PL + 2] - prm[P_P2 + 2])
    v0, v1, v2 = rotate(prm[P_W2], prm[P_W2 + 1], prm[P_W2 + 2], c2, s2, prm[P_VL], prm[P_VL + 1], prm[P_VL + 2])
    # X - P1 = x + P2 - P1; D' = (q + P1) - (x + P2)
    a0, a1, a2 = x0 + prm[P_P2] - prm[P_P1], x1 + prm[P_P2 + 1] - prm[P_P1 + 1], x2 + prm[P_P2 + 2] - prm[P_P1 + 2]
    return q0 - a0, q1 - a1, q2 - a2, v0, v1, v2, a0, a1, a2, x0, x1, x2


@njit
def _column(w0, w1, w2, a0, a1, a2, D0, D1, D2, v0, v1, v2):
    """``(w x a) x V' - D' x (w x V')``: one column of J' (eq. 22 in the alidade frame)."""
    p0, p1, p2 = _cross(w0, w1, w2, a0, a1, a2)
    x0, x1, x2 = _cross(p0, p1, p2, v0, v1, v2)
    d0, d1, d2 = _cross(w0, w1, w2, v0, v1, v2)
    y0, y1, y2 = _cross(D0, D1, D2, d0, d1, d2)
    return x0 - y0, x1 - y1, x2 - y2


@njit
def _gauss_newton(prm, t0, t1, t2, q1, q2, c1, s1, c2, s2, step_tol, max_iter):
    """Eq. 24 iterated from ``(q1, q2)`` (cos, sin ``c1 .. s2``), :func:`ntheo_pin.solve.linear.gauss_newton`'s rules.

    Stops when the largest step component is <= ``step_tol`` (converged), when
    ``J^T J`` is singular or not finite, when the step is not finite, or after
    ``max_iter`` steps.  Returns
    ``(q1, q2 not wrapped, iterations, converged, cos q1, sin q1, cos q2, sin q2, rr, k)`` (cos, sin carried by the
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
        J10, J11, J12 = _column(prm[P_W1], prm[P_W1 + 1], prm[P_W1 + 2], a0, a1, a2, D0, D1, D2, v0, v1, v2)
        J20, J21, J22 = _column(prm[P_W2], prm[P_W2 + 1], prm[P_W2 + 2], x0, x1, x2, D0, D1, D2, v0, v1, v2)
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


@njit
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
    size = prm[P_SIZE]
    d0, d1, d2 = t0 - prm[P_P1], t1 - prm[P_P1 + 1], t2 - prm[P_P1 + 2]
    e0, e1, e2 = _cross(d0, d1, d2, prm[P_W1], prm[P_W1 + 1], prm[P_W1 + 2])
    ad = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
    dist = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    f = face_of(prm, c2, s2)
    fits = res <= residual_tol * max(abs(k), size)
    code = NOT_CONVERGED_CODE
    if conv and fits and k > residual_tol * size and f == face:
        code = OK_CODE
    if conv and not fits:
        code = UNREACHABLE_CODE
    if ad <= singular_tol * max(dist, size):
        code = SINGULAR_CODE
    return code, res, k, ad, f


@njit
def _linear_range(prm, T, shift, theta0, face, step_tol, max_iter, residual_tol, singular_tol,
                  diagnose, branch_tol, th, it, code, res, rng, ad, fc, ecode, other, eth, ef, ei, lo, hi):
    # long: estimate, iteration, statuses and the exact diagnosis of one target, in one pass
    """Targets ``T[lo:hi] - shift``: the linear model's rows (and the diagnosis) into the outputs."""
    scratch = face_scratch()
    tn = np.empty(3)
    sin_tol = math.sin(branch_tol)
    er, ek, ead, egap = ef[0], ef[1], ef[2], ef[3]
    eit, enl, enf = ei[0], ei[1], ei[2]
    erows = (eth, er, ek, eit, ecode, ead, enl, enf, egap)
    for n in range(lo, hi):
        t0, t1, t2 = T[n, 0] - shift[0], T[n, 1] - shift[1], T[n, 2] - shift[2]
        if theta0.shape[0] > 0:
            e1, e2 = theta0[n, 0], theta0[n, 1]
            c1, s1, c2, s2 = math.cos(e1), math.sin(e1), math.cos(e2), math.sin(e2)
        else:  # atan2 values (no wrap needed to iterate), cos and sin from the same vectors
            e1, e2, c1, s1, c2, s2 = estimate_cs(prm, t0, t1, t2, face)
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
            face_row(prm, tn, face, residual_tol, singular_tol, erows, n, True, scratch)
            if ecode[n] != OK_CODE:
                st = ecode[n]
            elif st != OK_CODE:
                st = NOT_CONVERGED_CODE
            elif max(abs(wrap(q1 - eth[n, 0])), abs(wrap(q2 - eth[n, 1]))) > branch_tol:
                st = NOT_CONVERGED_CODE
                other[n] = True
        code[n] = st
        fc[n] = f if st == OK_CODE else 0


@njit
def _linear_serial(prm, T, shift, theta0, face, step_tol, max_iter, residual_tol, singular_tol,
                   diagnose, branch_tol, th, it, code, res, rng, ad, fc, ecode, other, eth, ef, ei):
    _linear_range(prm, T, shift, theta0, face, step_tol, max_iter, residual_tol, singular_tol, diagnose,
                  branch_tol, th, it, code, res, rng, ad, fc, ecode, other, eth, ef, ei, 0, T.shape[0])


@njit_par
def _linear_parallel(prm, T, shift, theta0, face, step_tol, max_iter, residual_tol, singular_tol,
                     diagnose, branch_tol, th, it, code, res, rng, ad, fc, ecode, other, eth, ef, ei):
    N = T.shape[0]
    for ci in prange((N + PAR_CHUNK - 1) // PAR_CHUNK):
        _linear_range(prm, T, shift, theta0, face, step_tol, max_iter, residual_tol, singular_tol,
                      diagnose, branch_tol, th, it, code, res, rng, ad, fc, ecode, other, eth, ef, ei,
                      ci * PAR_CHUNK, min(N, ci * PAR_CHUNK + PAR_CHUNK))


def aim_linear_numba(prm: np.ndarray, T: np.ndarray, shift: np.ndarray, face: int, *, step_tol: float,
                     max_iter: int, residual_tol: float, singular_tol: float, diagnose: bool, branch_tol: float,
                     theta0: np.ndarray | None = None, threads: int | None = 1) -> dict[str, np.ndarray]:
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


# --------------------------------------------------------------------------- the diagnosis's certificate

@njit
def face_unique_at(prm: np.ndarray, t0: float, t1: float, t2: float, face: int, c1: float, s1: float, c2: float,
                   s2: float, singular_tol: float, sn: float) -> bool:
    """True when the certified fast path proves the pose ``(q1, q2)`` [rad] exact for ``face``.

    Exact to ``tol`` [rad] for the centred target (t0, t1, t2): the face's only front solution, or
    the one of two that face selection takes.

    The pose is given by ``(c1, s1, c2, s2)``, cos and sin of q1 and q2 (unit
    to rounding); ``sn = sin(tol)``, ``tol`` < pi / 2.  Used by the linear
    model's diagnosis on its ``ok`` rows.  Under the certificate of
    :func:`front_cert` the front lines are the two sigma = +1 roots of
    ``phi(tau) = alpha + rho cos tau - c sqrt(Q(tau))``, one per arc of tau, and
    wherever ``|cos tau| <= hm`` on one arc (an interval holding that arc's
    root) ``|phi'| >= m = rho (1 - hm^2) - |c| Qa / (2 sqrt(Qmin))`` (as
    ``sqrt(1 - h^2) >= 1 - h^2``).  So a tau there is within
    ``delta = |phi(tau)| / m`` of the arc's root (mean value theorem), and
    ``(X, Y)`` of :func:`line_at` (theta2 = atan2(Y, X)) is within
    ``L delta`` of the root's, ``L`` the bound of :func:`line_speed`.

    The pose's own tau (``q1`` minus the phase) gives the root on its arc:
    proved within ``tol`` of the pose when ``delta <= sin(tol) / 2`` (theta1),
    the angle from ``(c2, s2)`` to ``(X, Y)`` is below ``tol / 2`` and
    ``L delta <= sin(tol) |(X, Y)| / 4`` (theta2), and on ``face`` when the face
    value ``A X + B Y`` exceeds ``L delta`` in magnitude with the right sign.
    The other arc's root must be on the other face (:func:`other_face`,
    from the mirror image of the pose's tau), or, proved on the same face,
    converged by Newton and farther from the orthogonal estimate than the
    pose (:func:`pick_key`, the squared angle distance of face selection)
    by more than ``13 tol`` (the pose is within ``tol`` of its root in each
    angle, so its distance is off by less than ``4 pi tol + 2 tol^2``).  Angles are compared without
    atan2 (cross and dot products against slightly smaller bounds: a tie is
    "not proved").  Where that certificate or its bounds fail (near targets,
    strongly skewed lasers), the proof is tried from the count of lines
    instead (:func:`unique_counted`).  False means "not proved" (then the
    full exact kernel decides), never "no".
    """
    r = reduce_target(prm, t0, t1, t2)
    if on_axis(prm, r, singular_tol):
        return False
    if unique_bounds(prm, t0, t1, t2, face, c1, s1, c2, s2, sn, r):
        return True
    return unique_counted(prm, t0, t1, t2, face, c1, s1, c2, s2, sn, r)


@njit
def unique_bounds(prm: np.ndarray, t0: float, t1: float, t2: float, face: int, c1: float, s1: float, c2: float,
                  s2: float, sn: float, r: Reduced) -> bool:
    # long: the fast path's certificate, then two root-distance bounds (the pose's root, the other)
    """The proof of :func:`face_unique_at` by the usual certificate and root-distance bounds.

    False: not proved.  ``r``: the target (:class:`~.geometry.Reduced`).
    """
    c, b = prm[P_C], prm[P_B]
    adn, rho, alpha, cph, sph, Q0, qc, qs = r.ad, r.rho, r.alpha, r.cph, r.sph, r.Q0, r.qc, r.qs
    case, lo, hi, hm, Qa, sQmin, sQmax, nlines = front_cert(alpha, rho, c, b, Q0, qc, qs)
    # refined arcs too: the bound below holds wherever |cos tau| <= hm
    if case != CASE_CERTIFIED and case != CASE_REFINED:
        return False
    hm = hm + HM_ROUNDING  # rounding of the interval's ends
    qd = Qa / (2.0 * sQmin)
    m = (rho * (1.0 - hm * hm) - abs(c) * qd) * (1.0 - SHRINK)
    if not (hm < 1.0 and m > 0):
        return False
    lip, f_eps, g_eps = line_speed(prm, alpha, rho, c, qd, sQmax, r.e0, r.e1, r.e2, adn)
    ct, st = c1 * cph + s1 * sph, s1 * cph - c1 * sph  # tau = q1 - phase
    if not (abs(ct) <= hm and st != 0.0):
        return False
    sQ = math.sqrt(max(Q0 + qc * ct + qs * st, 0.0))
    delta = (abs(alpha + rho * ct - c * sQ) + f_eps) / m
    sn = sn * (1.0 - SHRINK)
    if not delta <= 0.5 * sn:
        return False
    _, _, _, XA, YA = line_at(prm, r, 1.0, ct, st)
    r2 = XA * XA + YA * YA
    cr2, dt2 = c2 * YA - s2 * XA, c2 * XA + s2 * YA
    if not (dt2 > 0 and cr2 * cr2 <= 0.25 * sn * sn * r2 and (lip * delta) ** 2 <= 0.0625 * sn * sn * r2):
        return False
    g = prm[P_FACE_A] * XA + prm[P_FACE_B] * YA
    if not (abs(g) > lip * delta + g_eps and (FACE_1 if g > 0 else FACE_2) == face):
        return False
    arc = 1.0 if st > 0 else -1.0
    side, cto, sto = other_face(prm, face, r, hm, m, lip, f_eps, g_eps, -arc, ct, -st)
    if side != SIDE_SAME:
        return side == SIDE_OTHER
    # both front solutions on the face: the pose is the face's solution when it is the nearer
    # to the orthogonal estimate (face selection), by more than its own error can change
    for _ in range(NEWTON_MAX):
        good, d, cto, sto = newton_step(alpha, rho, c, Q0, qc, qs, 1.0, cto, sto)
        if not good:
            return False
        if abs(d) <= OTHER_NEWTON_TOL:
            break
    else:
        return False
    _, c1o, s1o, Xo, Yo = line_at(prm, r, 1.0, cto, sto)
    _, _, ec1, es1, ec2, es2 = estimate_cs(prm, t0, t1, t2, face)
    kp = pick_key(ec1, es1, ec2, es2, c1, s1, c2, s2)
    ko = pick_key(ec1, es1, ec2, es2, c1o, s1o, Xo, Yo)
    return ko - kp > PICK_MARGIN * math.asin(min(sn, 1.0)) + PICK_SLACK


# complex by design: each counted case of the uniqueness proof in one scalar body
@njit
def unique_counted(prm: np.ndarray, t0: float, t1: float, t2: float, face: int, c1: float, s1: float, c2: float,  # noqa: C901
                   s2: float, sn: float, r: Reduced) -> bool:
    # long: the pose's root deflated from the counted quartic, then every other line judged
    """The proof of :func:`face_unique_at` from the count of lines; False: not proved.

    The lines are the real roots of the quartic of :func:`line_count`, n of
    them.  The pose's tau (``q1`` minus the phase), as t of the turned angle,
    polished by two Newton steps on the quartic (and on the unsquared branch
    equation where the quartic's error bound exceeds 1e-13 rad, as in
    :func:`count_lines`), must move by less than a quarter of ``tol`` in
    tau (so the pose's theta1 is within ``tol`` of a root)
    and the root's line (:func:`line_at`, its branch ``sign(u c)``) must point
    within ``tol / 2`` of the pose's theta2, in front and on ``face``.  The
    quartic deflated by that root leaves a cubic whose real roots
    (:func:`cubic_real`: one when n = 2, three when n = 4, else no proof),
    polished on the quartic, are the other lines (when n = 2 the cubic's complex
    pair must lie off the real axis, :func:`pair_off_axis`): each must be distinct from
    the others (1e-6 rad), clearly in front or behind and clearly on a face,
    and a front one on ``face`` farther from the orthogonal estimate than the
    pose by more than ``13 tol`` (face selection, as in :func:`face_unique_at`).
    ``r``: the target (:class:`~.geometry.Reduced`).
    """
    size, c = prm[P_SIZE], prm[P_C]
    rho, alpha, cph, sph, Q0, qc, qs = r.rho, r.alpha, r.cph, r.sph, r.Q0, r.qc, r.qs
    m, a, b, q, d, e, turn, E = line_count(alpha, rho, c, Q0, qc, qs)
    if m <= 0:
        return False
    tol = math.asin(min(sn, 1.0))
    Qmax = Q0 + math.sqrt(qc * qc + qs * qs)
    qtol = Q_POSITIVE * max(Qmax, 0.0)
    smin = SIZE_ROUNDING * size + RANGE_ROUNDING * math.sqrt(max(Qmax, 0.0))  # |s| beyond rounding
    ct, st = c1 * cph + s1 * sph, s1 * cph - c1 * sph
    cp, sp = turn_cs(turn, ct, st, False)
    if not 1.0 + cp > HALF_ANGLE_MIN:
        return False
    tstart = sp / (1.0 + cp)
    n3, r0, r1, r2 = 0, 0.0, 0.0, 0.0
    b1, q1 = 0.0, 0.0
    ec1, es1, ec2, es2, kp = 0.0, 0.0, 0.0, 0.0, 0.0
    px, py, ux, uy, vx, vy = 0.0, 0.0, 9.0, 9.0, 9.0, 9.0  # roots so far, (cos, sin) of tau
    for i in range(m):
        t = tstart if i == 0 else (r0 if i == 1 else (r1 if i == 2 else r2))
        h, dp = 0.0, 0.0
        for _ in range(2):
            dp = ((4.0 * a * t + 3.0 * b) * t + 2.0 * q) * t + d
            if dp == 0.0:
                return False
            h = ((((a * t + b) * t + q) * t + d) * t + e) / dp
            t -= h
        at = abs(t)
        tsum = (((at + 1.0) * at + 1.0) * at + 1.0) * at + 1.0
        tt = 1.0 + t * t
        w = 1.0 / tt
        cr, sr = turn_cs(turn, (1.0 - t * t) * w, 2.0 * t * w, True)
        if not Q0 + qc * cr + qs * sr > qtol:
            return False
        sig = 1.0 if (alpha + rho * cr) * c >= 0 else -1.0
        if not (abs(h) <= ROOT_POLISHED * (1.0 + at) and (E + 8.0 * EPS) * tsum <= ROOT_ERROR * tt * abs(dp)):
            # not known to 1e-13 rad from the quartic: Newton on the unsquared phi_sigma
            conv, cr, sr, _ = branch_newton(alpha, rho, c, Q0, qc, qs, sig, cr, sr)
            if not (conv and Q0 + qc * cr + qs * sr > qtol):
                return False
            cp, sp = turn_cs(turn, cr, sr, False)
            if not 1.0 + cp > HALF_ANGLE_MIN:
                return False
            t = sp / (1.0 + cp)
        s_, c1r, s1r, X, Y = line_at(prm, r, sig, cr, sr)
        r2_ = X * X + Y * Y
        g = prm[P_FACE_A] * X + prm[P_FACE_B] * Y
        if not (abs(s_) > smin and r2_ > 0 and g * g > FACE_CLEAR_SQ * r2_):
            return False
        if i == 0:
            # the pose's root: theta1 within tol (tau moved < tol / 4), theta2 within tol / 2
            dtau = 2.0 * abs(t - tstart) / (1.0 + min(t * t, tstart * tstart))
            cr2, dt2 = c2 * Y - s2 * X, c2 * X + s2 * Y
            if not (dtau <= 0.25 * tol and dt2 > 0 and cr2 * cr2 <= 0.25 * sn * sn * r2_ and s_ > 0
                    and (FACE_1 if g > 0 else FACE_2) == face):
                return False
            b1 = b + a * t  # deflation by the pose's root: the cubic a t^3 + b1 t^2 + q1 t + d1
            q1 = q + b1 * t
            d1 = d + q1 * t
            n3, r0, r1, r2 = cubic_real(a, b1, q1, d1)
            if n3 != m - 1:
                return False
            px, py = cr, sr
            _, _, ec1, es1, ec2, es2 = estimate_cs(prm, t0, t1, t2, face)
            kp = pick_key(ec1, es1, ec2, es2, c1, s1, c2, s2)
            continue
        if m == 2 and not pair_off_axis(a, b1, q1, t):
            return False  # the other two roots nearly real: lines within tolerance may exist there
        if min((px - cr) ** 2 + (py - sr) ** 2, (ux - cr) ** 2 + (uy - sr) ** 2,
               (vx - cr) ** 2 + (vy - sr) ** 2) < ROOTS_APART:
            return False
        if i == 1:
            ux, uy = cr, sr
        else:
            vx, vy = cr, sr
        if s_ > 0 and (FACE_1 if g > 0 else FACE_2) == face and \
                not pick_key(ec1, es1, ec2, es2, c1r, s1r, X, Y) - kp > PICK_MARGIN * tol + PICK_SLACK:
            return False
    return True


@njit
def line_speed(prm: np.ndarray, alpha: float, rho: float, c: float, qd: float, sQmax: float, e0: float, e1: float,
               e2: float, ad: float) -> tuple[float, float, float]:
    """``(L, f_eps, g_eps)``: a bound on ``|d(X, Y)/dtau|`` of :func:`line_at` and rounding slacks.

    ``(X, Y)`` is the bilinear projection of ``x = PL + s VL - P2`` and
    ``y = e + qp cos t1 - m sin t1`` perpendicular to w2 (``|(X, Y)| = |x_perp| |y_perp|``), so it moves at most
    ``|s'| |y| + |x| |y'|`` per
    radian of tau, with ``|s'| <= qd = Qa / (2 sqrt(Qmin))``, ``|y| <= |e| + ad``
    (``|e| <= |e0| + |e1| + |e2|``), ``|y'| = ad`` (``qp`` and ``m`` are
    orthogonal, both of length ad) and ``|x| <= |PL - P2| + |b| + sqrt(Qmax)``.
    ``f_eps`` bounds the rounding of ``phi``, ``g_eps`` that of a face value
    ``A X + B Y`` (``A^2 + B^2 = 1``).
    """
    ymax = abs(e0) + abs(e1) + abs(e2) + ad
    xmax = prm[P_Y0_LEN] + abs(prm[P_B]) + sQmax
    lip = (qd * ymax + xmax * ad) * (1.0 + LIP_SLACK)
    return lip, PHI_ROUNDING * (abs(alpha) + rho + abs(c) * sQmax), FACE_ROUNDING * xmax * ymax


@njit
def other_face(prm: np.ndarray, face: int, r: Reduced, hm: float, m: float, lip: float, f_eps: float, g_eps: float,
               arc: float, ct: float, st: float) -> tuple[int, float, float]:
    """Which face the sigma = +1 root on arc ``arc`` is proved to lie on: ``(side, cos tau, sin tau)``.

    ``side`` :data:`~.layout.SIDE_OTHER`: the face other than ``face``;
    :data:`~.layout.SIDE_SAME`: ``face`` itself (then the iterate ``(cos tau, sin tau)``
    returned lies on the root's arc, in the region of the bounds);
    :data:`~.layout.SIDE_UNPROVED`: not proved.  ``r``: the target (:class:`~.geometry.Reduced`).

    The bounds of :func:`face_unique_at` (``|phi'| >= m`` where ``|cos tau| <= hm``
    on the arc, ``(X, Y)`` moving at most ``lip`` per radian): the face value
    ``A X + B Y`` keeps its sign at the root when ``|A X + B Y| > lip |phi| / m``
    (plus rounding slack) at an iterate.  Newton steps from the start
    ``(cos tau, sin tau) = (ct, st)`` stop as soon as that holds, usually at
    once, instead of converging.
    """
    c = prm[P_C]
    alpha, rho, Q0, qc, qs = r.alpha, r.rho, r.Q0, r.qc, r.qs
    for _ in range(NEWTON_MAX):
        if not abs(ct) <= hm or st * arc <= 0:
            return SIDE_UNPROVED, ct, st  # not on the arc: the bound does not apply
        f = alpha + rho * ct - c * math.sqrt(max(Q0 + qc * ct + qs * st, 0.0))
        _, _, _, XB, YB = line_at(prm, r, 1.0, ct, st)
        g = prm[P_FACE_A] * XB + prm[P_FACE_B] * YB
        if abs(g) * m > lip * (abs(f) + f_eps) + g_eps * m:
            return (SIDE_OTHER if (FACE_1 if g > 0 else FACE_2) != face else SIDE_SAME), ct, st
        good, d, ct, st = newton_step(alpha, rho, c, Q0, qc, qs, 1.0, ct, st)
        if not good or abs(d) <= OTHER_STEP:
            return SIDE_UNPROVED, ct, st
    return SIDE_UNPROVED, ct, st
