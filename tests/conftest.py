"""Shared fixtures: the paper instrument and seeded random instruments."""

from __future__ import annotations

import numpy as np
import pytest

from ntheo_pin import Theodolite


@pytest.fixture
def paper() -> Theodolite:
    return Theodolite.paper()


def tilt(v: np.ndarray, max_angle: float, rng: np.random.Generator) -> np.ndarray:
    """Rotate unit v by a random angle <= max_angle [rad] about a random axis perpendicular to it."""
    v = v / np.linalg.norm(v)
    a = rng.normal(size=3)
    a -= v * (a @ v)
    a /= np.linalg.norm(a)
    ang = rng.uniform(0.0, max_angle)
    return v * np.cos(ang) + np.cross(a, v) * np.sin(ang)


def random_instrument(rng: np.random.Generator, max_tilt_deg: float = 5.0,
                      max_offset_mm: float = 50.0, base: Theodolite | None = None) -> Theodolite:
    """The paper's instrument with axis directions tilted and points moved at random."""
    base = base or Theodolite.paper()
    t = np.deg2rad(max_tilt_deg)

    def move(p):
        d = rng.normal(size=3)
        return p + d / np.linalg.norm(d) * rng.uniform(0, max_offset_mm)

    return Theodolite.from_axes(
        tilt(base.vertical.direction, t, rng), move(base.vertical.point),
        tilt(base.horizontal.direction, t, rng), move(base.horizontal.point),
        tilt(base.laser.direction, t, rng), move(base.laser.point),
        unit="mm", name="random")
