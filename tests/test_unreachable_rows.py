"""Rows that do not hit carry the best in-limit pointing; every angle in its documented range.

The reference is a brute grid over (theta1, theta2) written here, with its own forward
kinematics (Rodrigues rotations about the instrument's two axis lines), refined by
shrinking grids around its best cells: the solver's pointing error must be at most the
reference's (plus 1e-9 rad) and its theta2 inside the limits.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from ntheo_pin import Theodolite
from ntheo_pin.solve.exact import aim_exact
from ntheo_pin.solve.linear import aim_linear

INSTRUMENTS = Path(__file__).resolve().parents[1] / "docs" / "example" / "instruments"
LIMITED = INSTRUMENTS / "table1-limited.json"
HORIZONTAL = INSTRUMENTS / "horizontal-laser.json"
MISSED = np.array([[0.001, 3000.0, 0.0], [0.0, 3000.0, 1.0], [5.0, 0.0, 0.0]])
HZ_TARGETS = np.array([[0.0, -5000.0, 0.0], [0.0, 0.0, -5000.0], [0.0, 0.0, 10.0]])


def _rot(w: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Rodrigues: ``(..., 3, 3)`` rotations by angles t [rad] about the unit axis w."""
    w = w / np.linalg.norm(w)
    K = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    t = np.asarray(t, dtype=float)[..., None, None]
    return np.eye(3) + np.sin(t) * K + (1 - np.cos(t)) * (K @ K)


def _error(theo, t1: np.ndarray, t2: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Angle [rad] between the beam at (t1, t2) and the direction from its origin to T."""
    R1, R2 = _rot(theo.vertical.direction, t1), _rot(theo.horizontal.direction, t2)
    p1, p2 = theo.vertical.point, theo.horizontal.point
    P = (R1 @ ((R2 @ (theo.laser.point - p2)) + p2 - p1)[..., None])[..., 0] + p1
    V = (R1 @ (R2 @ theo.laser.direction)[..., None])[..., 0]
    D = T - P
    c = np.einsum("...i,...i->...", D, V)
    s = np.linalg.norm(np.cross(D, V), axis=-1)
    return np.arctan2(s, c)


def _grid_minimum(theo, T: np.ndarray, lo: float, hi: float) -> float:
    """Smallest pointing error over theta1 in [-pi, pi], theta2 in [lo, hi]: a 721 x 361 grid,
    then 40 rounds of 11 x 11 grids halving about each of the 8 best cells."""
    a1, a2 = np.linspace(-math.pi, math.pi, 721), np.linspace(lo, hi, 361)
    E = _error(theo, a1[:, None], a2[None, :], T)
    best = math.inf
    for k in np.argsort(E, axis=None)[:8]:
        c1, c2 = a1[k // E.shape[1]], a2[k % E.shape[1]]
        h1, h2 = a1[1] - a1[0], a2[1] - a2[0]
        for _ in range(40):
            g1 = c1 + np.linspace(-h1, h1, 11)
            g2 = np.clip(c2 + np.linspace(-h2, h2, 11), lo, hi)
            e = _error(theo, g1[:, None], g2[None, :], T)
            i, j = np.unravel_index(np.argmin(e), e.shape)
            c1, c2 = g1[i], g2[j]
            h1, h2 = h1 / 2, h2 / 2
        best = min(best, float(_error(theo, np.array(c1), np.array(c2), T)))
    return best


@pytest.mark.parametrize("method", ["exact", "linear"])
def test_missed_rows_of_a_limited_instrument_carry_the_best_in_limit_pointing(method):
    theo = Theodolite.from_json(LIMITED)
    lo, hi = theo.horizontal_limits
    res = (aim_exact if method == "exact" else aim_linear)(theo, MISSED, 1)
    assert (res.status == "unreachable").all()
    assert res.pointing_error is not None
    assert ((res.theta[:, 1] >= lo) & (res.theta[:, 1] <= hi)).all(), res.theta
    for n in range(3):
        ref = _grid_minimum(theo, MISSED[n], lo, hi)
        assert res.pointing_error[n] <= ref + 1e-9, (n, res.pointing_error[n], ref)
        # the reported error is that of the returned angles (the reference's kinematics)
        own = float(_error(theo, res.theta[n, 0], res.theta[n, 1], MISSED[n]))
        assert abs(own - res.pointing_error[n]) <= 1e-12
    # the values the grid finds (about 0.19422, 0.19389, 1.31057 rad)
    assert np.allclose(res.pointing_error, [0.19422, 0.19389, 1.31056], atol=2e-5)


@pytest.mark.parametrize("method", ["exact", "linear"])
def test_unreachable_rows_without_limits_carry_the_best_pointing(method):
    theo = Theodolite.from_json(HORIZONTAL)
    T = np.array([[3.0, 4.0, 21.0], [0.0, 5.0, 15.0]])  # beside the beam's reach, off the axis
    res = (aim_exact if method == "exact" else aim_linear)(theo, T, 1)
    assert (res.status == "unreachable").all()
    assert res.pointing_error is not None
    assert (np.abs(res.theta[:, 1]) >= 0.5 * math.pi - 1e-12).all()
    for n in range(len(T)):
        # face 1 of this instrument (laser at right angles to both axes, 20 mm above them):
        # |theta2| > pi/2 (at theta2 = 0.15 the first target is hit on face 2)
        ref = _grid_minimum(theo, T[n], 0.5 * math.pi, 1.5 * math.pi)
        assert abs(res.pointing_error[n] - ref) <= 1e-9, (n, res.pointing_error[n], ref)
        own = float(_error(theo, res.theta[n, 0], res.theta[n, 1], T[n]))
        assert abs(own - res.pointing_error[n]) <= 1e-12


def _targets() -> np.ndarray:
    rng = np.random.default_rng(19)
    R = rng.normal(size=(300, 3))
    R *= (10.0 ** rng.uniform(0, 4, 300) / np.linalg.norm(R, axis=1))[:, None]
    axis = np.array([[0.0, 0.0, -5000.0], [0.0, 0.0, 5000.0], [0.0, 0.0, 10.0], [0.0, 0.0, 30.0], [0.0, 1e-9, 100.0]])
    return np.vstack([HZ_TARGETS, R, axis, -R[:20] * 1e-3])


@pytest.mark.parametrize("path", [HORIZONTAL, LIMITED, INSTRUMENTS / "near-parallel.json"])
@pytest.mark.parametrize(
    ("method", "face"), [("exact", 1), ("exact", 2), ("exact", "all"), ("linear", 1), ("linear", 2)]
)
def test_every_angle_is_in_its_documented_range(path, method, face):
    theo = Theodolite.from_json(path)
    T = _targets()
    res = (aim_exact if method == "exact" else aim_linear)(theo, T, face)
    t1, t2 = res.theta[:, 0], res.theta[:, 1]
    assert np.isfinite(res.theta).all()
    assert ((t1 > -math.pi) & (t1 <= math.pi)).all(), t1[(t1 <= -math.pi) | (t1 > math.pi)]
    lo, hi = theo.horizontal_limits
    if lo <= -math.pi and hi >= math.pi:
        assert ((t2 > -math.pi) & (t2 <= math.pi)).all(), t2[(t2 <= -math.pi) | (t2 > math.pi)]
    else:  # inside the limits wherever a row hits or carries the best pointing
        rows = np.isin(res.status, ("ok", "unreachable", "out_of_limits"))
        if face == "all":
            rows &= res.status == "ok"
        if method == "linear":  # its out_of_limits rows keep the solution found (docs/aiming.md)
            rows &= res.status != "out_of_limits"
        assert ((t2[rows] >= lo) & (t2[rows] <= hi)).all(), res.status[rows][(t2[rows] < lo) | (t2[rows] > hi)]
