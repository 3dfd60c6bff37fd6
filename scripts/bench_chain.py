"""Benchmark of aiming robots' pan-tilt chains beside the instrument form, same run.

Robots (``--preset``, several at once; default TIAGo's head): ``tiago`` (head_1/head_2,
xtion_rgb_optical_frame z; example-robot-data), ``panda`` (panda_joint5/panda_joint6,
panda_hand z) and ``kuka`` (lbr_iiwa_joint_5/lbr_iiwa_joint_6, lbr_iiwa_link_7 z), the
last two from pybullet's ``pybullet_data`` (skipped when it is not installed); or any
URDF with ``--robot/--joints/--frame/--axis``.

Targets are generated along the ray at random in-limit joint angles and split by
the face of their answer: "first face" targets (answered on the face the solver tries
first: face 1, or the reachable one where the tilt limits lie wholly on face 2, as on
TIAGo) and "other face" targets (that face's solution is outside the joint limits and
the other face's is used).  For each group:

* batch: ``ChainAimer.aim`` on N targets (default 1e5) beside ``Theodolite.aim``
  (exact) of the paper's instrument on N targets, interleaved rounds: time per
  target, median and spread of the rounds, and the ratios (floors: chain at most 3x
  the instrument form; other face at most 2x the first face);
* single: one call with one target and a new full configuration q each time
  (``chain.aim(T[i:i+1], q=q_i)``: the lines are taken from Pinocchio for that q,
  checked, aimed), median of the calls (floor: at most 50 us for TIAGo, 60 us for
  the arms; other face at most 2x the first face); also ``look_at`` at a fixed q.

The machine load (``/proc/loadavg`` where there is one, else ``os.getloadavg``) is
printed before and after, as other jobs on a shared machine inflate every number.

Usage::

    python scripts/bench_chain.py                         # TIAGo, 1e5 targets, 1000 single calls
    python scripts/bench_chain.py --preset tiago panda kuka
    python scripts/bench_chain.py --quick                 # smoke run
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
#: name -> (URDF: an example-robot-data suffix or "pybullet:" + a path in pybullet_data,
#: joints, frame, axis, single-call floor [s]).
PRESETS = {
    "tiago": (ROBOT, JOINTS, FRAME, "z", 50e-6),
    "panda": ("pybullet:franka_panda/panda.urdf", ("panda_joint5", "panda_joint6"), "panda_hand", "z", 60e-6),
    "kuka": ("pybullet:kuka_iiwa/model.urdf", ("lbr_iiwa_joint_5", "lbr_iiwa_joint_6"), "lbr_iiwa_link_7", "z", 60e-6),
}
NAMES = {"tiago": "TIAGo", "panda": "Panda", "kuka": "KUKA iiwa"}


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


def find_urdf(spec: str) -> str | None:
    """A URDF path: a file, ``pybullet:REL`` inside pybullet_data, or an example-robot-data suffix."""
    if os.path.isfile(spec):
        return spec
    if spec.startswith("pybullet:"):
        try:
            import pybullet_data
        except ImportError:
            return None
        path = os.path.join(pybullet_data.getDataPath(), spec[len("pybullet:") :])
        return path if os.path.isfile(path) else None
    return robot_urdf(spec)


def median_spread(xs) -> tuple[float, float, float]:
    return float(np.median(xs)), float(np.min(xs)), float(np.max(xs))


def random_q(model, rng):
    """Neutral configuration with every bounded 1-dof joint at a random in-limit value."""
    import pinocchio as pin

    q = pin.neutral(model)
    for jid in range(1, model.njoints):
        j = model.joints[jid]
        if j.nq == 1 and np.isfinite(model.upperPositionLimit[j.idx_q]):
            q[j.idx_q] = rng.uniform(model.lowerPositionLimit[j.idx_q], model.upperPositionLimit[j.idx_q])
    return q


def groups(chain, rng, n: int, q=None):
    """Targets on the ray at random in-limit angles (posture q), split by the face of the answer.

    ``(first face, first-face targets, other-face targets)``, each up to n.
    """
    lo, hi = chain.limits[:, 0], chain.limits[:, 1]
    lo, hi = np.maximum(lo, -np.pi), np.minimum(hi, np.pi)
    th = rng.uniform(lo, hi, (3 * n, 2))
    lines = chain.posture(q).instrument()
    P, V = lines.forward(th)
    T = P + rng.uniform(0.5, 6.0, (3 * n, 1)) * V
    res = chain.aim(T, q=q)
    first = 1 if np.any(chain.face_of(th, q) == 1) else 2
    a = np.flatnonzero(res.ok & (res.face == first))[:n]
    b = np.flatnonzero(res.ok & (res.face != first))[:n]
    return first, T[a], T[b]


def bench_robot(name, path, joints, frame, axis, floor, args, theo, Ti, rng) -> bool:
    # long: one robot's table: batch rounds interleaved with the instrument form, single calls
    """Print one robot's rows; True when its floors hold."""
    from ntheo_pin import ChainAimer

    chain = ChainAimer.from_urdf(path, tuple(joints), frame, axis)
    first, TA, TB = groups(chain, rng, args.n)
    chain.aim(TA[:10]), chain.aim(TB[:10]), theo.aim(Ti[:10])  # compile / warm up
    ta, tb, tin = [], [], []
    for _ in range(args.rounds):  # interleaved rounds
        for arr, out, f in ((TA, ta, chain.aim), (TB, tb, chain.aim), (Ti, tin, theo.aim)):
            if len(arr):
                t = time.perf_counter()
                f(arr)
                out.append((time.perf_counter() - t) / len(arr))
    inst = median_spread(tin)
    rows = [("first", TA, ta), ("other", TB, tb)]
    print(
        f"{name}: joints {joints[0]} {joints[1]}, frame {frame} {axis}; first face {first}; "
        f"targets {len(TA)} first-face, {len(TB)} other-face"
    )
    print(
        f"  {'instrument form, exact, batch':46s} {inst[0] * 1e6:9.3f} us/target "
        f"[{inst[1] * 1e6:.3f}-{inst[2] * 1e6:.3f}]"
    )
    ok = True
    med = {}
    for label, arr, ts in rows:
        if not ts:
            print(f"  {label}-face targets: none")
            continue
        m = median_spread(ts)
        med[label] = m[0]
        ratio = m[0] / inst[0]
        ok &= ratio <= 3.0
        print(
            f"  {f'batch of {len(arr)}, {label}-face targets':46s} {m[0] * 1e6:9.3f} us/target "
            f"[{m[1] * 1e6:.3f}-{m[2] * 1e6:.3f}]   ratio to instrument {ratio:.2f} (floor 3)"
        )
    if "first" in med and "other" in med:
        r = med["other"] / med["first"]
        ok &= r <= 2.0
        print(f"  {'batch other-face / first-face':46s} {r:9.2f}        (floor 2)")
    # single calls with a new q each time; targets made by a second aimer so that the timed one
    # meets every q for the first time; each call classified by the face of its answer
    other = ChainAimer.from_urdf(path, tuple(joints), frame, axis)
    times: dict[int, list] = {1: [], 2: []}
    looks: dict[int, list] = {1: [], 2: []}
    q0 = random_q(chain.model, rng)
    lo, hi = np.maximum(chain.limits[:, 0], -np.pi), np.minimum(chain.limits[:, 1], np.pi)
    for _ in range(args.single):
        q = random_q(chain.model, rng)
        Pq, Vq = other.posture(q).instrument().forward(rng.uniform(lo, hi, (1, 2)))
        Tq = Pq + rng.uniform(0.5, 6.0) * Vq
        t = time.perf_counter()
        r = chain.aim(Tq, q=q)
        dt = time.perf_counter() - t
        if r.ok[0]:
            times[1 if r.face[0] == first else 2].append(dt)
    _, LA, LB = groups(other, rng, args.single, q0)
    for key, arr in ((1, LA), (2, LB)):
        for T in arr:
            t = time.perf_counter()
            chain.look_at(T, q0)
            looks[key].append(time.perf_counter() - t)
    meds = {}
    for key, label in ((1, "first"), (2, "other")):
        if times[key]:
            m = median_spread(times[key])
            meds[key] = m[0]
            ok &= m[0] <= floor
            print(
                f"  {f'one target, new q, {label} face (median of {len(times[key])})':46s} "
                f"{m[0] * 1e6:9.1f} us   best {m[1] * 1e6:.1f} us   (floor {floor * 1e6:.0f} us)"
            )
        if looks[key]:
            m = median_spread(looks[key])
            print(
                f"  {f'look_at, same q, {label} face (median of {len(looks[key])})':46s} "
                f"{m[0] * 1e6:9.1f} us   best {m[1] * 1e6:.1f} us"
            )
    if 1 in meds and 2 in meds:
        r = meds[2] / meds[1]
        ok &= r <= 2.0
        print(f"  {'single other-face / first-face':46s} {r:9.2f}        (floor 2)")
    return ok


def main(argv=None) -> int:
    """Run the chain benchmark and print its table; 0 when every floor holds, else 3."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-n", type=int, default=100_000, help="batch size per target group (default 1e5)")
    ap.add_argument("--single", type=int, default=1000, help="single calls (default 1000)")
    ap.add_argument("--rounds", type=int, default=5, help="interleaved batch rounds (default 5)")
    ap.add_argument("--quick", action="store_true", help="small smoke run")
    ap.add_argument(
        "--preset",
        nargs="+",
        choices=sorted(PRESETS) + ["all"],
        default=None,
        help="robots to run (default tiago; 'all': tiago, panda, kuka)",
    )
    ap.add_argument(
        "--robot", default=None, help="URDF path (or its end inside example-robot-data) instead of a preset"
    )
    ap.add_argument(
        "--joints",
        nargs=2,
        default=list(JOINTS),
        metavar=("PAN", "TILT"),
        help="the pan and tilt joints of --robot (default: TIAGo's)",
    )
    ap.add_argument("--frame", default=FRAME, help=f"ray frame of --robot (default {FRAME})")
    ap.add_argument("--axis", default="z", help="ray axis of the frame (default z)")
    args = ap.parse_args(argv)
    if args.quick:
        args.n, args.single, args.rounds = 2000, 50, 2
    from ntheo_pin import Theodolite

    if args.robot is not None:
        runs = [(os.path.basename(args.robot).rsplit(".", 1)[0], args.robot, args.joints, args.frame, args.axis, 60e-6)]
    else:
        names = args.preset or ["tiago"]
        names = list(PRESETS) if "all" in names else names
        runs = [(NAMES[k],) + PRESETS[k][:4] + (PRESETS[k][4],) for k in names]
    print(f"machine load: {load()} on {os.cpu_count()} cpus (a shared machine inflates every number)")
    rng = np.random.default_rng(0)
    theo = Theodolite.paper()
    ti = np.column_stack([rng.uniform(-np.pi, np.pi, args.n), rng.uniform(0.1, 3.0, args.n)])
    Pi, Vi = theo.forward(ti)
    Ti = Pi + rng.uniform(500.0, 1e5, (args.n, 1)) * Vi
    ok = True
    for name, spec, joints, frame, axis, floor in runs:
        path = find_urdf(spec)
        if path is None:
            print(f"bench_chain: {spec} not found (example-robot-data / pybullet not installed?); skipped")
            continue
        label = "TIAGo head (ChainAimer)" if name == "TIAGo" else f"{name} (ChainAimer)"
        print(label)
        ok &= bench_robot(name, path, joints, frame, axis, floor, args, theo, Ti, rng)
    print(f"machine load after: {load()}")
    return 0 if ok else 3


if __name__ == "__main__":
    sys.exit(main())
