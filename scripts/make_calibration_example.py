"""Simulated data for the calibration -> guidance -> intersection walk-through (docs/example/).

Two non-orthogonal stations A and B (the paper's Table 1 instrument with axis
directions tilted by up to 5 deg and points moved by up to 50 mm), standing in a
laser tracker's frame (z up, mm).  Written files:

* ``true_A.json``, ``true_B.json``: the simulated truth (for checking only);
* ``obs_A.csv``, ``obs_B.csv``: tracker points on the beam, columns
  ``theta1,theta2,x,y,z`` (24 poses x 4 points at 2-10 m, noise 10 um);
* ``nominal.csv``: nominal points of an object (``x,y,z``);
* ``actual.csv``: where the object points really are (nominal + 0.2 mm noise);
* ``measured_angles.csv``: the angles the true stations read when aimed at the
  actual points, with 1 arcsec reading noise (``theta1_1,theta2_1,theta1_2,theta2_2``).

Usage: ``python scripts/make_calibration_example.py [--out docs/example] [--seed 7]``.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

import numpy as np

from ntheo_pin import Theodolite
from ntheo_pin.analysis.calibration import simulate_observations
from ntheo_pin.core.units import ARCSEC
from ntheo_pin.files.tables import TableWriter


def _tilt(v, max_angle, rng):
    a = rng.normal(size=3)
    a -= v * (a @ v)
    a /= np.linalg.norm(a)
    ang = rng.uniform(0.0, max_angle)
    return v * np.cos(ang) + np.cross(a, v) * np.sin(ang)


def make_station(rng: np.random.Generator, position_mm, yaw: float, name: str) -> Theodolite:
    """Paper instrument, perturbed (5 deg, 50 mm), stood upright (its y -> tracker z), yawed, placed."""
    base = Theodolite.paper()
    # y -> z, z -> -y (rotation by +90 deg about x), then yaw about z
    rx = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]]) @ rx
    t = np.asarray(position_mm, dtype=float)
    out = []
    for ax in (base.vertical, base.horizontal, base.laser):
        d = _tilt(ax.direction, np.deg2rad(5.0), rng)
        m = rng.normal(size=3)
        p = ax.point + m / np.linalg.norm(m) * rng.uniform(0.0, 50.0)
        out += [R @ d, R @ p + t]
    return Theodolite.from_axes(*out, unit="mm", name=name)


def _write(path, columns, data):
    with TableWriter(path, columns) as w:
        w.write(data)


def main(argv: Sequence[str] | None = None) -> int:
    """Write the example files; returns 0."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.join("docs", "example"), help="output folder")
    ap.add_argument("--seed", type=int, default=7)
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    os.makedirs(args.out, exist_ok=True)
    stations = [make_station(rng, [0.0, 0.0, 0.0], 0.3, "A"), make_station(rng, [6000.0, 500.0, 200.0], 2.6, "B")]
    for st in stations:
        st.to_json(os.path.join(args.out, f"true_{st.name}.json"))
        th = np.stack([rng.uniform(-np.pi, np.pi, 24), rng.uniform(0.35, 2.8, 24)], axis=1)
        rows, X = simulate_observations(st, th, rng.uniform(2000.0, 10000.0, (24, 4)), noise=0.010, rng=rng)
        _write(
            os.path.join(args.out, f"obs_{st.name}.csv"),
            ["theta1", "theta2", "x", "y", "z"],
            {"theta1": rows[:, 0], "theta2": rows[:, 1], "x": X[:, 0], "y": X[:, 1], "z": X[:, 2]},
        )
    # an object 4-6 m in front of both stations: a 3 x 3 grid on a vertical plane
    u, v = np.meshgrid([-1000.0, 0.0, 1000.0], [-800.0, 0.0, 800.0])
    nominal = np.column_stack([3000.0 + u.ravel() * 0.6, 4500.0 + u.ravel() * 0.8, 500.0 + v.ravel()])
    actual = nominal + rng.normal(scale=0.2, size=nominal.shape)
    _write(
        os.path.join(args.out, "nominal.csv"),
        ["x", "y", "z"],
        {"x": nominal[:, 0], "y": nominal[:, 1], "z": nominal[:, 2]},
    )
    _write(
        os.path.join(args.out, "actual.csv"), ["x", "y", "z"], {"x": actual[:, 0], "y": actual[:, 1], "z": actual[:, 2]}
    )
    data = {}
    for k, st in enumerate(stations, start=1):
        res = st.aim(actual, face=1)
        if not res.ok.all():
            print(f"station {st.name} cannot aim at every actual point", file=sys.stderr)
            return 1
        th = res.theta + rng.normal(scale=ARCSEC, size=res.theta.shape)
        data[f"theta1_{k}"], data[f"theta2_{k}"] = th[:, 0], th[:, 1]
    _write(os.path.join(args.out, "measured_angles.csv"), list(data), data)
    print(f"wrote the example to {args.out}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
