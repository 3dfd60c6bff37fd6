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
from ._kernels import aim_face_numba
from .result import RESIDUAL_TOL, SINGULAR_TOL

__all__ = ["line_params", "aim_face_lines", "forward_lines", "into_limits", "check_lines",
           "N_PARAMS"]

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
    prm = np.empty(32)
    prm[0:3], prm[3:6], prm[6:9], prm[9:12], prm[12:15], prm[15:18] = w1, p1, w2, p2, vl, pl
    prm[18], prm[19], prm[20], prm[21] = size, w2 @ vl, w2 @ y0, y0 @ vl
    prm[22:25], prm[25:28] = Cc, n12
    prm[28], prm[29] = w1 @ w2, n12 @ n12
    prm[30], prm[31] = (A / r, B / r) if r > 0.0 else (np.nan, np.nan)
    return prm, C


def line_params(L: np.ndarray, min_size: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """Packed kernel constants of the centred lines, and the centre.

    Args:
        L: ``(6, 3)`` float array ``w1, p1, w2, p2, vl, pl``.
        min_size: Floor of the characteristic size [length unit of L].

    Returns:
        ``(prm (32,), C (3,))``: targets are solved as ``T - C``.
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
    return aim_face_numba(prm, T, face, residual_tol, singular_tol, shift=shift)


@numba.njit(cache=True, nogil=True)
def _rotate(w, t, x):
    """Rodrigues: x turned about unit w by t."""
    c, s = math.cos(t), math.sin(t)
    wx = _cross(w, x)
    return x * c + wx * s + w * ((w @ x) * (1.0 - c))


@numba.njit(cache=True, nogil=True)
def _forward_lines(L, theta, T, P, V, res, k, ad):
    w1, p1, w2, p2, vl, pl = L[0], L[1], L[2], L[3], L[4], L[5]
    for i in range(theta.shape[0]):
        ad[i] = np.sqrt((_cross(T[i] - p1, w1) ** 2).sum())
        x = _rotate(w2, theta[i, 1], pl - p2) + p2
        p = _rotate(w1, theta[i, 0], x - p1) + p1
        v = _rotate(w1, theta[i, 0], _rotate(w2, theta[i, 1], vl))
        d = T[i] - p
        P[i], V[i] = p, v
        k[i] = d @ v
        res[i] = np.sqrt((_cross(d, v) ** 2).sum())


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
def _into_limits(theta, lo, hi, out, inside):
    two_pi = 2.0 * math.pi
    for i in range(theta.shape[0]):
        ok = True
        for j in range(2):
            x = theta[i, j]
            x = x - two_pi * math.floor((x + math.pi) / two_pi)     # [-pi, pi)
            if x == -math.pi:
                x = math.pi
            if not (lo[j] <= x <= hi[j]):
                for k in (-1.0, 1.0, -2.0, 2.0):
                    c = x + two_pi * k
                    if lo[j] <= c <= hi[j]:
                        x = c
                        break
            out[i, j] = x
            ok = ok and (lo[j] <= x <= hi[j])
        inside[i] = ok


def into_limits(theta: np.ndarray, limits: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Angles ``(N, 2)`` wrapped to (-pi, pi], then moved by a multiple of 2 pi into
    ``limits (2, 2)`` when one lands inside; ``(theta, inside (N,) bool)``.

    Infinite limits (continuous joints) keep the wrapped angle.
    """
    th = np.ascontiguousarray(theta, dtype=float).reshape(-1, 2)
    out, inside = np.empty_like(th), np.empty(th.shape[0], dtype=np.bool_)
    _into_limits(th, np.ascontiguousarray(limits[:, 0], dtype=float),
                 np.ascontiguousarray(limits[:, 1], dtype=float), out, inside)
    return out, inside


@numba.njit(cache=True, nogil=True)
def _check_lines(L, theta, got):
    dp, dv = 0.0, 0.0
    n = theta.shape[0]
    P, V = np.empty((n, 3)), np.empty((n, 3))
    res, k, ad = np.empty(n), np.empty(n), np.empty(n)
    _forward_lines(L, theta, np.zeros((n, 3)), P, V, res, k, ad)
    for i in range(n):
        scale = max(1.0, np.abs(P[i]).max())
        for j in range(3):
            dp = max(dp, abs(got[i, j] - P[i, j]) / scale)
            dv = max(dv, abs(got[i, 3 + j] - V[i, j]))
    return dp, dv


def check_lines(L: np.ndarray, theta: np.ndarray, got: np.ndarray) -> tuple[float, float]:
    """Largest differences between the lines' POE and rays ``got (n, 6)`` (point, direction)
    at ``theta (n, 2)``: ``(point / max(1, |P|), direction)``."""
    return _check_lines(np.ascontiguousarray(L, dtype=float), np.ascontiguousarray(theta, float),
                        np.ascontiguousarray(got, dtype=float))
