"""Best effort within joint limits: the in-limit angles that point the ray nearest a target.

When no solution of the aiming problem lies within the limits (a target behind
a robot's head, a theodolite's theta2 stop), the answer a robot needs is the
pose inside the limit box whose ray points closest to the target (what ROS
PointHead or a gaze cone give), with the angle it still misses by.

The pointing error of a pose is the angle between the ray V and the direction
from the ray's origin P to the target T (eqs. 9-11):

    e(theta) = atan2(|(T - P) x V|, (T - P) . V)    in [0, pi]

and the best effort minimises it over the box ``[lo1, hi1] x [lo2, hi2]``, a
two-dimensional bounded minimisation, by a bracketed grid search:

1. e on a :data:`GRID` x :data:`GRID` grid over the box (one vectorised POE
   evaluation per node, rows at once);
2. the :data:`STARTS` lowest grid-local minima (a node no larger than its 8
   neighbours) are each refined by zooming: a :data:`ZOOM` x :data:`ZOOM`
   grid of half-width h about the best point so far, clipped to the box, then
   h shrinks by ``2 / (ZOOM - 1)``; :data:`ROUNDS` rounds bring h below 1e-14
   rad.  The best point so far is always a node, so e never increases, and a
   minimum on an edge or a corner is found as one inside (the clipped grid
   lies on the edge);
3. the best refined point of the row.

A minimum whose basin is narrower than the grid step could be missed; on the
robots tested the result is never more than 1e-9 rad above that of a
600 x 600 grid (tests).  Used for the instrument form (theta2 within
``horizontal_limits``, theta1 free) by :func:`ntheo_pin.solve.exact.aim_exact`
and for URDF chains (limits on both joints) by :class:`ntheo_pin.robot.chain.ChainAimer`.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ..core.kinematics import face_coefficients, forward_params, lines_params, wrap_angle
from ..core.lie import dot
from .result import AimResult, centred, default_limits

if TYPE_CHECKING:
    from ..core.instrument import Instrument
    from ..core.types import ArrayLike

__all__ = [
    "GRID",
    "ZOOM",
    "ROUNDS",
    "STARTS",
    "pointing_error",
    "best_pointing",
    "limit_box",
    "face_interval",
    "best_effort_rows",
    "missed_rows",
]

GRID = 48
ZOOM = 9
ROUNDS = 26
STARTS = 3
#: Inside :func:`ntheo_pin.solve.kernels.interpreted`, searches of at most this many targets run
#: interpreted (about 60 ms each); more load the compiled kernel (about 0.5 s once, then microseconds).
INTERPRETED_SEARCH_ROWS = 4
#: Rows per block of the grid search (bounds memory: ROWS x GRID^2 poses).
ROWS = 128


def pointing_error(params: dict, theta: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Angle [rad] between the ray at ``theta (..., 2)`` and the direction to ``T (..., 3)``.

    ``params``: the lines (:func:`ntheo_pin.core.kinematics.lines_params`).
    """
    P, V = forward_params(params, theta)
    D = T - P
    return np.arctan2(np.linalg.norm(np.cross(D, V), axis=-1), dot(D, V))


def limit_box(limits: ArrayLike) -> np.ndarray:
    """``(2, 2)`` finite box: infinite or wider than 2 pi limits become [-pi, pi]."""
    box = np.array(limits, dtype=float).reshape(2, 2)
    for i in range(2):
        lo, hi = box[i]
        if not (math.isfinite(lo) and math.isfinite(hi)) or hi - lo >= 2 * math.pi:
            box[i] = (-math.pi, math.pi)
    return box


def grid_starts(params: dict, T: np.ndarray, box: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Up to :data:`STARTS` grid-local minima per row: ``(theta (n, S, 2), value (n, S))``."""
    n = T.shape[0]
    g1 = np.linspace(box[0, 0], box[0, 1], GRID)
    g2 = np.linspace(box[1, 0], box[1, 1], GRID)
    G = np.stack(np.meshgrid(g1, g2, indexing="ij"), axis=-1)  # (G, G, 2)
    e = pointing_error(params, G[None], T[:, None, None, :])  # (n, G, G)
    pad = np.pad(e, ((0, 0), (1, 1), (1, 1)), constant_values=np.inf)
    local = np.ones_like(e, dtype=bool)
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            if di or dj:
                local &= e <= pad[:, 1 + di : 1 + di + GRID, 1 + dj : 1 + dj + GRID]
    flat = np.where(local, e, np.inf).reshape(n, -1)
    order = np.argsort(flat, axis=1)[:, :STARTS]
    val = np.take_along_axis(flat, order, axis=1)
    best = np.argmin(e.reshape(n, -1), axis=1)  # always a start
    order[:, 0] = np.where(np.isfinite(val[:, 0]), order[:, 0], best)
    order = np.where(np.isfinite(val), order, order[:, :1])
    return G.reshape(-1, 2)[order], np.take_along_axis(e.reshape(n, -1), order, axis=1)


def zoom(
    params: dict, T: np.ndarray, box: np.ndarray, theta: np.ndarray, value: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Refine starts ``theta (m, 2)`` (targets ``T (m, 3)``) by the shrinking clipped grids."""
    h = (box[:, 1] - box[:, 0]) / (GRID - 1)
    s = np.linspace(-1.0, 1.0, ZOOM)
    off = np.stack(np.meshgrid(s, s, indexing="ij"), axis=-1).reshape(-1, 2)  # (Z^2, 2)
    for _ in range(ROUNDS):
        cand = np.clip(theta[:, None, :] + off[None] * h, box[:, 0], box[:, 1])
        e = pointing_error(params, cand, T[:, None, :])
        k = np.argmin(e, axis=1)
        ek = e[np.arange(len(k)), k]
        better = ek < value
        theta = np.where(better[:, None], cand[np.arange(len(k)), k], theta)
        value = np.where(better, ek, value)
        h = h * (2.0 / (ZOOM - 1))
    return theta, value


def best_pointing(
    params: dict, T: np.ndarray, limits: ArrayLike, backend: str = "auto"
) -> tuple[np.ndarray, np.ndarray]:
    """In-limit angles with the smallest pointing error at each target (module docstring).

    Args:
        params: The lines (:func:`ntheo_pin.core.kinematics.lines_params`), any unit;
            one set of lines (``(3,)`` arrays).
        T: ``(N, 3)`` targets in the lines' frame and unit.
        limits: ``(2, 2)`` [[lo1, hi1], [lo2, hi2]] [rad]; infinite = free.
        backend: ``"auto"``/``"numba"``: the compiled search (private module
            ``solve/kernels/limits.py``, about 0.3 ms per target); ``"numpy"``: the
            vectorised reference below (the same search; errors equal to rounding).

    Returns:
        ``(theta (N, 2) [rad] within the limits, error (N,) [rad])``.

    Raises:
        ValueError: unknown backend.
    """
    T = np.asarray(T, dtype=float).reshape(-1, 3)
    box = limit_box(limits)
    if backend in ("auto", "numba"):
        L = np.stack([np.asarray(params[k], dtype=float).reshape(3) for k in ("w1", "p1", "w2", "p2", "wl", "pl")])
        from .kernels import load

        # interpreted, a search costs ~60 ms per target: beyond a few rows loading numba pays
        kern = load("limits", allow_interpreted=T.shape[0] <= INTERPRETED_SEARCH_ROWS)
        return kern.best_pointing_numba(L, T, box, GRID, ZOOM, ROUNDS, STARTS)
    if backend != "numpy":
        raise ValueError(f"unknown backend {backend!r}; use 'auto', 'numba' or 'numpy'")
    theta = np.zeros((T.shape[0], 2))
    err = np.zeros(T.shape[0])
    for a in range(0, T.shape[0], ROWS):
        Tb = T[a : a + ROWS]
        starts, val = grid_starts(params, Tb, box)  # (n, S, 2), (n, S)
        n, S = val.shape
        th, v = zoom(params, np.repeat(Tb, S, axis=0), box, starts.reshape(-1, 2), val.reshape(-1))
        k = np.argmin(v.reshape(n, S), axis=1)
        theta[a : a + n] = th.reshape(n, S, 2)[np.arange(n), k]
        err[a : a + n] = v.reshape(n, S)[np.arange(n), k]
    return theta, err


def face_interval(theo: Instrument, face: int, lo: float, hi: float) -> tuple[float, float]:
    """The part of ``[lo, hi]`` (theta2 [rad]) on ``face``; all of it if none is.

    Face 1 is ``cos(theta2 - phi) > 0`` with ``(cos phi, sin phi)`` the face
    coefficients (:func:`ntheo_pin.core.kinematics.face_coefficients`): an open
    interval of length pi about phi, repeated every 2 pi; face 2 about phi + pi.
    The longest overlap with the limits is taken.
    """
    A, B = face_coefficients(theo)
    centre = math.atan2(B, A) + (0.0 if face == 1 else math.pi)
    best = (lo, hi, 0.0)
    for k in range(-3, 4):
        a = max(lo, centre - 0.5 * math.pi + 2 * math.pi * k)
        b = min(hi, centre + 0.5 * math.pi + 2 * math.pi * k)
        if b - a > best[2]:
            best = (a, b, b - a)
    return best[0], best[1]


def missed_rows(res: AimResult) -> np.ndarray:
    """Indices of the rows that do not hit: ``out_of_limits`` or ``unreachable``."""
    return np.flatnonzero((res.status == "out_of_limits") | (res.status == "unreachable"))


def best_effort_rows(theo: Instrument, res: AimResult, rows: np.ndarray, face: int, backend: str = "auto") -> None:
    """Instrument form, in place: ``rows`` of ``res`` get the best in-limit pointing.

    theta1 is free, theta2 within ``theo.horizontal_limits`` and on the
    requested face where the limits allow (:func:`face_interval`; ``face`` 0:
    either face, for ``face="all"``; without limits the face's whole half-turn,
    theta2 then wrapped to (-pi, pi]); theta1 is wrapped to (-pi, pi].
    Residual, range (forward kinematics of ``theo``) and ``pointing_error`` are
    those of the new angles; face 0 (the row has no solution); the status is kept.
    ``backend``: that of :func:`best_pointing` (the numpy one imports no numba).
    """
    if rows.size == 0:
        return
    free = default_limits(theo)
    lo, hi = (-3.0 * math.pi, 3.0 * math.pi) if free else theo.horizontal_limits
    theo_c, C = centred(theo)  # solve where the numbers are of the target distance
    params = lines_params(theo_c)
    T = res.targets[rows] - C
    box = face_interval(theo, face, lo, hi) if face in (1, 2) else ((-math.pi, math.pi) if free else (lo, hi))
    theta, err = best_pointing(params, T, [(-math.inf, math.inf), box], backend=backend)
    theta[:, 0] = wrap_angle(theta[:, 0])
    if free:
        theta[:, 1] = wrap_angle(theta[:, 1])
    P, V = forward_params(params, theta)
    D = T - P
    res.theta[rows] = theta
    res.range[rows] = dot(D, V)
    res.residual[rows] = np.linalg.norm(np.cross(D, V), axis=1)
    res.face[rows] = 0
    assert res.pointing_error is not None
    res.pointing_error[rows] = err
