"""Benchmark of tracking.

The online cost per ``Tracker.update`` (exact solve + ruckig step) and the offline ``track`` /
``trace`` throughput.

* online: ``--ticks`` (default 10,000) updates of a tracker already on a smoothly moving target
  (1 kHz ticks), each timed; the paper's instrument (floor: median <= 30 us) and TIAGo's
  head at a fixed q (floor: median <= 60 us); beside each, the exact solve of the same
  targets alone (its peer), in interleaved rounds;
* offline: ``track`` of ``-n`` (default 1e5) samples of the instrument (floor: <= 1 s) and
  ``trace`` of a 1 m square on a wall 5 m away at 0.5 m/s (no floor).

Timings: per-tick medians with the spread (10th-90th percentile) over all ticks, and the
median of the rounds' medians; offline the best of ``--rounds``.  The machine load is printed
before and after: other jobs on a shared machine inflate every number.

Usage::

    python scripts/bench_track.py            # the full run
    python scripts/bench_track.py --quick    # smoke run
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

TIAGO = "tiago_description/robots/tiago.urdf"


def load() -> str:
    """The machine load: ``/proc/loadavg`` or ``os.getloadavg``."""
    try:
        with open("/proc/loadavg", encoding="ascii") as f:
            return f"{f.read().strip()} (/proc/loadavg)"
    except OSError:
        return f"{os.getloadavg()} (os.getloadavg)"


def instrument_targets(t: np.ndarray) -> np.ndarray:
    """A target 5 m away circling slowly and rising and falling [mm]."""
    return np.stack([5000 * np.cos(0.2 * t), 1000 + 300 * np.sin(0.3 * t), 5000 * np.sin(0.2 * t)], 1)


def tiago_targets(t: np.ndarray) -> np.ndarray:
    """A target 2 m in front of TIAGo moving side to side and up and down [m]."""
    return np.stack([2.0 + 0 * t, 0.5 * np.sin(0.4 * t), 1.0 + 0.3 * np.sin(0.3 * t)], 1)


def online(tracker, solve, targets: np.ndarray, rounds: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-tick times [s] of ``tracker.update`` and of ``solve`` alone, interleaved by rounds."""
    chunks = np.array_split(np.arange(len(targets)), rounds)
    upd, sol, on = [], [], 0
    perf = time.perf_counter
    for idx in chunks:
        for i in idx:
            T = targets[i]
            t0 = perf()
            s = tracker.update(T)
            upd.append(perf() - t0)
            on += s.status == "tracking"
        for i in idx:
            T1 = targets[i][None]
            t0 = perf()
            solve(T1)
            sol.append(perf() - t0)
    print(f"  ({on} of {len(targets)} timed ticks tracking)")
    return np.array(upd), np.array(sol)


def summary(name: str, a: np.ndarray, rounds: int) -> float:
    med = float(np.median(a))
    p10, p90 = np.percentile(a, [10, 90])
    per_round = [float(np.median(c)) for c in np.array_split(a, rounds)]
    print(
        f"  {name:<34} median {med * 1e6:7.1f} us  (p10 {p10 * 1e6:6.1f}, p90 {p90 * 1e6:6.1f}; "
        f"rounds {min(per_round) * 1e6:.1f}-{max(per_round) * 1e6:.1f} us)"
    )
    return med


def main(argv=None) -> int:
    """Run the tracking benchmark and print its numbers; 0 when every floor holds, else 3."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ticks", type=int, default=10_000, help="online ticks (default 10000)")
    ap.add_argument("-n", type=int, default=100_000, help="offline samples (default 1e5)")
    ap.add_argument("--rounds", type=int, default=5, help="interleaved rounds (default 5)")
    ap.add_argument("--quick", action="store_true", help="small smoke run")
    args = ap.parse_args(argv)
    if args.quick:
        args.ticks, args.n, args.rounds = 400, 2000, 2
    from ntheo_pin import ChainAimer, Theodolite
    from ntheo_pin.track import Tracker, trace, track
    from ntheo_pin.track.solutions import Lines
    from ntheo_pin.viz.robot import example_robot_data_share

    print(f"machine load before: {load()}")
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} cpus (shared with other jobs)")
    ok = True
    dt = 1e-3
    warm = 2000 if not args.quick else 300
    t = np.arange(warm + args.ticks) * dt
    theo = Theodolite.paper()
    print("online (one update per 1 ms tick, tracker on the target):")
    T = instrument_targets(t)
    tr = Tracker(theo, v_max=1.0, a_max=2.0, j_max=20.0, dt=dt, theta=theo.aim(T[:1]).theta[0])
    for x in T[:warm]:
        tr.update(x)
    lines = Lines(theo)
    upd, sol = online(tr, lines.solve_one, T[warm:], args.rounds)
    med = summary("paper instrument: Tracker.update", upd, args.rounds)
    summary("  peer: its exact solve alone", sol, args.rounds)
    print(f"  floor <= 30 us: {'holds' if med <= 30e-6 else 'MISSED'}")
    ok &= med <= 30e-6
    share = example_robot_data_share()
    if share is not None:
        chain = ChainAimer.from_urdf(
            os.path.join(share, "example-robot-data", "robots", TIAGO),
            ("head_1_joint", "head_2_joint"),
            "xtion_rgb_optical_frame",
            "z",
        )
        T = tiago_targets(t)
        trc = Tracker(chain, a_max=3.0, j_max=30.0, dt=dt, theta=chain.aim(T[:1]).theta[0])
        for x in T[:warm]:
            trc.update(x)
        lines = Lines(chain)
        upd, sol = online(trc, lines.solve_one, T[warm:], args.rounds)
        med = summary("TIAGo head (fixed q): Tracker.update", upd, args.rounds)
        summary("  peer: its exact solve alone", sol, args.rounds)
        print(f"  floor <= 60 us: {'holds' if med <= 60e-6 else 'MISSED'}")
        ok &= med <= 60e-6
    else:
        print("  TIAGo: example-robot-data is not installed; skipped")
    print("offline:")
    ts = np.arange(args.n) * dt
    T = instrument_targets(ts)
    start = theo.aim(T[:1], face=1).theta[0]
    best = np.inf
    for _ in range(max(1, args.rounds // 2)):
        t0 = time.perf_counter()
        traj = track(theo, ts, T, theta=start, v_max=1.0, a_max=2.0, j_max=20.0)
        best = min(best, time.perf_counter() - t0)
    print(
        f"  track, {args.n} samples (paper instrument): best {best:.3f} s "
        f"({best / args.n * 1e6:.1f} us per sample; {traj.counts()})"
    )
    floor = args.n / 1e5
    print(f"  floor <= {floor:g} s: {'holds' if best <= floor else 'MISSED'}")
    ok &= best <= floor
    sq = np.array(
        [[-500, 500, 5000], [500, 500, 5000], [500, 1500, 5000], [-500, 1500, 5000], [-500, 500, 5000]], dtype=float
    )
    t0 = time.perf_counter()
    traj = trace(theo, sq, 500.0, v_max=1.0, a_max=0.3, dt=0.005)
    el = time.perf_counter() - t0
    print(
        f"  trace, 1 m square at 5 m, 0.5 m/s: {el:.3f} s for {len(traj)} samples "
        f"({traj.extra['duration']:.3f} s of motion)"
    )
    print(f"machine load after: {load()}")
    return 0 if ok else 3


if __name__ == "__main__":
    sys.exit(main())
