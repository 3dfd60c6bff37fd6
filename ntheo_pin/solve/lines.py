"""Exact aiming of an N-theodolite given as three raw lines: the fast path for changing postures.

A URDF pan-tilt chain at a posture q is an N-theodolite whose lines move with
q (:class:`ntheo_pin.robot.chain.ChainAimer`).  Building and validating an
:class:`~ntheo_pin.core.instrument.Instrument` for every new q costs about
0.1 ms in Python; here the packed constants of the exact solver's face kernel
(the layout of :func:`ntheo_pin.solve.exact.kernel_params` for the instrument
centred by :func:`ntheo_pin.solve.result.centred`) are computed from the six
arrays in one compiled call, and the face kernel is run on them.  The
results are those of :func:`ntheo_pin.solve.exact.aim_exact` on the same
lines with default limits (tested to rounding).

Lines: ``L (6, 3)`` = ``w1, p1, w2, p2, vl, pl`` (unit directions, points)
in any length unit; ``min_size`` the floor of the characteristic size (1 mm
in that unit).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ..core.geometry import CENTRE_MAX_SIZES
from ._kernels import PRM_SIZE, aim_face_numba, face_scalars, lines_solve_one
from .result import RESIDUAL_TOL, SINGULAR_TOL, STATUSES

__all__ = ["line_params", "aim_face_lines", "forward_lines", "into_limits", "check_lines",
           "frame_lines", "aim_face_limits", "reachable_face", "limit_rows", "limit_representatives",
           "N_PARAMS", "aim_limits_rows", "OTHER_FACE_PREF"]

#: Length of the packed constants (the layout of :func:`ntheo_pin.solve.exact.kernel_params`).
N_PARAMS = 32


@numba.njit(cache=True, nogil=True)
def _cross(a, b):
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


@numba.njit(cache=True, nogil=True)
def _centre(w1, p1, w2, p2, max_offset):
    """:func:`ntheo_pin.core.geometry.axes_centre`, compiled."""
    d = p2 - p1
    n = _cross(w1, w2)
    n2 = n @ n
    t = (_cross(d, w1) @ n) / n2 if n2 > 0.0 else np.nan
    if not abs(t) <= max_offset:
        t = -(d @ w2)
    return p2 + t * w2


@numba.njit(cache=True, nogil=True)
def _size(p1, p2, pl, floor):
    s = max(np.sqrt(((p1 - p2) ** 2).sum()), np.sqrt(((p1 - pl) ** 2).sum()),
            np.sqrt(((p2 - pl) ** 2).sum()))
    return max(s, floor)


@numba.njit(cache=True, nogil=True)
def _params(L, min_size, centre_sizes):
    w1, w2, vl = L[0], L[2], L[4]
    size = _size(L[1], L[3], L[5], min_size)
    C = _centre(w1, L[1], w2, L[3], centre_sizes * size)
    p1, p2, pl = L[1] - C, L[3] - C, L[5] - C
    y0 = pl - p2
    n12 = _cross(w1, w2)
    Cc = _centre(w1, p1, w2, p2, centre_sizes * size)
    n21 = -n12
    A = vl @ n21
    B = _cross(w2, vl) @ n21
    r = math.hypot(A, B)
    prm = np.empty(PRM_SIZE)
    prm[0:3], prm[3:6], prm[6:9], prm[9:12], prm[12:15], prm[15:18] = w1, p1, w2, p2, vl, pl
    prm[18], prm[19], prm[20], prm[21] = size, w2 @ vl, w2 @ y0, y0 @ vl
    prm[22:25], prm[25:28] = Cc, n12
    prm[28], prm[29] = w1 @ w2, n12 @ n12
    prm[30], prm[31] = (A / r, B / r) if r > 0.0 else (np.nan, np.nan)
    sn = math.sqrt(n12 @ n12)
    nn = n12 / sn
    prm[32], prm[33], prm[34:37], prm[37:40] = math.sqrt(y0 @ y0), sn, nn, _cross(nn, w1)
    return prm, C


def line_params(L: np.ndarray, min_size: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """Packed kernel constants of the centred lines, and the centre.

    Args:
        L: ``(6, 3)`` float array ``w1, p1, w2, p2, vl, pl``.
        min_size: Floor of the characteristic size [length unit of L].

    Returns:
        ``(prm (40,), C (3,))``: targets are solved as ``T - C`` (the layout of
        :func:`ntheo_pin.solve.exact.kernel_params`).
    """
    return _params(np.ascontiguousarray(L, dtype=float), float(min_size), float(CENTRE_MAX_SIZES))


def aim_face_lines(prm: np.ndarray, T: np.ndarray, face: int, shift: np.ndarray, *,
                   residual_tol: float = RESIDUAL_TOL, singular_tol: float = SINGULAR_TOL):
    """The exact solver's face kernel on targets ``T - shift``.

    Returns:
        the arrays ``theta``, ``residual``, ``range``, ``iterations``, ``code``,
        ``axis_distance``, ``n_lines``, ``n_front``, ``root_gap``; ``code`` indexes
        :data:`ntheo_pin.solve.result.STATUSES`.
    """
    return aim_face_numba(prm, T, face, residual_tol, singular_tol, shift=shift, threads=None)


def aim_face_limits(prm: np.ndarray, T: np.ndarray, face: int, shift: np.ndarray, lo: np.ndarray,
                    hi: np.ndarray, *, residual_tol: float = RESIDUAL_TOL,
                    singular_tol: float = SINGULAR_TOL, head: np.ndarray | None = None):
    """:func:`aim_face_lines`, then its angles :func:`into_limits` ``[lo, hi]`` (two ``(2,)``
    contiguous float arrays), nearest ``head (2,)`` [rad] (default 0) among representatives.

    Returns:
        ``(theta (N, 2), inside (N,) bool, residual, range, iterations, code, axis_distance)``.
    """
    th, res, k, it, code, ad, _, _, _ = aim_face_numba(prm, T, face, residual_tol, singular_tol,
                                                       shift=shift, threads=None)
    out, inside = np.empty_like(th), np.empty(th.shape[0], dtype=np.bool_)
    ref = np.zeros(2) if head is None else np.ascontiguousarray(head, dtype=float)
    limit_rows(th, lo, hi, out, inside, ref)
    return out, inside, res, k, it, code, ad


_OK = STATUSES.index("ok")
_UNREACHABLE = STATUSES.index("unreachable")
_SINGULAR = STATUSES.index("singular")
_OUT = STATUSES.index("out_of_limits")
#: Selection cost of a candidate off the requested face [rad]: above any sum of two wrapped
#: angle distances (2 pi), so a face's in-limit solution always wins over the other face's.
OTHER_FACE_PREF = 100.0


@numba.njit(cache=True, nogil=True)
def _wrap(a):
    """``a`` wrapped to (-pi, pi] (as :func:`ntheo_pin.core.kinematics.wrap_angle`)."""
    w = a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi))
    return math.pi if w == -math.pi else w


@numba.njit(cache=True, nogil=True)
def _into(x, lo, hi, ref):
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
    for d in (0.0, -1.0, 1.0):      # rounding at a limit: the neighbours
        c = x + two_pi * (j + d)
        if lo <= c <= hi:
            return (x0 if abs(c - x0) < 1.0 and lo <= x0 <= hi else c), True   # x0 itself: unrounded
    return x, False


@numba.njit(cache=True, nogil=True)
def _select_lines(prm, face, lo, hi, head, t1, t2, k, val):
    """Slot of the in-limit front line to take (``face`` first, then the nearest to ``head``
    in summed wrapped angle), -1 if none; ``(slot, theta1, theta2, any front line)``."""
    best, j, b1, b2, front = np.inf, -1, 0.0, 0.0, False
    for i in range(t1.shape[0]):
        if not (val[i] and k[i] > 0):
            continue
        front = True
        a1, in1 = _into(t1[i], lo[0], hi[0], head[0])
        a2, in2 = _into(t2[i], lo[1], hi[1], head[1])
        if not (in1 and in2):
            continue
        g = prm[30] * math.cos(a2) + prm[31] * math.sin(a2)
        f = 1 if g > 0 else (2 if g < 0 else 0)
        cost = (0.0 if f == face else OTHER_FACE_PREF) + abs(_wrap(a1 - head[0])) + abs(_wrap(a2 - head[1]))
        if cost < best:
            best, j, b1, b2 = cost, i, a1, a2
    return j, b1, b2, front


@numba.njit(cache=True, nogil=True)
def _limits_rows(prm, T, shift, face, lo, hi, head, residual_tol, singular_tol, th, res, k, it, code, ad,
                 fc):
    # long: per target the face kernel, the other face's, then every line with the limits, in one pass
    """:func:`aim_limits_rows`, compiled (one pass per target, scratch allocated once)."""
    z = np.empty(4, np.complex128)
    tn = np.empty(3)
    bt1, bt2, bk, br = np.empty(8), np.empty(8), np.empty(8), np.empty(8)
    bv, bi = np.empty(8, np.bool_), np.empty(8, np.int64)
    cand = np.empty((4, 8))
    s_th, s_fl, s_int = np.empty((1, 2)), np.empty((4, 1)), np.empty((4, 1), np.int64)
    gap = np.empty(8)
    for n in range(T.shape[0]):
        tn[0], tn[1], tn[2] = T[n, 0] - shift[0], T[n, 1] - shift[1], T[n, 2] - shift[2]
        f = face
        done = False
        e1 = e2 = er = ek = 0.0
        for attempt in range(2):
            r1, r2, rr, kk, nit, c, adn, nf = face_scalars(prm, tn, f, residual_tol, singular_tol, s_th, s_fl,
                                                       s_int, z, bt1, bt2, bk, br, bv, bi, cand)
            ad[n] = adn
            if attempt == 0:
                it[n] = nit      # a failed row keeps the requested face's count
                e1, e2, er, ek = r1, r2, rr, kk
            if c == _SINGULAR:
                th[n, 0], th[n, 1], res[n], k[n], it[n], code[n], fc[n] = r1, r2, rr, kk, 0, _SINGULAR, 0
                done = True
                break
            a1, in1 = _into(r1, lo[0], hi[0], head[0])
            a2, in2 = _into(r2, lo[1], hi[1], head[1])
            if c == _OK and in1 and in2:
                th[n, 0], th[n, 1], res[n], k[n], it[n], code[n], fc[n] = a1, a2, rr, kk, nit, _OK, f
                done = True
                break
            # the other face's kernel answer is the selection's only where each face holds one
            # front line (n_front 2, this face's one outside the limits); else every line
            if not (attempt == 0 and c == _OK and nf == 2):
                break
            f = 3 - face
        if done:
            continue
        a, sg, _ = lines_solve_one(prm, tn, residual_tol, singular_tol, bt1, bt2, bk, br, bv, bi, gap,
                                   z, cand)
        ad[n] = a
        j, a1, a2, front = _select_lines(prm, face, lo, hi, head, bt1, bt2, bk, bv)
        if j < 0:
            th[n, 0], th[n, 1], res[n], k[n] = e1, e2, er, ek
            code[n] = _SINGULAR if sg else (_OUT if front else _UNREACHABLE)
            fc[n] = 0
            continue
        g = prm[30] * math.cos(a2) + prm[31] * math.sin(a2)
        th[n, 0], th[n, 1], res[n], k[n], it[n] = a1, a2, br[j], bk[j], bi[j]
        code[n], fc[n] = _OK, (1 if g > 0 else (2 if g < 0 else 0))


def aim_limits_rows(prm: np.ndarray, T: np.ndarray, face: int, shift: np.ndarray, lo: np.ndarray,
                    hi: np.ndarray, head: np.ndarray, *, residual_tol: float = RESIDUAL_TOL,
                    singular_tol: float = SINGULAR_TOL):
    """In-limit exact aiming of targets ``T - shift``: the face kernel, then the other face, then
    every line, per target in one compiled pass (URDF chains with joint limits).

    Per target: the face kernel's solution of ``face`` (:func:`aim_face_lines`) when it lies in
    ``[lo, hi]`` (moved by multiples of 2 pi, :func:`limit_rows`); else, where each face holds
    one front line, the other face's kernel answer when inside; else every line
    (the solver of :func:`ntheo_pin.solve.exact.solve_lines`) and the in-limit front line on
    ``face`` first, then on the other face, nearest to ``head`` (summed wrapped angles) among
    equals.  Same selection as taking every line at once; the fast path costs one face
    kernel for most targets and two where the other face is used.

    Args:
        prm, T, shift: as :func:`aim_face_lines` (``T (N, 3)`` float, contiguous).
        face: 1 or 2.
        lo, hi: ``(2,)`` joint limits [rad] (infinite: free).
        head: ``(2,)`` the head's angles in q [rad] (the tie-break; of a solution's in-limit
            representatives the nearest is taken).

    Returns:
        ``(theta (N, 2), residual, range, iterations, code, axis_distance, face (N,))``:
        code ``ok`` (theta in the limits, residual and range of its check), ``out_of_limits``
        (front lines, none inside), ``unreachable`` or ``singular`` (on the pan axis).
    """
    N = T.shape[0]
    th, res, k, ad = np.empty((N, 2)), np.empty(N), np.empty(N), np.empty(N)
    it, code, fc = np.empty(N, np.int64), np.empty(N, np.int64), np.empty(N, np.int64)
    if not (T.dtype == np.float64 and T.flags.c_contiguous):
        T = np.ascontiguousarray(T, dtype=np.float64)
    _limits_rows(prm, T, shift, int(face), lo, hi, head, float(residual_tol), float(singular_tol), th, res,
                 k, it, code, ad, fc)
    return th, res, k, it, code, ad, fc


@numba.njit(cache=True, nogil=True)
def _rotate(w, c, s, x0, x1, x2):
    """Rodrigues: ``x`` turned about unit ``w`` by the angle whose (cos, sin) is ``(c, s)``."""
    w0, w1, w2 = w[0], w[1], w[2]
    d = (w0 * x0 + w1 * x1 + w2 * x2) * (1.0 - c)
    return (x0 * c + (w1 * x2 - w2 * x1) * s + w0 * d,
            x1 * c + (w2 * x0 - w0 * x2) * s + w1 * d,
            x2 * c + (w0 * x1 - w1 * x0) * s + w2 * d)


@numba.njit(cache=True, nogil=True)
def _pose(L, t1, t2):
    """The moved ray at ``(t1, t2)``: ``(P, V)`` as two 3-tuples (eqs. 9-12, no temporaries)."""
    c1, s1, c2, s2 = math.cos(t1), math.sin(t1), math.cos(t2), math.sin(t2)
    x0, x1, x2 = _rotate(L[2], c2, s2, L[5, 0] - L[3, 0], L[5, 1] - L[3, 1], L[5, 2] - L[3, 2])
    x0, x1, x2 = x0 + L[3, 0], x1 + L[3, 1], x2 + L[3, 2]
    p0, p1, p2 = _rotate(L[0], c1, s1, x0 - L[1, 0], x1 - L[1, 1], x2 - L[1, 2])
    u0, u1, u2 = _rotate(L[2], c2, s2, L[4, 0], L[4, 1], L[4, 2])
    return (p0 + L[1, 0], p1 + L[1, 1], p2 + L[1, 2]), _rotate(L[0], c1, s1, u0, u1, u2)


@numba.njit(cache=True, nogil=True)
def _forward_lines(L, theta, T, P, V, res, k, ad):
    for i in range(theta.shape[0]):
        e0, e1, e2 = T[i, 0] - L[1, 0], T[i, 1] - L[1, 1], T[i, 2] - L[1, 2]
        a0, a1, a2 = e1 * L[0, 2] - e2 * L[0, 1], e2 * L[0, 0] - e0 * L[0, 2], \
            e0 * L[0, 1] - e1 * L[0, 0]
        ad[i] = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
        (p0, p1, p2), (v0, v1, v2) = _pose(L, theta[i, 0], theta[i, 1])
        d0, d1, d2 = T[i, 0] - p0, T[i, 1] - p1, T[i, 2] - p2
        P[i, 0], P[i, 1], P[i, 2], V[i, 0], V[i, 1], V[i, 2] = p0, p1, p2, v0, v1, v2
        k[i] = d0 * v0 + d1 * v1 + d2 * v2
        a0, a1, a2 = d1 * v2 - d2 * v1, d2 * v0 - d0 * v2, d0 * v1 - d1 * v0
        res[i] = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)


def forward_lines(L: np.ndarray, theta: np.ndarray, T: np.ndarray):
    """POE of the lines (eqs. 9-12), compiled: ``(P, V, residual, range, axis_distance)``.

    At ``theta (N, 2)``: ``P = g(theta) pl``, ``V = R1 R2 vl``; residual
    ``|(T - P) x V|``, range ``(T - P) . V`` and the distance of ``T`` from the
    first axis line, for targets ``T (N, 3)``.  Same as
    :func:`ntheo_pin.core.kinematics.forward` to rounding (tested).
    """
    theta = np.ascontiguousarray(theta, dtype=float).reshape(-1, 2)
    N = theta.shape[0]
    P, V, res, k, ad = np.empty((N, 3)), np.empty((N, 3)), np.empty(N), np.empty(N), np.empty(N)
    _forward_lines(np.ascontiguousarray(L, dtype=float), theta,
                   np.ascontiguousarray(T, dtype=float).reshape(-1, 3), P, V, res, k, ad)
    return P, V, res, k, ad


@numba.njit(cache=True, nogil=True)
def limit_rows(theta, lo, hi, out, inside, ref):
    """Compiled core of :func:`into_limits` (callable from other kernels): ``theta (N, 2)`` into
    ``out (N, 2)``, ``inside (N,)`` bool, limits ``lo, hi (2,)``, representatives nearest
    ``ref (2,)`` [rad]."""
    for i in range(theta.shape[0]):
        ok = True
        for j in range(2):
            x, inj = _into(theta[i, j], lo[j], hi[j], ref[j])
            out[i, j] = x
            ok = ok and inj
        inside[i] = ok


def into_limits(theta: np.ndarray, limits: np.ndarray,
                near: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Angles ``(N, 2)`` wrapped to (-pi, pi], then moved by a multiple of 2 pi into
    ``limits (2, 2)`` when one lands inside; ``(theta, inside (N,) bool)``.

    Where several multiples land inside (limits spanning more than 2 pi), the angle nearest
    ``near (2,)`` [rad] (default 0) is taken.  Infinite limits (continuous joints) keep the
    wrapped angle.
    """
    th = np.ascontiguousarray(theta, dtype=float).reshape(-1, 2)
    ref = np.zeros(2) if near is None else np.ascontiguousarray(near, dtype=float).reshape(2)
    out, inside = np.empty_like(th), np.empty(th.shape[0], dtype=np.bool_)
    limit_rows(th, np.ascontiguousarray(limits[:, 0], dtype=float),
               np.ascontiguousarray(limits[:, 1], dtype=float), out, inside, ref)
    return out, inside


def limit_representatives(theta: np.ndarray, limits: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every representative ``theta + 2 pi (j1, j2)`` of angles ``theta (N, 2)`` inside
    ``limits (2, 2)`` [rad]: ``(rows (M,), angles (M, 2))``, ``rows`` naming the input row.

    A joint with infinite limits (continuous) has one, its angle wrapped to (-pi, pi]; a row
    with no representative inside gives none.
    """
    two_pi = 2.0 * math.pi
    w = np.asarray(theta, dtype=float).reshape(-1, 2)
    w = w - two_pi * np.floor((w + math.pi) / two_pi)
    w = np.where(w == -math.pi, math.pi, w)
    per = []
    for j in range(2):
        lo, hi = float(limits[j, 0]), float(limits[j, 1])
        if not (math.isfinite(lo) and math.isfinite(hi)):
            per.append((w[:, j:j + 1], np.ones((w.shape[0], 1), bool)))
            continue
        ks = np.arange(math.floor((lo - math.pi) / two_pi), math.ceil((hi + math.pi) / two_pi) + 1,
                       dtype=float)
        a = w[:, j:j + 1] + two_pi * ks        # as _into computes them
        per.append((a, (a >= lo) & (a <= hi)))
    (a1, v1), (a2, v2) = per
    ok = v1[:, :, None] & v2[:, None, :]
    rows, i1, i2 = np.nonzero(ok)
    return rows, np.stack([a1[rows, i1], a2[rows, i2]], axis=-1)


@numba.njit(cache=True, nogil=True)
def _check_lines(L, theta, got):
    dp, dv = 0.0, 0.0
    for i in range(theta.shape[0]):
        P, V = _pose(L, theta[i, 0], theta[i, 1])
        scale = max(1.0, abs(P[0]), abs(P[1]), abs(P[2]))
        for j in range(3):
            dp = max(dp, abs(got[i, j] - P[j]) / scale)
            dv = max(dv, abs(got[i, 3 + j] - V[j]))
    return dp, dv


def check_lines(L: np.ndarray, theta: np.ndarray, got: np.ndarray) -> tuple[float, float]:
    """Largest differences between the lines' POE and rays ``got (n, 6)`` (point, direction)
    at ``theta (n, 2)``: ``(point / max(1, |P|), direction)``."""
    return _check_lines(np.ascontiguousarray(L, dtype=float), np.ascontiguousarray(theta, float),
                        np.ascontiguousarray(got, dtype=float))


@numba.njit(cache=True, nogil=True)
def _frame_lines(H, axes, beam_index, beam_sign, theta, min_size, centre_sizes, L):
    for r in range(3):
        for i in range(2):
            L[2 * i, r] = H[i, r, 0] * axes[i, 0] + H[i, r, 1] * axes[i, 1] + \
                H[i, r, 2] * axes[i, 2]
            L[2 * i + 1, r] = H[i, r, 3]
        L[4, r] = H[2, r, beam_index] * beam_sign
        L[5, r] = H[2, r, 3]
    prm, C = _params(L, min_size, centre_sizes)
    n = theta.shape[0]
    got = np.empty((n, 6))
    for i in range(n):
        for r in range(3):
            got[i, r] = H[3 + i, r, 3]
            got[i, 3 + r] = H[3 + i, r, beam_index] * beam_sign
    dp, dv = _check_lines(L, theta, got)
    return prm, C, dp, dv


def frame_lines(H: np.ndarray, axes: np.ndarray, beam_index: int, beam_sign: float,
                theta: np.ndarray, L: np.ndarray, min_size: float = 1e-3):
    """A pan-tilt chain's lines from frame placements, and their POE checked, in one compiled call.

    Args:
        H: ``(3 + n, 4, 4)`` homogeneous placements in the world frame, head at
            0: the pan joint, the tilt joint, the ray's frame; then the ray's
            frame with the head at each ``theta[i]``.
        axes: ``(2, 3)`` the joints' unit axes in their own frames.
        beam_index, beam_sign: the ray is ``beam_sign`` times column
            ``beam_index`` of the frame's rotation.
        theta: ``(n, 2)`` the head angles of the check placements [rad].
        L: ``(6, 3)`` output: ``w1, p1, w2, p2, vl, pl``.

    Returns:
        ``(prm (40,), C (3,), dp, dv)``: :func:`line_params` of ``L`` and
        :func:`check_lines` of the POE of ``L`` at ``theta`` against the check placements.
    """
    return _frame_lines(H, axes, int(beam_index), float(beam_sign), theta, float(min_size),
                        float(CENTRE_MAX_SIZES), L)


@numba.njit(cache=True, nogil=True)
def reachable_face(prm, lo, hi, face):
    """``face``, or the other one when the tilt limits ``[lo, hi]`` [rad] lie wholly on the other.

    Face 1 is ``cos(theta2 - phi) > 0`` with ``(cos phi, sin phi) = prm[30:32]``; a
    face is reachable when its half-turn of theta2 (any multiple of 2 pi away,
    ``|k| <= 3``) overlaps the limits.  Limits a half turn wide or more, or
    infinite, reach both faces.  Compiled (called once per posture).
    """
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi - lo >= math.pi:
        return face
    phi = math.atan2(prm[31], prm[30])
    centre = phi if face == 1 else phi + math.pi
    for k in range(-3, 4):
        c = centre + 2 * math.pi * k
        top, bottom = c + 0.5 * math.pi, c - 0.5 * math.pi
        if (top if top < hi else hi) > (bottom if bottom > lo else lo):
            return face
    return 3 - face
