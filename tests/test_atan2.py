"""The kernels' own atan2 (ntheo_pin.solve.kernels.atan2) against the C library's math.atan2."""

from __future__ import annotations

import math

import numba
import numpy as np

from ntheo_pin.solve.kernels.atan2 import atan2


@numba.njit(cache=False)
def _many(y, x, out):
    for i in range(y.shape[0]):
        out[i] = atan2(y[i], x[i])


def _ulps(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    out = np.empty_like(y)
    _many(y, x, out)
    ref = np.array([math.atan2(a, b) for a, b in zip(y, x, strict=True)])
    return np.abs(out - ref) / np.spacing(np.abs(ref))


def test_random_angles_and_magnitudes_within_a_few_ulp():
    rng = np.random.default_rng(3)
    ang = rng.uniform(-np.pi, np.pi, 200_000)
    r = np.exp(rng.uniform(-200.0, 200.0, ang.size))  # 1e-87 .. 1e87
    assert _ulps(r * np.sin(ang), r * np.cos(ang)).max() <= 4.0


def test_interval_boundaries_octants_and_small_angles():
    rng = np.random.default_rng(4)
    t = np.tan((np.arange(17) + 0.5) * np.pi / 64.0)  # the reduction's interval boundaries, and beyond 1
    t = np.repeat(t, 2000) * (1.0 + rng.uniform(-1e-12, 1e-12, t.size * 2000))
    sy, sx = rng.choice([-1.0, 1.0], (2, t.size))
    assert _ulps(sy * t, sx * np.ones_like(t)).max() <= 4.0
    assert _ulps(sx * np.ones_like(t), sy * t).max() <= 4.0
    small = rng.uniform(-1e-8, 1e-8, 20000)  # relative accuracy kept near 0 and near pi
    assert _ulps(small, np.ones_like(small)).max() <= 1.0
    assert _ulps(small, -np.ones_like(small)).max() <= 2.0
    for a in (0.0, np.pi / 4, np.pi / 2, 3 * np.pi / 4):  # exact octant boundaries
        assert _ulps(np.array([math.sin(a)]), np.array([math.cos(a)])).max() <= 2.0


def test_zeros_infinities_nan_and_extremes_follow_the_c_library():
    cases = [
        (0.0, 1.0),
        (-0.0, 1.0),
        (0.0, -1.0),
        (-0.0, -1.0),
        (1.0, 0.0),
        (-1.0, -0.0),
        (0.0, 0.0),
        (-0.0, -0.0),
        (math.inf, 1.0),
        (1.0, -math.inf),
        (math.inf, -math.inf),
        (1e-310, 1.0),
        (1.0, -1e-320),
        (1e308, 1e-308),
        (-1e308, 1e308),
    ]
    for y, x in cases:
        a, b = atan2(y, x), math.atan2(y, x)
        assert a == b, (y, x)
        assert math.copysign(1.0, a) == math.copysign(1.0, b), (y, x)
    assert math.isnan(atan2(math.nan, 1.0))
    assert math.isnan(atan2(1.0, math.nan))
