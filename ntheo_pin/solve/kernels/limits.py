"""Compiled (numba) best in-limit pointing: :func:`ntheo_pin.solve.limits.best_pointing`, per target.

The same bracketed grid search as the numpy reference in :mod:`ntheo_pin.solve.limits`
(a :data:`~ntheo_pin.solve.limits.GRID` squared grid over the box, the
:data:`~ntheo_pin.solve.limits.STARTS` lowest grid-local minima, each refined by
:data:`~ntheo_pin.solve.limits.ROUNDS` shrinking clipped
:data:`~ntheo_pin.solve.limits.ZOOM` squared grids, the best refined point), in
scalars: one target costs about 9000 evaluations of the pointing error

    e(theta) = atan2(|(T - P) x V|, (T - P) . V),   P, V by eqs. 9-10,

instead of a few hundred small numpy calls (about 0.3 ms instead of 11 ms).
Lines ``L (6, 3)``: ``w1, p1, w2, p2, VL, PL`` in one frame and unit; angles [rad].
"""

from __future__ import annotations

import math

import numpy as np

from .atan2 import atan2
from .geometry import rotate
from .jit import njit

__all__ = ["best_pointing_numba"]


@njit
def _error(L, t0, t1, t2, a1, a2):
    """Pointing error [rad] of the pose ``(a1, a2)`` at the target (t0, t1, t2) (module docstring)."""
    c1, s1, c2, s2 = math.cos(a1), math.sin(a1), math.cos(a2), math.sin(a2)
    x0, x1, x2 = rotate(L[2, 0], L[2, 1], L[2, 2], c2, s2, L[5, 0] - L[3, 0], L[5, 1] - L[3, 1], L[5, 2] - L[3, 2])
    P0, P1, P2 = rotate(
        L[0, 0], L[0, 1], L[0, 2], c1, s1, x0 + L[3, 0] - L[1, 0], x1 + L[3, 1] - L[1, 1], x2 + L[3, 2] - L[1, 2]
    )
    v0, v1, v2 = rotate(L[2, 0], L[2, 1], L[2, 2], c2, s2, L[4, 0], L[4, 1], L[4, 2])
    V0, V1, V2 = rotate(L[0, 0], L[0, 1], L[0, 2], c1, s1, v0, v1, v2)
    D0, D1, D2 = t0 - P0 - L[1, 0], t1 - P1 - L[1, 1], t2 - P2 - L[1, 2]
    r0, r1, r2 = D1 * V2 - D2 * V1, D2 * V0 - D0 * V2, D0 * V1 - D1 * V0
    return atan2(math.sqrt(r0 * r0 + r1 * r1 + r2 * r2), D0 * V0 + D1 * V1 + D2 * V2)


# complex by design: the grid, zoom and restarts of one search in one scalar body
@njit
def _one(L, t0, t1, t2, box, grid, zoom, rounds, starts, e, cand):  # noqa: C901
    # long: the grid, its local minima, the zoom of each start, the best: as the numpy reference
    """``(theta1, theta2, error)`` of one target; ``e (grid, grid)`` and ``cand (starts, 3)`` scratch."""
    lo1, hi1, lo2, hi2 = box[0, 0], box[0, 1], box[1, 0], box[1, 1]
    d1, d2 = (hi1 - lo1) / (grid - 1), (hi2 - lo2) / (grid - 1)
    for i in range(grid):
        g1 = lo1 + i * d1 if i < grid - 1 else hi1
        for j in range(grid):
            g2 = lo2 + j * d2 if j < grid - 1 else hi2
            e[i, j] = _error(L, t0, t1, t2, g1, g2)
    # the lowest grid-local minima (no larger than any of the 8 neighbours)
    ns = 0
    for i in range(grid):
        for j in range(grid):
            v = e[i, j]
            local = True
            for di in range(-1, 2):
                for dj in range(-1, 2):
                    a, b = i + di, j + dj
                    if (di or dj) and 0 <= a < grid and 0 <= b < grid and not v <= e[a, b]:
                        local = False
            if not local:
                continue
            p = ns if ns < starts else starts
            while p > 0 and cand[p - 1, 2] > v:  # insertion: ascending, first come first
                if p < starts:
                    cand[p, 0], cand[p, 1], cand[p, 2] = cand[p - 1, 0], cand[p - 1, 1], cand[p - 1, 2]
                p -= 1
            if p < starts:
                cand[p, 0] = lo1 + i * d1 if i < grid - 1 else hi1
                cand[p, 1] = lo2 + j * d2 if j < grid - 1 else hi2
                cand[p, 2] = v
            ns = min(ns + 1, starts)
    if ns == 0:  # no finite local minimum (NaN errors): the grid's smallest value
        bi, bj, bv = 0, 0, math.inf
        for i in range(grid):
            for j in range(grid):
                if e[i, j] < bv:
                    bi, bj, bv = i, j, e[i, j]
        cand[0, 0] = lo1 + bi * d1 if bi < grid - 1 else hi1
        cand[0, 1] = lo2 + bj * d2 if bj < grid - 1 else hi2
        cand[0, 2] = e[bi, bj]
        ns = 1
    best1, best2, bestv = cand[0, 0], cand[0, 1], math.inf
    for s in range(ns):
        a1, a2, v = cand[s, 0], cand[s, 1], cand[s, 2]
        h1, h2 = d1, d2
        for _ in range(rounds):
            k1, k2, kv = a1, a2, math.inf
            for i in range(zoom):
                u = -1.0 + 2.0 * i / (zoom - 1)
                c1 = min(max(a1 + u * h1, lo1), hi1)
                for j in range(zoom):
                    w = -1.0 + 2.0 * j / (zoom - 1)
                    c2 = min(max(a2 + w * h2, lo2), hi2)
                    ev = _error(L, t0, t1, t2, c1, c2)
                    if ev < kv:
                        k1, k2, kv = c1, c2, ev
            if kv < v:
                a1, a2, v = k1, k2, kv
            h1, h2 = h1 * (2.0 / (zoom - 1)), h2 * (2.0 / (zoom - 1))
        if v < bestv:
            best1, best2, bestv = a1, a2, v
    if not bestv < math.inf:
        bestv = cand[0, 2]
    return best1, best2, bestv


@njit
def _all(L, T, box, grid, zoom, rounds, starts, theta, err):
    e = np.empty((grid, grid))
    cand = np.empty((starts, 3))
    for n in range(T.shape[0]):
        theta[n, 0], theta[n, 1], err[n] = _one(L, T[n, 0], T[n, 1], T[n, 2], box, grid, zoom, rounds, starts, e, cand)


def best_pointing_numba(
    L: np.ndarray, T: np.ndarray, box: np.ndarray, grid: int, zoom: int, rounds: int, starts: int
) -> tuple[np.ndarray, np.ndarray]:
    """``(theta (N, 2) [rad], error (N,) [rad])`` for targets ``T (N, 3)``, lines ``L (6, 3)``, box ``(2, 2)``."""
    T = np.ascontiguousarray(T, dtype=float).reshape(-1, 3)
    theta, err = np.empty((T.shape[0], 2)), np.empty(T.shape[0])
    _all(
        np.ascontiguousarray(L, dtype=float),
        T,
        np.ascontiguousarray(box, dtype=float),
        int(grid),
        int(zoom),
        int(rounds),
        int(starts),
        theta,
        err,
    )
    return theta, err
