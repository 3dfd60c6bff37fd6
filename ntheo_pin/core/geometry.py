"""Lines in space: nearest points, the instrument centre, Paden-Kahan subproblems 1 and 2.

Directions are unit vectors, points in any one length unit; functions are
vectorised where their docstring says so.  Nearly parallel lines are handled
without the cancellation of the textbook ``1 - (w_a . w_b)^2`` denominator,
which rounds to 0 for lines 1e-8 rad apart: it is computed as ``|w_a x w_b|^2``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InstrumentError
from .lie import dot

if TYPE_CHECKING:
    from .instrument import Instrument

__all__ = [
    "CENTRE_MAX_SIZES",
    "line_foot",
    "point_foot",
    "axes_centre",
    "instrument_centre",
    "angle_about",
    "direction_solution",
]

#: :func:`axes_centre` falls back to the foot of P1 when the nearest point lies
#: farther than this many instrument sizes along the horizontal axis (nearly
#: parallel axes, whose nearest point runs off along them).
CENTRE_MAX_SIZES = 10.0


def line_foot(w_a: np.ndarray, p_a: np.ndarray, w_b: np.ndarray, p_b: np.ndarray) -> np.ndarray:
    """Point of the line ``(w_a, p_a)`` nearest the line ``(w_b, p_b)``, shape ``(..., 3)``.

    With ``n = w_b x w_a``: ``x = p_a + s w_a``, ``s = ((p_a - p_b) x w_b) . n / |n|^2``
    (arrays broadcastable to ``(..., 3)``).  Numerator and denominator come from
    the same cross product, so both vanish together for parallel lines.

    Raises:
        InstrumentError: some pair of lines is parallel to rounding (``|n| == 0``).
    """
    w_a, p_a = np.asarray(w_a, dtype=float), np.asarray(p_a, dtype=float)
    w_b, p_b = np.asarray(w_b, dtype=float), np.asarray(p_b, dtype=float)
    n = np.cross(w_b, w_a)
    nn = dot(n, n)
    if not np.all(nn > 0.0):
        raise InstrumentError("the two lines are parallel: no nearest point")
    s = dot(np.cross(p_a - p_b, w_b), n) / nn
    return p_a + s[..., None] * w_a


def point_foot(direction: np.ndarray, point: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Point of the line (unit ``direction``, ``point``) nearest the point ``x``, shape (3,)."""
    return point + direction * float((x - point) @ direction)


def axes_centre(
    w1: np.ndarray, p1: np.ndarray, w2: np.ndarray, p2: np.ndarray, max_offset: float = math.inf
) -> np.ndarray:
    """Point of the horizontal axis line (w2, p2) nearest to the vertical axis line (w1, p1).

    ``C = p2 + t w2`` with ``t = ((p2 - p1) x w1) . n / |n|^2``, ``n = w1 x w2``.
    For parallel axes (``n = 0``), or when ``|t|`` exceeds ``max_offset``, the
    foot of p1 on the horizontal axis, ``t = -(p2 - p1) . w2``, is returned.

    Args:
        w1, w2: Unit axis directions (3,).
        p1, p2: Axis points (3,) [any length unit].
        max_offset: Largest accepted ``|t|`` [same unit].

    Returns:
        ``(3,)`` point; never NaN for finite input.
    """
    w1, p1, w2, p2 = (np.asarray(a, dtype=float) for a in (w1, p1, w2, p2))
    d = p2 - p1
    n = np.cross(w1, w2)
    n2 = float(n @ n)
    t = float(np.cross(d, w1) @ n) / n2 if n2 > 0.0 else math.nan
    if not abs(t) <= max_offset:  # parallel (NaN), or beyond max_offset
        t = -float(d @ w2)
    return p2 + t * w2


def instrument_centre(theo: Instrument) -> np.ndarray:
    """Instrument centre C: the point of the horizontal axis nearest the vertical axis, (3,).

    :func:`axes_centre` with ``max_offset = CENTRE_MAX_SIZES * theo.size``
    [instrument unit].  Aiming solves in a frame centred here (so results do
    not depend on where the base origin is), the accuracy simulation measures
    tracker distances from it, the viewer draws the ideal instrument about it.
    """
    return axes_centre(
        theo.vertical.direction,
        theo.vertical.point,
        theo.horizontal.direction,
        theo.horizontal.point,
        max_offset=CENTRE_MAX_SIZES * theo.size,
    )


def angle_about(w: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle [rad] of the rotation about unit ``w`` taking a's projection to b's (Paden-Kahan 1).

    ``atan2(w . (a' x b'), a' . b')`` with ``a' = a - w (a . w)``, ``b' = b - w (b . w)``;
    arrays broadcastable to ``(..., 3)``, result ``(...)``.
    """
    ap = a - w * dot(a, w)[..., None]
    bp = b - w * dot(b, w)[..., None]
    return np.arctan2(dot(np.broadcast_to(w, ap.shape), np.cross(ap, bp)), dot(ap, bp))


def direction_solution(
    w1: np.ndarray, w2: np.ndarray, vl: np.ndarray, u: np.ndarray, sign: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One solution of ``R1(t1) R2(t2) vl = u`` (Paden-Kahan subproblem 2), the zero-offset aim.

    The intermediate ``z = R2 vl = R1^T u`` satisfies ``w1.z = w1.u``,
    ``w2.z = w2.vl``, ``|z| = 1``.  In the orthonormal basis ``e1 = w1``,
    ``e2 = n x w1``, ``n = (w1 x w2) / s`` with ``s = |w1 x w2|`` (so
    ``w2 = c e1 + s e2``, ``c = w1.w2``): ``z = x e1 + y e2 + g n`` with
    ``x = w1.u``, ``y = (w2.vl - c x) / s`` and ``g = sign sqrt(1 - x^2 - y^2)``.
    The only division is by ``s``, computed from the cross product (never
    ``1 - c^2``, which cancels for nearly parallel axes): the problem's own
    conditioning, ``eps / s``.  ``z . (w2 x w1) = -g s``, so ``sign = -1`` gives
    the solution on face 1 of the general face definition
    (:func:`ntheo_pin.core.kinematics.face_of`), ``+1`` the one on face 2.

    Args:
        w1, w2: Unit axis directions (3,).
        vl: Unit ray direction at theta = 0 (3,).
        u: Unit desired directions, ``(N, 3)``.
        sign: -1.0 or +1.0, the branch.

    Returns:
        ``(t1 (N,), t2 (N,), exact (N,) bool)`` [rad] in (-pi, pi]; ``exact`` is
        False where no direction solution exists (g^2 < 0 was clamped to 0).

    Raises:
        InstrumentError: parallel axes (``s = 0``): no isolated solutions.
    """
    n12 = np.cross(w1, w2)
    s = float(np.linalg.norm(n12))
    if not s > 0.0:
        raise InstrumentError("the two rotation axes are parallel: the direction problem has no isolated solutions")
    n = n12 / s
    e2 = np.cross(n, w1)
    c = float(w1 @ w2)
    x = u @ w1
    y = (float(w2 @ vl) - c * x) / s
    g2 = 1.0 - x * x - y * y
    g = np.sqrt(np.maximum(g2, 0.0)) * sign
    z = x[..., None] * w1 + y[..., None] * e2 + g[..., None] * n
    return angle_about(w1, z, u), angle_about(w2, vl, z), g2 >= 0.0
