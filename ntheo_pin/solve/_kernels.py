"""Compiled (numba) kernels of the exact aiming solver, :mod:`ntheo_pin.solve.exact`.

The algorithm and its derivation are in the :mod:`ntheo_pin.solve.exact` module
docstring; this module holds the scalar per-target kernels that implement it
(one pass per target, no temporaries) and the solver constants shared with the
numpy reference backend (:mod:`._reference`).

Instrument constants reach the kernels packed in one float array ``prm``
(:func:`ntheo_pin.solve.exact.kernel_params`), in the instrument-centred frame.
Frames, units: instrument base frame translated to the instrument centre,
instrument unit, radians.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ._atan2 import atan2
from .result import STATUSES

#: Branch ambiguity threshold (relative): polish on both branches below it.
AMBIGUOUS = 1e-6
#: Two solutions whose angles agree to this [rad] are one.
DEDUP_TOL = 1e-8
#: Quartic roots with |log|z|| above this are not near a real angle.
CIRCLE_TOL = 0.25
#: Newton: stop when the step is below this [rad] (a few ulps of pi); iteration cap.
NEWTON_TOL = 2e-15
NEWTON_MAX = 30
#: Fast path: stop Newton after a step below this [rad] (certified quadratic regime).
FAST_STEP = 1e-9
#: Fast path only where |cos(tau)| stays below this on the root arcs (two-branch case).
FAST_COS_MAX = 0.99
#: ... and below this in the usual case (:func:`_nb_front_cert`: smin >= 0.014).
FRONT_COS_MAX = 0.9999
#: Unit roundoff of float64.
EPS = 2.0 ** -52
CT_LO, CT_HI = math.exp(-2.0 * CIRCLE_TOL), math.exp(2.0 * CIRCLE_TOL)
#: The quartic path's leading coefficient rho^2 / 2 below this fraction of F's other
#: coefficients (nearly parallel axes): the quartic in z, divided by rho^2, loses its roots
#: on the unit circle (Ferrari lost roots up to ~3e-5 in a review sweep), so F's first-degree
#: part gives Newton's starts instead (:func:`_nb_degree1_starts`).
LEAD_TINY = 1e-4
#: The counted paths give no answer where the quartic's complex pair ``x +- i y`` (in the
#: turned half-angle variable) has ``y < NEAR_REAL (1 + x^2)``: a target that near the edge of
#: the reachable region may have lines within the residual tolerance (the quartic path's).
NEAR_REAL = 1e-3

#: Length of the packed instrument constants ``prm`` (:func:`ntheo_pin.solve.exact.kernel_params`,
#: :func:`ntheo_pin.solve.lines.line_params`); the entry points refuse any other.
PRM_SIZE = 40

#: Status codes of the kernels: indices into :data:`~ntheo_pin.solve.result.STATUSES`.
OK_CODE = STATUSES.index("ok")
UNREACHABLE_CODE = STATUSES.index("unreachable")
SINGULAR_CODE = STATUSES.index("singular")

# --------------------------------------------------------------------------- numba
# Scalar kernels: the same algorithm as the numpy reference backend.  Trigonometry
# is kept to a minimum: the quartic root z gives (cos, sin) of tau directly,
# Newton steps update (cos, sin) by the angle-difference formulas, theta2's
# (cos, sin) come from the subproblem-1 vectors.
_njit = numba.njit(cache=True, nogil=True, error_model="numpy")


@_njit
def _nb_quad(beta, gamma):
    d = np.sqrt(beta * beta - 4.0 * gamma)
    if (np.conj(beta) * d).real < 0:
        d = -d
    y1 = -0.5 * (beta + d)
    y2 = gamma / y1 if y1 != 0 else 0.0 + 0.0j
    return y1, y2


@_njit
def _nb_cbrt(w):
    """Principal complex cube root."""
    r = abs(w)
    if r == 0:
        return 0.0 + 0.0j
    a = atan2(w.imag, w.real) / 3.0
    m = r ** (1.0 / 3.0)
    return complex(m * math.cos(a), m * math.sin(a))


@_njit
def _nb_quartic(a, b, c, d, z):
    a4 = a / 4.0
    p = b - 6.0 * a4 * a4
    a42 = a4 * a4
    q = c - 2.0 * a4 * b + 8.0 * a42 * a4
    r = d - a4 * c + a42 * b - 3.0 * a42 * a42
    A, B, C = -0.5 * p, -r, 0.5 * p * r - 0.125 * q * q
    Q3 = (A * A - 3.0 * B) / 9.0
    R3 = (2.0 * A * A * A - 9.0 * A * B + 27.0 * C) / 54.0
    sq = np.sqrt(R3 * R3 - Q3 * Q3 * Q3)
    if (np.conj(R3) * sq).real < 0:
        sq = -sq
    U = -_nb_cbrt(R3 + sq)
    V = Q3 / U if U != 0 else 0.0 + 0.0j
    h = 0.5j * math.sqrt(3.0) * (U - V)
    m = (U + V) - A / 3.0
    m2 = -0.5 * (U + V) - A / 3.0 + h
    m3 = -0.5 * (U + V) - A / 3.0 - h
    if abs(2.0 * m2 - p) > abs(2.0 * m - p):
        m = m2
    if abs(2.0 * m3 - p) > abs(2.0 * m - p):
        m = m3
    S = np.sqrt(2.0 * m - p)
    if abs(S) <= 1e-300:
        w1, w2 = _nb_quad(p, r)
        b1, b2 = np.sqrt(w1), np.sqrt(w2)
        z[0], z[1], z[2], z[3] = b1, -b1, b2, -b2
    else:
        z[0], z[1] = _nb_quad(-S, m + q / (2.0 * S))
        z[2], z[3] = _nb_quad(S, m - q / (2.0 * S))
    for i in range(4):
        z[i] -= a4


@_njit
def _nb_wrap(a):
    w = (a + math.pi) % (2.0 * math.pi) - math.pi
    if w <= -math.pi:
        w += 2.0 * math.pi
    return w


@_njit
def _nb_rotc(w0, w1_, w2_, c, s, x0, x1, x2):
    d = (w0 * x0 + w1_ * x1 + w2_ * x2) * (1.0 - c)
    return (x0 * c + (w1_ * x2 - w2_ * x1) * s + w0 * d,
            x1 * c + (w2_ * x0 - w0 * x2) * s + w1_ * d,
            x2 * c + (w0 * x1 - w1_ * x0) * s + w2_ * d)


@_njit
def _nb_check(prm, t0, t1, t2, c1, s1, c2, s2):
    """Range k and residual |(T - P) x V| at (cos, sin) of theta (eqs. 9-12)."""
    a0, a1, a2 = _nb_rotc(prm[6], prm[7], prm[8], c2, s2,
                          prm[15] - prm[9], prm[16] - prm[10], prm[17] - prm[11])
    P0, P1, P2 = _nb_rotc(prm[0], prm[1], prm[2], c1, s1, a0 + prm[9] - prm[3], a1 + prm[10] - prm[4],
                      a2 + prm[11] - prm[5])
    v0, v1, v2 = _nb_rotc(prm[6], prm[7], prm[8], c2, s2, prm[12], prm[13], prm[14])
    V0, V1, V2 = _nb_rotc(prm[0], prm[1], prm[2], c1, s1, v0, v1, v2)
    D0, D1, D2 = t0 - P0 - prm[3], t1 - P1 - prm[4], t2 - P2 - prm[5]
    k = D0 * V0 + D1 * V1 + D2 * V2
    r0 = D1 * V2 - D2 * V1
    r1 = D2 * V0 - D0 * V2
    r2 = D0 * V1 - D1 * V0
    return k, math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)


@_njit
def _nb_about3(w0, w1, w2, a0, a1, a2, b0, b1, b2):
    """Angle about unit (w0, w1, w2) from a to b (their parts perpendicular to w) [rad]."""
    da = a0 * w0 + a1 * w1 + a2 * w2
    db = b0 * w0 + b1 * w1 + b2 * w2
    x0, x1, x2 = a0 - w0 * da, a1 - w1 * da, a2 - w2 * da
    y0, y1, y2 = b0 - w0 * db, b1 - w1 * db, b2 - w2 * db
    cr = w0 * (x1 * y2 - x2 * y1) + w1 * (x2 * y0 - x0 * y2) + w2 * (x0 * y1 - x1 * y0)
    dt = x0 * y0 + x1 * y1 + x2 * y2
    r = math.sqrt(cr * cr + dt * dt)
    ir = 1.0 / r if r > 0 else 0.0
    c, s = (dt * ir, cr * ir) if r > 0 else (1.0, 0.0)  # cos, sin of the angle (atan2(0, 0) = 0)
    return atan2(cr, dt), c, s


@_njit
def _nb_estimate_cs(prm, t0, t1, t2, face):
    """Orthogonal estimate (eq. 14): ``(theta1, theta2, cos theta1, sin theta1, cos theta2, sin theta2)``.

    The angles are atan2 values in [-pi, pi], not wrapped; cos and sin come
    from the same vectors (unit to rounding), not from cos/sin of the angles.
    ``(0, 0, 1, 0, 1, 0)`` if not finite.
    """
    w10, w11, w12, w20, w21, w22 = prm[0], prm[1], prm[2], prm[6], prm[7], prm[8]
    c12 = prm[28]
    u0, u1, u2 = t0 - prm[22], t1 - prm[23], t2 - prm[24]  # not normalised: the angles are scale-free
    n = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
    if not n > 0:
        n = 1.0
    # orthonormal basis e1 = w1, e2 = nn x w1, nn = (w1 x w2) / s (no 1 - c^2 cancellation)
    s, nn0, nn1, nn2, e0, e1, e2 = prm[33], prm[34], prm[35], prm[36], prm[37], prm[38], prm[39]
    x = (u0 * w10 + u1 * w11 + u2 * w12) / n
    y = (prm[19] - c12 * x) / s
    g = math.sqrt(max(1.0 - x * x - y * y, 0.0))
    if face == 1:  # z . (w2 x w1) = -g s is the face sign
        g = -g
    z0 = x * w10 + y * e0 + g * nn0
    z1 = x * w11 + y * e1 + g * nn1
    z2 = x * w12 + y * e2 + g * nn2
    bt2, c2, s2 = _nb_about3(w20, w21, w22, prm[12], prm[13], prm[14], z0, z1, z2)
    bt1, c1, s1 = _nb_about3(w10, w11, w12, z0, z1, z2, u0, u1, u2)
    if not (math.isfinite(bt1) and math.isfinite(bt2) and math.isfinite(c1 + s1 + c2 + s2)):
        return 0.0, 0.0, 1.0, 0.0, 1.0, 0.0
    return bt1, bt2, c1, s1, c2, s2


@_njit
def _nb_estimate_raw(prm, t0, t1, t2, face):
    """Orthogonal estimate (eq. 14) as two atan2 values in [-pi, pi], not wrapped; (0, 0) if not finite."""
    bt1, bt2, c1, s1, c2, s2 = _nb_estimate_cs(prm, t0, t1, t2, face)
    return bt1, bt2


@_njit
def _nb_estimate(prm, t0, t1, t2, face):
    """Orthogonal estimate (eq. 14), as :func:`ntheo_pin.solve.estimate.orthogonal_estimate`."""
    bt1, bt2 = _nb_estimate_raw(prm, t0, t1, t2, face)
    return _nb_wrap(bt1), _nb_wrap(bt2)


@_njit
def _nb_pick_key(ec1, es1, ec2, es2, c1, s1, X, Y):
    """Squared angular distance of a line from the orthogonal estimate, for face selection.

    The estimate as ``(cos, sin)`` of its two angles, the line as ``(cos t1,
    sin t1)`` and ``(X, Y)`` with ``theta2 = atan2(Y, X)``: each difference
    is the atan2 of a cross and a dot product (in (-pi, pi], no wrap).
    """
    d1 = atan2(s1 * ec1 - c1 * es1, c1 * ec1 + s1 * es1)
    d2 = atan2(Y * ec2 - X * es2, X * ec2 + Y * es2)
    return d1 * d1 + d2 * d2


@_njit
def _nb_face(prm, X, Y):
    """Face of ``theta2 = atan2(Y, X)`` (general definition): 1, 2, or 0 on the plane."""
    sg = prm[30] * X + prm[31] * Y
    return 1 if sg > 0 else (2 if sg < 0 else 0)


@_njit
def _nb_reduce(prm, t0, t1, t2):
    """Per-target constants of the scalar equation (derivation in :mod:`ntheo_pin.solve.exact`).

    Returns ``(axis distance, |T - P1|, rho, alpha, cos ph, sin ph, Q0, qc, qs,
    q_perp (3), m (3), e (3))``: ``u = alpha + rho cos(tau)``,
    ``Q = Q0 + qc cos(tau) + qs sin(tau)``, ``tau = t1 - ph``.
    """
    c, h0, b = prm[19], prm[20], prm[21]
    y00, y01, y02 = prm[15] - prm[9], prm[16] - prm[10], prm[17] - prm[11]
    q0, q1, q2 = t0 - prm[3], t1 - prm[4], t2 - prm[5]
    qa = q0 * prm[0] + q1 * prm[1] + q2 * prm[2]
    qp0, qp1, qp2 = q0 - qa * prm[0], q1 - qa * prm[1], q2 - qa * prm[2]
    m0 = prm[1] * q2 - prm[2] * q1
    m1 = prm[2] * q0 - prm[0] * q2
    m2 = prm[0] * q1 - prm[1] * q0
    e0, e1, e2 = prm[3] - prm[9] + qa * prm[0], prm[4] - prm[10] + qa * prm[1], prm[5] - prm[11] + qa * prm[2]
    ad = math.sqrt(qp0 * qp0 + qp1 * qp1 + qp2 * qp2)
    dist = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2)
    A = qp0 * prm[6] + qp1 * prm[7] + qp2 * prm[8]
    Bc = -(m0 * prm[6] + m1 * prm[7] + m2 * prm[8])
    rho = math.sqrt(A * A + Bc * Bc)
    cph, sph = (A / rho, Bc / rho) if rho > 0 else (1.0, 0.0)
    alpha = e0 * prm[6] + e1 * prm[7] + e2 * prm[8] - h0 + c * b
    Q0 = b * b - (y00 * y00 + y01 * y01 + y02 * y02) + (e0 * e0 + e1 * e1 + e2 * e2) + ad * ad
    Qc_ = 2.0 * (e0 * qp0 + e1 * qp1 + e2 * qp2)
    Qs_ = -2.0 * (e0 * m0 + e1 * m1 + e2 * m2)
    qc = Qc_ * cph + Qs_ * sph
    qs = -Qc_ * sph + Qs_ * cph
    return ad, dist, rho, alpha, cph, sph, Q0, qc, qs, qp0, qp1, qp2, m0, m1, m2, e0, e1, e2


@_njit
def _nb_newton(alpha, rho, c, Q0, qc, qs, sig, ct, st):
    """One Newton step on ``phi_sigma(tau) = alpha + rho cos(tau) - sigma c sqrt(Q(tau))``.

    Works on ``(cos tau, sin tau)`` (angle-difference update, short series for
    small steps).  Returns ``(ok, step, cos, sin)``; ok False where phi' = 0.
    """
    sQ = math.sqrt(max(Q0 + qc * ct + qs * st, 1e-300))
    f = alpha + rho * ct - sig * c * sQ
    df2 = -2.0 * sQ * rho * st - sig * c * (-qc * st + qs * ct)  # phi' times 2 sqrt(Q): one division
    if df2 == 0:
        return False, 0.0, ct, st
    d = 2.0 * sQ * f / df2
    if abs(d) > 1e-3:
        cd, sd = math.cos(d), math.sin(d)
    else:
        d2 = d * d
        cd = 1.0 - 0.5 * d2 + d2 * d2 / 24.0
        sd = d * (1.0 - d2 / 6.0 + d2 * d2 / 120.0)
    return True, d, ct * cd + st * sd, st * cd - ct * sd


@_njit
def _nb_line(prm, sig, ct, st, Q0, qc, qs, cph, sph, qp0, qp1, qp2, m0, m1, m2, e0, e1, e2):
    """Back-substitution at a root tau: ``(s = k, cos t1, sin t1, X, Y)``, theta2 = atan2(Y, X).

    ``s = -b + sigma sqrt(Q)``; theta2 by subproblem 1, the angle about w2 from
    ``PL + s VL - P2`` to ``T'(t1) - P2``.
    """
    b = prm[21]
    y00, y01, y02 = prm[15] - prm[9], prm[16] - prm[10], prm[17] - prm[11]
    s = -b + sig * math.sqrt(max(Q0 + qc * ct + qs * st, 0.0))
    c1, s1 = ct * cph - st * sph, st * cph + ct * sph
    yv0 = e0 + qp0 * c1 - m0 * s1
    yv1 = e1 + qp1 * c1 - m1 * s1
    yv2 = e2 + qp2 * c1 - m2 * s1
    x00, x01, x02 = y00 + s * prm[12], y01 + s * prm[13], y02 + s * prm[14]
    Y = (prm[6] * (x01 * yv2 - x02 * yv1) + prm[7] * (x02 * yv0 - x00 * yv2)
         + prm[8] * (x00 * yv1 - x01 * yv0))
    X = (x00 * yv0 + x01 * yv1 + x02 * yv2
         - (x00 * prm[6] + x01 * prm[7] + x02 * prm[8]) * (yv0 * prm[6] + yv1 * prm[7] + yv2 * prm[8]))
    return s, c1, s1, X, Y


@_njit
def _nb_degree1_starts(K0, K1, K2, z):
    """Starts ``z = exp(i tau)`` where the quartic's leading coefficient ``rho^2 / 4`` vanishes.

    Then ``F = K0 + K1 cos tau + K2 sin tau + (rho^2 / 2) cos 2 tau`` is a first
    degree trigonometric polynomial to ``LEAD_TINY`` of its size (nearly
    parallel vertical and horizontal axes, ``rho = |w2 x w1|`` times the axis
    distance), and the quartic in z, divided by ``rho^2``, has lost its roots on
    the unit circle to rounding.  Its two roots ``tau = psi +- acos(-K0 / R)``
    (``R = |(K1, K2)|``, the cos clipped to [-1, 1] so that a near tangency
    still gives a start) go to ``z[0], z[1]`` for Newton's method on the branch
    functions; ``z[2] = z[3] = 0`` (off the circle: not used).
    """
    R = math.sqrt(K1 * K1 + K2 * K2)
    z[2] = z[3] = 0.0 + 0.0j
    if not R > 0:
        z[0] = z[1] = 0.0 + 0.0j
        return
    x = min(max(-K0 / R, -1.0), 1.0)
    y = math.sqrt(1.0 - x * x)
    cp, sp = K1 / R, K2 / R
    z[0] = complex(cp * x - sp * y, sp * x + cp * y)
    z[1] = complex(cp * x + sp * y, sp * x - cp * y)


@_njit
def _nb_solve_one(prm, T, residual_tol, singular_tol, o_t1, o_t2, o_k, o_res, o_val, o_it, z):
    size, c = prm[18], prm[19]
    for j in range(8):
        o_val[j] = False
        o_it[j] = 0
    (ad, dist, rho, alpha, cph, sph, Q0, qc, qs, qp0, qp1, qp2, m0, m1, m2, e0, e1,
     e2) = _nb_reduce(prm, T[0], T[1], T[2])
    if ad <= singular_tol * max(dist, size) or not rho > 0:
        return ad, True
    K0 = alpha * alpha + 0.5 * rho * rho - c * c * Q0
    K1 = 2.0 * alpha * rho - c * c * qc
    K2 = -c * c * qs
    if 0.5 * rho * rho < LEAD_TINY * max(abs(K0), abs(K1), abs(K2)):
        _nb_degree1_starts(K0, K1, K2, z)
    else:
        beta = (2.0 * K1 - 2.0j * K2) / (rho * rho)
        a2 = 4.0 * K0 / (rho * rho) + 0.0j
        _nb_quartic(beta, a2, np.conj(beta), 1.0 + 0.0j, z)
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
            good, d, ct, st = _nb_newton(alpha, rho, c, Q0, qc, qs, sig, ct, st)
            if not good or abs(d) <= NEWTON_TOL:
                break
        nr = math.sqrt(ct * ct + st * st)
        ct, st = ct / nr, st / nr
        s, c1, s1, X, Y = _nb_line(prm, sig, ct, st, Q0, qc, qs, cph, sph, qp0, qp1, qp2, m0, m1, m2,
                                   e0, e1, e2)
        t1 = atan2(s1, c1)
        t2 = atan2(Y, X)
        r2 = math.hypot(X, Y)
        c2, s2 = (X / r2, Y / r2) if r2 > 0 else (1.0, 0.0)
        k, res = _nb_check(prm, T[0], T[1], T[2], c1, s1, c2, s2)
        o_it[slot] = it
        if not res <= residual_tol * max(abs(k), size) or abs(k) <= residual_tol * size:
            continue  # not through the target, or through it at the laser point (k ~ 0)
        dup = False
        for i in range(slot):
            if o_val[i] and abs(_nb_wrap(o_t1[i] - t1)) <= DEDUP_TOL \
                    and abs(_nb_wrap(o_t2[i] - t2)) <= DEDUP_TOL:
                dup = True
        o_t1[slot], o_t2[slot], o_k[slot], o_res[slot] = t1, t2, k, res
        o_val[slot] = not dup
    return ad, False


@_njit
def _nb_front_cert(alpha, rho, c, b, Q0, qc, qs):
    """Certificate of the usual case: the front lines are two sigma = +1 roots, one per arc of tau.

    Returns ``(case, lo, hi, hm, Qa, sQmin, sQmax, n_lines)``.  ``Q(tau) = Q0 + qc cos
    tau + qs sin tau`` lies in ``[Qmin, Qmax] = [Q0 - Qa, Q0 + Qa]``.  If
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
    per arc (:func:`_nb_front_root`).  The sigma = -1 roots (``cos tau`` between
    ``C0 - c sQmin / rho`` and ``C0 - c sQmax / rho``) are counted the same way:
    none when that interval misses [-1, 1], one per arc when it passes the two
    conditions; ``n_lines`` = 2 + their number.

    Where the sigma = +1 arcs fail these conditions they are tried again on
    narrower arcs (:func:`_nb_refined_arcs`: ``case`` 3), and where the sigma =
    -1 lines are neither none nor one per arc, ``n_lines`` is the
    discriminant's count (:func:`_nb_line_count`; two of them are the sigma = +1
    lines).

    ``case`` 1: certified; 3: certified on refined arcs (``[lo, hi]`` the union
    of the two arcs' intervals, ``hm`` the largest ``|cos tau|`` on them);
    2: ``Qmin > 0`` but ``sQmin <= |b|`` (sigma = -1 lines may be in front: the
    two-branch certificate of :func:`_nb_fast_lines`); 0: no certificate (the
    quartic path).
    """
    Qa = math.sqrt(qc * qc + qs * qs)
    Qmin = Q0 - Qa
    if not Qmin > 0:
        return 0, 0.0, 0.0, 1.0, Qa, 0.0, 0.0, 0
    sQmin = math.sqrt(Qmin)
    if not sQmin > abs(b):
        return 2, 0.0, 0.0, 1.0, Qa, sQmin, 0.0, 0
    sQmax = math.sqrt(Q0 + Qa)
    ir = 1.0 / rho
    C0, cr = -alpha * ir, c * ir
    lo, hi, hm, one = _nb_branch_arcs(C0, cr, sQmin, sQmax, rho, c, Qa, Qmin)
    case = 1
    if not one:
        lo, hi, hm, one = _nb_refined_arcs(C0, cr, Q0, qc, qs, Qa, rho, c, lo, hi)
        if not one:
            return 0, lo, hi, hm, Qa, sQmin, sQmax, 0
        case = 3
    # the sigma = -1 lines (behind): none when their cos interval misses [-1, 1], else
    # one per arc under the same two conditions, else the discriminant's count
    lb, hb, _, oneb = _nb_branch_arcs(C0, -cr, sQmin, sQmax, rho, c, Qa, Qmin)
    if lb > 1.0 + 1e-9 or hb < -1.0 - 1e-9:
        return case, lo, hi, hm, Qa, sQmin, sQmax, 2
    if oneb:
        return case, lo, hi, hm, Qa, sQmin, sQmax, 4
    nl = _nb_line_count(alpha, rho, c, Q0, qc, qs)[0]
    if nl == 2 or nl == 4:
        return case, lo, hi, hm, Qa, sQmin, sQmax, nl
    return 0, lo, hi, hm, Qa, sQmin, sQmax, 0


@_njit
def _nb_refined_arcs(C0, cr, Q0, qc, qs, Qa, rho, c, lo, hi):
    """The certificate of :func:`_nb_front_cert` on narrower arcs: ``(lo, hi, hm, one)``.

    Where Q varies much around the circle, the interval ``[lo, hi]`` of the
    sigma = +1 roots' ``cos tau`` from Q's global range is wide.  The roots on
    one arc (sign of sin tau) lie on its sub-arc where ``cos tau`` is in
    ``[lo, hi]``; Q's range on that sub-arc (its ends, and Q's extremes
    ``Q0 +- Qa`` where their directions ``+-(qc, qs)`` fall inside) gives a new
    interval ``C0 + (c / rho) sqrt(Q)`` of their cos, inside the old: twice,
    per arc.  Each arc is then certified as in :func:`_nb_front_cert` with the
    last Q range ``[q0, q1]`` of its sub-arc (``rho^2 (1 - hm^2) q0 > c^2 Qa^2``:
    ``|Q'| <= Qa``; phi has the sign of ``c (sqrt(q0) - sqrt(Q))`` at one end of
    the sub-arc and of ``c (sqrt(q1) - sqrt(Q))`` at the other), so it holds
    exactly one root.  Returns the union of the two arcs' intervals (any sigma
    = +1 root found on an arc is then that arc's root), ``hm`` the largest
    ``|cos tau|`` on them, and whether both arcs passed.  Rounding: each Q
    bound moved out by 1e-12 of the largest Q.
    """
    slack = 1e-12 * (Q0 + Qa)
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


@_njit
def _nb_branch_arcs(C0, cr, sQmin, sQmax, rho, c, Qa, Qmin):
    """One branch's cos interval ``[lo, hi]`` (between ``C0 + cr sQmin`` and ``C0 + cr sQmax``),
    ``hm = max(|lo|, |hi|)`` and whether it holds one root per arc (:func:`_nb_front_cert`)."""
    u1, u2 = C0 + cr * sQmin, C0 + cr * sQmax
    lo, hi = min(u1, u2), max(u1, u2)
    hm = max(abs(lo), abs(hi))
    # rho smin > |c| Qa / sqrt(Qmin), squared
    return lo, hi, hm, hm < FRONT_COS_MAX and rho * rho * (1.0 - hm * hm) * Qmin > c * c * Qa * Qa


@_njit
def _nb_branch_newton(alpha, rho, c, Q0, qc, qs, sig, ct, st):
    """Newton's method (:func:`_nb_newton`) on ``phi_sig`` from ``(cos tau, sin tau) = (ct, st)``.

    Stops after a step below ``FAST_STEP`` (then in the quadratic regime, see
    :func:`_nb_front_root`), at most ``NEWTON_MAX`` steps.  Returns
    ``(converged, cos tau, sin tau, iterations)``.
    """
    nit = 0
    for _ in range(NEWTON_MAX):
        nit += 1
        good, d, ct, st = _nb_newton(alpha, rho, c, Q0, qc, qs, sig, ct, st)
        if not good:
            return False, ct, st, nit
        if abs(d) <= FAST_STEP:
            return True, ct, st, nit
    return False, ct, st, nit


@_njit
def _nb_front_root(alpha, rho, c, Q0, qc, qs, lo, hi, arc):
    """The sigma = +1 root on arc ``arc`` (+1 or -1: the sign of sin tau) certified by :func:`_nb_front_cert`.

    :func:`_nb_branch_root` from ``[lo, hi]``.  Returns ``(ok, cos tau, sin tau,
    iterations)``; ok False (a failed step, no convergence, a root off the arc
    or outside ``[lo, hi]``) sends the caller to the general path.  On the
    certificate's arcs ``|phi'| >= rho smin / 2`` and ``|phi''|`` is of order
    rho, so after a step below ``FAST_STEP`` the next would be below
    ~1e-18 / smin (quadratic convergence).
    """
    conv, ct, st, nit = _nb_branch_root(alpha, rho, c, Q0, qc, qs, lo, hi, arc, 1.0)
    return conv and (lo - 1e-9 <= ct <= hi + 1e-9) and st * arc > 0, ct, st, nit


@_njit
def _nb_branch_root(alpha, rho, c, Q0, qc, qs, lo, hi, arc, sig):
    """Newton's method on ``phi_sig(tau) = alpha + rho cos tau - sig c sqrt(Q(tau))`` started on arc ``arc``.

    Start: the middle of ``[lo, hi]`` (an interval of ``cos tau`` holding the
    root, inside [-1, 1]) or, when that is wider than 1e-7, one Newton step on
    ``rho x + alpha - sig c sqrt(Q(x))`` in ``x = cos tau`` from the middle
    (clipped to the interval; usually within 1e-9 of the root, so that one step
    in tau is enough); then Newton steps in tau (:func:`_nb_newton`) until one
    is below ``FAST_STEP``.  Returns ``(converged, cos tau, sin tau,
    iterations)``; the caller decides what the root proves.
    """
    cs = 0.5 * (lo + hi)
    if hi - lo > 1e-7:  # a wide interval: one Newton step in x = cos tau first
        sx = math.sqrt(1.0 - cs * cs)
        sQ = math.sqrt(max(Q0 + qc * cs + qs * arc * sx, 1e-300))
        # g(x) = rho x + alpha - sig c sqrt(Q(x)), Q(x) = Q0 + qc x + qs arc sqrt(1 - x^2);
        # x - g / g' with g' = rho - sig c (qc - qs arc x / sx) / (2 sQ), times 2 sQ sx
        sc = sig * c
        den = 2.0 * sQ * sx * rho - sc * (qc * sx - qs * arc * cs)
        if den != 0.0:
            cs = min(max(cs - 2.0 * sQ * sx * (rho * cs + alpha - sc * sQ) / den, lo), hi)
    return _nb_branch_newton(alpha, rho, c, Q0, qc, qs, sig, cs, arc * math.sqrt(1.0 - cs * cs))


@_njit
def _nb_line_count(alpha, rho, c, Q0, qc, qs):
    # long: the discriminant of a quartic is 16 monomials, written out once
    """Number of lines through the target, from the discriminant: 0, 2, 4, or -1 when not certain.

    Returns ``(n, a, b, q, d, e, turn, E)``: the count, the scaled quartic
    ``a t^4 + b t^3 + q t^2 + d t + e``, the quarter turn ``turn`` (0, 1,
    2, 3: ``tau0`` = 0, pi, pi / 2, -pi / 2; :func:`_nb_turn_cs`) and the
    bound E on the error of each scaled coefficient.

    The lines are the real roots of ``F(tau) = u^2 - c^2 Q = K0 + K1 cos tau +
    K2 sin tau + K3 cos 2 tau`` (:mod:`ntheo_pin.solve.exact`; F > 0 where
    Q < 0, so every real root is a line).  Turned by a quarter turn ``tau0``
    (the one of the largest ``|F(tau0 + pi)|``) and written in
    ``t = tan((tau - tau0) / 2)``, ``(1 + t^2)^2 F`` is the real quartic
    ``(K0 - L1 + L3) t^4 + 2 L2 t^3 + (2 K0 - 6 L3) t^2 + 2 L2 t + K0 + L1 + L3``
    (``L`` the turned ``K``), whose leading coefficient ``F(tau0 + pi)`` is not
    zero: its real roots are the lines, one to one.  Discriminant ``D < 0``: two
    real roots; ``D > 0``: four (when ``8 a c - 3 b^2 < 0`` and ``64 a^3 e -
    16 a^2 c^2 + 16 a b^2 c - 16 a^2 b d - 3 b^4 < 0``) or none.  The sign of D
    is trusted only beyond a bound on its rounding: coefficients scaled to
    ``max = 1``, each with an absolute error below ``E`` (16 ulps of the size
    of the terms of F), D moves by less than ``1069 (7 E + 40 eps)`` (1069:
    the sum of the magnitudes of D's integer coefficients).  Near a double root
    (the edge of the reachable region, or ``c`` near 0 where the two branches'
    roots pair up) the bound is not met: -1.
    """
    K3 = 0.5 * rho * rho
    cc = c * c
    K0 = alpha * alpha + K3 - cc * Q0
    K1 = 2.0 * alpha * rho - cc * qc
    K2 = -cc * qs
    L1, L2, L3 = K1, K2, K3
    best = abs(K0 - K1 + K3)
    turn = 0
    for r in range(1, 4):
        M1, M2, M3 = (-K1, -K2, K3) if r == 1 else ((K2, -K1, -K3) if r == 2 else (-K2, K1, -K3))
        v = abs(K0 - M1 + M3)
        if v > best:
            best, L1, L2, L3, turn = v, M1, M2, M3, r
    a, b, q, d, e = K0 - L1 + L3, 2.0 * L2, 2.0 * K0 - 6.0 * L3, 2.0 * L2, K0 + L1 + L3
    S = max(abs(a), abs(b), abs(q), abs(e))
    if not (S > 0 and math.isfinite(S)):
        return -1, a, b, q, d, e, turn, 1.0
    iS = 1.0 / S
    a, b, q, d, e = a * iS, b * iS, q * iS, d * iS, e * iS
    aa, bb, qq, dd, ee = a * a, b * b, q * q, d * d, e * e
    D = (256.0 * aa * a * ee * e - 192.0 * aa * b * d * ee - 128.0 * aa * qq * ee + 144.0 * aa * q * dd * e
         - 27.0 * aa * dd * dd + 144.0 * a * bb * q * ee - 6.0 * a * bb * dd * e - 80.0 * a * b * qq * d * e
         + 18.0 * a * b * q * dd * d + 16.0 * a * qq * qq * e - 4.0 * a * qq * q * dd - 27.0 * bb * bb * ee
         + 18.0 * bb * b * q * d * e - 4.0 * bb * b * dd * d - 4.0 * bb * qq * q * e + bb * qq * dd)
    E = 16.0 * EPS * (alpha * alpha + rho * rho + 2.0 * abs(alpha) * rho
                      + cc * (abs(Q0) + abs(qc) + abs(qs))) * iS
    if not abs(D) > 1069.0 * (7.0 * E + 40.0 * EPS):
        return -1, a, b, q, d, e, turn, 1.0
    if D < 0:
        return 2, a, b, q, d, e, turn, E
    P = 8.0 * a * q - 3.0 * bb
    R = 64.0 * aa * a * e - 16.0 * aa * qq + 16.0 * a * bb * q - 16.0 * aa * b * d - 3.0 * bb * bb
    return (4 if (P < 0 and R < 0) else 0), a, b, q, d, e, turn, E


@_njit
def _nb_turn_cs(turn, ct, st, back):
    """``(cos, sin)`` of ``tau - tau0`` (``back`` False) or ``tau' + tau0`` (True); ``tau0`` of ``turn``."""
    if turn == 0:
        return ct, st
    if turn == 1:
        return -ct, -st
    if (turn == 2) != back:  # tau - pi / 2, or tau' - pi / 2
        return st, -ct
    return -st, ct


@_njit
def _nb_poly_root(a, b, q, d, e, t):
    """Newton's method on the polynomial ``a t^4 + b t^3 + q t^2 + d t + e`` (``a = 0``: a cubic) from t.

    Stops one step after a step below ``1e-8 (1 + |t|)`` (quadratic
    convergence).  Returns ``(ok, t, iterations)``.
    """
    nit = 0
    last = False
    for _ in range(NEWTON_MAX):
        nit += 1
        p = (((a * t + b) * t + q) * t + d) * t + e
        dp = ((4.0 * a * t + 3.0 * b) * t + 2.0 * q) * t + d
        if not (dp != 0.0 and math.isfinite(dp)):
            return False, t, nit
        h = p / dp
        t -= h
        if last:
            return True, t, nit
        last = abs(h) <= 1e-8 * (1.0 + abs(t))
    return False, t, nit


@_njit
def _nb_cubic_real(a, b, c, d):
    """The real roots of ``a t^3 + b t^2 + c t + d`` (a != 0) in closed form: ``(n, t0, t1, t2)``, t0 the largest.

    Depressed cubic ``y^3 + p y + r`` (``t = y - b / (3 a)``): where ``(r / 2)^2 +
    (p / 3)^3 > 0`` one real root (n = 1) by Cardano's formula in its
    cancellation-free form, else three (n = 3) by the trigonometric form.
    Unpolished.
    """
    B, C, D = b / a, c / a, d / a
    B3 = B / 3.0
    p = C - B * B3
    r = (2.0 * B3 * B3 - C) * B3 + D
    h = 0.25 * r * r + p * p * p / 27.0
    if h > 0:
        A = -math.copysign(np.cbrt(0.5 * abs(r) + math.sqrt(h)), r)
        y = A - p / (3.0 * A) if A != 0.0 else 0.0
        return 1, y - B3, 0.0, 0.0
    if p < 0:
        m = math.sqrt(-p / 3.0)
        ph = math.acos(min(max(-0.5 * r / (m * m * m), -1.0), 1.0)) / 3.0
        w = 2.0 * math.pi / 3.0
        return 3, 2.0 * m * math.cos(ph) - B3, 2.0 * m * math.cos(ph - w) - B3, 2.0 * m * math.cos(ph + w) - B3
    return 3, -B3, -B3, -B3  # p = r = 0: a triple root


@_njit
def _nb_cubic_root(a, b, c, d):
    """The largest real root of ``a t^3 + b t^2 + c t + d`` (a != 0) (:func:`_nb_cubic_real`), polished by
    Newton's method on the cubic (:func:`_nb_poly_root`): ``(ok, t, iterations)``."""
    _, y, _, _ = _nb_cubic_real(a, b, c, d)
    return _nb_poly_root(0.0, a, b, c, d, y)

@_njit
def _nb_quartic_real(a, b, q, d, e):
    """The real roots of ``a t^4 + b t^3 + q t^2 + d t + e`` (a != 0) by Ferrari's method in real numbers.

    Depressed (``t = y - b / (4 a)``): ``y^4 + p y^2 + r1 y + r0``; with m the
    largest real root of the resolvent cubic ``m^3 - (p / 2) m^2 - r0 m + p r0 / 2
    - r1^2 / 8`` (:func:`_nb_cubic_root`; m > p / 2), ``s = sqrt(2 m - p)``,
    ``(y^2 + m)^2 = (s y - r1 / (2 s))^2``: the quadratics ``y^2 -+ s y + m +-
    r1 / (2 s)``, each solved without cancellation; where ``2 m - p`` vanishes
    (``r1`` = 0: biquadratic) ``y^2`` from its quadratic.  Returns ``(n, t0, t1, t2,
    t3)``, the n real roots first; n = -1 where the method breaks down (then no
    answer).  Accurate to a few ulps of the coefficients' scale divided by the
    derivative at the root, not better: the caller polishes.
    """
    B, C, D, E = b / a, q / a, d / a, e / a
    sh = 0.25 * B
    sh2 = sh * sh
    p = C - 6.0 * sh2
    r1 = D - 2.0 * C * sh + 8.0 * sh2 * sh
    r0 = E - D * sh + C * sh2 - 3.0 * sh2 * sh2
    ok, m, _ = _nb_cubic_root(1.0, -0.5 * p, -r0, 0.5 * p * r0 - 0.125 * r1 * r1)
    s2 = 2.0 * m - p
    if not ok:
        return -1, 0.0, 0.0, 0.0, 0.0
    if not s2 > 1e-12 * (abs(p) + abs(m)):  # (nearly) biquadratic, r1 ~ 0: y^2 from a quadratic
        disc = p * p - 4.0 * r0
        if disc < 0:
            return 0, 0.0, 0.0, 0.0, 0.0
        z1 = -0.5 * (p + math.copysign(math.sqrt(disc), p))
        z2 = r0 / z1 if z1 != 0.0 else 0.0
        n = 0
        t0, t1, t2, t3 = 0.0, 0.0, 0.0, 0.0
        for z in (z1, z2):
            if z >= 0:
                y = math.sqrt(z)
                if n == 0:
                    t0, t1 = y - sh, -y - sh
                else:
                    t2, t3 = y - sh, -y - sh
                n += 2
        return n, t0, t1, t2, t3
    sr = math.sqrt(s2)
    h = r1 / (2.0 * sr)
    n = 0
    t0, t1, t2, t3 = 0.0, 0.0, 0.0, 0.0
    for sg in (1.0, -1.0):  # y^2 - sg s y + (m + sg h) = 0
        bq, cq = -sg * sr, m + sg * h
        disc = bq * bq - 4.0 * cq
        if disc < 0:
            continue
        y1 = -0.5 * (bq + math.copysign(math.sqrt(disc), bq))
        if y1 == 0.0:
            return -1, 0.0, 0.0, 0.0, 0.0
        ya, yb = y1 - sh, cq / y1 - sh
        if n == 0:
            t0, t1 = ya, yb
        else:
            t2, t3 = ya, yb
        n += 2
    return n, t0, t1, t2, t3


@_njit
def _nb_pair_off_axis(a, b, c, t):
    """True when the quadratic left by deflating ``a t'^3 + b t'^2 + c t' + d`` by its root ``t`` has its
    complex pair ``x +- i y`` off the real axis: ``y >= NEAR_REAL (1 + x^2)``."""
    b2 = b + a * t
    q2 = c + b2 * t
    disc = b2 * b2 - 4.0 * a * q2
    x = -0.5 * b2 / a
    return disc < 0 and -disc >= 4.0 * a * a * (NEAR_REAL * (1.0 + x * x)) ** 2


@_njit
def _nb_count_lines(prm, alpha, rho, c, Q0, qc, qs, Qa, cph, sph, qp0, qp1, qp2, m0, m1, m2, e0, e1, e2,
                    cand):
    # long: the counted quartic's real roots, each polished and put on its branch
    """Every line through a target, complete by the count of :func:`_nb_line_count`.

    The real roots of the quartic of :func:`_nb_line_count` (in ``t``) in
    closed form (:func:`_nb_quartic_real`), as many as counted, each polished
    by two Newton steps on the quartic.  Each root (a value of tau) then takes
    its branch ``sigma = sign(u c)`` (``u = sigma c sqrt(Q)`` at a root; Q > 0
    required: a root of F, not of the clipped square root).  Where the root's
    error bound (the last step, coefficient errors and rounding over ``|P'|``)
    is above 1e-13 rad, it is polished by Newton on the unsquared
    ``phi_sigma`` (:func:`_nb_newton`, stopped as in :func:`_nb_front_root`).
    The roots must be pairwise more than 1e-6 rad apart (chord; each is within
    ~1e-13 rad of its root): then they are the count's distinct roots, so
    every line.  With two lines, the complex pair left by deflating the quartic
    by both must lie off the real axis (:func:`_nb_pair_off_axis`): nearer,
    the target is at the edge of the reachable region, where the quartic path
    accepts lines that pass within the residual tolerance.  Returns the number of lines
    (rows ``cand[:n]`` as in :func:`_nb_fast_lines`), or -1 (not certified:
    use the quartic path).
    """
    m, a, b, q, d, e, turn, E = _nb_line_count(alpha, rho, c, Q0, qc, qs)
    if m <= 0:
        return -1
    nr, r0, r1, r2, r3 = _nb_quartic_real(a, b, q, d, e)
    if nr != m:
        return -1
    ts = (r0, r1, r2, r3)
    Qmax = Q0 + Qa
    tfirst = 0.0
    qtol = 1e-12 * max(Qmax, 0.0)
    for i in range(m):
        t = ts[i]
        # two Newton steps on the quartic (the closed form's rounding) and the error bound of t
        # they leave: coefficients off by E each, evaluation rounding, |coef| <= 1
        h, dp = 0.0, 0.0
        for _ in range(2):
            p = (((a * t + b) * t + q) * t + d) * t + e
            dp = ((4.0 * a * t + 3.0 * b) * t + 2.0 * q) * t + d
            if not dp != 0.0:
                return -1
            h = p / dp
            t -= h
        if m == 2 and i == 0:
            tfirst = t
        elif m == 2 and not _nb_pair_off_axis(a, b + a * tfirst, q + (b + a * tfirst) * tfirst, t):
            return -1  # the other two roots nearly real: lines within tolerance may exist there
        at = abs(t)
        tsum = (((at + 1.0) * at + 1.0) * at + 1.0) * at + 1.0  # sum of |t|^k, k = 0..4
        tt = 1.0 + t * t
        w = 1.0 / tt
        ct, st = _nb_turn_cs(turn, (1.0 - t * t) * w, 2.0 * t * w, True)
        if not Q0 + qc * ct + qs * st > qtol:
            return -1
        sig = 1.0 if (alpha + rho * ct) * c >= 0 else -1.0
        nit = 2
        # tau within 2 dt / (1 + t^2) of the root: below 1e-13, the root as it is; else
        # Newton on the unsquared phi_sigma (the squared equation may have lost digits)
        if not (abs(h) <= 1e-9 * (1.0 + at) and (E + 8.0 * EPS) * tsum <= 5e-14 * tt * abs(dp)):
            conv, ct, st, n_ = _nb_branch_newton(alpha, rho, c, Q0, qc, qs, sig, ct, st)
            nit += n_
            if not (conv and Q0 + qc * ct + qs * st > qtol):
                return -1
        for j in range(i):
            if (cand[j, 6] - ct) ** 2 + (cand[j, 7] - st) ** 2 < 1e-12:
                return -1
        s_, c1, s1, X, Y = _nb_line(prm, sig, ct, st, Q0, qc, qs, cph, sph, qp0, qp1, qp2, m0, m1, m2,
                                    e0, e1, e2)
        cand[i, 0], cand[i, 1], cand[i, 2], cand[i, 3], cand[i, 4], cand[i, 5] = s_, c1, s1, X, Y, nit
        cand[i, 6], cand[i, 7] = ct, st
    return m


@_njit
def _nb_fast_lines(prm, t0, t1, t2, singular_tol, cand, hint):
    """Certified quartic-free lines through one target; ``(False, ...)`` -> use the general path.

    ``hint`` 0 skips the certificates of the usual and the two-branch cases
    (known to fail: :func:`_nb_fast_one`) for the count of :func:`_nb_count_lines`;
    -1: every path.
    Returns ``(ok, ncand, nsig, axis_distance, n_lines)``; rows ``cand[:ncand]`` hold
    ``s (= range k), cos t1, sin t1, X, Y, iterations`` with
    ``theta2 = atan2(Y, X)``.  ``nsig = 1``: only the sigma = +1 lines (both
    front; the two sigma = -1 lines are certified to be behind the laser), by
    :func:`_nb_front_cert` and :func:`_nb_front_root`.

    ``nsig = 2`` (``sqrt(Qmin) <= |b|``, a target near the instrument): with
    ``Qmin = min Q > 0`` every root of F has ``|u| <= M = |c| sqrt(max Q)``,
    i.e. ``cos(tau)`` in ``[C0 - dl, C0 + dl]`` (``C0 = -alpha / rho``,
    ``dl = M / rho``).  When that interval stays inside (-1, 1) the roots lie on
    two disjoint arcs (sin tau > 0 and < 0) with ``|sin tau| >= smin``, and when
    ``rho smin > 2 |c| max|Q'| / (2 sqrt(Qmin))`` each branch function is
    strictly monotone on each arc and changes sign across it: exactly one root
    per branch per arc, four lines in all, found by Newton from the arc centre
    without the quartic (stopped as in :func:`_nb_front_root`).
    Any doubt (a Newton iterate leaving its arc, a failed residual check, no
    front solution on the face) returns False.
    """
    size, c, b = prm[18], prm[19], prm[21]
    (adn, dist, rho, alpha, cph, sph, Q0, qc, qs, qp0, qp1, qp2, m0, m1, m2, e0, e1,
     e2) = _nb_reduce(prm, t0, t1, t2)
    if adn <= singular_tol * max(dist, size) or not rho > 0:
        return False, 0, 0, 0.0, 0
    case, lo, hi, hm, Qa, sQmin, sQmax, nlines = 0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0
    if hint != 0:  # hint 0: :func:`_nb_fast_one` found no certificate (or its roots failed): count at once
        case, lo, hi, hm, Qa, sQmin, sQmax, nlines = _nb_front_cert(alpha, rho, c, b, Q0, qc, qs)
    if case == 1 or case == 3:
        done = True
        for i in range(2):
            okr, ct, st, nit = _nb_front_root(alpha, rho, c, Q0, qc, qs, lo, hi, 1.0 if i == 0 else -1.0)
            if not okr:
                done = False
                break
            s, c1, s1, X, Y = _nb_line(prm, 1.0, ct, st, Q0, qc, qs, cph, sph, qp0, qp1, qp2, m0, m1,
                                       m2, e0, e1, e2)
            cand[i, 0], cand[i, 1], cand[i, 2], cand[i, 3], cand[i, 4], cand[i, 5] = s, c1, s1, X, Y, nit
        if done:
            return True, 2, 1, adn, nlines
    elif case == 2 and _nb_two_branch_lines(prm, alpha, rho, c, Q0, qc, qs, Qa, cph, sph, qp0, qp1, qp2,
                                            m0, m1, m2, e0, e1, e2, cand):
        return True, 4, 2, adn, 4
    n = _nb_count_lines(prm, alpha, rho, c, Q0, qc, qs, math.sqrt(qc * qc + qs * qs), cph, sph, qp0, qp1,
                        qp2, m0, m1, m2, e0, e1, e2, cand)
    if n < 0:
        return False, 0, 0, 0.0, 0
    return True, n, 2, adn, n


@_njit
def _nb_two_branch_lines(prm, alpha, rho, c, Q0, qc, qs, Qa, cph, sph, qp0, qp1, qp2, m0, m1, m2, e0, e1,
                         e2, cand):
    """The four lines of the two-branch case of :func:`_nb_fast_lines` into ``cand[:4]``; False: not certified."""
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
            conv, ct, st, nit = _nb_arc_root(alpha, rho, c, Q0, qc, qs, C0, sc, arc, sig)
            if not conv:
                return False
            slack = 1e-9
            if not (lo_c - slack <= ct <= hi_c + slack) or st * arc <= 0:
                return False
            s, c1, s1, X, Y = _nb_line(prm, sig, ct, st, Q0, qc, qs, cph, sph, qp0, qp1, qp2, m0, m1,
                                       m2, e0, e1, e2)
            cand[i, 0], cand[i, 1], cand[i, 2], cand[i, 3], cand[i, 4], cand[i, 5] = s, c1, s1, X, Y, nit
            i += 1
    return True


@_njit
def _nb_fast_face(prm, t0, t1, t2, face, residual_tol, singular_tol, th, res, k, it, code, ad, nl,
                  nf, gap, n, cand, hint):
    """Face selection on the certified fast path (:func:`_nb_fast_lines`); False -> general path."""
    okf, ncand, nsig, adn, nlines = _nb_fast_lines(prm, t0, t1, t2, singular_tol, cand, hint)
    if not okf:
        return False
    size = prm[18]
    nfront = 0
    cnt = 0
    j = -1
    for i in range(ncand):
        if cand[i, 0] > 0:
            nfront += 1
            if _nb_face(prm, cand[i, 3], cand[i, 4]) == face:
                cnt += 1
                if j < 0:
                    j = i
    if cnt == 0:
        return _nb_fast_unreachable(prm, t0, t1, t2, face, residual_tol, ncand, cand, th, res, k, it, code,
                                    ad, nl, nf, gap, n, adn, nlines, nfront)
    if cnt > 1:
        _, _, ec1, es1, ec2, es2 = _nb_estimate_cs(prm, t0, t1, t2, face)
        best = np.inf
        for i in range(ncand):
            if cand[i, 0] > 0 and _nb_face(prm, cand[i, 3], cand[i, 4]) == face:
                dd = _nb_pick_key(ec1, es1, ec2, es2, cand[i, 1], cand[i, 2], cand[i, 3], cand[i, 4])
                if dd < best:
                    best = dd
                    j = i
    c1, s1, X, Y = cand[j, 1], cand[j, 2], cand[j, 3], cand[j, 4]
    r2 = math.sqrt(X * X + Y * Y)
    if not r2 > 0:
        return False
    kk, rr = _nb_check(prm, t0, t1, t2, c1, s1, X / r2, Y / r2)
    if not rr <= residual_tol * max(abs(kk), size) or abs(kk) <= residual_tol * size:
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
        gap[n] = abs(atan2(c1 * cand[bi, 2] - s1 * cand[bi, 1],
                                c1 * cand[bi, 1] + s1 * cand[bi, 2]))
    else:
        gap[n] = math.pi
    th[n, 0], th[n, 1] = atan2(s1, c1), atan2(Y, X)
    res[n], k[n], it[n], code[n], ad[n], nl[n] = rr, kk, int(cand[j, 5]), OK_CODE, adn, nlines
    nf[n] = nfront if nsig == 2 else 2
    return True


@_njit
def _nb_fast_unreachable(prm, t0, t1, t2, face, residual_tol, ncand, cand, th, res, k, it, code, ad, nl, nf,
                         gap, n, adn, nlines, nfront):
    """Row n for a target whose certified lines ``cand[:ncand]`` have no front solution on ``face``.

    What :func:`_nb_face_general` writes then (as :func:`_nb_fast_none` for
    the usual case): ``unreachable``, the orthogonal estimate with its residual
    and range, 0 iterations, gap pi.  Every line must pass the general path's
    residual check and every front line lie clearly off the face boundary
    (``|A X + B Y| > 1e-9 |(X, Y)|``), else False (the general path decides).
    """
    size = prm[18]
    for i in range(ncand):
        X, Y = cand[i, 3], cand[i, 4]
        r2 = X * X + Y * Y
        if not r2 > 0:
            return False
        g = prm[30] * X + prm[31] * Y
        if cand[i, 0] > 0 and not g * g > 1e-18 * r2:
            return False
        r = math.sqrt(r2)
        kk, rr = _nb_check(prm, t0, t1, t2, cand[i, 1], cand[i, 2], X / r, Y / r)
        if not rr <= residual_tol * max(abs(kk), size) or abs(kk) <= residual_tol * size:
            return False
        if (kk > 0) != (cand[i, 0] > 0):
            return False
    g1, g2 = _nb_estimate(prm, t0, t1, t2, face)
    kk, rr = _nb_check(prm, t0, t1, t2, math.cos(g1), math.sin(g1), math.cos(g2), math.sin(g2))
    th[n, 0], th[n, 1] = g1, g2
    res[n], k[n], it[n], code[n] = rr, kk, 0, UNREACHABLE_CODE
    ad[n], nl[n], nf[n], gap[n] = adn, nlines, nfront, math.pi
    return True


@_njit
def _nb_arc_root(alpha, rho, c, Q0, qc, qs, C0, sc, arc, sig):
    """Certified Newton root of ``phi_sig`` on one arc (as :func:`_nb_fast_lines`): ``(ok, ct, st, nit)``."""
    Qm = max(Q0 + qc * C0 + qs * arc * sc, 0.0)
    cs = min(max(C0 + sig * c * math.sqrt(Qm) / rho, -1.0), 1.0)
    return _nb_branch_newton(alpha, rho, c, Q0, qc, qs, sig, cs, arc * math.sqrt(1.0 - cs * cs))


@_njit
def _nb_fast_one(prm, t0, t1, t2, face, residual_tol, singular_tol):
    # long: the certified fast path fused into straight-line code (two arcs unrolled, no scratch)
    """The usual case of :func:`_nb_fast_face` as straight-line code, in scalars.

    Returns ``(ok, theta1, theta2, residual, range, iterations, axis distance,
    root gap, n_lines, code)``; ``n_front`` 2; code ok, or unreachable when both
    front lines are on the other face (:func:`_nb_fast_none`).  ok False
    -> :func:`_nb_face_general`, with ``code`` the hint of :func:`_nb_fast_lines`
    (0: no certificate, or its roots failed: count the lines at once; -1: all
    paths).  Scalars only: no arrays cross the call.

    Same arithmetic in the same order and the same certificates as
    :func:`_nb_fast_lines` + :func:`_nb_fast_face` (so bit-identical output),
    restricted to ``nsig = 1`` (only the two sigma = +1 lines, one per arc, are
    in front): the two arcs are unrolled and no candidate array is used.
    """
    size, c, b = prm[18], prm[19], prm[21]
    bad = (False, 0.0, 0.0, 0.0, 0.0, 0, 0.0, 0.0, 0, -1)
    count = (False, 0.0, 0.0, 0.0, 0.0, 0, 0.0, 0.0, 0, 0)  # the hint: count the lines
    (adn, dist, rho, alpha, cph, sph, Q0, qc, qs, qp0, qp1, qp2, m0, m1, m2, e0, e1,
     e2) = _nb_reduce(prm, t0, t1, t2)
    if adn <= singular_tol * max(dist, size) or not rho > 0:
        return bad
    case, lo, hi, hm, Qa, sQmin, sQmax, nlines = _nb_front_cert(alpha, rho, c, b, Q0, qc, qs)
    if case == 2:
        return bad  # sigma = -1 lines may be in front: the general fast path
    if case != 1 and case != 3:
        return count
    okA, ctA, stA, nA = _nb_front_root(alpha, rho, c, Q0, qc, qs, lo, hi, 1.0)
    if not okA:
        return count
    okB, ctB, stB, nB = _nb_front_root(alpha, rho, c, Q0, qc, qs, lo, hi, -1.0)
    if not okB:
        return count
    sA, c1A, s1A, XA, YA = _nb_line(prm, 1.0, ctA, stA, Q0, qc, qs, cph, sph, qp0, qp1, qp2,
                                    m0, m1, m2, e0, e1, e2)
    sB, c1B, s1B, XB, YB = _nb_line(prm, 1.0, ctB, stB, Q0, qc, qs, cph, sph, qp0, qp1, qp2,
                                    m0, m1, m2, e0, e1, e2)
    fA = sA > 0 and _nb_face(prm, XA, YA) == face
    fB = sB > 0 and _nb_face(prm, XB, YB) == face
    if fA and fB:  # two on the face: the one nearest the orthogonal estimate (A on a tie)
        _, _, ec1, es1, ec2, es2 = _nb_estimate_cs(prm, t0, t1, t2, face)
        useA = not (_nb_pick_key(ec1, es1, ec2, es2, c1B, s1B, XB, YB)
                    < _nb_pick_key(ec1, es1, ec2, es2, c1A, s1A, XA, YA))
    elif fA or fB:
        useA = fA
    else:  # both front lines on the other face: unreachable on this one, as the general path says
        return _nb_fast_none(prm, t0, t1, t2, face, residual_tol, adn, nlines, c1A, s1A, XA, YA, c1B, s1B,
                             XB, YB)
    if useA:
        c1, s1, X, Y, nit, oth, oc, osn = c1A, s1A, XA, YA, nA, sB > 0, c1B, s1B
    else:
        c1, s1, X, Y, nit, oth, oc, osn = c1B, s1B, XB, YB, nB, sA > 0, c1A, s1A
    r2 = math.sqrt(X * X + Y * Y)
    if not r2 > 0:
        return bad
    kk, rr = _nb_check(prm, t0, t1, t2, c1, s1, X / r2, Y / r2)
    if not rr <= residual_tol * max(abs(kk), size) or abs(kk) <= residual_tol * size:
        return bad
    g = abs(atan2(c1 * osn - s1 * oc, c1 * oc + s1 * osn)) if oth else math.pi
    return True, atan2(s1, c1), atan2(Y, X), rr, kk, nit, adn, g, nlines, OK_CODE


@_njit
def _nb_fast_none(prm, t0, t1, t2, face, residual_tol, adn, nlines, c1A, s1A, XA, YA, c1B, s1B, XB, YB):
    """The row of a target whose two certified front lines A, B are both off ``face``.

    What :func:`_nb_face_general` writes when no front line is on the face:
    ``unreachable``, the orthogonal estimate with its residual and range, 0
    iterations, gap pi; as a tuple of :func:`_nb_fast_one` (``n_front`` 2).
    Both lines must pass the general path's residual check and lie clearly off
    the face boundary (``|A X + B Y| > 1e-9 |(X, Y)|``), else ``bad``.
    """
    size = prm[18]
    bad = (False, 0.0, 0.0, 0.0, 0.0, 0, 0.0, 0.0, 0, 0)
    for c1, s1, X, Y in ((c1A, s1A, XA, YA), (c1B, s1B, XB, YB)):
        r2 = X * X + Y * Y
        g = prm[30] * X + prm[31] * Y
        if not (r2 > 0 and g * g > 1e-18 * r2):
            return bad
        r = math.sqrt(r2)
        kk, rr = _nb_check(prm, t0, t1, t2, c1, s1, X / r, Y / r)
        if not rr <= residual_tol * max(abs(kk), size) or abs(kk) <= residual_tol * size:
            return bad
    g1, g2 = _nb_estimate(prm, t0, t1, t2, face)
    kk, rr = _nb_check(prm, t0, t1, t2, math.cos(g1), math.sin(g1), math.cos(g2), math.sin(g2))
    return True, g1, g2, rr, kk, 0, adn, math.pi, nlines, UNREACHABLE_CODE


@_njit
def _nb_face_general(prm, tn, face, residual_tol, singular_tol, th, res, k, it, code, ad, nl, nf, gap,
                     n, fast, hint, z, bt1, bt2, bk, br, bv, bi, cand):
    # long: face selection over the candidate slots of the quartic path, step for step as select_numpy
    """Face ``face`` solution of target ``tn`` (centred) into row n: fast path, else the quartic path.

    ``hint``: that of :func:`_nb_fast_lines` (-1 when unknown).
    """
    if fast and _nb_fast_face(prm, tn[0], tn[1], tn[2], face, residual_tol, singular_tol,
                              th, res, k, it, code, ad, nl, nf, gap, n, cand, hint):
        return
    a, sg = _nb_solve_one(prm, tn, residual_tol, singular_tol, bt1, bt2, bk, br, bv, bi, z)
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
                if _nb_face(prm, math.cos(bt2[i]), math.sin(bt2[i])) == face:
                    cnt += 1
                    if j < 0:
                        j = i
    if cnt > 1:
        e1, e2 = _nb_estimate(prm, tn[0], tn[1], tn[2], face)
        best = np.inf
        for i in range(8):
            if bv[i] and bk[i] > 0 and _nb_face(prm, math.cos(bt2[i]), math.sin(bt2[i])) == face:
                d1, d2 = _nb_wrap(bt1[i] - e1), _nb_wrap(bt2[i] - e2)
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
        e1, e2 = _nb_estimate(prm, tn[0], tn[1], tn[2], face)
        th[n, 0], th[n, 1] = e1, e2
        k[n], res[n] = _nb_check(prm, tn[0], tn[1], tn[2], math.cos(e1), math.sin(e1),
                                math.cos(e2), math.sin(e2))
        it[n] = 0
        code[n] = SINGULAR_CODE if sg else UNREACHABLE_CODE
        gap[n] = math.pi


@_njit
def _nb_face_range(prm, T, shift, face, residual_tol, singular_tol, th, res, k, it, code, ad, nl, nf,
                   gap, fast, lo, hi):
    """Face 1/2 solution of targets ``T[lo:hi] - shift`` (shift: the centre, so no shifted copy)."""
    z = np.empty(4, np.complex128)
    tn = np.empty(3)
    bt1, bt2, bk, br = np.empty(8), np.empty(8), np.empty(8), np.empty(8)
    bv, bi = np.empty(8, np.bool_), np.empty(8, np.int64)
    cand = np.empty((4, 8))
    for n in range(lo, hi):
        tn[0], tn[1], tn[2] = T[n, 0] - shift[0], T[n, 1] - shift[1], T[n, 2] - shift[2]
        hint = -1
        if fast:
            ok, a1, a2, rr, kk, nit, adn, g, nlines, cd = _nb_fast_one(prm, tn[0], tn[1], tn[2], face,
                                                                       residual_tol, singular_tol)
            if ok:  # both sigma = +1 lines in front: n_front 2
                th[n, 0], th[n, 1], res[n], k[n], it[n], code[n], ad[n], nl[n], nf[n], gap[n] = (
                    a1, a2, rr, kk, nit, cd, adn, nlines, 2, g)
                continue
            hint = cd
        _nb_face_general(prm, tn, face, residual_tol, singular_tol, th, res, k, it, code, ad, nl, nf,
                         gap, n, fast, hint, z, bt1, bt2, bk, br, bv, bi, cand)


@_njit
def _nb_face_serial(prm, T, shift, face, residual_tol, singular_tol, th, fl, ints, fast):
    """Face kernel on every target; ``fl`` (4, N): residual, range, axis distance, gap;
    ``ints`` (4, N): iterations, code, n_lines, n_front."""
    _nb_face_range(prm, T, shift, face, residual_tol, singular_tol, th, fl[0], fl[1], ints[0], ints[1],
                   fl[2], ints[2], ints[3], fl[3], fast, 0, T.shape[0])


#: Targets per parallel task.  Fixed, so that every target is solved by the same
#: code whatever the number of threads: results are bit-identical for any count.
PAR_CHUNK = 2048

_njit_par = numba.njit(cache=True, nogil=True, error_model="numpy", parallel=True)


@_njit_par
def _nb_face_parallel(prm, T, shift, face, residual_tol, singular_tol, th, fl, ints, fast):
    """:func:`_nb_face_serial` over fixed chunks of :data:`PAR_CHUNK` targets in parallel."""
    N = T.shape[0]
    for ci in numba.prange((N + PAR_CHUNK - 1) // PAR_CHUNK):
        _nb_face_range(prm, T, shift, face, residual_tol, singular_tol, th, fl[0], fl[1], ints[0], ints[1],
                       fl[2], ints[2], ints[3], fl[3], fast, ci * PAR_CHUNK, min(N, ci * PAR_CHUNK + PAR_CHUNK))


# --------------------------------------------------------------------------- all lines
@_njit
def _nb_lines_one(prm, tn, residual_tol, singular_tol, fast, t1, t2, k, res, val, it, gap, z, cand):
    # long: certified fast lines with their checks, else the quartic path, then the gaps
    """Every line through target ``tn`` (centred) into 8 candidate slots; ``(axis distance, singular, n_lines)``."""
    size = prm[18]
    done = False
    adn, sing, nl = 0.0, False, 0
    if fast:
        okf, ncand, nsig, adf, nlf = _nb_fast_lines(prm, tn[0], tn[1], tn[2], singular_tol, cand, -1)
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
                kk, rr = _nb_check(prm, tn[0], tn[1], tn[2], c1, s1, X / r2, Y / r2)
                if not rr <= residual_tol * max(abs(kk), size) or abs(kk) <= residual_tol * size:
                    done = False
                    break
                t1[i], t2[i] = atan2(s1, c1), atan2(Y, X)
                k[i], res[i], val[i], it[i] = kk, rr, True, int(cand[i, 5])
            if done:
                adn, sing, nl = adf, False, nlf
    if not done:
        adn, sing = _nb_solve_one(prm, tn, residual_tol, singular_tol, t1, t2, k, res, val, it, z)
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


@_njit
def _nb_lines_range(prm, T, residual_tol, singular_tol, t1, t2, k, res, val, it, ad, sing, gap, nl,
                    fast, lo, hi):
    z = np.empty(4, np.complex128)
    cand = np.empty((4, 8))
    for n in range(lo, hi):
        ad[n], sing[n], nl[n] = _nb_lines_one(prm, T[n], residual_tol, singular_tol, fast, t1[n], t2[n],
                                              k[n], res[n], val[n], it[n], gap[n], z, cand)


@_njit
def _nb_all_fast(prm, t0, t1, t2, residual_tol, singular_tol):
    # long: the certified two-line case of face "all" as straight-line code (both arcs unrolled)
    """The usual case of face "all" in scalars: ``(ok, axis distance, gap, n_lines, line, line)``, sorted.

    Same certificate, roots and checks as :func:`_nb_fast_lines` with
    ``nsig = 1`` followed by :func:`_nb_lines_one` (the two sigma = +1 lines,
    one per arc, both in front), the faces taken from ``(X, Y)``
    as in :func:`_nb_fast_one` (no cos, sin of theta2).  Each line is
    ``(theta1, theta2, range, residual, iterations, face)``, the two in the
    order (face, theta1).  Scalars only: no arrays cross the call.  ok False ->
    the general path (:func:`_nb_all_one`).
    """
    size, c, b = prm[18], prm[19], prm[21]
    bad = (False, 0.0, 0.0, 0, (0.0, 0.0, 0.0, 0.0, 0, 0), (0.0, 0.0, 0.0, 0.0, 0, 0))
    (adn, dist, rho, alpha, cph, sph, Q0, qc, qs, qp0, qp1, qp2, m0, m1, m2, e0, e1,
     e2) = _nb_reduce(prm, t0, t1, t2)
    if adn <= singular_tol * max(dist, size) or not rho > 0:
        return bad
    case, lo, hi, hm, Qa, sQmin, sQmax, nlines = _nb_front_cert(alpha, rho, c, b, Q0, qc, qs)
    if case != 1 and case != 3:
        return bad
    okA, ctA, stA, nA = _nb_front_root(alpha, rho, c, Q0, qc, qs, lo, hi, 1.0)
    if not okA:
        return bad
    okB, ctB, stB, nB = _nb_front_root(alpha, rho, c, Q0, qc, qs, lo, hi, -1.0)
    if not okB:
        return bad
    _, c1A, s1A, XA, YA = _nb_line(prm, 1.0, ctA, stA, Q0, qc, qs, cph, sph, qp0, qp1, qp2, m0, m1, m2,
                                   e0, e1, e2)
    _, c1B, s1B, XB, YB = _nb_line(prm, 1.0, ctB, stB, Q0, qc, qs, cph, sph, qp0, qp1, qp2, m0, m1, m2,
                                   e0, e1, e2)
    rA, rB = math.sqrt(XA * XA + YA * YA), math.sqrt(XB * XB + YB * YB)
    if not (rA > 0 and rB > 0):
        return bad
    kA, resA = _nb_check(prm, t0, t1, t2, c1A, s1A, XA / rA, YA / rA)
    kB, resB = _nb_check(prm, t0, t1, t2, c1B, s1B, XB / rB, YB / rB)
    if not resA <= residual_tol * max(abs(kA), size) or abs(kA) <= residual_tol * size or not kA > 0:
        return bad
    if not resB <= residual_tol * max(abs(kB), size) or abs(kB) <= residual_tol * size or not kB > 0:
        return bad
    lA = (atan2(s1A, c1A), atan2(YA, XA), kA, resA, nA, _nb_face(prm, XA, YA))
    lB = (atan2(s1B, c1B), atan2(YB, XB), kB, resB, nB, _nb_face(prm, XB, YB))
    d = abs(lA[0] - lB[0])
    g = min(math.pi, d, 2.0 * math.pi - d)
    if lA[5] > lB[5] or (lA[5] == lB[5] and lA[0] > lB[0]):  # stable sort by (face, theta1)
        return True, adn, g, nlines, lB, lA
    return True, adn, g, nlines, lA, lB


@_njit
def _nb_all_one(prm, tn, residual_tol, singular_tol, fast, t1, t2, k, res, val, it, gap, z, cand, order,
                fc):
    """Front lines of target ``tn`` (centred), sorted (face, theta1) (stable, as the numpy lexsort).

    Slots ``order[:m]`` of the 8-slot scratch ``t1 .. gap`` hold them, ``fc`` their faces.
    Returns ``(m, axis distance, singular, n_lines)``.
    """
    a, sg, nlines = _nb_lines_one(prm, tn, residual_tol, singular_tol, fast, t1, t2, k, res, val, it,
                                  gap, z, cand)
    m = 0
    for i in range(8):
        if val[i] and k[i] > 0:
            f = _nb_face(prm, math.cos(t2[i]), math.sin(t2[i]))
            # insertion into the sorted list (stable: after equal keys)
            p = m
            while p > 0 and (fc[order[p - 1]] > f or (fc[order[p - 1]] == f and t1[order[p - 1]] > t1[i])):
                order[p] = order[p - 1]
                p -= 1
            order[p] = i
            fc[i] = f
            m += 1
    return m, a, sg, nlines


@_njit
def _nb_all_range(prm, T, residual_tol, singular_tol, fast, st1, st2, sk, sres, sit, sgap, sface,
                  nfront, ad, sing, nl, lo, hi):
    """Pass 1 of face "all": the front solutions of each target, sorted (face, theta1), in slots."""
    z = np.empty(4, np.complex128)
    cand = np.empty((4, 8))
    t1, t2, k, res, gap = np.empty(8), np.empty(8), np.empty(8), np.empty(8), np.empty(8)
    val, it = np.empty(8, np.bool_), np.empty(8, np.int64)
    order = np.empty(8, np.int64)
    fc = np.empty(8, np.int64)
    for n in range(lo, hi):
        if fast:
            okf, a, g, nlf, l0, l1 = _nb_all_fast(prm, T[n, 0], T[n, 1], T[n, 2], residual_tol, singular_tol)
            if okf:
                ad[n], sing[n], nl[n], nfront[n] = a, False, nlf, 2
                st1[n, 0], st2[n, 0], sk[n, 0], sres[n, 0], sit[n, 0], sface[n, 0] = l0
                st1[n, 1], st2[n, 1], sk[n, 1], sres[n, 1], sit[n, 1], sface[n, 1] = l1
                sgap[n, 0] = sgap[n, 1] = g
                continue
        m, ad[n], sing[n], nl[n] = _nb_all_one(prm, T[n], residual_tol, singular_tol, fast, t1, t2, k,
                                               res, val, it, gap, z, cand, order, fc)
        nfront[n] = m
        for p in range(m):
            i = order[p]
            st1[n, p], st2[n, p], sk[n, p], sres[n, p] = t1[i], t2[i], k[i], res[i]
            sit[n, p], sgap[n, p], sface[n, p] = it[i], gap[i], fc[i]


@_njit
def _nb_all_rows(prm, T, shift, start, residual_tol, singular_tol, fast, lo, r0, th, res, k, it, code,
                 face, index, oad, onl, onf, ogap, tg):
    # long: face "all" in one pass (solve, sort, rows), the same values as pass 1 + pass 2
    """Face "all" of targets ``T[lo:] - shift`` straight into rows from ``r0`` (serial, one pass).

    Stops before a target that might not fit (fewer than 8 free rows): returns
    ``(next target, next row)``; the caller grows the arrays and calls again.
    ``tg`` receives each row's target ``T[n]`` (uncentred).
    """
    z = np.empty(4, np.complex128)
    cand = np.empty((4, 8))
    tn = np.empty(3)
    t1, t2, kk, rr, gap = np.empty(8), np.empty(8), np.empty(8), np.empty(8), np.empty(8)
    val, itv = np.empty(8, np.bool_), np.empty(8, np.int64)
    order = np.empty(8, np.int64)
    fc = np.empty(8, np.int64)
    cap = th.shape[0]
    r = r0
    for n in range(lo, T.shape[0]):
        if r + 8 > cap:
            return n, r
        tn[0], tn[1], tn[2] = T[n, 0] - shift[0], T[n, 1] - shift[1], T[n, 2] - shift[2]
        if fast:
            okf, a, g, nlf, l0, l1 = _nb_all_fast(prm, tn[0], tn[1], tn[2], residual_tol, singular_tol)
            if okf:
                for p in range(2):
                    ln = l0 if p == 0 else l1
                    th[r, 0], th[r, 1], k[r], res[r], it[r], face[r] = ln
                    code[r], ogap[r], index[r] = OK_CODE, g, start + n
                    oad[r], onl[r], onf[r] = a, nlf, 2
                    tg[r, 0], tg[r, 1], tg[r, 2] = T[n, 0], T[n, 1], T[n, 2]
                    r += 1
                continue
        m, a, sg, nlines = _nb_all_one(prm, tn, residual_tol, singular_tol, fast, t1, t2, kk, rr, val,
                                       itv, gap, z, cand, order, fc)
        if m == 0:
            e1, e2 = _nb_estimate(prm, tn[0], tn[1], tn[2], 1)
            th[r, 0], th[r, 1] = e1, e2
            k[r], res[r] = _nb_check(prm, tn[0], tn[1], tn[2], math.cos(e1), math.sin(e1),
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
    return T.shape[0], r


@_njit
def _nb_all_gather(prm, T, start, st1, st2, sk, sres, sit, sgap, sface, nfront, ad, sing, nl, off, th,
                   res, k, it, code, face, index, oad, onl, onf, ogap, lo, hi):
    """Pass 2 of face "all": rows from ``off[n]`` on (one per front solution, or one status row)."""
    for n in range(lo, hi):
        r = off[n]
        m = nfront[n]
        if m == 0:
            e1, e2 = _nb_estimate(prm, T[n, 0], T[n, 1], T[n, 2], 1)
            th[r, 0], th[r, 1] = e1, e2
            k[r], res[r] = _nb_check(prm, T[n, 0], T[n, 1], T[n, 2], math.cos(e1), math.sin(e1),
                                     math.cos(e2), math.sin(e2))
            it[r], code[r], face[r], ogap[r] = 0, SINGULAR_CODE if sing[n] else UNREACHABLE_CODE, 0, math.pi
            index[r], oad[r], onl[r], onf[r] = start + n, ad[n], nl[n], 0
            continue
        for p in range(m):
            th[r + p, 0], th[r + p, 1] = st1[n, p], st2[n, p]
            k[r + p], res[r + p], it[r + p], code[r + p] = sk[n, p], sres[n, p], sit[n, p], OK_CODE
            face[r + p], ogap[r + p], index[r + p] = sface[n, p], sgap[n, p], start + n
            oad[r + p], onl[r + p], onf[r + p] = ad[n], nl[n], m


@_njit
def _nb_all_pass1_serial(prm, T, residual_tol, singular_tol, fast, st1, st2, sk, sres, sit, sgap, sface,
                         nfront, ad, sing, nl):
    _nb_all_range(prm, T, residual_tol, singular_tol, fast, st1, st2, sk, sres, sit, sgap, sface,
                  nfront, ad, sing, nl, 0, T.shape[0])


@_njit_par
def _nb_all_pass1_parallel(prm, T, residual_tol, singular_tol, fast, st1, st2, sk, sres, sit, sgap,
                           sface, nfront, ad, sing, nl):
    N = T.shape[0]
    for ci in numba.prange((N + PAR_CHUNK - 1) // PAR_CHUNK):
        _nb_all_range(prm, T, residual_tol, singular_tol, fast, st1, st2, sk, sres, sit, sgap, sface,
                      nfront, ad, sing, nl, ci * PAR_CHUNK, min(N, ci * PAR_CHUNK + PAR_CHUNK))


@_njit
def _nb_all_pass2_serial(prm, T, start, st1, st2, sk, sres, sit, sgap, sface, nfront, ad, sing, nl, off,
                         th, res, k, it, code, face, index, oad, onl, onf, ogap):
    _nb_all_gather(prm, T, start, st1, st2, sk, sres, sit, sgap, sface, nfront, ad, sing, nl, off, th,
                   res, k, it, code, face, index, oad, onl, onf, ogap, 0, T.shape[0])


@_njit_par
def _nb_all_pass2_parallel(prm, T, start, st1, st2, sk, sres, sit, sgap, sface, nfront, ad, sing, nl,
                           off, th, res, k, it, code, face, index, oad, onl, onf, ogap):
    N = T.shape[0]
    for ci in numba.prange((N + PAR_CHUNK - 1) // PAR_CHUNK):
        _nb_all_gather(prm, T, start, st1, st2, sk, sres, sit, sgap, sface, nfront, ad, sing, nl, off,
                       th, res, k, it, code, face, index, oad, onl, onf, ogap, ci * PAR_CHUNK,
                       min(N, ci * PAR_CHUNK + PAR_CHUNK))


@_njit
def _nb_lines_serial(prm, T, residual_tol, singular_tol, t1, t2, k, res, val, it, ad, sing, gap, nl,
                     fast):
    _nb_lines_range(prm, T, residual_tol, singular_tol, t1, t2, k, res, val, it, ad, sing, gap, nl,
                    fast, 0, T.shape[0])


@_njit
def face_solve_one(prm, tn, face, residual_tol, singular_tol, th, res, k, it, code, ad, nl, nf, gap, n,
                   z, bt1, bt2, bk, br, bv, bi, cand):
    """Exact face ``face`` solution of one centred target ``tn`` (3,) into row ``n`` of the outputs.

    The per-target body of the face kernel (fused fast path, then the general
    path); ``z, bt1 .. cand`` are scratch arrays as allocated by
    :func:`_nb_face_range`.  Called by the linear model's diagnosis (:mod:`._linear_kernels`).
    """
    ok, a1, a2, rr, kk, nit, adn, g, nlines, cd = _nb_fast_one(prm, tn[0], tn[1], tn[2], face, residual_tol,
                                                               singular_tol)
    if ok:  # both sigma = +1 lines in front: n_front 2
        th[n, 0], th[n, 1], res[n], k[n], it[n], code[n], ad[n], nl[n], nf[n], gap[n] = (
            a1, a2, rr, kk, nit, cd, adn, nlines, 2, g)
        return
    _nb_face_general(prm, tn, face, residual_tol, singular_tol, th, res, k, it, code, ad, nl, nf, gap,
                     n, True, cd, z, bt1, bt2, bk, br, bv, bi, cand)


@_njit
def face_scalars(prm, tn, face, residual_tol, singular_tol, th, fl, ints, z, bt1, bt2, bk, br, bv, bi, cand):
    """:func:`face_solve_one` of one centred target ``tn`` (3,) returned as scalars:
    ``(theta1, theta2, residual, range, iterations, code, axis distance, n_front)``.

    The fused fast path returns straight away; the general path writes row 0 of the
    scratch ``th (1, 2)``, ``fl (4, 1)``, ``ints (4, 1)`` (as :func:`face_solve_one`) first.
    """
    ok, a1, a2, rr, kk, nit, adn, g, nlines, cd = _nb_fast_one(prm, tn[0], tn[1], tn[2], face, residual_tol,
                                                               singular_tol)
    if ok:
        return a1, a2, rr, kk, nit, cd, adn, 2
    _nb_face_general(prm, tn, face, residual_tol, singular_tol, th, fl[0], fl[1], ints[0], ints[1], fl[2],
                     ints[2], ints[3], fl[3], 0, True, cd, z, bt1, bt2, bk, br, bv, bi, cand)
    return th[0, 0], th[0, 1], fl[0, 0], fl[1, 0], ints[0, 0], ints[1, 0], fl[2, 0], ints[3, 0]


@_njit
def lines_solve_one(prm, tn, residual_tol, singular_tol, t1, t2, k, res, val, it, gap, z, cand):
    """Every line through one centred target ``tn`` (3,) into 8 candidate slots (the per-target
    body of :func:`solve_numba`: certified fast lines, else the quartic path);
    ``(axis distance, singular, n_lines)``.  ``z (4,) complex``, ``cand (4, 8)``: scratch."""
    return _nb_lines_one(prm, tn, residual_tol, singular_tol, True, t1, t2, k, res, val, it, gap, z, cand)


@_njit
def face_unique_at(prm, t0, t1, t2, face, c1, s1, c2, s2, singular_tol, sn):
    """True when the certified fast path proves that the pose ``(q1, q2)`` [rad] is, to ``tol`` [rad],
    the exact solution of ``face`` for the centred target (t0, t1, t2): the face's only front
    solution, or the one of two that face selection takes.

    The pose is given by ``(c1, s1, c2, s2)``, cos and sin of q1 and q2 (unit
    to rounding); ``sn = sin(tol)``, ``tol`` < pi / 2.  Used by the linear
    model's diagnosis on its ``ok`` rows.  Under the certificate of
    :func:`_nb_front_cert` the front lines are the two sigma = +1 roots of
    ``phi(tau) = alpha + rho cos tau - c sqrt(Q(tau))``, one per arc of tau, and
    wherever ``|cos tau| <= hm`` on one arc (an interval holding that arc's
    root) ``|phi'| >= m = rho (1 - hm^2) - |c| Qa / (2 sqrt(Qmin))`` (as
    ``sqrt(1 - h^2) >= 1 - h^2``).  So a tau there is within
    ``delta = |phi(tau)| / m`` of the arc's root (mean value theorem), and
    ``(X, Y)`` of :func:`_nb_line` (theta2 = atan2(Y, X)) is within
    ``L delta`` of the root's, ``L`` the bound of :func:`_nb_line_speed`.

    The pose's own tau (``q1`` minus the phase) gives the root on its arc:
    proved within ``tol`` of the pose when ``delta <= sin(tol) / 2`` (theta1),
    the angle from ``(c2, s2)`` to ``(X, Y)`` is below ``tol / 2`` and
    ``L delta <= sin(tol) |(X, Y)| / 4`` (theta2), and on ``face`` when the face
    value ``A X + B Y`` exceeds ``L delta`` in magnitude with the right sign.
    The other arc's root must be on the other face (:func:`_nb_other_face`,
    from the mirror image of the pose's tau), or, proved on the same face,
    converged by Newton and farther from the orthogonal estimate than the
    pose (:func:`_nb_pick_key`, the squared angle distance of face selection)
    by more than ``13 tol`` (the pose is within ``tol`` of its root in each
    angle, so its distance is off by less than ``4 pi tol + 2 tol^2``).  Angles are compared without
    atan2 (cross and dot products against slightly smaller bounds: a tie is
    "not proved").  Where that certificate or its bounds fail (near targets,
    strongly skewed lasers), the proof is tried from the count of lines
    instead (:func:`_nb_unique_counted`).  False means "not proved" (then the
    full exact kernel decides), never "no".
    """
    size = prm[18]
    (adn, dist, rho, alpha, cph, sph, Q0, qc, qs, qp0, qp1, qp2, m0, m1, m2, e0, e1,
     e2) = _nb_reduce(prm, t0, t1, t2)
    if adn <= singular_tol * max(dist, size) or not rho > 0:
        return False
    if _nb_unique_bounds(prm, t0, t1, t2, face, c1, s1, c2, s2, sn, adn, rho, alpha, cph, sph, Q0, qc, qs,
                         qp0, qp1, qp2, m0, m1, m2, e0, e1, e2):
        return True
    return _nb_unique_counted(prm, t0, t1, t2, face, c1, s1, c2, s2, sn, rho, alpha, cph, sph, Q0, qc, qs,
                              qp0, qp1, qp2, m0, m1, m2, e0, e1, e2)


@_njit
def _nb_unique_bounds(prm, t0, t1, t2, face, c1, s1, c2, s2, sn, adn, rho, alpha, cph, sph, Q0, qc, qs,
                      qp0, qp1, qp2, m0, m1, m2, e0, e1, e2):
    # long: the fast path's certificate, then two root-distance bounds (the pose's root, the other)
    """The proof of :func:`face_unique_at` by the usual certificate and root-distance bounds.

    False: not proved.
    """
    c, b = prm[19], prm[21]
    case, lo, hi, hm, Qa, sQmin, sQmax, nlines = _nb_front_cert(alpha, rho, c, b, Q0, qc, qs)
    if case != 1 and case != 3:  # 3: refined arcs; the bound below holds wherever |cos tau| <= hm
        return False
    hm = hm + 2e-9  # rounding of the interval's ends
    qd = Qa / (2.0 * sQmin)
    m = (rho * (1.0 - hm * hm) - abs(c) * qd) * (1.0 - 1e-9)
    if not (hm < 1.0 and m > 0):
        return False
    lip, f_eps, g_eps = _nb_line_speed(prm, alpha, rho, c, qd, sQmax, e0, e1, e2, adn)
    ct, st = c1 * cph + s1 * sph, s1 * cph - c1 * sph  # tau = q1 - phase
    if not (abs(ct) <= hm and st != 0.0):
        return False
    sQ = math.sqrt(max(Q0 + qc * ct + qs * st, 0.0))
    delta = (abs(alpha + rho * ct - c * sQ) + f_eps) / m
    sn = sn * (1.0 - 1e-9)
    if not delta <= 0.5 * sn:
        return False
    _, _, _, XA, YA = _nb_line(prm, 1.0, ct, st, Q0, qc, qs, cph, sph, qp0, qp1, qp2, m0, m1, m2,
                               e0, e1, e2)
    r2 = XA * XA + YA * YA
    cr2, dt2 = c2 * YA - s2 * XA, c2 * XA + s2 * YA
    if not (dt2 > 0 and cr2 * cr2 <= 0.25 * sn * sn * r2 and (lip * delta) ** 2 <= 0.0625 * sn * sn * r2):
        return False
    g = prm[30] * XA + prm[31] * YA
    if not (abs(g) > lip * delta + g_eps and (1 if g > 0 else 2) == face):
        return False
    arc = 1.0 if st > 0 else -1.0
    side, cto, sto = _nb_other_face(prm, face, alpha, rho, c, Q0, qc, qs, hm, m, lip, f_eps, g_eps, -arc, ct,
                                    -st, cph, sph, qp0, qp1, qp2, m0, m1, m2, e0, e1, e2)
    if side != 2:
        return side == 1
    # both front solutions on the face: the pose is the face's solution when it is the nearer
    # to the orthogonal estimate (face selection), by more than its own error can change
    for _ in range(NEWTON_MAX):
        good, d, cto, sto = _nb_newton(alpha, rho, c, Q0, qc, qs, 1.0, cto, sto)
        if not good:
            return False
        if abs(d) <= 1e-12:
            break
    else:
        return False
    _, c1o, s1o, Xo, Yo = _nb_line(prm, 1.0, cto, sto, Q0, qc, qs, cph, sph, qp0, qp1, qp2, m0, m1, m2,
                                   e0, e1, e2)
    _, _, ec1, es1, ec2, es2 = _nb_estimate_cs(prm, t0, t1, t2, face)
    kp = _nb_pick_key(ec1, es1, ec2, es2, c1, s1, c2, s2)
    ko = _nb_pick_key(ec1, es1, ec2, es2, c1o, s1o, Xo, Yo)
    return ko - kp > 13.0 * math.asin(min(sn, 1.0)) + 1e-9


@_njit
def _nb_unique_counted(prm, t0, t1, t2, face, c1, s1, c2, s2, sn, rho, alpha, cph, sph, Q0, qc, qs, qp0, qp1,
                       qp2, m0, m1, m2, e0, e1, e2):
    # long: the pose's root deflated from the counted quartic, then every other line judged
    """The proof of :func:`face_unique_at` from the count of lines; False: not proved.

    The lines are the real roots of the quartic of :func:`_nb_line_count`, n of
    them.  The pose's tau (``q1`` minus the phase), as t of the turned angle,
    polished by two Newton steps on the quartic (and on the unsquared branch
    equation where the quartic's error bound exceeds 1e-13 rad, as in
    :func:`_nb_count_lines`), must move by less than a quarter of ``tol`` in
    tau (so the pose's theta1 is within ``tol`` of a root)
    and the root's line (:func:`_nb_line`, its branch ``sign(u c)``) must point
    within ``tol / 2`` of the pose's theta2, in front and on ``face``.  The
    quartic deflated by that root leaves a cubic whose real roots
    (:func:`_nb_cubic_real`: one when n = 2, three when n = 4, else no proof),
    polished on the quartic, are the other lines (when n = 2 the cubic's complex
    pair must lie off the real axis, :func:`_nb_pair_off_axis`): each must be distinct from
    the others (1e-6 rad), clearly in front or behind and clearly on a face,
    and a front one on ``face`` farther from the orthogonal estimate than the
    pose by more than ``13 tol`` (face selection, as in :func:`face_unique_at`).
    """
    size, c = prm[18], prm[19]
    m, a, b, q, d, e, turn, E = _nb_line_count(alpha, rho, c, Q0, qc, qs)
    if m <= 0:
        return False
    tol = math.asin(min(sn, 1.0))
    Qmax = Q0 + math.sqrt(qc * qc + qs * qs)
    qtol = 1e-12 * max(Qmax, 0.0)
    smin = 1e-9 * size + 1e-12 * math.sqrt(max(Qmax, 0.0))  # |s| beyond rounding
    ct, st = c1 * cph + s1 * sph, s1 * cph - c1 * sph
    cp, sp = _nb_turn_cs(turn, ct, st, False)
    if not 1.0 + cp > 1e-6:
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
            if not dp != 0.0:
                return False
            h = ((((a * t + b) * t + q) * t + d) * t + e) / dp
            t -= h
        at = abs(t)
        tsum = (((at + 1.0) * at + 1.0) * at + 1.0) * at + 1.0
        tt = 1.0 + t * t
        w = 1.0 / tt
        cr, sr = _nb_turn_cs(turn, (1.0 - t * t) * w, 2.0 * t * w, True)
        if not Q0 + qc * cr + qs * sr > qtol:
            return False
        sig = 1.0 if (alpha + rho * cr) * c >= 0 else -1.0
        if not (abs(h) <= 1e-9 * (1.0 + at) and (E + 8.0 * EPS) * tsum <= 5e-14 * tt * abs(dp)):
            # not known to 1e-13 rad from the quartic: Newton on the unsquared phi_sigma
            conv, cr, sr, _ = _nb_branch_newton(alpha, rho, c, Q0, qc, qs, sig, cr, sr)
            if not (conv and Q0 + qc * cr + qs * sr > qtol):
                return False
            cp, sp = _nb_turn_cs(turn, cr, sr, False)
            if not 1.0 + cp > 1e-6:
                return False
            t = sp / (1.0 + cp)
        s_, c1r, s1r, X, Y = _nb_line(prm, sig, cr, sr, Q0, qc, qs, cph, sph, qp0, qp1, qp2, m0, m1, m2,
                                      e0, e1, e2)
        r2_ = X * X + Y * Y
        g = prm[30] * X + prm[31] * Y
        if not (abs(s_) > smin and r2_ > 0 and g * g > 1e-18 * r2_):
            return False
        if i == 0:
            # the pose's root: theta1 within tol (tau moved < tol / 4), theta2 within tol / 2
            dtau = 2.0 * abs(t - tstart) / (1.0 + min(t * t, tstart * tstart))
            cr2, dt2 = c2 * Y - s2 * X, c2 * X + s2 * Y
            if not (dtau <= 0.25 * tol and dt2 > 0 and cr2 * cr2 <= 0.25 * sn * sn * r2_ and s_ > 0
                    and (1 if g > 0 else 2) == face):
                return False
            b1 = b + a * t  # deflation by the pose's root: the cubic a t^3 + b1 t^2 + q1 t + d1
            q1 = q + b1 * t
            d1 = d + q1 * t
            n3, r0, r1, r2 = _nb_cubic_real(a, b1, q1, d1)
            if n3 != m - 1:
                return False
            px, py = cr, sr
            _, _, ec1, es1, ec2, es2 = _nb_estimate_cs(prm, t0, t1, t2, face)
            kp = _nb_pick_key(ec1, es1, ec2, es2, c1, s1, c2, s2)
            continue
        if m == 2 and not _nb_pair_off_axis(a, b1, q1, t):
            return False  # the other two roots nearly real: lines within tolerance may exist there
        if min((px - cr) ** 2 + (py - sr) ** 2, (ux - cr) ** 2 + (uy - sr) ** 2,
               (vx - cr) ** 2 + (vy - sr) ** 2) < 1e-12:
            return False
        if i == 1:
            ux, uy = cr, sr
        else:
            vx, vy = cr, sr
        if s_ > 0 and (1 if g > 0 else 2) == face:
            if not _nb_pick_key(ec1, es1, ec2, es2, c1r, s1r, X, Y) - kp > 13.0 * tol + 1e-9:
                return False
    return True


@_njit
def _nb_line_speed(prm, alpha, rho, c, qd, sQmax, e0, e1, e2, ad):
    """``(L, f_eps, g_eps)``: a bound on ``|d(X, Y)/dtau|`` of :func:`_nb_line` and rounding slacks.

    ``(X, Y)`` is the bilinear projection of ``x = PL + s VL - P2`` and
    ``y = e + qp cos t1 - m sin t1`` perpendicular to w2 (``|(X, Y)| =
    |x_perp| |y_perp|``), so it moves at most ``|s'| |y| + |x| |y'|`` per
    radian of tau, with ``|s'| <= qd = Qa / (2 sqrt(Qmin))``, ``|y| <= |e| + ad``
    (``|e| <= |e0| + |e1| + |e2|``), ``|y'| = ad`` (``qp`` and ``m`` are
    orthogonal, both of length ad) and ``|x| <= |PL - P2| + |b| + sqrt(Qmax)``.
    ``f_eps`` bounds the rounding of ``phi``, ``g_eps`` that of a face value
    ``A X + B Y`` (``A^2 + B^2 = 1``).
    """
    ymax = abs(e0) + abs(e1) + abs(e2) + ad
    xmax = prm[32] + abs(prm[21]) + sQmax
    lip = (qd * ymax + xmax * ad) * (1.0 + 1e-6)
    return lip, 1e-13 * (abs(alpha) + rho + abs(c) * sQmax), 1e-12 * xmax * ymax


@_njit
def _nb_other_face(prm, face, alpha, rho, c, Q0, qc, qs, hm, m, lip, f_eps, g_eps, arc, ct, st,
                   cph, sph, qp0, qp1, qp2, m0, m1, m2, e0, e1, e2):
    """Which face the sigma = +1 root on arc ``arc`` is proved to lie on: ``(side, cos tau, sin tau)``.

    ``side`` 1: the face other than ``face``; 2: ``face`` itself (then the
    iterate ``(cos tau, sin tau)`` returned lies on the root's arc, in the
    region of the bounds); 0: not proved.

    The bounds of :func:`face_unique_at` (``|phi'| >= m`` where ``|cos tau| <= hm``
    on the arc, ``(X, Y)`` moving at most ``lip`` per radian): the face value
    ``A X + B Y`` keeps its sign at the root when ``|A X + B Y| > lip |phi| / m``
    (plus rounding slack) at an iterate.  Newton steps from the start
    ``(cos tau, sin tau) = (ct, st)`` stop as soon as that holds, usually at
    once, instead of converging.
    """
    for _ in range(NEWTON_MAX):
        if not abs(ct) <= hm or st * arc <= 0:
            return 0, ct, st  # not on the arc: the bound does not apply
        f = alpha + rho * ct - c * math.sqrt(max(Q0 + qc * ct + qs * st, 0.0))
        _, _, _, XB, YB = _nb_line(prm, 1.0, ct, st, Q0, qc, qs, cph, sph, qp0, qp1, qp2, m0, m1, m2,
                                   e0, e1, e2)
        g = prm[30] * XB + prm[31] * YB
        if abs(g) * m > lip * (abs(f) + f_eps) + g_eps * m:
            return (1 if (1 if g > 0 else 2) != face else 2), ct, st
        good, d, ct, st = _nb_newton(alpha, rho, c, Q0, qc, qs, 1.0, ct, st)
        if not good or abs(d) <= 1e-15:
            return 0, ct, st
    return 0, ct, st


#: Scalar kernels shared with :mod:`._linear_kernels` (and the tests) under public names.
estimate_one = _nb_estimate
estimate_raw_one = _nb_estimate_raw
estimate_cs_one = _nb_estimate_cs
wrap_one = _nb_wrap
rotate_one = _nb_rotc
face_one = _nb_face
quartic_real = _nb_quartic_real


# --------------------------------------------------------------------------- Python entry points
def thread_count(threads: int | None) -> int:
    """Threads to use: ``None`` -> every core numba may use, else ``threads`` capped at that.

    Raises:
        ValueError: ``threads`` not a positive integer (checked by the API layer as SolverError).
    """
    top = int(numba.config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]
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


def run_kernel(serial, parallel, n: int, threads: int | None, *args) -> None:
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
    old = numba.get_num_threads()
    numba.set_num_threads(nt)
    try:
        parallel(*args)
    finally:
        numba.set_num_threads(old)


def solve_numba(prm, T, residual_tol, singular_tol, fast=True):
    """Every line through each target of ``T`` (N, 3) (centred): ``(out, ad (N,), singular (N,))``.

    ``out`` maps ``t1 t2 k res gap`` (N, 8) floats, ``valid`` (N, 8) bool,
    ``it`` (N, 8) and ``n_lines`` (N,) ints (see :func:`ntheo_pin.solve.exact.solve_lines`).
    """
    check_prm(prm)
    N = T.shape[0]
    out = {n: np.zeros((N, 8)) for n in ("t1", "t2", "k", "res", "gap")}
    out["valid"] = np.zeros((N, 8), bool)
    out["it"] = np.zeros((N, 8), np.int64)
    out["n_lines"] = np.zeros(N, np.int64)
    ad = np.empty(N)
    sing = np.empty(N, bool)
    _nb_lines_serial(prm, np.ascontiguousarray(T), float(residual_tol), float(singular_tol),
                     out["t1"], out["t2"], out["k"], out["res"], out["valid"], out["it"], ad, sing,
                     out["gap"], out["n_lines"], bool(fast))
    return out, ad, sing


_ZERO3 = np.zeros(3)  # never written (a writable array: one compiled signature for every call)


def aim_face_numba(prm, T, face, residual_tol, singular_tol, fast=True, shift=None, threads=1,
                   out=None):
    """Face kernel on targets ``T - shift`` (``shift`` (3,), default 0).

    Returns ``(theta (N, 2), residual, range, iterations, code, axis_distance,
    n_lines, n_front, root_gap)``; ``code`` indexes :data:`STATUSES`.  ``out``:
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
    run_kernel(_nb_face_serial, _nb_face_parallel, N, threads, prm, T, shift, int(face), float(residual_tol),
               float(singular_tol), th, fl, ints, bool(fast))
    return th, fl[0], fl[1], ints[0], ints[1], fl[2], ints[2], ints[3], fl[3]


def aim_all_numba(prm, T, residual_tol, singular_tol, threads=1, fast=True, start=0):
    """Face "all" on centred targets ``T`` (N, 3): rows ordered by target, face, theta1.

    Returns a dict of row arrays ``theta (M, 2), residual, range, iterations,
    code, face, index (start + target), axis_distance, n_lines, n_front,
    root_gap``; a target without a front solution gets one row (its status,
    face 0, the face-1 orthogonal estimate as theta).
    """
    N = T.shape[0]
    T = np.ascontiguousarray(T, dtype=float)
    slots = [np.empty((N, 8)) for _ in range(5)]
    sit, sface = np.empty((N, 8), np.int64), np.empty((N, 8), np.int64)
    nfront, nl = np.empty(N, np.int64), np.empty(N, np.int64)
    ad, sing = np.empty(N), np.empty(N, np.bool_)
    st1, st2, sk, sres, sgap = slots
    run_kernel(_nb_all_pass1_serial, _nb_all_pass1_parallel, N, threads, prm, T, float(residual_tol),
               float(singular_tol), bool(fast), st1, st2, sk, sres, sit, sgap, sface, nfront, ad, sing, nl)
    off = np.zeros(N + 1, np.int64)
    np.cumsum(np.maximum(nfront, 1), out=off[1:])
    M = int(off[-1])
    r = {"theta": np.empty((M, 2)), "residual": np.empty(M), "range": np.empty(M),
         "iterations": np.empty(M, np.int64), "code": np.empty(M, np.int64),
         "face": np.empty(M, np.int64), "index": np.empty(M, np.int64), "axis_distance": np.empty(M),
         "n_lines": np.empty(M, np.int64), "n_front": np.empty(M, np.int64), "root_gap": np.empty(M)}
    run_kernel(_nb_all_pass2_serial, _nb_all_pass2_parallel, N, threads, prm, T, int(start), st1, st2,
               sk, sres, sit, sgap, sface, nfront, ad, sing, nl, off, r["theta"], r["residual"],
               r["range"], r["iterations"], r["code"], r["face"], r["index"], r["axis_distance"],
               r["n_lines"], r["n_front"], r["root_gap"])
    return r


def runs_serially(n: int, threads: int | None) -> bool:
    """True when :func:`run_kernel` would run ``n`` targets on ``threads`` on the calling thread only."""
    return n <= PAR_CHUNK or threads == 1 or thread_count(threads) == 1


#: Row arrays of face "all": name, dtype, extra shape.
_ALL_ROWS = (("theta", np.float64, (2,)), ("residual", np.float64, ()), ("range", np.float64, ()),
             ("iterations", np.int64, ()), ("code", np.int64, ()), ("face", np.int64, ()),
             ("index", np.int64, ()), ("axis_distance", np.float64, ()), ("n_lines", np.int64, ()),
             ("n_front", np.int64, ()), ("root_gap", np.float64, ()), ("targets", np.float64, (3,)))


def aim_all_serial_numba(prm, T, shift, residual_tol, singular_tol, fast=True):
    """Face "all" on targets ``T - shift`` (N, 3) in one serial pass, no per-target slot arrays.

    Returns the dict of :func:`aim_all_numba` (``index`` from 0) plus ``targets``
    (M, 3), the rows of ``T``.  Rows are written in place; the arrays start at
    two rows per target (the usual count) and grow when a target has more.
    Same values as :func:`aim_all_numba`.
    """
    check_prm(prm)
    N = T.shape[0]
    if not (T.dtype == np.float64 and T.flags.c_contiguous):
        T = np.ascontiguousarray(T, dtype=np.float64)
    shift = _ZERO3 if shift is None else np.asarray(shift, dtype=np.float64)
    cap = 2 * N + 16
    arrs = {name: np.empty((cap,) + shp, dt) for name, dt, shp in _ALL_ROWS}
    n, r = 0, 0
    while True:
        n, r = _nb_all_rows(prm, T, shift, 0, float(residual_tol), float(singular_tol), bool(fast), n, r,
                            *(arrs[name] for name, _, _ in _ALL_ROWS))
        if n >= N:
            break
        cap = cap + max(cap // 2, 8 * (N - n) // 4 + 16)
        grown = {name: np.empty((cap,) + shp, dt) for name, dt, shp in _ALL_ROWS}
        for name in arrs:
            grown[name][:r] = arrs[name][:r]
        arrs = grown
    if 4 * r < 3 * cap:  # grown by more than needed: do not keep the slack alive
        return {name: a[:r].copy() for name, a in arrs.items()}
    return {name: a[:r] for name, a in arrs.items()}
