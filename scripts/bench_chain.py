"""Benchmark of aiming a robot's pan-tilt head (TIAGo) beside the instrument form, same run.

* batch: ``ChainAimer.aim`` on N targets (default 1e5) generated along TIAGo's
  camera ray at random in-limit head angles, against ``Theodolite.aim`` (exact)
  of the paper's instrument on N targets: time per target and the ratio
  (floor: at most 3x);
* single: one call with one target and a new full configuration q each time
  (``chain.aim(T[i:i+1], q=q_i)``: the lines are taken from Pinocchio for that
  q, checked, aimed), median of ``--single`` calls (floor: at most 50 us);
  also ``look_at`` at a fixed q.

Timings are the best of ``--rounds`` rounds (batch) and the median and best
(single); the machine load (``/proc/loadavg`` where there is one, else
``os.getloadavg``) is printed before and after, as other jobs on a shared
machine inflate both.

Usage::

    python scripts/bench_chain.py            # 1e5 targets, 1000 single calls
    python scripts/bench_chain.py --quick    # smoke run
    python scripts/bench_chain.py --robot talos_data/robots/talos_reduced.urdf \
        --joints head_1_joint head_2_joint --frame rgbd_rgb_optical_frame --axis z   # another head
"""

from __future__ import annotations

import argparse
import importlib.metadata
import os
import sys
import time

import numpy as np

ROBOT = "tiago_description/robots/tiago_no_hand.urdf"
JOINTS = ("head_1_joint", "head_2_joint")
FRAME = "xtion_rgb_optical_frame"


def robot_urdf(suffix: str = ROBOT) -> str | None:
    """The URDF whose path ends with ``suffix`` in an installed example-robot-data, or None."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        return None
    for f in dist.files or ():
        if str(f).endswith(suffix):
            return str(dist.locate_file(f))
    return None


def load() -> str:
    """The machine load: ``/proc/loadavg`` (1, 5, 15 min, running/total tasks) or ``os.getloadavg``."""
    try:
        with open("/proc/loadavg", encoding="ascii") as f:
            return f"{f.read().strip()} (/proc/loadavg)"
    except OSError:
        return f"{os.getloadavg()} (os.getloadavg)"


def best_time(f, rounds: int) -> float:
    out = []
    for _ in range(rounds):
        t = time.perf_counter()
        f()
        out.append(time.perf_counter() - t)
    return min(out)


def main(argv=None) -> int:
    """Run the chain benchmark and print its table; 0 when both floors hold, else 3."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-n", type=int, default=100_000, help="batch size (default 1e5)")
    ap.add_argument("--single", type=int, default=1000, help="single calls (default 1000)")
    ap.add_argument("--rounds", type=int, default=5, help="batch rounds (default 5)")
    ap.add_argument("--quick", action="store_true", help="small smoke run")
    ap.add_argument("--robot", default=ROBOT,
                    help=f"URDF path (or its end inside example-robot-data; default {ROBOT})")
    ap.add_argument("--joints", nargs=2, default=list(JOINTS), metavar=("PAN", "TILT"),
                    help="the head's pan and tilt joints (default: TIAGo's)")
    ap.add_argument("--frame", default=FRAME, help=f"camera frame (default {FRAME})")
    ap.add_argument("--axis", default="z", help="ray axis of the frame (default z)")
    args = ap.parse_args(argv)
    if args.quick:
        args.n, args.single, args.rounds = 2000, 50, 2
    import pinocchio as pin

    from ntheo_pin import ChainAimer, Theodolite
    path = args.robot if os.path.isfile(args.robot) else robot_urdf(args.robot)
    if path is None:
        print(f"bench_chain: {args.robot} not found (is example-robot-data installed?); skipped")
        return 0
    name = "TIAGo" if args.robot == ROBOT else os.path.basename(path).rsplit(".", 1)[0]
    print(f"machine load: {load()} on {os.cpu_count()} cpus")
    chain = ChainAimer.from_urdf(path, tuple(args.joints), args.frame, args.axis)
    rng = np.random.default_rng(0)
    lo, hi = chain.limits[:, 0], chain.limits[:, 1]
    th = rng.uniform(lo, hi, (args.n, 2))
    P, V = chain.lines.forward(th)
    T = P + rng.uniform(0.5, 6.0, (args.n, 1)) * V
    theo = Theodolite.paper()
    ti = np.column_stack([rng.uniform(-np.pi, np.pi, args.n), rng.uniform(0.1, 3.0, args.n)])
    Pi, Vi = theo.forward(ti)
    Ti = Pi + rng.uniform(500.0, 1e5, (args.n, 1)) * Vi
    chain.aim(T[:10]), theo.aim(Ti[:10])               # compile / warm up
    t_chain = best_time(lambda: chain.aim(T), args.rounds) / args.n
    t_inst = best_time(lambda: theo.aim(Ti), args.rounds) / args.n
    res = chain.aim(T)
    ok = int(np.count_nonzero(res.status == "ok"))
    # single call with a new q each time
    qs = []
    for _ in range(args.single):
        q = pin.neutral(chain.model)
        for jid in range(1, chain.model.njoints):
            j = chain.model.joints[jid]
            if j.nq == 1 and np.isfinite(chain.model.upperPositionLimit[j.idx_q]):
                q[j.idx_q] = rng.uniform(chain.model.lowerPositionLimit[j.idx_q],
                                         chain.model.upperPositionLimit[j.idx_q])
        qs.append(q)
    # each single call's target on the ray at that q (in limits there), made by a second aimer so
    # that the timed one meets every q for the first time
    other = ChainAimer.from_urdf(path, tuple(args.joints), args.frame, args.axis)
    Tq = np.empty((len(qs), 3))
    for i, q in enumerate(qs):
        Pq, Vq = other.posture(q).instrument().forward(th[i:i + 1])
        Tq[i] = Pq[0] + rng.uniform(0.5, 6.0) * Vq[0]
    singles, looks = [], []
    for i, q in enumerate(qs):
        t = time.perf_counter()
        chain.aim(Tq[i:i + 1], q=q)
        singles.append(time.perf_counter() - t)
    for i in range(args.single):
        t = time.perf_counter()
        chain.look_at(T[i], qs[0])
        looks.append(time.perf_counter() - t)
    single, single_best = float(np.median(singles)), float(np.min(singles))
    look, look_best = float(np.median(looks)), float(np.min(looks))
    ratio = t_chain / t_inst
    print(f"{'case':44s} {'per target':>12s}")
    print(f"{'instrument form, exact, batch of %d' % args.n:44s} {t_inst * 1e6:10.3f} us")
    print(f"{f'{name} head (ChainAimer), batch of {args.n}':44s} {t_chain * 1e6:10.3f} us"
          f"   ratio {ratio:.2f} (floor 3)   ok {ok}/{args.n}")
    print(f"{f'{name}, one target, new q (median of {args.single})':44s} {single * 1e6:10.1f} us"
          f"   best {single_best * 1e6:.1f} us   (floor 50 us)")
    print(f"{f'{name}, look_at, same q (median of {args.single})':44s} {look * 1e6:10.1f} us"
          f"   best {look_best * 1e6:.1f} us")
    print(f"machine load after: {load()}")
    return 0 if ratio <= 3.0 and single <= 50e-6 else 3


if __name__ == "__main__":
    sys.exit(main())
