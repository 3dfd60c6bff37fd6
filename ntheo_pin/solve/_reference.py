"""Reference backend of the exact solver in vectorised numpy (``backend="numpy"``).

The same algorithm as the compiled kernels of :mod:`.kernels` (derivation in
:mod:`ntheo_pin.solve.exact`), written with whole-array operations over
candidate slots: 4 quartic roots x 2 branches per target.  It is slower and is
kept as an independent implementation that the tests compare the kernels
against (same statuses, angles equal to rounding).
"""

from __future__ import annotations

import math

import numpy as np

from ..core.kinematics import faces_of_theta2, forward_params, wrap_angle
from ..core.lie import dot
from .estimate import orthogonal_estimate
from .kernels.layout import (
    AMBIGUOUS,
    CT_HI,
    CT_LO,
    DEDUP_TOL,
    LEAD_TINY,
    NEWTON_MAX,
    NEWTON_TOL,
    P_B,
    P_C,
    P_H0,
    P_P1,
    P_P2,
    P_PL,
    P_SIZE,
    P_VL,
    P_W1,
    P_W2,
    QUARTIC_ZERO,
    SQRT_FLOOR,
    VEC,
)

__all__ = ["solve_numpy", "select_numpy", "candidate_gap", "prm_lines"]


def prm_lines(prm: np.ndarray) -> dict[str, np.ndarray]:
    """The axis lines packed in the kernel constants ``prm`` (:func:`ntheo_pin.solve.exact.kernel_params`)."""
    slots = (P_W1, P_P1, P_W2, P_P2, P_VL, P_PL)
    return {k: prm[i : i + VEC] for i, k in zip(slots, ("w1", "p1", "w2", "p2", "wl", "pl"))}


def _quad_np(beta, gamma):
    """Both roots of y^2 + beta y + gamma (complex arrays), cancellation-free."""
    d = np.sqrt(beta * beta - 4.0 * gamma)
    d = np.where((np.conj(beta) * d).real >= 0, d, -d)
    y1 = -0.5 * (beta + d)
    y2 = np.where(y1 != 0, gamma / np.where(y1 != 0, y1, 1.0), 0.0)
    return y1, y2


def _quartic_np(a, b, c, d) -> np.ndarray:
    """Roots of z^4 + a z^3 + b z^2 + c z + d (complex arrays (N,)), Ferrari; (N, 4)."""
    a4 = a / 4.0
    p = b - 6.0 * a4 * a4
    q = c - 2.0 * a4 * b + 8.0 * a4**3
    r = d - a4 * c + a4 * a4 * b - 3.0 * a4**4
    # resolvent m^3 + A m^2 + B m + C = 0 (Cardano, complex)
    A, B, C = -0.5 * p, -r, 0.5 * p * r - 0.125 * q * q
    Q3 = (A * A - 3.0 * B) / 9.0
    R3 = (2.0 * A**3 - 9.0 * A * B + 27.0 * C) / 54.0
    sq = np.sqrt(R3 * R3 - Q3**3)
    sq = np.where((np.conj(R3) * sq).real >= 0, sq, -sq)
    U = -((R3 + sq) ** (1.0 / 3.0))
    V = np.where(U != 0, Q3 / np.where(U != 0, U, 1.0), 0.0)
    h = 0.5j * math.sqrt(3.0) * (U - V)
    best = (U + V) - A / 3.0
    for m in (-0.5 * (U + V) - A / 3.0 + h, -0.5 * (U + V) - A / 3.0 - h):
        best = np.where(np.abs(2.0 * m - p) > np.abs(2.0 * best - p), m, best)
    m = best
    S = np.sqrt(2.0 * m - p)
    tiny = np.abs(S) <= QUARTIC_ZERO
    Ss = np.where(tiny, 1.0, S)
    y1, y2 = _quad_np(-Ss, m + q / (2.0 * Ss))
    y3, y4 = _quad_np(Ss, m - q / (2.0 * Ss))
    # S = 0: biquadratic y^4 + p y^2 + r
    w1, w2 = _quad_np(p, r)
    b1, b2 = np.sqrt(w1), np.sqrt(w2)
    y = np.stack(
        [np.where(tiny, b1, y1), np.where(tiny, -b1, y2), np.where(tiny, b2, y3), np.where(tiny, -b2, y4)], axis=1
    )
    return y - a4[:, None]


def solve_numpy(prm: np.ndarray, T: np.ndarray, residual_tol: float, singular_tol: float):
    # long: one vectorised pass of the algorithm, step for step beside the compiled kernel
    """All lines through each target, vectorised; see the module docstring.

    Returns ``(out, axis_distance (N,), singular (N,))``, ``out`` mapping
    ``t1, t2, k, res, valid, it`` to ``(N, 8)`` candidate-slot arrays (4 quartic
    roots x 2 branches; the second branch only where ambiguous).
    """
    w1, p1, w2, p2, vl, pl = (prm[i : i + VEC] for i in (P_W1, P_P1, P_W2, P_P2, P_VL, P_PL))
    size, c, h0, b = prm[P_SIZE], prm[P_C], prm[P_H0], prm[P_B]
    y0 = pl - p2
    N = T.shape[0]
    q = T - p1
    qa = q @ w1
    qp = q - qa[:, None] * w1
    mm = np.cross(np.broadcast_to(w1, q.shape), q)
    e = (p1 - p2) + qa[:, None] * w1
    ad = np.sqrt(dot(qp, qp))
    dist = np.sqrt(dot(q, q))
    A = qp @ w2
    Bc = -(mm @ w2)
    alpha = e @ w2 - h0 + c * b
    rho = np.hypot(A, Bc)
    singular = (ad <= singular_tol * np.maximum(dist, size)) | ~(rho > 0)
    ph = np.arctan2(Bc, A)
    Q0 = b * b - y0 @ y0 + dot(e, e) + ad * ad
    Qc_, Qs_ = 2.0 * dot(e, qp), -2.0 * dot(e, mm)
    cph, sph = np.cos(ph), np.sin(ph)
    qc = Qc_ * cph + Qs_ * sph
    qs = -Qc_ * sph + Qs_ * cph
    # quartic z^4 + beta z^3 + a z^2 + conj(beta) z + 1 (tau = t1 - ph)
    rr = np.where(singular | (rho <= 0), 1.0, rho)
    K0 = alpha * alpha + 0.5 * rr * rr - c * c * Q0
    K1 = 2.0 * alpha * rr - c * c * qc
    K2 = -c * c * qs
    beta = (2.0 * K1 - 2.0j * K2) / (rr * rr)
    a2 = (4.0 * K0 / (rr * rr)).astype(complex)
    z = _quartic_np(beta, a2, np.conj(beta), np.ones(N, complex))
    # leading coefficient ~ 0 (nearly parallel axes): F of first degree, its two roots as starts
    lead = 0.5 * rr * rr < LEAD_TINY * np.maximum(np.maximum(np.abs(K0), np.abs(K1)), np.abs(K2))
    if lead.any():
        R = np.hypot(K1[lead], K2[lead])
        Rs = np.where(R > 0, R, 1.0)
        x = np.clip(-K0[lead] / Rs, -1.0, 1.0)
        y = np.sqrt(1.0 - x * x)
        cp, sp = K1[lead] / Rs, K2[lead] / Rs
        z1 = np.where(R > 0, (cp * x - sp * y) + 1j * (sp * x + cp * y), 0.0)
        z2 = np.where(R > 0, (cp * x + sp * y) + 1j * (sp * x - cp * y), 0.0)
        z[lead] = np.stack([z1, z2, np.zeros_like(z1), np.zeros_like(z1)], axis=1)
    az2 = z.real**2 + z.imag**2
    tau0 = np.angle(z)
    near = (az2 >= CT_LO) & (az2 <= CT_HI) & ~(singular | (rho <= 0))[:, None]

    def Qf(t):
        return Q0[:, None] + qc[:, None] * np.cos(t) + qs[:, None] * np.sin(t)

    Qv = np.maximum(Qf(tau0), 0.0)
    uv = alpha[:, None] + rho[:, None] * np.cos(tau0)
    scale = np.abs(alpha)[:, None] + rho[:, None]
    amb = np.abs(c) * np.sqrt(Qv) <= AMBIGUOUS * scale
    sig = np.where(uv * c >= 0, 1.0, -1.0)
    tau = np.concatenate([tau0, tau0], axis=1)
    sg = np.concatenate([sig, -sig], axis=1)
    act = np.concatenate([near, near & amb], axis=1)
    # Newton on phi_sigma (vectorised, compressing the active set)
    rows, cols = np.nonzero(act)
    t = tau[rows, cols]
    sgn = sg[rows, cols]
    al, rh, q0_, qc1, qs1 = alpha[rows], rho[rows], Q0[rows], qc[rows], qs[rows]
    its = np.zeros(t.shape, np.int64)
    live = np.arange(t.size)
    for _ in range(NEWTON_MAX):
        if live.size == 0:
            break
        tt = t[live]
        ct, st = np.cos(tt), np.sin(tt)
        Qx = q0_[live] + qc1[live] * ct + qs1[live] * st
        sQ = np.sqrt(np.maximum(Qx, SQRT_FLOOR))
        f = al[live] + rh[live] * ct - sgn[live] * c * sQ
        dQ = -qc1[live] * st + qs1[live] * ct
        df = -rh[live] * st - sgn[live] * c * dQ / (2.0 * sQ)
        good = df != 0
        step = np.where(good, f / np.where(good, df, 1.0), 0.0)
        t[live] = tt - step
        its[live] += 1
        stop = ~good | (np.abs(step) <= NEWTON_TOL)
        live = live[~stop]
    # back-substitution: s, theta1, theta2
    t1 = wrap_angle(t + ph[rows])
    s = -b + sgn * np.sqrt(np.maximum(Q0[rows] + qc[rows] * np.cos(t) + qs[rows] * np.sin(t), 0.0))
    ct1, st1 = np.cos(t1), np.sin(t1)
    yv = e[rows] + qp[rows] * ct1[:, None] - mm[rows] * st1[:, None]
    x0 = y0 + s[:, None] * vl
    t2 = np.arctan2(np.cross(x0, yv) @ w2, dot(x0, yv) - (x0 @ w2) * (yv @ w2))
    th = np.stack([t1, t2], axis=1)
    P, V = forward_params(prm_lines(prm), th)
    D = T[rows] - P
    k = dot(D, V)
    res = np.sqrt(dot(np.cross(D, V), np.cross(D, V)))
    # a line through the target at the laser point itself (k ~ 0) is no aim
    val = (res <= residual_tol * np.maximum(np.abs(k), size)) & (np.abs(k) > residual_tol * size)
    shape = (N, 8)
    out: dict[str, np.ndarray] = {n: np.zeros(shape) for n in ("t1", "t2", "k", "res")}
    out["valid"] = np.zeros(shape, bool)
    out["it"] = np.zeros(shape, np.int64)
    for n, v in (("t1", t1), ("t2", t2), ("k", k), ("res", res), ("valid", val), ("it", its)):
        out[n][rows, cols] = v
    # merge duplicates (keep the first slot)
    for j in range(1, 8):
        for i in range(j):
            same = (
                out["valid"][:, i]
                & out["valid"][:, j]
                & (np.abs(wrap_angle(out["t1"][:, i] - out["t1"][:, j])) <= DEDUP_TOL)
                & (np.abs(wrap_angle(out["t2"][:, i] - out["t2"][:, j])) <= DEDUP_TOL)
            )
            out["valid"][:, j] &= ~same
    return out, ad, singular


def select_numpy(out, face, theo, T):
    """Per target the front solution of ``face`` (nearest the orthogonal estimate if several).

    Returns ``(N,)`` slot index, -1 where the face has no front solution.
    """
    f = faces_of_theta2(theo, out["t2"])
    ok = out["valid"] & (out["k"] > 0) & (f == face)
    cnt = ok.sum(axis=1)
    j = np.where(cnt > 0, np.argmax(ok, axis=1), -1)
    many = np.flatnonzero(cnt > 1)
    if many.size:
        est = orthogonal_estimate(theo, T[many], face)[0]
        d = wrap_angle(out["t1"][many] - est[:, :1]) ** 2 + wrap_angle(out["t2"][many] - est[:, 1:]) ** 2
        j[many] = np.argmin(np.where(ok[many], d, np.inf), axis=1)
    return j


def candidate_gap(out) -> np.ndarray:
    """(N, 8) distance in theta1 to the nearest other front solution [rad] (pi if none)."""
    g = np.full(out["t1"].shape, np.pi)
    front = out["valid"] & (out["k"] > 0)
    for i in range(8):
        for j in range(8):
            if i != j:
                d = np.abs(wrap_angle(out["t1"][:, i] - out["t1"][:, j]))
                both = front[:, i] & front[:, j]
                g[:, i] = np.where(both, np.minimum(g[:, i], d), g[:, i])
    return g
