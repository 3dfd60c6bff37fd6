"""Speed beside the peer over instruments and target distributions (issue 12's floors, wider).

`scripts/bench.py` times the paper's instrument (or one ``--instrument``) on
targets 0.5..100 m away; this sweep repeats its one-thread comparisons on
instruments of growing skew (the paper's Table 1 instrument with two axis
directions turned by ``tilt`` degrees and the axis points moved ``offset`` mm
apart: :func:`skewed`) and four seeded target sets generated on the beam:

* ``std``: range 0.5..100 m, theta2 5..175 deg (bench.py's set);
* ``near``: range 0.05..1 m (as near as the axis offsets);
* ``far``: range 100..2000 m;
* ``zenith``: theta2 1..10 deg (close to the vertical axis).

Per row: the peer (bench.py's independent numba Gauss-Newton, one thread)
[ns/target] and the fraction of its rows that converged, exact face 1 vs the
peer, ``face="all"`` vs exact face 1, ``method="linear"`` vs the peer, and the
fraction of ``ok`` rows of exact face 1 (a target generated with theta2 in
5..175 deg is not on face 1 of a skewed instrument everywhere).  Each time is
the best of ``--rounds`` rounds, the four calls interleaved in each round (the
sweep is for ratios, not for absolute numbers: run ``bench.py`` for those).  A ``<`` marks a ratio beyond issue 12's
floors (1.0x, 2.5x, 1.5x).

Usage::

    python scripts/bench_sweep.py              # 200000 targets per row, 3 rounds (~2 min)
    python scripts/bench_sweep.py -n 20000     # quicker
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench  # noqa: E402  (the peer and the target generator)

from ntheo_pin import Theodolite  # noqa: E402
from ntheo_pin.core.lie import rotate_vector  # noqa: E402

#: (name, range [m], theta2 [deg]) of the target sets.
TARGET_SETS = (
    ("std", (0.5, 100.0), (5.0, 175.0)),
    ("near", (0.05, 1.0), (5.0, 175.0)),
    ("far", (100.0, 2000.0), (5.0, 175.0)),
    ("zenith", (0.5, 100.0), (1.0, 10.0)),
)
#: (tilt [deg], offset [mm]) of the instruments; (0, 0) is the paper's.
INSTRUMENTS = ((0.0, 0.0), (5.0, 50.0), (10.0, 100.0), (20.0, 300.0), (30.0, 300.0))


def skewed(tilt_deg: float, offset_mm: float) -> Theodolite:
    """The paper's instrument skewed by ``tilt_deg`` and with its axes ``offset_mm`` apart.

    Deterministic: the vertical axis and the laser turned by the tilt about the
    base z axis (w1.w2 and w2.VL both ~ sin(tilt) from orthogonal), the laser
    also raised by half the tilt about x; the horizontal axis point moved by the
    offset along z, the vertical axis point along (1, 0, 1) / sqrt(2), the laser
    point along -z (no two axes intersect).
    """
    base = Theodolite.paper()
    if tilt_deg == 0 and offset_mm == 0:
        return base
    t = np.deg2rad(tilt_deg)
    z, x = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])
    w1 = rotate_vector(z, t, base.vertical.direction)
    vl = rotate_vector(x, 0.5 * t, rotate_vector(z, t, base.laser.direction))
    return Theodolite.from_axes(
        w1,
        base.vertical.point + offset_mm * np.array([1.0, 0.0, 1.0]) / np.sqrt(2.0),
        base.horizontal.direction,
        base.horizontal.point + offset_mm * z,
        vl,
        base.laser.point - offset_mm * z,
        unit="mm",
        name=f"skewed-{tilt_deg:g}deg-{offset_mm:g}mm",
    )


def best_ns(fns: dict[str, Callable[[], object]], n: int, rounds: int) -> dict[str, float]:
    """Best wall time per target [ns] of each call over ``rounds`` interleaved rounds (after a warm-up)."""
    for fn in fns.values():
        fn()
    best = {k: float("inf") for k in fns}
    for _ in range(rounds):
        for k, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            best[k] = min(best[k], (time.perf_counter() - t0) / n * 1e9)
    return best


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", type=int, default=200_000, help="targets per row (default 200000)")
    ap.add_argument("--rounds", type=int, default=3, help="timing rounds, best taken (default 3)")
    ap.add_argument("--seed", type=int, default=7, help="seed of the targets (default 7)")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    print(f"{args.n} targets per row, best of {args.rounds} rounds, one thread, {bench.loadavg()}")
    print(
        f"{'tilt':>5s}{'offset':>7s} {'targets':8s}{'peer ns':>8s}{'conv':>7s}{'exact/peer':>12s}"
        f"{'all/exact':>11s}{'linear/peer':>13s}{'ok':>8s}"
    )
    for tilt, offset in INSTRUMENTS:
        theo = skewed(tilt, offset)
        for name, range_m, theta2 in TARGET_SETS:
            T, _ = bench.random_targets(
                theo, args.n, seed=int(rng.integers(1 << 30)), range_m=range_m, theta2_deg=theta2
            )
            ns = best_ns(
                {
                    "peer": lambda th=theo, X=T: bench.peer_aim(th, X),
                    "exact": lambda th=theo, X=T: th.aim(X, threads=1),
                    "all": lambda th=theo, X=T: th.aim(X, face="all", threads=1),
                    "linear": lambda th=theo, X=T: th.aim(X, method="linear", threads=1),
                },
                args.n,
                args.rounds,
            )
            peer, exact, every, linear = ns["peer"], ns["exact"], ns["all"], ns["linear"]
            conv = bench.peer_aim(theo, T)[2].mean()
            ok = (theo.aim(T, threads=1).status == "ok").mean()
            r1, r2, r3 = exact / peer, every / exact, linear / peer
            print(
                f"{tilt:5g}{offset:7g} {name:8s}{peer:8.0f}{conv:7.1%}{r1:10.2f}x{'<' if r1 > 1.0 else ' '}"
                f"{r2:9.2f}x{'<' if r2 > 2.5 else ' '}{r3:11.2f}x{'<' if r3 > 1.5 else ' '}{ok:8.1%}",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
