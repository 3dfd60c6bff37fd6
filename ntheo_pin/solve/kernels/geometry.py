"""Per-target geometry of the exact solver's kernels.

Rotations, the forward-kinematics check of a pose, the orthogonal estimate (eq. 14), faces, the
reduction of a target to the scalar equation
``phi_sigma(tau) = alpha + rho cos tau - sigma c sqrt(Q(tau))`` (:class:`Reduced`), Newton's step on
it and the back-substitution of a root to a line.

Frames, units: the instrument-centred frame, instrument unit, radians; instrument
constants ``prm`` in the layout of :mod:`.layout`.
"""

from __future__ import annotations

import math
from collections import namedtuple
from typing import TYPE_CHECKING

from . import layout
from .atan2 import atan2
from .jit import njit
from .layout import (
    FACE_1,
    FACE_2,
    FACE_NONE,
    P_B,
    P_C,
    P_C12,
    P_CENTRE,
    P_E2,
    P_FACE_A,
    P_FACE_B,
    P_H0,
    P_NN,
    P_P1,
    P_P2,
    P_PL,
    P_SIZE,
    P_SN,
    P_VL,
    P_W1,
    P_W2,
    SERIES_STEP,
    SQRT_FLOOR,
)

if TYPE_CHECKING:  # annotations only (numba ignores them)
    import numpy as np

__all__ = [
    "Reduced",
    "accepted",
    "on_axis",
    "wrap",
    "rotate",
    "check_pose",
    "about3",
    "estimate_cs",
    "estimate",
    "pick_key",
    "face_of",
    "reduce_target",
    "newton_step",
    "line_at",
]


#: A target reduced to its scalar equation (:func:`reduce_target`): axis distance ``ad``,
#: ``dist = |T - P1|``, ``u = alpha + rho cos(tau)``, ``Q = Q0 + qc cos(tau) + qs sin(tau)``,
#: ``tau = t1 - ph`` with ``(cph, sph) = (cos ph, sin ph)``; ``q_perp = (qp0, qp1, qp2)``,
#: ``m = (m0, m1, m2)`` and ``e = (e0, e1, e2)`` of the back-substitution (:func:`line_at`).
Reduced = namedtuple(
    "Reduced",
    [
        "ad",
        "dist",
        "rho",
        "alpha",
        "cph",
        "sph",
        "Q0",
        "qc",
        "qs",
        "qp0",
        "qp1",
        "qp2",
        "m0",
        "m1",
        "m2",
        "e0",
        "e1",
        "e2",
    ],
)

#: :func:`ntheo_pin.solve.kernels.layout.accepted`, compiled (one test for the kernels and numpy).
accepted = njit(layout.accepted)


@njit
def wrap(a: float) -> float:
    """``a`` [rad] wrapped to (-pi, pi]."""
    w = (a + math.pi) % (2.0 * math.pi) - math.pi
    if w <= -math.pi:
        w += 2.0 * math.pi
    return w


@njit
def rotate(
    w0: float, w1_: float, w2_: float, c: float, s: float, x0: float, x1: float, x2: float
) -> tuple[float, float, float]:
    """``x`` rotated about the unit axis ``w`` by the angle of ``(c, s) = (cos, sin)`` (Rodrigues)."""
    d = (w0 * x0 + w1_ * x1 + w2_ * x2) * (1.0 - c)
    return (
        x0 * c + (w1_ * x2 - w2_ * x1) * s + w0 * d,
        x1 * c + (w2_ * x0 - w0 * x2) * s + w1_ * d,
        x2 * c + (w0 * x1 - w1_ * x0) * s + w2_ * d,
    )


@njit
def check_pose(
    prm: np.ndarray, t0: float, t1: float, t2: float, c1: float, s1: float, c2: float, s2: float
) -> tuple[float, float]:
    """Range k and residual |(T - P) x V| at (cos, sin) of theta (eqs. 9-12)."""
    a0, a1, a2 = rotate(
        prm[P_W2],
        prm[P_W2 + 1],
        prm[P_W2 + 2],
        c2,
        s2,
        prm[P_PL] - prm[P_P2],
        prm[P_PL + 1] - prm[P_P2 + 1],
        prm[P_PL + 2] - prm[P_P2 + 2],
    )
    P0, P1, P2 = rotate(
        prm[P_W1],
        prm[P_W1 + 1],
        prm[P_W1 + 2],
        c1,
        s1,
        a0 + prm[P_P2] - prm[P_P1],
        a1 + prm[P_P2 + 1] - prm[P_P1 + 1],
        a2 + prm[P_P2 + 2] - prm[P_P1 + 2],
    )
    v0, v1, v2 = rotate(prm[P_W2], prm[P_W2 + 1], prm[P_W2 + 2], c2, s2, prm[P_VL], prm[P_VL + 1], prm[P_VL + 2])
    V0, V1, V2 = rotate(prm[P_W1], prm[P_W1 + 1], prm[P_W1 + 2], c1, s1, v0, v1, v2)
    D0, D1, D2 = t0 - P0 - prm[P_P1], t1 - P1 - prm[P_P1 + 1], t2 - P2 - prm[P_P1 + 2]
    k = D0 * V0 + D1 * V1 + D2 * V2
    r0 = D1 * V2 - D2 * V1
    r1 = D2 * V0 - D0 * V2
    r2 = D0 * V1 - D1 * V0
    return k, math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)


@njit
def about3(
    w0: float, w1: float, w2: float, a0: float, a1: float, a2: float, b0: float, b1: float, b2: float
) -> tuple[float, float, float]:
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


@njit
def estimate_cs(
    prm: np.ndarray, t0: float, t1: float, t2: float, face: int
) -> tuple[float, float, float, float, float, float]:
    """Orthogonal estimate (eq. 14): ``(theta1, theta2, cos theta1, sin theta1, cos theta2, sin theta2)``.

    The angles are atan2 values in [-pi, pi], not wrapped; cos and sin come
    from the same vectors (unit to rounding), not from cos/sin of the angles.
    ``(0, 0, 1, 0, 1, 0)`` if not finite.
    """
    w10, w11, w12, w20, w21, w22 = prm[P_W1], prm[P_W1 + 1], prm[P_W1 + 2], prm[P_W2], prm[P_W2 + 1], prm[P_W2 + 2]
    c12 = prm[P_C12]
    u0, u1, u2 = t0 - prm[P_CENTRE], t1 - prm[P_CENTRE + 1], t2 - prm[P_CENTRE + 2]  # not normalised
    n = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
    if not n > 0:
        n = 1.0
    # orthonormal basis e1 = w1, e2 = nn x w1, nn = (w1 x w2) / s (no 1 - c^2 cancellation)
    s = prm[P_SN]
    nn0, nn1, nn2 = prm[P_NN], prm[P_NN + 1], prm[P_NN + 2]
    e0, e1, e2 = prm[P_E2], prm[P_E2 + 1], prm[P_E2 + 2]
    x = (u0 * w10 + u1 * w11 + u2 * w12) / n
    y = (prm[P_C] - c12 * x) / s
    g = math.sqrt(max(1.0 - x * x - y * y, 0.0))
    if face == 1:  # z . (w2 x w1) = -g s is the face sign
        g = -g
    z0 = x * w10 + y * e0 + g * nn0
    z1 = x * w11 + y * e1 + g * nn1
    z2 = x * w12 + y * e2 + g * nn2
    bt2, c2, s2 = about3(w20, w21, w22, prm[P_VL], prm[P_VL + 1], prm[P_VL + 2], z0, z1, z2)
    bt1, c1, s1 = about3(w10, w11, w12, z0, z1, z2, u0, u1, u2)
    if not (math.isfinite(bt1) and math.isfinite(bt2) and math.isfinite(c1 + s1 + c2 + s2)):
        return 0.0, 0.0, 1.0, 0.0, 1.0, 0.0
    return bt1, bt2, c1, s1, c2, s2


@njit
def estimate(prm: np.ndarray, t0: float, t1: float, t2: float, face: int) -> tuple[float, float]:
    """Orthogonal estimate (eq. 14), as :func:`ntheo_pin.solve.estimate.orthogonal_estimate`."""
    bt1, bt2, _, _, _, _ = estimate_cs(prm, t0, t1, t2, face)
    return wrap(bt1), wrap(bt2)


@njit
def pick_key(ec1: float, es1: float, ec2: float, es2: float, c1: float, s1: float, X: float, Y: float) -> float:
    """Squared angular distance of a line from the orthogonal estimate, for face selection.

    The estimate as ``(cos, sin)`` of its two angles, the line as ``(cos t1, sin t1)`` and ``(X, Y)`` with
    ``theta2 = atan2(Y, X)``: each difference
    is the atan2 of a cross and a dot product (in (-pi, pi], no wrap).
    """
    d1 = atan2(s1 * ec1 - c1 * es1, c1 * ec1 + s1 * es1)
    d2 = atan2(Y * ec2 - X * es2, X * ec2 + Y * es2)
    return d1 * d1 + d2 * d2


@njit
def face_of(prm: np.ndarray, X: float, Y: float) -> int:
    """Face of ``theta2 = atan2(Y, X)`` (general definition): 1, 2, or 0 on the plane."""
    sg = prm[P_FACE_A] * X + prm[P_FACE_B] * Y
    return FACE_1 if sg > 0 else (FACE_2 if sg < 0 else FACE_NONE)


@njit
def reduce_target(prm: np.ndarray, t0: float, t1: float, t2: float) -> Reduced:
    """Per-target constants of the scalar equation (derivation in :mod:`ntheo_pin.solve.exact`).

    Returns :class:`Reduced`
    ``(axis distance, |T - P1|, rho, alpha, cos ph, sin ph, Q0, qc, qs, q_perp (3), m (3), e (3))``:
    ``u = alpha + rho cos(tau)``,
    ``Q = Q0 + qc cos(tau) + qs sin(tau)``, ``tau = t1 - ph``.
    """
    c, h0, b = prm[P_C], prm[P_H0], prm[P_B]
    y00, y01, y02 = prm[P_PL] - prm[P_P2], prm[P_PL + 1] - prm[P_P2 + 1], prm[P_PL + 2] - prm[P_P2 + 2]
    q0, q1, q2 = t0 - prm[P_P1], t1 - prm[P_P1 + 1], t2 - prm[P_P1 + 2]
    qa = q0 * prm[P_W1] + q1 * prm[P_W1 + 1] + q2 * prm[P_W1 + 2]
    qp0, qp1, qp2 = q0 - qa * prm[P_W1], q1 - qa * prm[P_W1 + 1], q2 - qa * prm[P_W1 + 2]
    m0 = prm[P_W1 + 1] * q2 - prm[P_W1 + 2] * q1
    m1 = prm[P_W1 + 2] * q0 - prm[P_W1] * q2
    m2 = prm[P_W1] * q1 - prm[P_W1 + 1] * q0
    e0 = prm[P_P1] - prm[P_P2] + qa * prm[P_W1]
    e1 = prm[P_P1 + 1] - prm[P_P2 + 1] + qa * prm[P_W1 + 1]
    e2 = prm[P_P1 + 2] - prm[P_P2 + 2] + qa * prm[P_W1 + 2]
    ad = math.sqrt(qp0 * qp0 + qp1 * qp1 + qp2 * qp2)
    dist = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2)
    A = qp0 * prm[P_W2] + qp1 * prm[P_W2 + 1] + qp2 * prm[P_W2 + 2]
    Bc = -(m0 * prm[P_W2] + m1 * prm[P_W2 + 1] + m2 * prm[P_W2 + 2])
    rho = math.sqrt(A * A + Bc * Bc)
    cph, sph = (A / rho, Bc / rho) if rho > 0 else (1.0, 0.0)
    alpha = e0 * prm[P_W2] + e1 * prm[P_W2 + 1] + e2 * prm[P_W2 + 2] - h0 + c * b
    Q0 = b * b - (y00 * y00 + y01 * y01 + y02 * y02) + (e0 * e0 + e1 * e1 + e2 * e2) + ad * ad
    Qc_ = 2.0 * (e0 * qp0 + e1 * qp1 + e2 * qp2)
    Qs_ = -2.0 * (e0 * m0 + e1 * m1 + e2 * m2)
    qc = Qc_ * cph + Qs_ * sph
    qs = -Qc_ * sph + Qs_ * cph
    return Reduced(ad, dist, rho, alpha, cph, sph, Q0, qc, qs, qp0, qp1, qp2, m0, m1, m2, e0, e1, e2)


@njit
def on_axis(prm: np.ndarray, r: Reduced, singular_tol: float) -> bool:
    """True for a target on the vertical axis or where ``rho`` vanishes.

    On the axis: axis distance <= ``singular_tol max(|T - P1|, size)``; there every theta1 is a
    solution or none is.
    """
    return r.ad <= singular_tol * max(r.dist, prm[P_SIZE]) or not r.rho > 0


@njit
def newton_step(
    alpha: float, rho: float, c: float, Q0: float, qc: float, qs: float, sig: float, ct: float, st: float
) -> tuple[bool, float, float, float]:
    """One Newton step on ``phi_sigma(tau) = alpha + rho cos(tau) - sigma c sqrt(Q(tau))``.

    Works on ``(cos tau, sin tau)`` (angle-difference update, short series for
    small steps).  Returns ``(ok, step, cos, sin)``; ok False where phi' = 0.
    """
    sQ = math.sqrt(max(Q0 + qc * ct + qs * st, SQRT_FLOOR))
    f = alpha + rho * ct - sig * c * sQ
    df2 = -2.0 * sQ * rho * st - sig * c * (-qc * st + qs * ct)  # phi' times 2 sqrt(Q): one division
    if df2 == 0:
        return False, 0.0, ct, st
    d = 2.0 * sQ * f / df2
    if abs(d) > SERIES_STEP:
        cd, sd = math.cos(d), math.sin(d)
    else:
        d2 = d * d
        cd = 1.0 - 0.5 * d2 + d2 * d2 / 24.0
        sd = d * (1.0 - d2 / 6.0 + d2 * d2 / 120.0)
    return True, d, ct * cd + st * sd, st * cd - ct * sd


@njit
def line_at(prm: np.ndarray, r: Reduced, sig: float, ct: float, st: float) -> tuple[float, float, float, float, float]:
    """Back-substitution at a root tau of target ``r`` (:class:`Reduced`).

    ``(s = k, cos t1, sin t1, X, Y)``, theta2 = atan2(Y, X).

    ``s = -b + sigma sqrt(Q)``; theta2 by subproblem 1, the angle about w2 from
    ``PL + s VL - P2`` to ``T'(t1) - P2``.
    """
    Q0, qc, qs, cph, sph = r.Q0, r.qc, r.qs, r.cph, r.sph
    qp0, qp1, qp2, m0, m1, m2, e0, e1, e2 = r.qp0, r.qp1, r.qp2, r.m0, r.m1, r.m2, r.e0, r.e1, r.e2
    b = prm[P_B]
    y00, y01, y02 = prm[P_PL] - prm[P_P2], prm[P_PL + 1] - prm[P_P2 + 1], prm[P_PL + 2] - prm[P_P2 + 2]
    s = -b + sig * math.sqrt(max(Q0 + qc * ct + qs * st, 0.0))
    c1, s1 = ct * cph - st * sph, st * cph + ct * sph
    yv0 = e0 + qp0 * c1 - m0 * s1
    yv1 = e1 + qp1 * c1 - m1 * s1
    yv2 = e2 + qp2 * c1 - m2 * s1
    x00, x01, x02 = y00 + s * prm[P_VL], y01 + s * prm[P_VL + 1], y02 + s * prm[P_VL + 2]
    Y = (
        prm[P_W2] * (x01 * yv2 - x02 * yv1)
        + prm[P_W2 + 1] * (x02 * yv0 - x00 * yv2)
        + prm[P_W2 + 2] * (x00 * yv1 - x01 * yv0)
    )
    X = (
        x00 * yv0
        + x01 * yv1
        + x02 * yv2
        - (x00 * prm[P_W2] + x01 * prm[P_W2 + 1] + x02 * prm[P_W2 + 2])
        * (yv0 * prm[P_W2] + yv1 * prm[P_W2 + 1] + yv2 * prm[P_W2 + 2])
    )
    return s, c1, s1, X, Y
