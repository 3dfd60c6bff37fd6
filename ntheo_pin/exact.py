"""Exact all-branch aiming: every laser line through a target, in closed form.

Derivation (frames: instrument base frame at home, instrument unit, radians).
A point x lies on the moved laser line iff ``x = g(theta)(PL + s VL)`` for some
s (eqs. 9-10); g is rigid and VL is unit, so then ``s = (x - P).V = k``, the
range of eq. 11.  Write ``g = exp(xi1 t1) exp(xi2 t2)`` and move the target
into the alidade frame, ``T'(t1) = R1(-t1)(T - P1) + P1``.  The condition is
``R2(t2)(PL + s VL - P2) + P2 = T'(t1)``: a rotation about the horizontal axis
(w2, P2) taking the laser point at distance s onto T'.  Such a rotation exists
iff both points have the same height ``h(x) = w2.(x - P2)`` and the same
distance ``|x - P2|`` from P2 (Paden-Kahan subproblem 1 solvability).  With
``y0 = PL - P2``, ``c = w2.VL``, ``h0 = w2.y0``, ``b = y0.VL``:

    h0 + c s = H(t1) := w2.(T'(t1) - P2)                      (height)
    |y0 + s VL|^2 = D(t1) := |T'(t1) - P2|^2                  (distance)

With ``q = T - P1 = qa w1 + q_perp``, ``m = w1 x q`` and
``e = P1 - P2 + qa w1``, ``T'(t1) - P2 = e + q_perp cos t1 - m sin t1``, so H
and D are first-order trigonometric polynomials.  The distance equation gives
``s = -b + sigma sqrt(Q(t1))``, ``Q = b^2 - |y0|^2 + D`` (``|y0|^2 - b^2`` is
the squared distance from P2 to the home laser line, so ``Q < 0`` where the
target is nearer to P2 than the laser line ever comes), sigma = +-1 (the
branch; sigma = +1 is the far, usual one).  Substituting in the height
equation gives one scalar equation per branch,

    phi_sigma(t1) = u(t1) - sigma c sqrt(Q(t1)) = 0,   u = H - h0 + c b
                  = alpha + rho cos(tau) with tau = t1 - phase,

where ``rho = |w2 x w1| * axis distance of T``.  Squaring gives
``F = u^2 - c^2 Q = 0``, a trigonometric polynomial of degree 2; with
``z = exp(i tau)`` it is the self-inversive quartic
``z^4 + beta z^3 + a z^2 + conj(beta) z + 1 = 0`` (leading coefficient rho^2/4,
non-zero away from the vertical axis): at most 4 lines through a target, real
solutions on |z| = 1.  For the paper's instrument c = w2.VL ~ 0.004, so the
two roots near each zero of u (one per branch) are only ~2c apart and a
quartic root is accurate to ~sqrt(eps) only; each quartic root (Ferrari,
complex arithmetic) is therefore used as the start of Newton's method on the
unsquared branch function phi_sigma, whose roots are simple, to reach machine
precision.  The branch of a root is the sign of ``u / c`` there; where the two
branches cannot be told apart (``|c| sqrt(Q)`` below ``AMBIGUOUS`` times the
scale of u, e.g. c = 0) the root is polished on both.  Then
``s = -b + sigma sqrt(Q)`` and theta2 in closed form (subproblem 1): the angle
about w2 from ``PL + s VL - P2`` to ``T'(t1) - P2``.

Every candidate is checked independently with the forward kinematics: a line
is accepted when the perpendicular distance of the target from the beam is at
most ``residual_tol * max(|k|, size)``; duplicates (angles equal to
``DEDUP_TOL``) are merged.  A front solution has k > 0.

Statuses: ``ok`` (a front solution on the requested face);
``unreachable`` (no laser line through the target has it in front on that
face: e.g. nearer to the horizontal axis than the laser line comes, inside
the cone of half-angle ~asin(c) about the vertical axis that the beam never
sweeps, or behind the laser only); ``singular`` (axis distance <=
``singular_tol * max(distance from P1, size)``, where theta1 is undefined; the
row's ``axis_distance`` tells how close a target is, theta1's sensitivity to a
target error being ~1 / axis_distance [rad per unit]).

Face selection: face 1 (theta2 in (0, pi)) or 2 (theta2 in (-pi, 0)) returns
the front solution of that face; where a face holds two (near the instrument,
or near the vertical axis) the one nearest (in angle) to the orthogonal
estimate of eq. 14, i.e. the one a nominal instrument would point to.
``face="all"`` returns every front solution (one row each, ``index`` naming
the target; a target with none gets one row with its status, face 0).
``extra`` holds ``n_lines`` (lines through the target, front or back),
``n_front`` (front solutions) and ``root_gap`` (distance in theta1 [rad] to the
nearest other front solution, pi if none: small near the edge of the reachable
region, where two solutions merge and the angles become ill-conditioned).

Implementation: a compiled numba kernel when numba is importable (one pass per
target, no temporaries; for face 1/2 a certified quartic-free fast path, see
:func:`_nb_fast_face`, with the quartic path as fallback), else the same
algorithm in vectorised numpy (``backend="numpy"``, or environment variable
``NTHEO_PIN_NO_NUMBA=1``); both give the same statuses and agree to rounding
(tested).  The numpy path and ``face="all"`` work in chunks of ``CHUNK``
targets to bound memory.
"""

from __future__ import annotations

import math
import os

import numpy as np

from .aiming import AimResult, RESIDUAL_TOL, SINGULAR_TOL, STATUSES, check_targets, orthogonal_estimate
from .errors import SolverError
from .kinematics import forward, wrap_angle

__all__ = ["aim_exact", "solve_lines", "HAVE_NUMBA", "AMBIGUOUS", "DEDUP_TOL", "CIRCLE_TOL"]

#: Branch ambiguity threshold (relative): polish on both branches below it.
AMBIGUOUS = 1e-6
#: Two solutions whose angles agree to this [rad] are one.
DEDUP_TOL = 1e-8
#: Quartic roots with |log|z|| above this are not near a real angle.
CIRCLE_TOL = 0.25
#: Newton: stop when the step is below this [rad] (a few ulps of pi); iteration cap.
NEWTON_TOL = 2e-15
NEWTON_MAX = 30
#: Targets per chunk on the candidate-slot path (face="all" or the numpy backend).
CHUNK = 65536
#: Fast path: stop Newton after a step below this [rad] (certified quadratic regime).
FAST_STEP = 1e-9
#: Fast path only where |cos(tau)| stays below this on the root arcs.
FAST_COS_MAX = 0.99
_CT_LO, _CT_HI = math.exp(-2.0 * CIRCLE_TOL), math.exp(2.0 * CIRCLE_TOL)

_OK, _UNREACHABLE, _SINGULAR = STATUSES.index("ok"), STATUSES.index("unreachable"), \
    STATUSES.index("singular")

try:  # optional compiled fast path; NTHEO_PIN_NO_NUMBA=1 forces the numpy backend
    if os.environ.get("NTHEO_PIN_NO_NUMBA", "") not in ("", "0"):
        raise ImportError("disabled by NTHEO_PIN_NO_NUMBA")
    import numba as _numba
    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - depends on the environment
    _numba = None
    HAVE_NUMBA = False


def _params(theo) -> np.ndarray:
    """Instrument constants packed for the kernels, (29,) float.

    ``w1 p1 w2 p2 vl pl | size, c = w2.VL, h0 = w2.y0, b = y0.VL | C, w1 x w2, w1.w2``
    with ``y0 = PL - P2`` and C the centre used by the orthogonal estimate.
    """
    from .aiming import _instrument_centre
    w1, p1 = theo.vertical.direction, theo.vertical.point
    w2, p2 = theo.horizontal.direction, theo.horizontal.point
    vl, pl = theo.laser.direction, theo.laser.point
    y0 = pl - p2
    return np.concatenate([w1, p1, w2, p2, vl, pl,
                           [theo.size, float(w2 @ vl), float(w2 @ y0), float(y0 @ vl)],
                           _instrument_centre(theo), np.cross(w1, w2), [float(w1 @ w2)]]).astype(float)


# --------------------------------------------------------------------------- numpy
def _cross(a, b):
    return np.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
                     a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)


def _dot(a, b):
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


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
    q = c - 2.0 * a4 * b + 8.0 * a4 ** 3
    r = d - a4 * c + a4 * a4 * b - 3.0 * a4 ** 4
    # resolvent m^3 + A m^2 + B m + C = 0 (Cardano, complex)
    A, B, C = -0.5 * p, -r, 0.5 * p * r - 0.125 * q * q
    Q3 = (A * A - 3.0 * B) / 9.0
    R3 = (2.0 * A ** 3 - 9.0 * A * B + 27.0 * C) / 54.0
    sq = np.sqrt(R3 * R3 - Q3 ** 3)
    sq = np.where((np.conj(R3) * sq).real >= 0, sq, -sq)
    U = -(R3 + sq) ** (1.0 / 3.0)
    V = np.where(U != 0, Q3 / np.where(U != 0, U, 1.0), 0.0)
    h = 0.5j * math.sqrt(3.0) * (U - V)
    best = None
    for m in ((U + V) - A / 3.0, -0.5 * (U + V) - A / 3.0 + h, -0.5 * (U + V) - A / 3.0 - h):
        if best is None:
            best = m
        else:
            best = np.where(np.abs(2.0 * m - p) > np.abs(2.0 * best - p), m, best)
    m = best
    S = np.sqrt(2.0 * m - p)
    tiny = np.abs(S) <= 1e-300
    Ss = np.where(tiny, 1.0, S)
    y1, y2 = _quad_np(-Ss, m + q / (2.0 * Ss))
    y3, y4 = _quad_np(Ss, m - q / (2.0 * Ss))
    # S = 0: biquadratic y^4 + p y^2 + r
    w1, w2 = _quad_np(p, r)
    b1, b2 = np.sqrt(w1), np.sqrt(w2)
    y = np.stack([np.where(tiny, b1, y1), np.where(tiny, -b1, y2),
                  np.where(tiny, b2, y3), np.where(tiny, -b2, y4)], axis=1)
    return y - a4[:, None]


def _solve_numpy(prm: np.ndarray, T: np.ndarray, residual_tol: float, singular_tol: float):
    """All lines through each target, vectorised; see the module docstring.

    Returns ``(out, axis_distance (N,), singular (N,))``, ``out`` mapping
    ``t1, t2, k, res, valid, it`` to ``(N, 8)`` candidate-slot arrays (4 quartic
    roots x 2 branches; the second branch only where ambiguous).
    """
    w1, p1, w2, p2, vl, pl = (prm[3 * i:3 * i + 3] for i in range(6))
    size, c, h0, b = prm[18], prm[19], prm[20], prm[21]
    y0 = pl - p2
    N = T.shape[0]
    q = T - p1
    qa = q @ w1
    qp = q - qa[:, None] * w1
    mm = _cross(np.broadcast_to(w1, q.shape), q)
    e = (p1 - p2) + qa[:, None] * w1
    ad = np.sqrt(_dot(qp, qp))
    dist = np.sqrt(_dot(q, q))
    A = qp @ w2
    Bc = -(mm @ w2)
    alpha = e @ w2 - h0 + c * b
    rho = np.hypot(A, Bc)
    singular = (ad <= singular_tol * np.maximum(dist, size)) | ~(rho > 0)
    ph = np.arctan2(Bc, A)
    Q0 = b * b - y0 @ y0 + _dot(e, e) + ad * ad
    Qc_, Qs_ = 2.0 * _dot(e, qp), -2.0 * _dot(e, mm)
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
    az2 = z.real ** 2 + z.imag ** 2
    tau0 = np.angle(z)
    near = (az2 >= _CT_LO) & (az2 <= _CT_HI) & ~(singular | (rho <= 0))[:, None]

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
        sQ = np.sqrt(np.maximum(Qx, 1e-300))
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
    t2 = np.arctan2(_cross(x0, yv) @ w2, _dot(x0, yv) - (x0 @ w2) * (yv @ w2))
    th = np.stack([t1, t2], axis=1)
    P = _forward_P(prm, th)
    V = _forward_V(prm, th)
    D = T[rows] - P
    k = _dot(D, V)
    res = np.sqrt(_dot(_cross(D, V), _cross(D, V)))
    val = res <= residual_tol * np.maximum(np.abs(k), size)
    shape = (N, 8)
    out = {n: np.zeros(shape) for n in ("t1", "t2", "k", "res")}
    out["valid"] = np.zeros(shape, bool)
    out["it"] = np.zeros(shape, np.int64)
    for n, v in (("t1", t1), ("t2", t2), ("k", k), ("res", res), ("valid", val), ("it", its)):
        out[n][rows, cols] = v
    # merge duplicates (keep the first slot)
    for j in range(1, 8):
        for i in range(j):
            same = (out["valid"][:, i] & out["valid"][:, j]
                    & (np.abs(wrap_angle(out["t1"][:, i] - out["t1"][:, j])) <= DEDUP_TOL)
                    & (np.abs(wrap_angle(out["t2"][:, i] - out["t2"][:, j])) <= DEDUP_TOL))
            out["valid"][:, j] &= ~same
    return out, ad, singular


def _rot_np(w, t, x):
    c, s = np.cos(t)[:, None], np.sin(t)[:, None]
    return x * c + _cross(np.broadcast_to(w, x.shape), x) * s + w * ((x @ w)[:, None] * (1.0 - c))


def _forward_P(prm, th):
    w1, p1, w2, p2, vl, pl = (prm[3 * i:3 * i + 3] for i in range(6))
    x = _rot_np(w2, th[:, 1], np.broadcast_to(pl - p2, (th.shape[0], 3))) + (p2 - p1)
    return _rot_np(w1, th[:, 0], x) + p1


def _forward_V(prm, th):
    w1, w2, vl = prm[0:3], prm[6:9], prm[12:15]
    return _rot_np(w1, th[:, 0], _rot_np(w2, th[:, 1], np.broadcast_to(vl, (th.shape[0], 3))))


def _select_numpy(out, face, theo, T):
    """Per target the front solution of ``face`` (nearest the orthogonal estimate if several).

    Returns ``(N,)`` slot index, -1 where the face has no front solution.
    """
    f = np.where(out["t2"] > 0, 1, np.where(out["t2"] < 0, 2, 0))
    ok = out["valid"] & (out["k"] > 0) & (f == face)
    cnt = ok.sum(axis=1)
    j = np.where(cnt > 0, np.argmax(ok, axis=1), -1)
    many = np.flatnonzero(cnt > 1)
    if many.size:
        est = orthogonal_estimate(theo, T[many], face)[0]
        d = (wrap_angle(out["t1"][many] - est[:, :1]) ** 2
             + wrap_angle(out["t2"][many] - est[:, 1:]) ** 2)
        j[many] = np.argmin(np.where(ok[many], d, np.inf), axis=1)
    return j


def _gap(out) -> np.ndarray:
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


# --------------------------------------------------------------------------- numba
# Scalar kernels: the same algorithm as _solve_numpy, compiled by numba when it
# is installed (plain Python functions otherwise, unused).  Trigonometry is kept
# to a minimum: the quartic root z gives (cos, sin) of tau directly, Newton steps
# update (cos, sin) by the angle-difference formulas, theta2's (cos, sin) come
# from the subproblem-1 vectors.
if HAVE_NUMBA:
    _njit = _numba.njit(cache=True, nogil=True, error_model="numpy")
else:  # pragma: no cover
    def _njit(f):
        return f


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
    a = math.atan2(w.imag, w.real) / 3.0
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
def _nb_about(w, a0, a1, a2, b0, b1, b2):
    da = a0 * w[0] + a1 * w[1] + a2 * w[2]
    db = b0 * w[0] + b1 * w[1] + b2 * w[2]
    x0, x1, x2 = a0 - w[0] * da, a1 - w[1] * da, a2 - w[2] * da
    y0, y1, y2 = b0 - w[0] * db, b1 - w[1] * db, b2 - w[2] * db
    cr = w[0] * (x1 * y2 - x2 * y1) + w[1] * (x2 * y0 - x0 * y2) + w[2] * (x0 * y1 - x1 * y0)
    return math.atan2(cr, x0 * y0 + x1 * y1 + x2 * y2)


@_njit
def _nb_estimate(prm, t0, t1, t2, face):
    """Orthogonal estimate (eq. 14), as :func:`ntheo_pin.aiming.orthogonal_estimate`."""
    w1, w2, C, n12 = prm[0:3], prm[6:9], prm[22:25], prm[25:28]
    c12 = prm[28]
    u0, u1, u2 = t0 - C[0], t1 - C[1], t2 - C[2]
    n = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
    if not n > 0:
        n = 1.0
    u0, u1, u2 = u0 / n, u1 / n, u2 / n
    den = 1.0 - c12 * c12
    a1 = u0 * prm[0] + u1 * prm[1] + u2 * prm[2]
    a2 = prm[6] * prm[12] + prm[7] * prm[13] + prm[8] * prm[14]
    al = (a1 - c12 * a2) / den
    be = (a2 - c12 * a1) / den
    g = math.sqrt(max((1.0 - al * al - be * be - 2.0 * al * be * c12) / den, 0.0))
    bt1, bt2 = 0.0, 0.0
    for i in range(2):
        sg = g if i == 0 else -g
        z0 = al * prm[0] + be * prm[6] + sg * n12[0]
        z1 = al * prm[1] + be * prm[7] + sg * n12[1]
        z2 = al * prm[2] + be * prm[8] + sg * n12[2]
        a2_ = _nb_wrap(_nb_about(w2, prm[12], prm[13], prm[14], z0, z1, z2))
        a1_ = _nb_wrap(_nb_about(w1, z0, z1, z2, u0, u1, u2))
        if i == 0:
            bt1, bt2 = a1_, a2_
        elif ((a2_ > 0) == (face == 1)) and ((bt2 > 0) != (face == 1)):
            bt1, bt2 = a1_, a2_
    return bt1, bt2


@_njit
def _nb_solve_one(prm, T, residual_tol, singular_tol, o_t1, o_t2, o_k, o_res, o_val, o_it, z):
    size, c, h0, b = prm[18], prm[19], prm[20], prm[21]
    y00, y01, y02 = prm[15] - prm[9], prm[16] - prm[10], prm[17] - prm[11]
    q0, q1, q2 = T[0] - prm[3], T[1] - prm[4], T[2] - prm[5]
    qa = q0 * prm[0] + q1 * prm[1] + q2 * prm[2]
    qp0, qp1, qp2 = q0 - qa * prm[0], q1 - qa * prm[1], q2 - qa * prm[2]
    m0 = prm[1] * q2 - prm[2] * q1
    m1 = prm[2] * q0 - prm[0] * q2
    m2 = prm[0] * q1 - prm[1] * q0
    e0, e1, e2 = prm[3] - prm[9] + qa * prm[0], prm[4] - prm[10] + qa * prm[1], prm[5] - prm[11] + qa * prm[2]
    ad = math.sqrt(qp0 * qp0 + qp1 * qp1 + qp2 * qp2)
    dist = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2)
    for j in range(8):
        o_val[j] = False
        o_it[j] = 0
    A = qp0 * prm[6] + qp1 * prm[7] + qp2 * prm[8]
    Bc = -(m0 * prm[6] + m1 * prm[7] + m2 * prm[8])
    rho = math.hypot(A, Bc)
    if ad <= singular_tol * max(dist, size) or not rho > 0:
        return ad, True
    alpha = e0 * prm[6] + e1 * prm[7] + e2 * prm[8] - h0 + c * b
    cph, sph = A / rho, Bc / rho
    Q0 = b * b - (y00 * y00 + y01 * y01 + y02 * y02) + (e0 * e0 + e1 * e1 + e2 * e2) + ad * ad
    Qc_ = 2.0 * (e0 * qp0 + e1 * qp1 + e2 * qp2)
    Qs_ = -2.0 * (e0 * m0 + e1 * m1 + e2 * m2)
    qc = Qc_ * cph + Qs_ * sph
    qs = -Qc_ * sph + Qs_ * cph
    K0 = alpha * alpha + 0.5 * rho * rho - c * c * Q0
    K1 = 2.0 * alpha * rho - c * c * qc
    K2 = -c * c * qs
    beta = (2.0 * K1 - 2.0j * K2) / (rho * rho)
    a2 = 4.0 * K0 / (rho * rho) + 0.0j
    _nb_quartic(beta, a2, np.conj(beta), 1.0 + 0.0j, z)
    scale = abs(alpha) + rho
    for slot in range(8):
        zi = z[slot % 4]
        az2 = zi.real * zi.real + zi.imag * zi.imag
        if not (_CT_LO <= az2 <= _CT_HI):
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
            sQ = math.sqrt(max(Q0 + qc * ct + qs * st, 1e-300))
            f = alpha + rho * ct - sig * c * sQ
            df = -rho * st - sig * c * (-qc * st + qs * ct) / (2.0 * sQ)
            it += 1
            if df == 0:
                break
            d = f / df
            if abs(d) > 1e-3:
                cd, sd = math.cos(d), math.sin(d)
            else:
                d2 = d * d
                cd = 1.0 - 0.5 * d2 + d2 * d2 / 24.0
                sd = d * (1.0 - d2 / 6.0 + d2 * d2 / 120.0)
            ct, st = ct * cd + st * sd, st * cd - ct * sd
            if abs(d) <= NEWTON_TOL:
                break
        nr = math.sqrt(ct * ct + st * st)
        ct, st = ct / nr, st / nr
        s = -b + sig * math.sqrt(max(Q0 + qc * ct + qs * st, 0.0))
        c1, s1 = ct * cph - st * sph, st * cph + ct * sph
        t1 = math.atan2(s1, c1)
        yv0 = e0 + qp0 * c1 - m0 * s1
        yv1 = e1 + qp1 * c1 - m1 * s1
        yv2 = e2 + qp2 * c1 - m2 * s1
        x00, x01, x02 = y00 + s * prm[12], y01 + s * prm[13], y02 + s * prm[14]
        Y = (prm[6] * (x01 * yv2 - x02 * yv1) + prm[7] * (x02 * yv0 - x00 * yv2)
             + prm[8] * (x00 * yv1 - x01 * yv0))
        X = (x00 * yv0 + x01 * yv1 + x02 * yv2
             - (x00 * prm[6] + x01 * prm[7] + x02 * prm[8]) * (yv0 * prm[6] + yv1 * prm[7] + yv2 * prm[8]))
        t2 = math.atan2(Y, X)
        r2 = math.hypot(X, Y)
        c2, s2 = (X / r2, Y / r2) if r2 > 0 else (1.0, 0.0)
        k, res = _nb_check(prm, T[0], T[1], T[2], c1, s1, c2, s2)
        o_it[slot] = it
        if not res <= residual_tol * max(abs(k), size):
            continue
        dup = False
        for i in range(slot):
            if o_val[i] and abs(_nb_wrap(o_t1[i] - t1)) <= DEDUP_TOL \
                    and abs(_nb_wrap(o_t2[i] - t2)) <= DEDUP_TOL:
                dup = True
        o_t1[slot], o_t2[slot], o_k[slot], o_res[slot] = t1, t2, k, res
        o_val[slot] = not dup
    return ad, False


@_njit
def _nb_solve_all(prm, T, residual_tol, singular_tol, t1, t2, k, res, val, it, ad, sing, gap, nl,
                  fast):
    z = np.empty(4, np.complex128)
    cand = np.empty((4, 6))
    size = prm[18]
    for n in range(T.shape[0]):
        done = False
        if fast:
            okf, ncand, nsig, adn = _nb_fast_lines(prm, T[n, 0], T[n, 1], T[n, 2], singular_tol, cand)
            if okf:
                done = True
                for i in range(8):
                    val[n, i] = False
                    it[n, i] = 0
                for i in range(ncand):
                    c1, s1, X, Y = cand[i, 1], cand[i, 2], cand[i, 3], cand[i, 4]
                    r2 = math.sqrt(X * X + Y * Y)
                    if not r2 > 0:
                        done = False
                        break
                    kk, rr = _nb_check(prm, T[n, 0], T[n, 1], T[n, 2], c1, s1, X / r2, Y / r2)
                    if not rr <= residual_tol * max(abs(kk), size):
                        done = False
                        break
                    t1[n, i], t2[n, i] = math.atan2(s1, c1), math.atan2(Y, X)
                    k[n, i], res[n, i], val[n, i], it[n, i] = kk, rr, True, int(cand[i, 5])
                if done:
                    ad[n], sing[n], nl[n] = adn, False, 4
        if not done:
            ad[n], sing[n] = _nb_solve_one(prm, T[n], residual_tol, singular_tol, t1[n], t2[n], k[n],
                                           res[n], val[n], it[n], z)
            c = 0
            for i in range(8):
                if val[n, i]:
                    c += 1
            nl[n] = c
        for i in range(8):  # distance in theta1 to the nearest other front solution
            g = math.pi
            if val[n, i] and k[n, i] > 0:
                for j in range(8):
                    if j != i and val[n, j] and k[n, j] > 0:
                        d = abs(t1[n, i] - t1[n, j])
                        g = min(g, d, 2.0 * math.pi - d)
            gap[n, i] = g


@_njit
def _nb_fast_lines(prm, t0, t1, t2, singular_tol, cand):
    """Certified quartic-free lines through one target; ``(False, ...)`` -> use the general path.

    Returns ``(ok, ncand, nsig, axis_distance)``; rows ``cand[:ncand]`` hold
    ``s (= range k), cos t1, sin t1, X, Y, iterations`` with
    ``theta2 = atan2(Y, X)``.  ``nsig = 1``: only the sigma = +1 lines (both
    front; the two sigma = -1 lines are certified to be behind the laser).

    With ``Qmin = min Q > 0`` every root of F has ``|u| <= M = |c| sqrt(max Q)``,
    i.e. ``cos(tau)`` in ``[C0 - dl, C0 + dl]`` (``C0 = -alpha / rho``,
    ``dl = M / rho``).  When that interval stays inside (-1, 1) the roots lie on
    two disjoint arcs (sin tau > 0 and < 0) with ``|sin tau| >= smin``, and when
    ``rho smin > 2 |c| max|Q'| / (2 sqrt(Qmin))`` each branch function is
    strictly monotone on each arc and changes sign across it: exactly one root
    per branch per arc, four lines in all, found by Newton from the arc centre
    without the quartic.  There ``|phi'| >= rho smin / 2`` and ``|phi''|`` is
    of order rho, so once a step is below ``FAST_STEP`` (1e-9) the next would
    be below ~1e-17 / smin: the iteration stops there (quadratic convergence).
    Any doubt (a Newton iterate leaving its arc, a failed residual check, no
    front solution on the face) returns False.
    """
    size, c, h0, b = prm[18], prm[19], prm[20], prm[21]
    y00, y01, y02 = prm[15] - prm[9], prm[16] - prm[10], prm[17] - prm[11]
    q0, q1, q2 = t0 - prm[3], t1 - prm[4], t2 - prm[5]
    qa = q0 * prm[0] + q1 * prm[1] + q2 * prm[2]
    qp0, qp1, qp2 = q0 - qa * prm[0], q1 - qa * prm[1], q2 - qa * prm[2]
    m0 = prm[1] * q2 - prm[2] * q1
    m1 = prm[2] * q0 - prm[0] * q2
    m2 = prm[0] * q1 - prm[1] * q0
    e0, e1, e2 = prm[3] - prm[9] + qa * prm[0], prm[4] - prm[10] + qa * prm[1], prm[5] - prm[11] + qa * prm[2]
    adn = math.sqrt(qp0 * qp0 + qp1 * qp1 + qp2 * qp2)
    dist = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2)
    A = qp0 * prm[6] + qp1 * prm[7] + qp2 * prm[8]
    Bc = -(m0 * prm[6] + m1 * prm[7] + m2 * prm[8])
    rho = math.sqrt(A * A + Bc * Bc)
    if adn <= singular_tol * max(dist, size) or not rho > 0:
        return False, 0, 0, 0.0
    alpha = e0 * prm[6] + e1 * prm[7] + e2 * prm[8] - h0 + c * b
    cph, sph = A / rho, Bc / rho
    Q0 = b * b - (y00 * y00 + y01 * y01 + y02 * y02) + (e0 * e0 + e1 * e1 + e2 * e2) + adn * adn
    Qc_ = 2.0 * (e0 * qp0 + e1 * qp1 + e2 * qp2)
    Qs_ = -2.0 * (e0 * m0 + e1 * m1 + e2 * m2)
    qc = Qc_ * cph + Qs_ * sph
    qs = -Qc_ * sph + Qs_ * cph
    Qa = math.sqrt(qc * qc + qs * qs)
    Qmin = Q0 - Qa
    if not Qmin > 0:
        return False, 0, 0, 0.0
    C0 = -alpha / rho
    dl = abs(c) * math.sqrt(Q0 + Qa) / rho
    hi = abs(C0) + dl
    if not hi < FAST_COS_MAX:
        return False, 0, 0, 0.0
    # rho smin > |c| Qa / sqrt(Qmin), squared
    if not rho * rho * (1.0 - hi * hi) * Qmin > c * c * Qa * Qa:
        return False, 0, 0, 0.0
    sc = math.sqrt(1.0 - C0 * C0)
    lo_c, hi_c = C0 - dl, C0 + dl
    # s = -b + sigma sqrt(Q): if sqrt(Qmin) > |b| every sigma = +1 line has the
    # target in front and every sigma = -1 line behind, so only the two
    # sigma = +1 roots are needed (n_lines 4, n_front 2)
    sQmin = math.sqrt(Qmin)
    nsig = 1 if sQmin > abs(b) else 2
    i = 0
    for arc in (1.0, -1.0):
        Qm = max(Q0 + qc * C0 + qs * arc * sc, 0.0)
        for isg in range(nsig):
            sig = 1.0 if isg == 0 else -1.0
            cs = min(max(C0 + sig * c * math.sqrt(Qm) / rho, -1.0), 1.0)
            ct, st = cs, arc * math.sqrt(1.0 - cs * cs)
            nit = 0
            conv = False
            for _ in range(NEWTON_MAX):
                sQ = math.sqrt(max(Q0 + qc * ct + qs * st, 1e-300))
                f = alpha + rho * ct - sig * c * sQ
                df = -rho * st - sig * c * (-qc * st + qs * ct) / (2.0 * sQ)
                nit += 1
                if df == 0:
                    return False, 0, 0, 0.0
                d = f / df
                if abs(d) > 1e-3:
                    cd, sd = math.cos(d), math.sin(d)
                else:
                    d2 = d * d
                    cd = 1.0 - 0.5 * d2 + d2 * d2 / 24.0
                    sd = d * (1.0 - d2 / 6.0 + d2 * d2 / 120.0)
                ct, st = ct * cd + st * sd, st * cd - ct * sd
                if abs(d) <= FAST_STEP:
                    conv = True
                    break
            if not conv:
                return False, 0, 0, 0.0
            slack = 1e-9
            if not (lo_c - slack <= ct <= hi_c + slack) or st * arc <= 0:
                return False, 0, 0, 0.0
            s = -b + sig * math.sqrt(max(Q0 + qc * ct + qs * st, 0.0))
            c1, s1 = ct * cph - st * sph, st * cph + ct * sph
            yv0 = e0 + qp0 * c1 - m0 * s1
            yv1 = e1 + qp1 * c1 - m1 * s1
            yv2 = e2 + qp2 * c1 - m2 * s1
            x00, x01, x02 = y00 + s * prm[12], y01 + s * prm[13], y02 + s * prm[14]
            Y = (prm[6] * (x01 * yv2 - x02 * yv1) + prm[7] * (x02 * yv0 - x00 * yv2)
                 + prm[8] * (x00 * yv1 - x01 * yv0))
            X = (x00 * yv0 + x01 * yv1 + x02 * yv2
                 - (x00 * prm[6] + x01 * prm[7] + x02 * prm[8])
                 * (yv0 * prm[6] + yv1 * prm[7] + yv2 * prm[8]))
            cand[i, 0], cand[i, 1], cand[i, 2], cand[i, 3], cand[i, 4], cand[i, 5] = s, c1, s1, X, Y, nit
            i += 1
    return True, i, nsig, adn


@_njit
def _nb_fast_face(prm, t0, t1, t2, face, residual_tol, singular_tol, th, res, k, it, code, ad, nl,
                  nf, gap, n, cand):
    """Face selection on the certified fast path (:func:`_nb_fast_lines`); False -> general path."""
    okf, ncand, nsig, adn = _nb_fast_lines(prm, t0, t1, t2, singular_tol, cand)
    if not okf:
        return False
    size = prm[18]
    nfront = 0
    cnt = 0
    j = -1
    for i in range(ncand):
        if cand[i, 0] > 0:
            nfront += 1
            if (cand[i, 4] > 0 and face == 1) or (cand[i, 4] < 0 and face == 2):
                cnt += 1
                if j < 0:
                    j = i
    if cnt == 0:
        return False
    if cnt > 1:
        e1_, e2_ = _nb_estimate(prm, t0, t1, t2, face)
        best = np.inf
        for i in range(ncand):
            if cand[i, 0] > 0 and ((cand[i, 4] > 0 and face == 1) or (cand[i, 4] < 0 and face == 2)):
                d1 = _nb_wrap(math.atan2(cand[i, 2], cand[i, 1]) - e1_)
                d2 = _nb_wrap(math.atan2(cand[i, 4], cand[i, 3]) - e2_)
                if d1 * d1 + d2 * d2 < best:
                    best = d1 * d1 + d2 * d2
                    j = i
    c1, s1, X, Y = cand[j, 1], cand[j, 2], cand[j, 3], cand[j, 4]
    r2 = math.sqrt(X * X + Y * Y)
    if not r2 > 0:
        return False
    kk, rr = _nb_check(prm, t0, t1, t2, c1, s1, X / r2, Y / r2)
    if not rr <= residual_tol * max(abs(kk), size):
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
        gap[n] = abs(math.atan2(c1 * cand[bi, 2] - s1 * cand[bi, 1],
                                c1 * cand[bi, 1] + s1 * cand[bi, 2]))
    else:
        gap[n] = math.pi
    th[n, 0], th[n, 1] = math.atan2(s1, c1), math.atan2(Y, X)
    res[n], k[n], it[n], code[n], ad[n], nl[n] = rr, kk, int(cand[j, 5]), _OK, adn, 4
    nf[n] = nfront if nsig == 2 else 2
    return True


@_njit
def _nb_aim_face(prm, T, face, residual_tol, singular_tol, th, res, k, it, code, ad, nl, nf, gap,
                 fast):
    z = np.empty(4, np.complex128)
    bt1, bt2, bk, br = np.empty(8), np.empty(8), np.empty(8), np.empty(8)
    bv, bi = np.empty(8, np.bool_), np.empty(8, np.int64)
    cand = np.empty((4, 6))
    for n in range(T.shape[0]):
        if fast and _nb_fast_face(prm, T[n, 0], T[n, 1], T[n, 2], face, residual_tol, singular_tol,
                                  th, res, k, it, code, ad, nl, nf, gap, n, cand):
            continue
        a, sg = _nb_solve_one(prm, T[n], residual_tol, singular_tol, bt1, bt2, bk, br, bv, bi, z)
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
                    if (bt2[i] > 0 and face == 1) or (bt2[i] < 0 and face == 2):
                        cnt += 1
                        if j < 0:
                            j = i
        if cnt > 1:
            e1, e2 = _nb_estimate(prm, T[n, 0], T[n, 1], T[n, 2], face)
            best = np.inf
            for i in range(8):
                if bv[i] and bk[i] > 0 and ((bt2[i] > 0 and face == 1) or (bt2[i] < 0 and face == 2)):
                    d1, d2 = _nb_wrap(bt1[i] - e1), _nb_wrap(bt2[i] - e2)
                    dd = d1 * d1 + d2 * d2
                    if dd < best:
                        best = dd
                        j = i
        nl[n] = nlines
        nf[n] = nfront
        if j >= 0:
            th[n, 0], th[n, 1] = bt1[j], bt2[j]
            res[n], k[n], it[n], code[n] = br[j], bk[j], bi[j], _OK
            g = math.pi
            for i in range(8):
                if bv[i] and bk[i] > 0 and i != j:
                    d = abs(bt1[i] - bt1[j])
                    g = min(g, d, 2.0 * math.pi - d)
            gap[n] = g
        else:
            e1, e2 = _nb_estimate(prm, T[n, 0], T[n, 1], T[n, 2], face)
            th[n, 0], th[n, 1] = e1, e2
            k[n], res[n] = _nb_check(prm, T[n, 0], T[n, 1], T[n, 2], math.cos(e1), math.sin(e1),
                                    math.cos(e2), math.sin(e2))
            it[n] = 0
            code[n] = _SINGULAR if sg else _UNREACHABLE
            gap[n] = math.pi


def _solve_numba(prm, T, residual_tol, singular_tol, fast=True):
    N = T.shape[0]
    out = {n: np.zeros((N, 8)) for n in ("t1", "t2", "k", "res", "gap")}
    out["valid"] = np.zeros((N, 8), bool)
    out["it"] = np.zeros((N, 8), np.int64)
    out["n_lines"] = np.zeros(N, np.int64)
    ad = np.empty(N)
    sing = np.empty(N, bool)
    _nb_solve_all(prm, np.ascontiguousarray(T), float(residual_tol), float(singular_tol),
                  out["t1"], out["t2"], out["k"], out["res"], out["valid"], out["it"], ad, sing,
                  out["gap"], out["n_lines"], bool(fast))
    return out, ad, sing


def _aim_face_numba(prm, T, face, residual_tol, singular_tol, fast=True):
    N = T.shape[0]
    th = np.empty((N, 2))
    res, k, ad, gap = np.empty(N), np.empty(N), np.empty(N), np.empty(N)
    it, code, nl, nf = (np.empty(N, np.int64) for _ in range(4))
    _nb_aim_face(prm, np.ascontiguousarray(T), int(face), float(residual_tol),
                 float(singular_tol), th, res, k, it, code, ad, nl, nf, gap, bool(fast))
    return th, res, k, it, code, ad, nl, nf, gap


# --------------------------------------------------------------------------- API
def solve_lines(theo, targets: np.ndarray, *, residual_tol: float = RESIDUAL_TOL,
                singular_tol: float = SINGULAR_TOL, backend: str = "auto"):
    """Every laser line through each target (front and back), before face selection.

    Args:
        theo: Instrument.
        targets: ``(N, 3)`` [instrument unit], base frame.
        residual_tol, singular_tol: as in :func:`aim_exact`.
        backend: ``"auto"`` (numba when installed), ``"numba"`` or ``"numpy"``.

    Returns:
        ``(out, axis_distance (N,), singular (N,))``; ``out`` maps ``t1, t2, k,
        res, valid, it`` to ``(N, 8)`` arrays of candidate slots (``valid`` marks
        distinct accepted lines; k is the range, negative behind the laser).
        The numba backend also gives ``gap (N, 8)`` and ``n_lines (N,)``: its
        certified fast path (:func:`_nb_fast_lines`) may leave out the lines
        it proves to be behind the laser, which ``n_lines`` still counts.

    Raises:
        SolverError: bad targets, unknown backend, numba requested but missing.
    """
    T = check_targets(targets)
    prm = _params(theo)
    if _backend(backend) == "numba":
        return _solve_numba(prm, T, residual_tol, singular_tol)
    return _solve_numpy(prm, T, residual_tol, singular_tol)


def _range_residual(theo, theta, T):
    """Range k and residual |(T - P) x V| at theta by the forward kinematics (eqs. 9-12)."""
    P, V = forward(theo, theta)
    D = T - P
    return _dot(D, V), np.linalg.norm(_cross(D, V), axis=1)


def _concat(parts: list, starts: list) -> AimResult:
    """Join chunk results; ``index`` shifted by each chunk's first target."""
    cat = np.concatenate
    return AimResult(
        theta=cat([p.theta for p in parts]), residual=cat([p.residual for p in parts]),
        range=cat([p.range for p in parts]), iterations=cat([p.iterations for p in parts]),
        status=cat([p.status for p in parts]), face=cat([p.face for p in parts]),
        index=cat([p.index + s for p, s in zip(parts, starts)]),
        axis_distance=cat([p.axis_distance for p in parts]), targets=cat([p.targets for p in parts]),
        method="exact", extra={k: cat([p.extra[k] for p in parts]) for k in parts[0].extra})


def _backend(backend: str) -> str:
    if backend == "auto":
        return "numba" if HAVE_NUMBA else "numpy"
    if backend == "numba" and not HAVE_NUMBA:
        raise SolverError("backend='numba' needs the numba package")
    if backend not in ("numba", "numpy"):
        raise SolverError(f"unknown backend {backend!r}; use 'auto', 'numba' or 'numpy'")
    return backend


def aim_exact(theo, targets: np.ndarray, face: int | str = 1, *,
              residual_tol: float = RESIDUAL_TOL, singular_tol: float = SINGULAR_TOL,
              backend: str = "auto") -> AimResult:
    """Aim exactly: every front solution, or the one of a face (module docstring).

    Args:
        theo: Instrument.
        targets: ``(N, 3)`` target points in the base frame [instrument unit].
        face: 1 (theta2 in (0, pi)), 2 (theta2 in (-pi, 0)) or ``"all"``.
        residual_tol: A line is accepted when the target's distance from it is
            at most ``residual_tol * max(|range|, size)`` [relative].
        singular_tol: ``singular`` when axis distance <= ``singular_tol *
            max(distance from P1, size)``.
        backend: ``"auto"``, ``"numba"`` or ``"numpy"`` (same results).

    Returns:
        :class:`~ntheo_pin.aiming.AimResult`: N rows for face 1/2; for "all",
        one row per front solution, ordered by target, face, theta1 (a target
        without one gets one row with its status, face 0).  Rows that are not ``ok`` carry the orthogonal
        estimate (eq. 14) as theta, never NaN.

    Raises:
        SolverError: bad targets, bad face, bad backend.
    """
    if face not in (1, 2, "all"):
        raise SolverError(f"face must be 1, 2 or 'all', got {face!r}")
    T = check_targets(targets)
    N = T.shape[0]
    backend = _backend(backend)
    status_names = np.array(STATUSES, dtype="<U13")
    if (face == "all" or backend == "numpy") and N > CHUNK:
        # the candidate-slot path holds (n, 8) arrays: bound memory by chunks
        parts = [aim_exact(theo, T[i:i + CHUNK], face, residual_tol=residual_tol,
                           singular_tol=singular_tol, backend=backend)
                 for i in range(0, N, CHUNK)]
        return _concat(parts, [min(i, N) for i in range(0, N, CHUNK)])
    if face != "all" and backend == "numba":
        th, res, k, it, code, ad, nl, nf, gap = _aim_face_numba(_params(theo), T, face,
                                                                residual_tol, singular_tol)
        return AimResult(theta=th, residual=res, range=k, iterations=it,
                         status=status_names[code], face=np.where(code == _OK, face, 0),
                         index=np.arange(N), axis_distance=ad, targets=T, method="exact",
                         extra={"n_lines": nl, "n_front": nf, "root_gap": gap})
    out, ad, sing = solve_lines(theo, T, residual_tol=residual_tol, singular_tol=singular_tol,
                                backend=backend)
    front = out["valid"] & (out["k"] > 0)
    n_lines = out["n_lines"] if "n_lines" in out else out["valid"].sum(axis=1)
    n_front = front.sum(axis=1)
    gap = out["gap"] if "gap" in out else _gap(out)
    if face == "all":
        rows, cols = np.nonzero(front)
        none = np.flatnonzero(n_front == 0)
        idx = np.concatenate([rows, none])
        t2 = np.concatenate([out["t2"][rows, cols], np.zeros(none.size)])
        t1s = np.concatenate([out["t1"][rows, cols], np.zeros(none.size)])
        fpre = np.where(t2 > 0, 1, np.where(t2 < 0, 2, 0))
        order = np.lexsort((t1s, fpre, idx))  # by target, face, then theta1
        idx = idx[order]
        M = idx.size
        theta = np.zeros((M, 2))
        nfr = rows.size
        theta[:nfr, 0] = out["t1"][rows, cols]
        theta[:nfr, 1] = out["t2"][rows, cols]
        kk = np.concatenate([out["k"][rows, cols], np.zeros(none.size)])
        rr = np.concatenate([out["res"][rows, cols], np.zeros(none.size)])
        if none.size:
            theta[nfr:] = orthogonal_estimate(theo, T[none], 1)[0]
            kk[nfr:], rr[nfr:] = _range_residual(theo, theta[nfr:], T[none])
        theta, kk, rr = theta[order], kk[order], rr[order]
        code = np.concatenate([np.full(nfr, _OK), np.where(sing[none], _SINGULAR, _UNREACHABLE)])[order]
        it = np.concatenate([out["it"][rows, cols], np.zeros(none.size, np.int64)])[order]
        g = np.concatenate([gap[rows, cols], np.full(none.size, np.pi)])[order]
        f = np.where(theta[:, 1] > 0, 1, np.where(theta[:, 1] < 0, 2, 0))
        f = np.where(code == _OK, f, 0)
    else:
        j = _select_numpy(out, face, theo, T)
        has = j >= 0
        jj = np.where(has, j, 0)
        r = np.arange(N)
        theta = np.stack([out["t1"][r, jj], out["t2"][r, jj]], axis=1)
        kk, rr = out["k"][r, jj], out["res"][r, jj]
        if not has.all():
            theta[~has] = orthogonal_estimate(theo, T[~has], face)[0]
            kk[~has], rr[~has] = _range_residual(theo, theta[~has], T[~has])
        code = np.where(has, _OK, np.where(sing, _SINGULAR, _UNREACHABLE))
        it = np.where(has, out["it"][r, jj], 0)
        g = np.where(has, gap[r, jj], np.pi)
        f = np.where(has, face, 0)
        idx = r
    # solution rows carry the range and residual of their forward-kinematics check
    Tr = T[idx]
    return AimResult(theta=theta, residual=rr, range=kk, iterations=it.astype(np.int64),
                     status=status_names[code], face=f.astype(np.int64), index=idx,
                     axis_distance=ad[idx], targets=Tr, method="exact",
                     extra={"n_lines": n_lines[idx], "n_front": n_front[idx], "root_gap": g})
