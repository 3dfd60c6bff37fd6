"""Certified quartic-free fast paths of the exact solver's kernels.

:func:`two_arc_lines` is the usual case (two sigma = +1 lines, one per arc of tau, the
sigma = -1 lines proved behind the laser), written once and used by the face kernel
(:func:`fast_one`, in scalars), by face "all" (:func:`all_fast`) and by the candidate-array
path (:func:`fast_lines`, which adds the two-branch case and the counted lines).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from .atan2 import atan2
from .certificates import arc_root, branch_newton, front_cert, front_root
from .geometry import accepted, check_pose, estimate, estimate_cs, face_of, line_at, on_axis, pick_key, reduce_target
from .jit import njit
from .layout import (
    ARC_SLACK,
    CASE_CERTIFIED,
    CASE_NONE,
    CASE_REFINED,
    CASE_TWO_BRANCH,
    EPS,
    FACE_CLEAR_SQ,
    FAST_COS_MAX,
    HINT_ALL,
    HINT_COUNT,
    OK_CODE,
    P_B,
    P_C,
    P_FACE_A,
    P_FACE_B,
    P_SIZE,
    Q_POSITIVE,
    ROOT_ERROR,
    ROOT_POLISHED,
    ROOTS_APART,
    UNREACHABLE_CODE,
)
from .roots import line_count, pair_off_axis, quartic_real, turn_cs

if TYPE_CHECKING:  # annotations only (numba ignores them)
    from .geometry import Reduced

__all__ = [
    "count_lines",
    "fast_lines",
    "two_arc_lines",
    "two_branch_lines",
    "fast_face",
    "fast_unreachable",
    "fast_one",
    "fast_none",
    "all_fast",
]


@njit
def count_lines(prm: np.ndarray, r: Reduced, Qa: float, cand: np.ndarray) -> int:
    # long: the counted quartic's real roots, each polished and put on its branch
    """Every line through a target, complete by the count of :func:`line_count`.

    The real roots of the quartic of :func:`line_count` (in ``t``) in
    closed form (:func:`quartic_real`), as many as counted, each polished
    by two Newton steps on the quartic.  Each root (a value of tau) then takes
    its branch ``sigma = sign(u c)`` (``u = sigma c sqrt(Q)`` at a root; Q > 0
    required: a root of F, not of the clipped square root).  Where the root's
    error bound (the last step, coefficient errors and rounding over ``|P'|``)
    is above 1e-13 rad, it is polished by Newton on the unsquared
    ``phi_sigma`` (:func:`newton_step`, stopped as in :func:`front_root`).
    The roots must be pairwise more than 1e-6 rad apart (chord; each is within
    ~1e-13 rad of its root): then they are the count's distinct roots, so
    every line.  With two lines, the complex pair left by deflating the quartic
    by both must lie off the real axis (:func:`pair_off_axis`): nearer,
    the target is at the edge of the reachable region, where the quartic path
    accepts lines that pass within the residual tolerance.  Returns the number of lines
    (rows ``cand[:n]`` as in :func:`fast_lines`), or -1 (not certified:
    use the quartic path).  ``r``: the target (:class:`~.geometry.Reduced`); ``Qa = |(qc, qs)|``.
    """
    c = prm[P_C]
    alpha, rho, Q0, qc, qs = r.alpha, r.rho, r.Q0, r.qc, r.qs
    m, a, b, q, d, e, turn, E = line_count(alpha, rho, c, Q0, qc, qs)
    if m <= 0:
        return -1
    nr, r0, r1, r2, r3 = quartic_real(a, b, q, d, e)
    if nr != m:
        return -1
    ts = (r0, r1, r2, r3)
    Qmax = Q0 + Qa
    tfirst = 0.0
    qtol = Q_POSITIVE * max(Qmax, 0.0)
    for i in range(m):
        t = ts[i]
        # two Newton steps on the quartic (the closed form's rounding) and the error bound of t
        # they leave: coefficients off by E each, evaluation rounding, |coef| <= 1
        h, dp = 0.0, 0.0
        for _ in range(2):
            p = (((a * t + b) * t + q) * t + d) * t + e
            dp = ((4.0 * a * t + 3.0 * b) * t + 2.0 * q) * t + d
            if dp == 0.0:
                return -1
            h = p / dp
            t -= h
        if m == 2 and i == 0:
            tfirst = t
        elif m == 2 and not pair_off_axis(a, b + a * tfirst, q + (b + a * tfirst) * tfirst, t):
            return -1  # the other two roots nearly real: lines within tolerance may exist there
        at = abs(t)
        tsum = (((at + 1.0) * at + 1.0) * at + 1.0) * at + 1.0  # sum of |t|^k, k = 0..4
        tt = 1.0 + t * t
        w = 1.0 / tt
        ct, st = turn_cs(turn, (1.0 - t * t) * w, 2.0 * t * w, True)
        if not Q0 + qc * ct + qs * st > qtol:
            return -1
        sig = 1.0 if (alpha + rho * ct) * c >= 0 else -1.0
        nit = 2
        # tau within 2 dt / (1 + t^2) of the root: below 1e-13, the root as it is; else
        # Newton on the unsquared phi_sigma (the squared equation may have lost digits)
        if not (abs(h) <= ROOT_POLISHED * (1.0 + at) and (E + 8.0 * EPS) * tsum <= ROOT_ERROR * tt * abs(dp)):
            conv, ct, st, n_ = branch_newton(alpha, rho, c, Q0, qc, qs, sig, ct, st)
            nit += n_
            if not (conv and Q0 + qc * ct + qs * st > qtol):
                return -1
        for j in range(i):
            if (cand[j, 6] - ct) ** 2 + (cand[j, 7] - st) ** 2 < ROOTS_APART:
                return -1
        s_, c1, s1, X, Y = line_at(prm, r, sig, ct, st)
        cand[i, 0], cand[i, 1], cand[i, 2], cand[i, 3], cand[i, 4], cand[i, 5] = s_, c1, s1, X, Y, nit
        cand[i, 6], cand[i, 7] = ct, st
    return m


@njit
def fast_lines(
    prm: np.ndarray, t0: float, t1: float, t2: float, singular_tol: float, cand: np.ndarray, hint: int
) -> tuple[bool, int, int, float, int]:
    """Certified quartic-free lines through one target; ``(False, ...)`` -> use the general path.

    ``hint`` 0 skips the certificates of the usual and the two-branch cases
    (known to fail: :func:`fast_one`) for the count of :func:`count_lines`;
    -1: every path.
    Returns ``(ok, ncand, nsig, axis_distance, n_lines)``; rows ``cand[:ncand]`` hold
    ``s (= range k), cos t1, sin t1, X, Y, iterations`` with
    ``theta2 = atan2(Y, X)``.  ``nsig = 1``: only the sigma = +1 lines (both
    front; the two sigma = -1 lines are certified to be behind the laser), by
    :func:`front_cert` and :func:`front_root`.

    ``nsig = 2`` (``sqrt(Qmin) <= |b|``, a target near the instrument): with
    ``Qmin = min Q > 0`` every root of F has ``|u| <= M = |c| sqrt(max Q)``,
    i.e. ``cos(tau)`` in ``[C0 - dl, C0 + dl]`` (``C0 = -alpha / rho``,
    ``dl = M / rho``).  When that interval stays inside (-1, 1) the roots lie on
    two disjoint arcs (sin tau > 0 and < 0) with ``|sin tau| >= smin``, and when
    ``rho smin > 2 |c| max|Q'| / (2 sqrt(Qmin))`` each branch function is
    strictly monotone on each arc and changes sign across it: exactly one root
    per branch per arc, four lines in all, found by Newton from the arc centre
    without the quartic (stopped as in :func:`front_root`).
    Any doubt (a Newton iterate leaving its arc, a failed residual check, no
    front solution on the face) returns False.
    """
    r = reduce_target(prm, t0, t1, t2)
    if on_axis(prm, r, singular_tol):
        return False, 0, 0, 0.0, 0
    if hint != HINT_COUNT:  # HINT_COUNT: fast_one found no certificate (or its roots failed): count at once
        state, nlines, Qa, la, lb = two_arc_lines(prm, r)
        if state == CASE_CERTIFIED:
            cand[0, 0], cand[0, 1], cand[0, 2], cand[0, 3], cand[0, 4], cand[0, 5] = la
            cand[1, 0], cand[1, 1], cand[1, 2], cand[1, 3], cand[1, 4], cand[1, 5] = lb
            return True, 2, 1, r.ad, nlines
        if state == CASE_TWO_BRANCH and two_branch_lines(prm, r, Qa, cand):
            return True, 4, 2, r.ad, 4
    n = count_lines(prm, r, math.sqrt(r.qc * r.qc + r.qs * r.qs), cand)
    if n < 0:
        return False, 0, 0, 0.0, 0
    return True, n, 2, r.ad, n


@njit
def two_arc_lines(
    prm: np.ndarray, r: Reduced
) -> tuple[
    int, int, float, tuple[float, float, float, float, float, int], tuple[float, float, float, float, float, int]
]:
    """The usual case, written once: the two sigma = +1 lines of target ``r``, one per arc of tau.

    :func:`~.certificates.front_cert` proves that the front lines are the two sigma = +1
    roots, one per arc (the sigma = -1 lines behind the laser), and
    :func:`~.certificates.front_root` finds each (arc +1 first).  Returns ``(state, n_lines, Qa, line A, line B)``,
    each line ``(s (= range k), cos t1, sin t1, X, Y, iterations)`` with ``theta2 = atan2(Y, X)``; ``state``:
    :data:`~.layout.CASE_CERTIFIED`
    (both lines found; also on refined arcs), :data:`~.layout.CASE_TWO_BRANCH`
    (sigma = -1 lines may be in front: the two-branch certificate, :func:`two_branch_lines`,
    with this ``Qa``), :data:`~.layout.CASE_NONE` (no certificate, or a root failed: count
    the lines).  Used by :func:`fast_lines`, :func:`fast_one` and :func:`all_fast`.
    """
    c = prm[P_C]
    none = (0.0, 0.0, 0.0, 0.0, 0.0, 0)
    case, lo, hi, hm, Qa, sQmin, sQmax, nlines = front_cert(r.alpha, r.rho, c, prm[P_B], r.Q0, r.qc, r.qs)
    if case == CASE_TWO_BRANCH:
        return CASE_TWO_BRANCH, nlines, Qa, none, none
    if case != CASE_CERTIFIED and case != CASE_REFINED:
        return CASE_NONE, nlines, Qa, none, none
    okA, ctA, stA, nA = front_root(r.alpha, r.rho, c, r.Q0, r.qc, r.qs, lo, hi, 1.0)
    if not okA:
        return CASE_NONE, nlines, Qa, none, none
    okB, ctB, stB, nB = front_root(r.alpha, r.rho, c, r.Q0, r.qc, r.qs, lo, hi, -1.0)
    if not okB:
        return CASE_NONE, nlines, Qa, none, none
    sA, c1A, s1A, XA, YA = line_at(prm, r, 1.0, ctA, stA)
    sB, c1B, s1B, XB, YB = line_at(prm, r, 1.0, ctB, stB)
    return CASE_CERTIFIED, nlines, Qa, (sA, c1A, s1A, XA, YA, nA), (sB, c1B, s1B, XB, YB, nB)


@njit
def two_branch_lines(prm: np.ndarray, r: Reduced, Qa: float, cand: np.ndarray) -> bool:
    """The four lines of the two-branch case of :func:`fast_lines` into ``cand[:4]``; False: not certified."""
    c = prm[P_C]
    alpha, rho, Q0, qc, qs = r.alpha, r.rho, r.Q0, r.qc, r.qs
    Qmin = Q0 - Qa
    C0 = -alpha / rho
    dl = abs(c) * math.sqrt(Q0 + Qa) / rho
    hi = abs(C0) + dl
    if not hi < FAST_COS_MAX:
        return False
    # rho smin > |c| Qa / sqrt(Qmin), squared
    if not rho * rho * (1.0 - hi * hi) * Qmin > c * c * Qa * Qa:
        return False
    sc = math.sqrt(1.0 - C0 * C0)
    lo_c, hi_c = C0 - dl, C0 + dl
    i = 0
    for arc in (1.0, -1.0):
        for isg in range(2):
            sig = 1.0 if isg == 0 else -1.0
            conv, ct, st, nit = arc_root(alpha, rho, c, Q0, qc, qs, C0, sc, arc, sig)
            if not conv:
                return False
            if not (lo_c - ARC_SLACK <= ct <= hi_c + ARC_SLACK) or st * arc <= 0:
                return False
            s, c1, s1, X, Y = line_at(prm, r, sig, ct, st)
            cand[i, 0], cand[i, 1], cand[i, 2], cand[i, 3], cand[i, 4], cand[i, 5] = s, c1, s1, X, Y, nit
            i += 1
    return True


# complex by design: the certified cases of the fast path in one scalar body (no calls in the hot loop)
@njit
def fast_face(  # noqa: C901
    prm: np.ndarray,
    t0: float,
    t1: float,
    t2: float,
    face: int,
    residual_tol: float,
    singular_tol: float,
    rows: tuple[np.ndarray, ...],
    n: int,
    cand: np.ndarray,
    hint: int,
) -> bool:
    """Face selection on the certified fast path (:func:`fast_lines`) into row ``n`` of ``rows``.

    As :func:`~.general.face_general`; False -> the general path.
    """
    th, res, k, it, code, ad, nl, nf, gap = rows
    okf, ncand, nsig, adn, nlines = fast_lines(prm, t0, t1, t2, singular_tol, cand, hint)
    if not okf:
        return False
    size = prm[P_SIZE]
    nfront = 0
    cnt = 0
    j = -1
    for i in range(ncand):
        if cand[i, 0] > 0:
            nfront += 1
            if face_of(prm, cand[i, 3], cand[i, 4]) == face:
                cnt += 1
                if j < 0:
                    j = i
    if cnt == 0:
        return fast_unreachable(prm, t0, t1, t2, face, residual_tol, ncand, cand, rows, n, adn, nlines, nfront)
    if cnt > 1:
        _, _, ec1, es1, ec2, es2 = estimate_cs(prm, t0, t1, t2, face)
        best = np.inf
        for i in range(ncand):
            if cand[i, 0] > 0 and face_of(prm, cand[i, 3], cand[i, 4]) == face:
                dd = pick_key(ec1, es1, ec2, es2, cand[i, 1], cand[i, 2], cand[i, 3], cand[i, 4])
                if dd < best:
                    best = dd
                    j = i
    c1, s1, X, Y = cand[j, 1], cand[j, 2], cand[j, 3], cand[j, 4]
    r2 = math.sqrt(X * X + Y * Y)
    if not r2 > 0:
        return False
    kk, rr = check_pose(prm, t0, t1, t2, c1, s1, X / r2, Y / r2)
    if not accepted(rr, kk, residual_tol, size):
        return False
    # nearest other front solution in theta1 (chord, then one atan2)
    bi = -1
    bd = np.inf
    for i in range(ncand):
        if i != j and cand[i, 0] > 0:
            dd = (cand[i, 1] - c1) ** 2 + (cand[i, 2] - s1) ** 2
            if dd < bd:
                bd = dd
                bi = i
    if bi >= 0:
        gap[n] = abs(atan2(c1 * cand[bi, 2] - s1 * cand[bi, 1], c1 * cand[bi, 1] + s1 * cand[bi, 2]))
    else:
        gap[n] = math.pi
    th[n, 0], th[n, 1] = atan2(s1, c1), atan2(Y, X)
    res[n], k[n], it[n], code[n], ad[n], nl[n] = rr, kk, int(cand[j, 5]), OK_CODE, adn, nlines
    nf[n] = nfront if nsig == 2 else 2
    return True


@njit
def fast_unreachable(
    prm: np.ndarray,
    t0: float,
    t1: float,
    t2: float,
    face: int,
    residual_tol: float,
    ncand: int,
    cand: np.ndarray,
    rows: tuple[np.ndarray, ...],
    n: int,
    adn: float,
    nlines: int,
    nfront: int,
) -> bool:
    """Row n for a target whose certified lines ``cand[:ncand]`` have no front solution on ``face``.

    What :func:`face_general` writes then (as :func:`fast_none` for
    the usual case): ``unreachable``, the orthogonal estimate with its residual
    and range, 0 iterations, gap pi.  Every line must pass the general path's
    residual check and every front line lie clearly off the face boundary
    (``|A X + B Y| > 1e-9 |(X, Y)|``), else False (the general path decides).
    """
    th, res, k, it, code, ad, nl, nf, gap = rows
    size = prm[P_SIZE]
    for i in range(ncand):
        X, Y = cand[i, 3], cand[i, 4]
        r2 = X * X + Y * Y
        if not r2 > 0:
            return False
        g = prm[P_FACE_A] * X + prm[P_FACE_B] * Y
        if cand[i, 0] > 0 and not g * g > FACE_CLEAR_SQ * r2:
            return False
        r = math.sqrt(r2)
        kk, rr = check_pose(prm, t0, t1, t2, cand[i, 1], cand[i, 2], X / r, Y / r)
        if not accepted(rr, kk, residual_tol, size):
            return False
        if (kk > 0) != (cand[i, 0] > 0):
            return False
    g1, g2 = estimate(prm, t0, t1, t2, face)
    kk, rr = check_pose(prm, t0, t1, t2, math.cos(g1), math.sin(g1), math.cos(g2), math.sin(g2))
    th[n, 0], th[n, 1] = g1, g2
    res[n], k[n], it[n], code[n] = rr, kk, 0, UNREACHABLE_CODE
    ad[n], nl[n], nf[n], gap[n] = adn, nlines, nfront, math.pi
    return True


@njit
def fast_one(
    prm: np.ndarray, t0: float, t1: float, t2: float, face: int, residual_tol: float, singular_tol: float
) -> tuple[bool, float, float, float, float, int, float, float, int, int]:
    # long: the certified fast path fused into straight-line code (two arcs unrolled, no scratch)
    """The usual case of :func:`fast_face` as straight-line code, in scalars.

    Returns ``(ok, theta1, theta2, residual, range, iterations, axis distance, root gap, n_lines, code)``;
    ``n_front`` 2; code ok, or unreachable when both
    front lines are on the other face (:func:`fast_none`).  ok False
    -> :func:`face_general`, with ``code`` the hint of :func:`fast_lines`
    (0: no certificate, or its roots failed: count the lines at once; -1: all
    paths).  Scalars only: no arrays cross the call.

    Same arithmetic in the same order and the same certificates as
    :func:`fast_lines` + :func:`fast_face` (so bit-identical output),
    restricted to ``nsig = 1`` (only the two sigma = +1 lines, one per arc, are
    in front): the two arcs are unrolled and no candidate array is used.
    """
    size = prm[P_SIZE]
    bad = (False, 0.0, 0.0, 0.0, 0.0, 0, 0.0, 0.0, 0, HINT_ALL)
    count = (False, 0.0, 0.0, 0.0, 0.0, 0, 0.0, 0.0, 0, HINT_COUNT)
    r = reduce_target(prm, t0, t1, t2)
    if on_axis(prm, r, singular_tol):
        return bad
    state, nlines, _, la, lb = two_arc_lines(prm, r)
    if state == CASE_TWO_BRANCH:
        return bad  # sigma = -1 lines may be in front: the general fast path
    if state != CASE_CERTIFIED:
        return count
    adn = r.ad
    sA, c1A, s1A, XA, YA, nA = la
    sB, c1B, s1B, XB, YB, nB = lb
    fA = sA > 0 and face_of(prm, XA, YA) == face
    fB = sB > 0 and face_of(prm, XB, YB) == face
    if fA and fB:  # two on the face: the one nearest the orthogonal estimate (A on a tie)
        _, _, ec1, es1, ec2, es2 = estimate_cs(prm, t0, t1, t2, face)
        useA = not (pick_key(ec1, es1, ec2, es2, c1B, s1B, XB, YB) < pick_key(ec1, es1, ec2, es2, c1A, s1A, XA, YA))
    elif fA or fB:
        useA = fA
    else:  # both front lines on the other face: unreachable on this one, as the general path says
        return fast_none(prm, t0, t1, t2, face, residual_tol, adn, nlines, c1A, s1A, XA, YA, c1B, s1B, XB, YB)
    if useA:
        c1, s1, X, Y, nit, oth, oc, osn = c1A, s1A, XA, YA, nA, sB > 0, c1B, s1B
    else:
        c1, s1, X, Y, nit, oth, oc, osn = c1B, s1B, XB, YB, nB, sA > 0, c1A, s1A
    r2 = math.sqrt(X * X + Y * Y)
    if not r2 > 0:
        return bad
    kk, rr = check_pose(prm, t0, t1, t2, c1, s1, X / r2, Y / r2)
    if not accepted(rr, kk, residual_tol, size):
        return bad
    g = abs(atan2(c1 * osn - s1 * oc, c1 * oc + s1 * osn)) if oth else math.pi
    return True, atan2(s1, c1), atan2(Y, X), rr, kk, nit, adn, g, nlines, OK_CODE


@njit
def fast_none(
    prm: np.ndarray,
    t0: float,
    t1: float,
    t2: float,
    face: int,
    residual_tol: float,
    adn: float,
    nlines: int,
    c1A: float,
    s1A: float,
    XA: float,
    YA: float,
    c1B: float,
    s1B: float,
    XB: float,
    YB: float,
) -> tuple[bool, float, float, float, float, int, float, float, int, int]:
    """The row of a target whose two certified front lines A, B are both off ``face``.

    What :func:`face_general` writes when no front line is on the face:
    ``unreachable``, the orthogonal estimate with its residual and range, 0
    iterations, gap pi; as a tuple of :func:`fast_one` (``n_front`` 2).
    Both lines must pass the general path's residual check and lie clearly off
    the face boundary (``|A X + B Y| > 1e-9 |(X, Y)|``), else ``bad``.
    """
    size = prm[P_SIZE]
    bad = (False, 0.0, 0.0, 0.0, 0.0, 0, 0.0, 0.0, 0, 0)
    for c1, s1, X, Y in ((c1A, s1A, XA, YA), (c1B, s1B, XB, YB)):
        r2 = X * X + Y * Y
        g = prm[P_FACE_A] * X + prm[P_FACE_B] * Y
        if not (r2 > 0 and g * g > FACE_CLEAR_SQ * r2):
            return bad
        r = math.sqrt(r2)
        kk, rr = check_pose(prm, t0, t1, t2, c1, s1, X / r, Y / r)
        if not accepted(rr, kk, residual_tol, size):
            return bad
    g1, g2 = estimate(prm, t0, t1, t2, face)
    kk, rr = check_pose(prm, t0, t1, t2, math.cos(g1), math.sin(g1), math.cos(g2), math.sin(g2))
    return True, g1, g2, rr, kk, 0, adn, math.pi, nlines, UNREACHABLE_CODE


@njit
def all_fast(
    prm: np.ndarray, t0: float, t1: float, t2: float, residual_tol: float, singular_tol: float
) -> tuple[
    bool, float, float, int, tuple[float, float, float, float, int, int], tuple[float, float, float, float, int, int]
]:
    # long: the certified two-line case of face "all" as straight-line code (both arcs unrolled)
    """The usual case of face "all" in scalars: ``(ok, axis distance, gap, n_lines, line, line)``, sorted.

    Same certificate, roots and checks as :func:`fast_lines` with
    ``nsig = 1`` followed by :func:`lines_one` (the two sigma = +1 lines,
    one per arc, both in front), the faces taken from ``(X, Y)``
    as in :func:`fast_one` (no cos, sin of theta2).  Each line is
    ``(theta1, theta2, range, residual, iterations, face)``, the two in the
    order (face, theta1).  Scalars only: no arrays cross the call.  ok False ->
    the general path (:func:`all_one`).
    """
    size = prm[P_SIZE]
    bad = (False, 0.0, 0.0, 0, (0.0, 0.0, 0.0, 0.0, 0, 0), (0.0, 0.0, 0.0, 0.0, 0, 0))
    r = reduce_target(prm, t0, t1, t2)
    if on_axis(prm, r, singular_tol):
        return bad
    state, nlines, _, la, lb = two_arc_lines(prm, r)
    if state != CASE_CERTIFIED:
        return bad
    adn = r.ad
    _, c1A, s1A, XA, YA, nA = la
    _, c1B, s1B, XB, YB, nB = lb
    rA, rB = math.sqrt(XA * XA + YA * YA), math.sqrt(XB * XB + YB * YB)
    if not (rA > 0 and rB > 0):
        return bad
    kA, resA = check_pose(prm, t0, t1, t2, c1A, s1A, XA / rA, YA / rA)
    kB, resB = check_pose(prm, t0, t1, t2, c1B, s1B, XB / rB, YB / rB)
    if not (accepted(resA, kA, residual_tol, size) and kA > 0):
        return bad
    if not (accepted(resB, kB, residual_tol, size) and kB > 0):
        return bad
    lA = (atan2(s1A, c1A), atan2(YA, XA), kA, resA, nA, face_of(prm, XA, YA))
    lB = (atan2(s1B, c1B), atan2(YB, XB), kB, resB, nB, face_of(prm, XB, YB))
    d = abs(lA[0] - lB[0])
    g = min(math.pi, d, 2.0 * math.pi - d)
    if lA[5] > lB[5] or (lA[5] == lB[5] and lA[0] > lB[0]):  # stable sort by (face, theta1)
        return True, adn, g, nlines, lB, lA
    return True, adn, g, nlines, lA, lB
