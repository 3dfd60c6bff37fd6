"""Lines in space: nearest points between lines and the instrument centre.

Directions are unit vectors, points in any one length unit; functions are
vectorised where their docstring says so.  Nearly parallel lines are handled
without the cancellation of the textbook ``1 - (w_a . w_b)^2`` denominator,
which rounds to 0 for lines 1e-8 rad apart: it is computed as ``|w_a x w_b|^2``.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import InstrumentError

__all__ = ["CENTRE_MAX_SIZES", "line_foot", "axes_centre", "instrument_centre"]

#: :func:`axes_centre` falls back to the foot of P1 when the nearest point lies
#: farther than this many instrument sizes along the horizontal axis (nearly
#: parallel axes, whose nearest point runs off along them).
CENTRE_MAX_SIZES = 10.0


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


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
    nn = _dot(n, n)
    if not np.all(nn > 0.0):
        raise InstrumentError("the two lines are parallel: no nearest point")
    s = _dot(np.cross(p_a - p_b, w_b), n) / nn
    return p_a + s[..., None] * w_a


def axes_centre(w1: np.ndarray, p1: np.ndarray, w2: np.ndarray, p2: np.ndarray,
                max_offset: float = math.inf) -> np.ndarray:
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


def instrument_centre(theo) -> np.ndarray:
    """Instrument centre C: the point of the horizontal axis nearest the vertical axis, (3,).

    :func:`axes_centre` with ``max_offset = CENTRE_MAX_SIZES * theo.size``
    [instrument unit].  Aiming solves in a frame centred here (so results do
    not depend on where the base origin is), the accuracy simulation measures
    tracker distances from it, the viewer draws the ideal instrument about it.
    """
    return axes_centre(theo.vertical.direction, theo.vertical.point,
                       theo.horizontal.direction, theo.horizontal.point,
                       max_offset=CENTRE_MAX_SIZES * theo.size)
