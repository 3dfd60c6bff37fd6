"""Polynomial roots of the exact solver's kernels.

The quartic in z (complex Ferrari), the counted real quartic (its discriminant, Ferrari in real
numbers, the resolvent cubic) and the starts where the quartic degenerates.

Derivation in :mod:`ntheo_pin.solve.exact`; every function here is scalar and pure.
"""

from __future__ import annotations

import math

import numpy as np

from .atan2 import atan2
from .jit import njit
from .layout import (
    BIQUADRATIC,
    EPS,
    NEAR_REAL,
    NEWTON_MAX,
    POLY_STEP,
    QUARTIC_ZERO,
    TURN_0,
    TURN_HALF_PI,
    TURN_PI,
)

__all__ = [
    "quad_roots",
    "cbrt_complex",
    "quartic_complex",
    "degree1_starts",
    "line_count",
    "turn_cs",
    "poly_root",
    "cubic_real",
    "cubic_root",
    "quartic_real",
    "pair_off_axis",
]


@njit
def quad_roots(beta: complex, gamma: complex) -> tuple[complex, complex]:
    """Both roots of ``y^2 + beta y + gamma`` (complex), without cancellation."""
    d = np.sqrt(beta * beta - 4.0 * gamma)
    if (np.conj(beta) * d).real < 0:
        d = -d
    y1 = -0.5 * (beta + d)
    y2 = gamma / y1 if y1 != 0 else 0.0 + 0.0j
    return y1, y2


@njit
def cbrt_complex(w: complex) -> complex:
    """Principal complex cube root."""
    r = abs(w)
    if r == 0:
        return 0.0 + 0.0j
    a = atan2(w.imag, w.real) / 3.0
    m = r ** (1.0 / 3.0)
    return complex(m * math.cos(a), m * math.sin(a))


@njit
def quartic_complex(a: complex, b: complex, c: complex, d: complex, z: np.ndarray) -> None:
    """The four roots of ``z^4 + a z^3 + b z^2 + c z + d`` (Ferrari, complex) into ``z (4,)``."""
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
    U = -cbrt_complex(R3 + sq)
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
    if abs(S) <= QUARTIC_ZERO:
        w1, w2 = quad_roots(p, r)
        b1, b2 = np.sqrt(w1), np.sqrt(w2)
        z[0], z[1], z[2], z[3] = b1, -b1, b2, -b2
    else:
        z[0], z[1] = quad_roots(-S, m + q / (2.0 * S))
        z[2], z[3] = quad_roots(S, m - q / (2.0 * S))
    for i in range(4):
        z[i] -= a4


@njit
def degree1_starts(K0: float, K1: float, K2: float, z: np.ndarray) -> None:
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


@njit
def line_count(
    alpha: float, rho: float, c: float, Q0: float, qc: float, qs: float
) -> tuple[int, float, float, float, float, float, int, float]:
    # long: the discriminant of a quartic is 16 monomials, written out once
    """Number of lines through the target, from the discriminant: 0, 2, 4, or -1 when not certain.

    Returns ``(n, a, b, q, d, e, turn, E)``: the count, the scaled quartic
    ``a t^4 + b t^3 + q t^2 + d t + e``, the quarter turn ``turn`` (0, 1,
    2, 3: ``tau0`` = 0, pi, pi / 2, -pi / 2; :func:`turn_cs`) and the
    bound E on the error of each scaled coefficient.

    The lines are the real roots of ``F(tau) = u^2 - c^2 Q = K0 + K1 cos tau + K2 sin tau + K3 cos 2 tau``
    (:mod:`ntheo_pin.solve.exact`; F > 0 where
    Q < 0, so every real root is a line).  Turned by a quarter turn ``tau0``
    (the one of the largest ``|F(tau0 + pi)|``) and written in
    ``t = tan((tau - tau0) / 2)``, ``(1 + t^2)^2 F`` is the real quartic
    ``(K0 - L1 + L3) t^4 + 2 L2 t^3 + (2 K0 - 6 L3) t^2 + 2 L2 t + K0 + L1 + L3``
    (``L`` the turned ``K``), whose leading coefficient ``F(tau0 + pi)`` is not
    zero: its real roots are the lines, one to one.  Discriminant ``D < 0``: two
    real roots; ``D > 0``: four (when ``8 a c - 3 b^2 < 0`` and
    ``64 a^3 e - 16 a^2 c^2 + 16 a b^2 c - 16 a^2 b d - 3 b^4 < 0``) or none.  The sign of D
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
    turn = TURN_0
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
    D = (
        256.0 * aa * a * ee * e
        - 192.0 * aa * b * d * ee
        - 128.0 * aa * qq * ee
        + 144.0 * aa * q * dd * e
        - 27.0 * aa * dd * dd
        + 144.0 * a * bb * q * ee
        - 6.0 * a * bb * dd * e
        - 80.0 * a * b * qq * d * e
        + 18.0 * a * b * q * dd * d
        + 16.0 * a * qq * qq * e
        - 4.0 * a * qq * q * dd
        - 27.0 * bb * bb * ee
        + 18.0 * bb * b * q * d * e
        - 4.0 * bb * b * dd * d
        - 4.0 * bb * qq * q * e
        + bb * qq * dd
    )
    E = 16.0 * EPS * (alpha * alpha + rho * rho + 2.0 * abs(alpha) * rho + cc * (abs(Q0) + abs(qc) + abs(qs))) * iS
    if not abs(D) > 1069.0 * (7.0 * E + 40.0 * EPS):
        return -1, a, b, q, d, e, turn, 1.0
    if D < 0:
        return 2, a, b, q, d, e, turn, E
    P = 8.0 * a * q - 3.0 * bb
    R = 64.0 * aa * a * e - 16.0 * aa * qq + 16.0 * a * bb * q - 16.0 * aa * b * d - 3.0 * bb * bb
    return (4 if (P < 0 and R < 0) else 0), a, b, q, d, e, turn, E


@njit
def turn_cs(turn: int, ct: float, st: float, back: bool) -> tuple[float, float]:
    """``(cos, sin)`` of ``tau - tau0`` (``back`` False) or ``tau' + tau0`` (True); ``tau0`` of ``turn``."""
    if turn == TURN_0:
        return ct, st
    if turn == TURN_PI:
        return -ct, -st
    if (turn == TURN_HALF_PI) != back:  # tau - pi / 2, or tau' - pi / 2 (else TURN_MINUS_HALF_PI)
        return st, -ct
    return -st, ct


@njit
def poly_root(a: float, b: float, q: float, d: float, e: float, t: float) -> tuple[bool, float, int]:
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
        last = abs(h) <= POLY_STEP * (1.0 + abs(t))
    return False, t, nit


@njit
def cubic_real(a: float, b: float, c: float, d: float) -> tuple[int, float, float, float]:
    """The real roots of ``a t^3 + b t^2 + c t + d`` (a != 0) in closed form: ``(n, t0, t1, t2)``, t0 the largest.

    Depressed cubic ``y^3 + p y + r`` (``t = y - b / (3 a)``): where ``(r / 2)^2 + (p / 3)^3 > 0`` one real root (n
    = 1) by Cardano's formula in its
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


@njit
def cubic_root(a: float, b: float, c: float, d: float) -> tuple[bool, float, int]:
    """The largest real root of ``a t^3 + b t^2 + c t + d`` (a != 0), polished.

    By :func:`cubic_real`, then Newton's method on the cubic (:func:`poly_root`):
    ``(ok, t, iterations)``.
    """
    _, y, _, _ = cubic_real(a, b, c, d)
    return poly_root(0.0, a, b, c, d, y)


@njit
def quartic_real(a: float, b: float, q: float, d: float, e: float) -> tuple[int, float, float, float, float]:
    """The real roots of ``a t^4 + b t^3 + q t^2 + d t + e`` (a != 0) by Ferrari's method in real numbers.

    Depressed (``t = y - b / (4 a)``): ``y^4 + p y^2 + r1 y + r0``; with m the
    largest real root of the resolvent cubic ``m^3 - (p / 2) m^2 - r0 m + p r0 / 2 - r1^2 / 8`` (:func:`cubic_root`;
    m > p / 2), ``s = sqrt(2 m - p)``,
    ``(y^2 + m)^2 = (s y - r1 / (2 s))^2``: the quadratics ``y^2 -+ s y + m +- r1 / (2 s)``, each solved without
    cancellation; where ``2 m - p`` vanishes
    (``r1`` = 0: biquadratic) ``y^2`` from its quadratic.  Returns ``(n, t0, t1, t2, t3)``, the n real roots first;
    n = -1 where the method breaks down (then no
    answer).  Accurate to a few ulps of the coefficients' scale divided by the
    derivative at the root, not better: the caller polishes.
    """
    B, C, D, E = b / a, q / a, d / a, e / a
    sh = 0.25 * B
    sh2 = sh * sh
    p = C - 6.0 * sh2
    r1 = D - 2.0 * C * sh + 8.0 * sh2 * sh
    r0 = E - D * sh + C * sh2 - 3.0 * sh2 * sh2
    ok, m, _ = cubic_root(1.0, -0.5 * p, -r0, 0.5 * p * r0 - 0.125 * r1 * r1)
    s2 = 2.0 * m - p
    if not ok:
        return -1, 0.0, 0.0, 0.0, 0.0
    if not s2 > BIQUADRATIC * (abs(p) + abs(m)):  # (nearly) biquadratic, r1 ~ 0: y^2 from a quadratic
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


@njit
def pair_off_axis(a: float, b: float, c: float, t: float) -> bool:
    """True when the deflated quadratic's complex pair is off the real axis.

    The quadratic left by deflating ``a t'^3 + b t'^2 + c t' + d`` by its root ``t`` has roots
    ``x +- i y``; off the axis: ``y >= NEAR_REAL (1 + x^2)``.
    """
    b2 = b + a * t
    q2 = c + b2 * t
    disc = b2 * b2 - 4.0 * a * q2
    x = -0.5 * b2 / a
    return disc < 0 and -disc >= 4.0 * a * a * (NEAR_REAL * (1.0 + x * x)) ** 2
