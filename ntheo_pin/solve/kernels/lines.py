"""Compiled (numba) kernels of :mod:`ntheo_pin.solve.lines`.

The packed constants of raw lines, the lines' POE and its check, angles into joint limits, and in-
limit exact aiming per target.

Lines ``L (6, 3)`` = ``w1, p1, w2, p2, vl, pl``; ``prm`` in the layout of :mod:`.layout`.
Docstrings of the Python entry points are in :mod:`ntheo_pin.solve.lines`.
"""

from __future__ import annotations

import math

import numpy as np

from .drivers import face_scalars, lines_solve_one
from .general import face_scratch
from .jit import njit_raising
from .layout import (
    FACE_1,
    FACE_2,
    FACE_NONE,
    OK_CODE,
    OTHER_FACE_PREF,
    OUT_OF_LIMITS_CODE,
    P_B,
    P_C,
    P_C12,
    P_CENTRE,
    P_E2,
    P_FACE_A,
    P_FACE_B,
    P_H0,
    P_N12,
    P_N12_SQ,
    P_NN,
    P_P1,
    P_P2,
    P_PL,
    P_SIZE,
    P_SN,
    P_VL,
    P_W1,
    P_W2,
    P_Y0_LEN,
    PRM_SIZE,
    SINGULAR_CODE,
    UNREACHABLE_CODE,
    VEC,
)

__all__ = [
    "cross",
    "centre",
    "size_of",
    "params",
    "wrap_pi",
    "into",
    "select_lines",
    "limits_rows",
    "rotate_about",
    "pose",
    "forward_rows",
    "limit_rows",
    "check_rows",
    "frame_rows",
]


@njit_raising
def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` of two ``(3,)`` vectors."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


@njit_raising
def centre(w1: np.ndarray, p1: np.ndarray, w2: np.ndarray, p2: np.ndarray, max_offset: float) -> np.ndarray:
    """:func:`ntheo_pin.core.geometry.axes_centre`, compiled."""
    d = p2 - p1
    n = cross(w1, w2)
    n2 = n @ n
    t = (cross(d, w1) @ n) / n2 if n2 > 0.0 else np.nan
    if not abs(t) <= max_offset:
        t = -(d @ w2)
    return p2 + t * w2


@njit_raising
def size_of(p1: np.ndarray, p2: np.ndarray, pl: np.ndarray, floor: float) -> float:
    """The lines' characteristic size: the largest distance between their points, at least ``floor``."""
    s = max(np.sqrt(((p1 - p2) ** 2).sum()), np.sqrt(((p1 - pl) ** 2).sum()), np.sqrt(((p2 - pl) ** 2).sum()))
    return max(s, floor)


@njit_raising
def params(L: np.ndarray, min_size: float, centre_sizes: float) -> tuple[np.ndarray, np.ndarray]:
    """Packed kernel constants ``(prm (40,), C (3,))`` of the lines ``L (6, 3)``, centred on ``C``."""
    w1, w2, vl = L[0], L[2], L[4]
    size = size_of(L[1], L[3], L[5], min_size)
    C = centre(w1, L[1], w2, L[3], centre_sizes * size)
    p1, p2, pl = L[1] - C, L[3] - C, L[5] - C
    y0 = pl - p2
    n12 = cross(w1, w2)
    Cc = centre(w1, p1, w2, p2, centre_sizes * size)
    n21 = -n12
    A = vl @ n21
    B = cross(w2, vl) @ n21
    r = math.hypot(A, B)
    prm = np.empty(PRM_SIZE)
    prm[P_W1 : P_W1 + VEC], prm[P_P1 : P_P1 + VEC], prm[P_W2 : P_W2 + VEC] = w1, p1, w2
    prm[P_P2 : P_P2 + VEC], prm[P_VL : P_VL + VEC], prm[P_PL : P_PL + VEC] = p2, vl, pl
    prm[P_SIZE], prm[P_C], prm[P_H0], prm[P_B] = size, w2 @ vl, w2 @ y0, y0 @ vl
    prm[P_CENTRE : P_CENTRE + VEC], prm[P_N12 : P_N12 + VEC] = Cc, n12
    prm[P_C12], prm[P_N12_SQ] = w1 @ w2, n12 @ n12
    prm[P_FACE_A], prm[P_FACE_B] = (A / r, B / r) if r > 0.0 else (np.nan, np.nan)
    sn = math.sqrt(n12 @ n12)
    nn = n12 / sn
    prm[P_Y0_LEN], prm[P_SN], prm[P_NN : P_NN + VEC], prm[P_E2 : P_E2 + VEC] = (
        math.sqrt(y0 @ y0),
        sn,
        nn,
        cross(nn, w1),
    )
    return prm, C


@njit_raising
def wrap_pi(a: float) -> float:
    """``a`` wrapped to (-pi, pi] (as :func:`ntheo_pin.core.kinematics.wrap_angle`)."""
    w = a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi))
    return math.pi if w == -math.pi else w


@njit_raising
def into(x: float, lo: float, hi: float, ref: float) -> tuple[float, bool]:
    """One angle as :func:`limit_rows` moves it: ``(angle, inside)``.

    ``x`` wrapped to (-pi, pi]; with finite limits, of its representatives ``x + 2 pi j``
    inside ``[lo, hi]`` the one nearest ``ref`` [rad] (limits spanning more than 2 pi hold
    several; ``x`` itself, unrounded, when it is that one); the wrapped angle when none is
    inside or the joint is continuous.
    """
    two_pi = 2.0 * math.pi
    x0 = x
    x = x - two_pi * math.floor((x + math.pi) / two_pi)
    if x == -math.pi:
        x = math.pi
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return x, lo <= x <= hi
    jlo, jhi = math.ceil((lo - x) / two_pi), math.floor((hi - x) / two_pi)
    j = min(max(float(round((ref - x) / two_pi)), jlo), jhi) if math.isfinite(ref) else jlo
    for d in (0.0, -1.0, 1.0):  # rounding at a limit: the neighbours
        c = x + two_pi * (j + d)
        if lo <= c <= hi:
            return (x0 if abs(c - x0) < 1.0 and lo <= x0 <= hi else c), True  # x0 itself: unrounded
    return x, False


@njit_raising
def select_lines(
    prm: np.ndarray,
    face: int,
    lo: np.ndarray,
    hi: np.ndarray,
    head: np.ndarray,
    t1: np.ndarray,
    t2: np.ndarray,
    k: np.ndarray,
    val: np.ndarray,
) -> tuple[int, float, float, bool]:
    """Slot of the in-limit front line to take, -1 if none.

    ``face`` first, then the nearest to ``head`` in summed wrapped angle;
    ``(slot, theta1, theta2, any front line)``.
    """
    best, j, b1, b2, front = np.inf, -1, 0.0, 0.0, False
    for i in range(t1.shape[0]):
        if not (val[i] and k[i] > 0):
            continue
        front = True
        a1, in1 = into(t1[i], lo[0], hi[0], head[0])
        a2, in2 = into(t2[i], lo[1], hi[1], head[1])
        if not (in1 and in2):
            continue
        g = prm[P_FACE_A] * math.cos(a2) + prm[P_FACE_B] * math.sin(a2)
        f = 1 if g > 0 else (2 if g < 0 else 0)
        cost = (0.0 if f == face else OTHER_FACE_PREF) + abs(wrap_pi(a1 - head[0])) + abs(wrap_pi(a2 - head[1]))
        if cost < best:
            best, j, b1, b2 = cost, i, a1, a2
    return j, b1, b2, front


@njit_raising
def limits_rows(
    prm: np.ndarray,
    T: np.ndarray,
    shift: np.ndarray,
    face: int,
    lo: np.ndarray,
    hi: np.ndarray,
    head: np.ndarray,
    residual_tol: float,
    singular_tol: float,
    th: np.ndarray,
    res: np.ndarray,
    k: np.ndarray,
    it: np.ndarray,
    code: np.ndarray,
    ad: np.ndarray,
    fc: np.ndarray,
) -> None:
    # long: per target the face kernel, the other face's, then every line with the limits, in one pass
    """:func:`aim_limits_rows`, compiled (one pass per target, scratch allocated once)."""
    scratch = face_scratch()
    z, bt1, bt2, bk, br, bv, bi, cand = scratch
    tn = np.empty(3)
    s_th, s_fl, s_int = np.empty((1, 2)), np.empty((4, 1)), np.empty((4, 1), np.int64)
    gap = np.empty(8)
    for n in range(T.shape[0]):
        tn[0], tn[1], tn[2] = T[n, 0] - shift[0], T[n, 1] - shift[1], T[n, 2] - shift[2]
        f = face
        done = False
        e1 = e2 = er = ek = 0.0
        for attempt in range(2):
            r1, r2, rr, kk, nit, c, adn, nf = face_scalars(
                prm, tn, f, residual_tol, singular_tol, s_th, s_fl, s_int, scratch
            )
            ad[n] = adn
            if attempt == 0:
                it[n] = nit  # a failed row keeps the requested face's count
                e1, e2, er, ek = r1, r2, rr, kk
            if c == SINGULAR_CODE:
                th[n, 0], th[n, 1], res[n], k[n], it[n], code[n], fc[n] = r1, r2, rr, kk, 0, SINGULAR_CODE, 0
                done = True
                break
            a1, in1 = into(r1, lo[0], hi[0], head[0])
            a2, in2 = into(r2, lo[1], hi[1], head[1])
            if c == OK_CODE and in1 and in2:
                th[n, 0], th[n, 1], res[n], k[n], it[n], code[n], fc[n] = a1, a2, rr, kk, nit, OK_CODE, f
                done = True
                break
            # the other face's kernel answer is the selection's only where each face holds one
            # front line (n_front 2, this face's one outside the limits); else every line
            if not (attempt == 0 and c == OK_CODE and nf == 2):
                break
            f = 3 - face
        if done:
            continue
        a, sg, _ = lines_solve_one(prm, tn, residual_tol, singular_tol, bt1, bt2, bk, br, bv, bi, gap, z, cand)
        ad[n] = a
        j, a1, a2, front = select_lines(prm, face, lo, hi, head, bt1, bt2, bk, bv)
        if j < 0:
            th[n, 0], th[n, 1], res[n], k[n] = e1, e2, er, ek
            code[n] = SINGULAR_CODE if sg else (OUT_OF_LIMITS_CODE if front else UNREACHABLE_CODE)
            fc[n] = 0
            continue
        g = prm[P_FACE_A] * math.cos(a2) + prm[P_FACE_B] * math.sin(a2)
        th[n, 0], th[n, 1], res[n], k[n], it[n] = a1, a2, br[j], bk[j], bi[j]
        code[n], fc[n] = OK_CODE, (FACE_1 if g > 0 else (FACE_2 if g < 0 else FACE_NONE))


@njit_raising
def rotate_about(w: np.ndarray, c: float, s: float, x0: float, x1: float, x2: float) -> tuple[float, float, float]:
    """Rodrigues: ``x`` turned about unit ``w`` by the angle whose (cos, sin) is ``(c, s)``."""
    w0, w1, w2 = w[0], w[1], w[2]
    d = (w0 * x0 + w1 * x1 + w2 * x2) * (1.0 - c)
    return (
        x0 * c + (w1 * x2 - w2 * x1) * s + w0 * d,
        x1 * c + (w2 * x0 - w0 * x2) * s + w1 * d,
        x2 * c + (w0 * x1 - w1 * x0) * s + w2 * d,
    )


@njit_raising
def pose(L: np.ndarray, t1: float, t2: float) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """The moved ray at ``(t1, t2)``: ``(P, V)`` as two 3-tuples (eqs. 9-12, no temporaries)."""
    c1, s1, c2, s2 = math.cos(t1), math.sin(t1), math.cos(t2), math.sin(t2)
    x0, x1, x2 = rotate_about(L[2], c2, s2, L[5, 0] - L[3, 0], L[5, 1] - L[3, 1], L[5, 2] - L[3, 2])
    x0, x1, x2 = x0 + L[3, 0], x1 + L[3, 1], x2 + L[3, 2]
    p0, p1, p2 = rotate_about(L[0], c1, s1, x0 - L[1, 0], x1 - L[1, 1], x2 - L[1, 2])
    u0, u1, u2 = rotate_about(L[2], c2, s2, L[4, 0], L[4, 1], L[4, 2])
    return (p0 + L[1, 0], p1 + L[1, 1], p2 + L[1, 2]), rotate_about(L[0], c1, s1, u0, u1, u2)


@njit_raising
def forward_rows(
    L: np.ndarray,
    theta: np.ndarray,
    T: np.ndarray,
    P: np.ndarray,
    V: np.ndarray,
    res: np.ndarray,
    k: np.ndarray,
    ad: np.ndarray,
) -> None:
    """Per row: the POE pose at ``theta[i]`` and the target's residual, range and axis distance (in place)."""
    for i in range(theta.shape[0]):
        e0, e1, e2 = T[i, 0] - L[1, 0], T[i, 1] - L[1, 1], T[i, 2] - L[1, 2]
        a0, a1, a2 = e1 * L[0, 2] - e2 * L[0, 1], e2 * L[0, 0] - e0 * L[0, 2], e0 * L[0, 1] - e1 * L[0, 0]
        ad[i] = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
        (p0, p1, p2), (v0, v1, v2) = pose(L, theta[i, 0], theta[i, 1])
        d0, d1, d2 = T[i, 0] - p0, T[i, 1] - p1, T[i, 2] - p2
        P[i, 0], P[i, 1], P[i, 2], V[i, 0], V[i, 1], V[i, 2] = p0, p1, p2, v0, v1, v2
        k[i] = d0 * v0 + d1 * v1 + d2 * v2
        a0, a1, a2 = d1 * v2 - d2 * v1, d2 * v0 - d0 * v2, d0 * v1 - d1 * v0
        res[i] = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)


@njit_raising
def limit_rows(
    theta: np.ndarray, lo: np.ndarray, hi: np.ndarray, out: np.ndarray, inside: np.ndarray, ref: np.ndarray
) -> None:
    """Compiled core of :func:`into_limits` (callable from other kernels).

    ``theta (N, 2)`` into ``out (N, 2)``, ``inside (N,)`` bool, limits ``lo, hi (2,)``,
    representatives nearest ``ref (2,)`` [rad].
    """
    for i in range(theta.shape[0]):
        ok = True
        for j in range(2):
            x, inj = into(theta[i, j], lo[j], hi[j], ref[j])
            out[i, j] = x
            ok = ok and inj
        inside[i] = ok


@njit_raising
def check_rows(L: np.ndarray, theta: np.ndarray, got: np.ndarray) -> tuple[float, float]:
    """Largest point and direction differences between the POE poses at ``theta`` and the placements ``got``."""
    dp, dv = 0.0, 0.0
    for i in range(theta.shape[0]):
        P, V = pose(L, theta[i, 0], theta[i, 1])
        scale = max(1.0, abs(P[0]), abs(P[1]), abs(P[2]))
        for j in range(3):
            dp = max(dp, abs(got[i, j] - P[j]) / scale)
            dv = max(dv, abs(got[i, 3 + j] - V[j]))
    return dp, dv


@njit_raising
def frame_rows(
    H: np.ndarray,
    axes: np.ndarray,
    beam_index: int,
    beam_sign: float,
    theta: np.ndarray,
    min_size: float,
    centre_sizes: float,
    L: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, float, float]:
    """The lines ``L`` from frame placements, packed, and their POE check.

    The kernel of :func:`ntheo_pin.solve.lines.frame_lines`.
    """
    for r in range(3):
        for i in range(2):
            L[2 * i, r] = H[i, r, 0] * axes[i, 0] + H[i, r, 1] * axes[i, 1] + H[i, r, 2] * axes[i, 2]
            L[2 * i + 1, r] = H[i, r, 3]
        L[4, r] = H[2, r, beam_index] * beam_sign
        L[5, r] = H[2, r, 3]
    prm, C = params(L, min_size, centre_sizes)
    n = theta.shape[0]
    got = np.empty((n, 6))
    for i in range(n):
        for r in range(3):
            got[i, r] = H[3 + i, r, 3]
            got[i, 3 + r] = H[3 + i, r, beam_index] * beam_sign
    dp, dv = check_rows(L, theta, got)
    return prm, C, dp, dv
