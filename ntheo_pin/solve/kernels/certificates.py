"""Certificates of the fast paths.

Intervals of ``cos tau`` holding exactly one root of a branch function per arc of tau, and the
certified Newton roots on them.

A certificate proves the number and place of the lines through a target without the
quartic (proofs in the docstrings); anything unproved sends the caller to the general path.
"""

from __future__ import annotations

import math

from .geometry import newton_step
from .jit import njit
from .layout import (
    ARC_SLACK,
    CASE_CERTIFIED,
    CASE_NONE,
    CASE_REFINED,
    CASE_TWO_BRANCH,
    FAST_STEP,
    FRONT_COS_MAX,
    NEWTON_MAX,
    Q_SLACK,
    SQRT_FLOOR,
    WIDE_START,
)
from .roots import line_count

__all__ = ["front_cert", "refined_arcs", "branch_arcs", "branch_newton", "front_root", "branch_root", "arc_root"]


@njit
def front_cert(
    alpha: float, rho: float, c: float, b: float, Q0: float, qc: float, qs: float
) -> tuple[int, float, float, float, float, float, float, int]:
    """Certificate of the usual case: the front lines are two sigma = +1 roots, one per arc of tau.

    Returns ``(case, lo, hi, hm, Qa, sQmin, sQmax, n_lines)``.  ``Q(tau) = Q0 + qc cos tau + qs sin tau`` lies in
    ``[Qmin, Qmax] = [Q0 - Qa, Q0 + Qa]``.  If
    ``Qmin > 0`` and ``sQmin = sqrt(Qmin) > |b|``, every sigma = +1 line
    (``s = -b + sqrt(Q) > 0``) has the target in front and every sigma = -1
    line behind.  A sigma = +1 root has ``cos tau = C0 + c sqrt(Q) / rho``
    (``C0 = -alpha / rho``), so ``cos tau`` in ``[lo, hi]``, the interval
    between ``C0 + c sQmin / rho`` and ``C0 + c sQmax / rho``.  With
    ``hm = max(|lo|, |hi|) < FRONT_COS_MAX`` the roots lie on two disjoint arcs
    (sin tau > 0 and < 0) where ``|sin tau| >= smin = sqrt(1 - hm^2)``, and
    with ``rho smin > |c| Qa / sqrt(Qmin)`` the branch function
    ``phi(tau) = alpha + rho cos tau - c sqrt(Q(tau))`` is strictly monotone on
    each arc (``|phi'| >= rho smin - |c| Qa / (2 sqrt(Qmin)) > rho smin / 2``)
    and changes sign across it (``phi`` has the sign of ``c (sQmin - sqrt(Q))``
    at one end and of ``c (sQmax - sqrt(Q))`` at the other): exactly one root
    per arc (:func:`front_root`).  The sigma = -1 roots (``cos tau`` between
    ``C0 - c sQmin / rho`` and ``C0 - c sQmax / rho``) are counted the same way:
    none when that interval misses [-1, 1], one per arc when it passes the two
    conditions; ``n_lines`` = 2 + their number.

    Where the sigma = +1 arcs fail these conditions they are tried again on
    narrower arcs (:func:`refined_arcs`: ``case`` 3), and where the sigma =
    -1 lines are neither none nor one per arc, ``n_lines`` is the
    discriminant's count (:func:`line_count`; two of them are the sigma = +1
    lines).

    ``case`` 1: certified; 3: certified on refined arcs (``[lo, hi]`` the union
    of the two arcs' intervals, ``hm`` the largest ``|cos tau|`` on them);
    2: ``Qmin > 0`` but ``sQmin <= |b|`` (sigma = -1 lines may be in front: the
    two-branch certificate of :func:`fast_lines`); 0: no certificate (the
    quartic path).
    """
    Qa = math.sqrt(qc * qc + qs * qs)
    Qmin = Q0 - Qa
    if not Qmin > 0:
        return CASE_NONE, 0.0, 0.0, 1.0, Qa, 0.0, 0.0, 0
    sQmin = math.sqrt(Qmin)
    if not sQmin > abs(b):
        return CASE_TWO_BRANCH, 0.0, 0.0, 1.0, Qa, sQmin, 0.0, 0
    sQmax = math.sqrt(Q0 + Qa)
    ir = 1.0 / rho
    C0, cr = -alpha * ir, c * ir
    lo, hi, hm, one = branch_arcs(C0, cr, sQmin, sQmax, rho, c, Qa, Qmin)
    case = CASE_CERTIFIED
    if not one:
        lo, hi, hm, one = refined_arcs(C0, cr, Q0, qc, qs, Qa, rho, c, lo, hi)
        if not one:
            return CASE_NONE, lo, hi, hm, Qa, sQmin, sQmax, 0
        case = CASE_REFINED
    # the sigma = -1 lines (behind): none when their cos interval misses [-1, 1], else
    # one per arc under the same two conditions, else the discriminant's count
    lb, hb, _, oneb = branch_arcs(C0, -cr, sQmin, sQmax, rho, c, Qa, Qmin)
    if lb > 1.0 + ARC_SLACK or hb < -1.0 - ARC_SLACK:
        return case, lo, hi, hm, Qa, sQmin, sQmax, 2
    if oneb:
        return case, lo, hi, hm, Qa, sQmin, sQmax, 4
    nl = line_count(alpha, rho, c, Q0, qc, qs)[0]
    if nl == 2 or nl == 4:
        return case, lo, hi, hm, Qa, sQmin, sQmax, nl
    return CASE_NONE, lo, hi, hm, Qa, sQmin, sQmax, 0


@njit
def refined_arcs(
    C0: float, cr: float, Q0: float, qc: float, qs: float, Qa: float, rho: float, c: float, lo: float, hi: float
) -> tuple[float, float, float, bool]:
    """The certificate of :func:`front_cert` on narrower arcs: ``(lo, hi, hm, one)``.

    Where Q varies much around the circle, the interval ``[lo, hi]`` of the
    sigma = +1 roots' ``cos tau`` from Q's global range is wide.  The roots on
    one arc (sign of sin tau) lie on its sub-arc where ``cos tau`` is in
    ``[lo, hi]``; Q's range on that sub-arc (its ends, and Q's extremes
    ``Q0 +- Qa`` where their directions ``+-(qc, qs)`` fall inside) gives a new
    interval ``C0 + (c / rho) sqrt(Q)`` of their cos, inside the old: twice,
    per arc.  Each arc is then certified as in :func:`front_cert` with the
    last Q range ``[q0, q1]`` of its sub-arc (``rho^2 (1 - hm^2) q0 > c^2 Qa^2``:
    ``|Q'| <= Qa``; phi has the sign of ``c (sqrt(q0) - sqrt(Q))`` at one end of
    the sub-arc and of ``c (sqrt(q1) - sqrt(Q))`` at the other), so it holds
    exactly one root.  Returns the union of the two arcs' intervals (any sigma
    = +1 root found on an arc is then that arc's root), ``hm`` the largest
    ``|cos tau|`` on them, and whether both arcs passed.  Rounding: each Q
    bound moved out by 1e-12 of the largest Q.
    """
    slack = Q_SLACK * (Q0 + Qa)
    cm = qc / Qa if Qa > 0 else 2.0
    ulo, uhi, hm = 1.0, -1.0, 0.0
    one = True
    for ia in range(2):
        arc = 1.0 if ia == 0 else -1.0
        al, h = lo, hi
        q0, q1 = 0.0, 0.0
        for _ in range(2):
            al, h = max(al, -1.0), min(h, 1.0)  # the sub-arc: cos tau in [al, h]
            if al > h:
                return lo, hi, 1.0, False
            sl, sh = math.sqrt(max(1.0 - al * al, 0.0)), math.sqrt(max(1.0 - h * h, 0.0))
            Qh, Ql = Q0 + qc * h + qs * arc * sh, Q0 + qc * al + qs * arc * sl
            q0, q1 = min(Qh, Ql), max(Qh, Ql)
            if qs * arc > 0 and al <= cm <= h:  # Q's maximum inside the sub-arc
                q1 = Q0 + Qa
            if qs * arc < 0 and al <= -cm <= h:  # Q's minimum inside
                q0 = Q0 - Qa
            q0, q1 = max(q0 - slack, Q0 - Qa), q1 + slack
            u1, u2 = C0 + cr * math.sqrt(q0), C0 + cr * math.sqrt(q1)
            al, h = min(u1, u2), max(u1, u2)
        ha = max(abs(al), abs(h))
        if not (ha < FRONT_COS_MAX and rho * rho * (1.0 - ha * ha) * q0 > c * c * Qa * Qa):
            one = False
        ulo, uhi, hm = min(ulo, al), max(uhi, h), max(hm, ha)
    return ulo, uhi, hm, one


@njit
def branch_arcs(
    C0: float, cr: float, sQmin: float, sQmax: float, rho: float, c: float, Qa: float, Qmin: float
) -> tuple[float, float, float, bool]:
    """One branch's cos interval ``[lo, hi]``, ``hm = max(|lo|, |hi|)`` and whether it holds one root per arc.

    The interval lies between ``C0 + cr sQmin`` and ``C0 + cr sQmax`` (:func:`front_cert`).
    """
    u1, u2 = C0 + cr * sQmin, C0 + cr * sQmax
    lo, hi = min(u1, u2), max(u1, u2)
    hm = max(abs(lo), abs(hi))
    # rho smin > |c| Qa / sqrt(Qmin), squared
    return lo, hi, hm, hm < FRONT_COS_MAX and rho * rho * (1.0 - hm * hm) * Qmin > c * c * Qa * Qa


@njit
def branch_newton(
    alpha: float, rho: float, c: float, Q0: float, qc: float, qs: float, sig: float, ct: float, st: float
) -> tuple[bool, float, float, int]:
    """Newton's method (:func:`newton_step`) on ``phi_sig`` from ``(cos tau, sin tau) = (ct, st)``.

    Stops after a step below ``FAST_STEP`` (then in the quadratic regime, see
    :func:`front_root`), at most ``NEWTON_MAX`` steps.  Returns
    ``(converged, cos tau, sin tau, iterations)``.
    """
    nit = 0
    for _ in range(NEWTON_MAX):
        nit += 1
        good, d, ct, st = newton_step(alpha, rho, c, Q0, qc, qs, sig, ct, st)
        if not good:
            return False, ct, st, nit
        if abs(d) <= FAST_STEP:
            return True, ct, st, nit
    return False, ct, st, nit


@njit
def front_root(
    alpha: float, rho: float, c: float, Q0: float, qc: float, qs: float, lo: float, hi: float, arc: float
) -> tuple[bool, float, float, int]:
    """The sigma = +1 root on arc ``arc`` (+1 or -1: the sign of sin tau) certified by :func:`front_cert`.

    :func:`branch_root` from ``[lo, hi]``.  Returns ``(ok, cos tau, sin tau, iterations)``; ok False (a failed step,
    no convergence, a root off the arc
    or outside ``[lo, hi]``) sends the caller to the general path.  On the
    certificate's arcs ``|phi'| >= rho smin / 2`` and ``|phi''|`` is of order
    rho, so after a step below ``FAST_STEP`` the next would be below
    ~1e-18 / smin (quadratic convergence).
    """
    conv, ct, st, nit = branch_root(alpha, rho, c, Q0, qc, qs, lo, hi, arc, 1.0)
    return conv and (lo - ARC_SLACK <= ct <= hi + ARC_SLACK) and st * arc > 0, ct, st, nit


@njit
def branch_root(
    alpha: float, rho: float, c: float, Q0: float, qc: float, qs: float, lo: float, hi: float, arc: float, sig: float
) -> tuple[bool, float, float, int]:
    """Newton's method on ``phi_sig(tau) = alpha + rho cos tau - sig c sqrt(Q(tau))`` started on arc ``arc``.

    Start: the middle of ``[lo, hi]`` (an interval of ``cos tau`` holding the
    root, inside [-1, 1]) or, when that is wider than 1e-7, one Newton step on
    ``rho x + alpha - sig c sqrt(Q(x))`` in ``x = cos tau`` from the middle
    (clipped to the interval; usually within 1e-9 of the root, so that one step
    in tau is enough); then Newton steps in tau (:func:`newton_step`) until one
    is below ``FAST_STEP``.  Returns ``(converged, cos tau, sin tau, iterations)``; the caller decides what the root
    proves.
    """
    cs = 0.5 * (lo + hi)
    if hi - lo > WIDE_START:  # a wide interval: one Newton step in x = cos tau first
        sx = math.sqrt(1.0 - cs * cs)
        sQ = math.sqrt(max(Q0 + qc * cs + qs * arc * sx, SQRT_FLOOR))
        # g(x) = rho x + alpha - sig c sqrt(Q(x)), Q(x) = Q0 + qc x + qs arc sqrt(1 - x^2);
        # x - g / g' with g' = rho - sig c (qc - qs arc x / sx) / (2 sQ), times 2 sQ sx
        sc = sig * c
        den = 2.0 * sQ * sx * rho - sc * (qc * sx - qs * arc * cs)
        if den != 0.0:
            cs = min(max(cs - 2.0 * sQ * sx * (rho * cs + alpha - sc * sQ) / den, lo), hi)
    return branch_newton(alpha, rho, c, Q0, qc, qs, sig, cs, arc * math.sqrt(1.0 - cs * cs))


@njit
def arc_root(
    alpha: float, rho: float, c: float, Q0: float, qc: float, qs: float, C0: float, sc: float, arc: float, sig: float
) -> tuple[bool, float, float, int]:
    """Certified Newton root of ``phi_sig`` on one arc (as :func:`fast_lines`): ``(ok, ct, st, nit)``."""
    Qm = max(Q0 + qc * C0 + qs * arc * sc, 0.0)
    cs = min(max(C0 + sig * c * math.sqrt(Qm) / rho, -1.0), 1.0)
    return branch_newton(alpha, rho, c, Q0, qc, qs, sig, cs, arc * math.sqrt(1.0 - cs * cs))
