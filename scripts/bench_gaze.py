"""Benchmark of whole-body gaze with pink: exact seeding, and a LookAt step beside a FrameTask step.

* seeding: Talos (free-flyer, feet held, legs + torso + head free) and TIAGo (torso lift +
  head) solved by :class:`ntheo_pin.pink.GazeSolver` to 1e-6 rad on the same random targets,
  from the start posture and from :meth:`ntheo_pin.robot.chain.ChainAimer.seed` (the exact
  pan-tilt answer of the head at the start): pink steps per target and time per target
  (the seed's own cost included), median and spread (min-max) of ``--rounds`` interleaved
  rounds (unseeded, seeded; the order alternating);
* step: one pink step (``Configuration.update`` + ``solve_ik`` with daqp) on Talos with the
  feet held and a :class:`~ntheo_pin.pink.LookAtTask` on the camera, beside the same step
  with pink's own ``FrameTask`` on the camera instead; and the task alone (its error and
  Jacobian) for both.  Median and spread of ``--rounds`` interleaved rounds of ``--steps``
  calls each.

The machine load is printed before and after: on a shared machine other jobs inflate every
time (the iteration counts do not depend on it).

Usage::

    python scripts/bench_gaze.py            # 40 targets per robot, 7 rounds
    python scripts/bench_gaze.py --quick    # smoke run
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

LEGS = [f"leg_{s}_{i}_joint" for s in ("left", "right") for i in range(1, 7)]
#: (URDF, camera frame, free joints, held frames, seed joints, largest target azimuth [deg])
TALOS = (
    "talos_data/robots/talos_reduced.urdf",
    "rgbd_rgb_optical_frame",
    ["root_joint", *LEGS, "torso_1_joint", "torso_2_joint", "head_1_joint", "head_2_joint"],
    ("left_sole_link", "right_sole_link"),
    ("head_1_joint", "head_2_joint"),
    120.0,
)
TIAGO = (
    "tiago_description/robots/tiago_no_hand.urdf",
    "xtion_rgb_optical_frame",
    ["torso_lift_joint", "head_1_joint", "head_2_joint"],
    (),
    ("head_1_joint", "head_2_joint"),
    70.0,
)


def load() -> str:
    """The machine load (``/proc/loadavg``, or ``os.getloadavg``)."""
    try:
        with open("/proc/loadavg", encoding="ascii") as f:
            return f"{f.read().strip()} (/proc/loadavg)"
    except OSError:
        return f"{os.getloadavg()} (os.getloadavg)"


def robots_dir() -> str:
    from ntheo_pin.viz.robot import example_robot_data_share

    share = example_robot_data_share()
    if share is None:
        raise SystemExit("bench_gaze: example-robot-data is not installed")
    return os.path.join(share, "example-robot-data", "robots")


def solver_for(case, seeded: bool):
    """A GazeSolver of a robot case (Talos: free-flyer at half-sitting)."""
    import pinocchio as pin

    from ntheo_pin.pink import GazeSolver

    urdf, frame, joints, hold, head, _ = case
    path = os.path.join(robots_dir(), urdf)
    if joints[0] == "root_joint":
        model = pin.buildModelFromUrdf(path, pin.JointModelFreeFlyer())
        pin.loadReferenceConfigurations(model, os.path.join(robots_dir(), "talos_data/srdf/talos.srdf"))
        q0 = model.referenceConfigurations["half_sitting"].copy()
    else:
        model = pin.buildModelFromUrdf(path)
        q0 = pin.neutral(model)
    return GazeSolver(model, frame, "z", joints, q0, hold=hold, seed_joints=head if seeded else None, file=path)


def targets_for(solver, n: int, seed: int = 0, azimuth_deg: float = 120.0) -> np.ndarray:
    """Targets 1.5-3 m from the camera at azimuths up to ``azimuth_deg`` and elevations -30..30 deg."""
    import pinocchio as pin

    data = solver.full_model.createData()
    pin.framesForwardKinematics(solver.full_model, data, solver.q0)
    P = data.oMf[solver.frame_id].translation
    rng = np.random.default_rng(seed)
    az = np.radians(rng.uniform(-azimuth_deg, azimuth_deg, n))
    el = np.radians(rng.uniform(-30, 30, n))
    r = rng.uniform(1.5, 3.0, n)
    return P + r[:, None] * np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=1)


def spread(x) -> str:
    x = np.asarray(x, dtype=float)
    return f"{np.median(x):9.3g} [{x.min():.3g}-{x.max():.3g}]"


def bench_seeding(case, name: str, n: int, rounds: int) -> None:
    plain, seeded = solver_for(case, False), solver_for(case, True)
    T = targets_for(plain, n, azimuth_deg=case[5])
    seeded.solve_targets(T[:2])  # compile the seed's kernels once
    times: dict = {False: [], True: []}
    its, ok = {}, {}
    for r in range(rounds):
        for s in (False, True) if r % 2 == 0 else (True, False):
            solver = seeded if s else plain
            t = time.perf_counter()
            res = solver.solve_targets(T)
            times[s].append((time.perf_counter() - t) / n * 1e3)
            its[s], ok[s] = res.iterations, int(np.count_nonzero(res.status == "ok"))
    for s in (False, True):
        label = "seeded (ChainAimer.seed)" if s else "from the start posture"
        print(
            f"{name:8s} {label:26s} {ok[s]:3d}/{n:<3d} steps median {np.median(its[s]):4.1f} "
            f"mean {np.mean(its[s]):5.2f} max {int(np.max(its[s])):3d}   "
            f"ms/target {spread(times[s])}"
        )
    print(f"{'':8s} targets solved in 0 steps when seeded: {int(np.count_nonzero(its[True] == 0))}/{n}")


def bench_step(steps: int, rounds: int) -> None:
    import pinocchio as pin
    from pink import solve_ik
    from pink.configuration import Configuration
    from pink.tasks import FrameTask

    from ntheo_pin.pink import LookAtTask

    solver = solver_for(TALOS, False)
    model, q0 = solver.model, solver.q0_reduced
    conf = Configuration(model, model.createData(), q0, copy_data=False)
    feet = []
    for f in TALOS[3]:
        ft = FrameTask(f, position_cost=1.0, orientation_cost=1.0)
        ft.set_target_from_configuration(conf)
        feet.append(ft)
    look = LookAtTask(TALOS[1], "z", targets_for(solver, 1, seed=3)[0])
    frame = FrameTask(TALOS[1], position_cost=1.0, orientation_cost=1.0)
    M = conf.get_transform_frame_to_world(TALOS[1])
    frame.set_target(M * pin.SE3(pin.utils.rpyToMatrix(0.0, 0.3, 0.5), np.array([0.1, 0.0, 0.0])))
    rng = np.random.default_rng(4)
    Q = [pin.integrate(model, q0, 0.05 * rng.uniform(-1, 1, model.nv)) for _ in range(steps)]

    def step(task):
        def run():
            for q in Q:
                conf.update(q)
                solve_ik(conf, [task, *feet], 1.0, solver.solver, damping=1e-8, limits=[solver.limit])

        return run

    def task_only(task):
        def run():
            for _ in range(steps):
                task.compute_error(conf)
                task.compute_jacobian(conf)

        return run

    conf.update(q0)
    cases = [
        ("pink step, LookAtTask + feet", step(look)),
        ("pink step, FrameTask + feet", step(frame)),
        ("LookAtTask error + Jacobian", task_only(look)),
        ("FrameTask error + Jacobian", task_only(frame)),
    ]
    times: dict = {c[0]: [] for c in cases}
    for r in range(rounds):
        for label, f in cases if r % 2 == 0 else cases[::-1]:
            t = time.perf_counter()
            f()
            times[label].append((time.perf_counter() - t) / steps * 1e6)
    for label, _ in cases:
        print(f"talos    {label:32s} us/call {spread(times[label])}")


def main(argv=None) -> int:
    """Run the gaze benchmark and print its tables; 0."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-n", type=int, default=40, help="targets per robot (default 40)")
    ap.add_argument("--rounds", type=int, default=7, help="interleaved rounds (default 7)")
    ap.add_argument("--steps", type=int, default=200, help="pink steps per round (default 200)")
    ap.add_argument("--quick", action="store_true", help="small smoke run")
    args = ap.parse_args(argv)
    if args.quick:
        args.n, args.rounds, args.steps = 4, 2, 5
    import pink

    print(
        f"bench_gaze: pink {pink.__version__}, python {sys.version.split()[0]}; the machine may be "
        "shared: times vary with its load"
    )
    print(f"load before: {load()}")
    print(
        f"\nseeding: {args.n} targets 1.5-3 m away (azimuth up to 120 deg for Talos, 70 for "
        "TIAGo), tolerance 1e-6 rad; "
        f"{args.rounds} interleaved rounds, median [min-max]"
    )
    bench_seeding(TALOS, "talos", args.n, args.rounds)
    bench_seeding(TIAGO, "tiago", args.n, args.rounds)
    print(
        f"\nstep: {args.steps} calls per round at postures near half-sitting, {args.rounds} "
        "interleaved rounds, median [min-max]"
    )
    bench_step(args.steps, args.rounds)
    print(f"\nload after: {load()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
