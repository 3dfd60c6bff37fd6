"""A compiled ``atan2`` for the kernels: one division, a short series, no library call.

``atan2(y, x)`` [rad] in [-pi, pi] for finite, non-zero, not extreme ``(x, y)``;
every other input (a zero, an infinity, a NaN, a coordinate outside
[1e-300, 1e300], roughly) goes to ``math.atan2``, so the IEEE conventions for signed
zeros are those of the C library.

Method.  With ``a = min(|x|, |y|)``, ``b = max(|x|, |y|)`` the angle
``t = atan(a / b)`` is in [0, pi/4].  The nearest of the nine angles
``t_k = k pi / 32`` is picked by comparing ``a`` with ``tan((2k+1) pi / 64) b``
(no division), and

    atan(a / b) = atan(c_k) + atan(u),   u = (a - c_k b) / (b + c_k a),   c_k = tan(t_k)

(tangent subtraction formula, ``c_k`` the stored double and ``atan(c_k)``
computed for that double) with ``|u| <= tan(pi / 64) = 0.0491``.  There the
Taylor series ``atan(u) = u - u^3/3 + ... + u^13/13`` leaves an error below
``|u| u^14 / 15 < 3e-20 |u|``.  The octant is restored by ``pi/2 - t`` (when
``|y| > |x|``), ``pi - t`` (when ``x < 0``) and the sign of ``y``, with pi/2
and pi as two-double constants.  Error: a few units in the last place of the
result (tested against ``math.atan2`` on random and boundary inputs); ``k = 0``
(``c = 0``) keeps small angles to full relative accuracy.

It replaces the C library's ``atan2`` (about 23 ns on the reference machine,
a third of the orthogonal estimate) in the per-target kernels.
"""

from __future__ import annotations

import math

import numpy as np

from .jit import njit

__all__ = ["atan2"]

#: Inputs with the smaller coordinate below this or the sum above :data:`_HUGE` (and zeros,
#: infinities, NaN) go to ``math.atan2``: the series needs neither underflow nor overflow.
_TINY = 1e-300
_HUGE = 1e300

#: ``c_k = tan(k pi / 32)``, k = 0..8 (``c_0 = 0``, ``c_8 = 1`` exactly).
_C = np.array([0.0] + [math.tan(k * math.pi / 32.0) for k in range(1, 8)] + [1.0])
#: ``atan(c_k)`` of the stored doubles (``atan(1) = pi/4``).
_A = np.array([math.atan(c) for c in _C])
#: Interval boundaries ``tan((2k+1) pi / 64)``, k = 0..7.
_B = np.array([math.tan((2 * k + 1) * math.pi / 64.0) for k in range(8)])
_PI_2_HI = math.pi / 2.0
_PI_2_LO = 6.123233995736766e-17  # pi/2 - _PI_2_HI
_PI_HI = math.pi
_PI_LO = 1.2246467991473532e-16  # pi - _PI_HI
_B0, _B1, _B2, _B3, _B4, _B5, _B6, _B7 = (float(b) for b in _B)


@njit
def atan2(y: float, x: float) -> float:
    """``atan2(y, x)`` [rad], as ``math.atan2`` to a few ulp (module docstring); scalars."""
    ax, ay = abs(x), abs(y)
    a, b = min(ax, ay), max(ax, ay)
    if not (a >= _TINY and ax + ay <= _HUGE):  # zeros, infinities, NaN (in the sum), extremes
        return math.atan2(y, x)
    k = (
        int(a > _B0 * b)
        + int(a > _B1 * b)
        + int(a > _B2 * b)
        + int(a > _B3 * b)
        + int(a > _B4 * b)
        + int(a > _B5 * b)
        + int(a > _B6 * b)
        + int(a > _B7 * b)
    )
    c = _C[k]
    u = (a - c * b) / (b + c * a)
    z = u * u
    z2 = z * z  # Estrin's scheme: a shorter dependency chain than Horner's
    p = z * (
        (-1.0 / 3.0 + z * (1.0 / 5.0)) + z2 * ((-1.0 / 7.0 + z * (1.0 / 9.0)) + z2 * (-1.0 / 11.0 + z * (1.0 / 13.0)))
    )
    t = _A[k] + (u + u * p)
    t = (_PI_2_HI - t) + _PI_2_LO if ay > ax else t
    t = (_PI_HI - t) + _PI_LO if x < 0 else t
    return -t if y < 0 else t
