"""Benchmark of aiming: exact vs linear vs a per-target Pinocchio loop (vs ikpy if installed).

Targets are generated on the beam at known poses (like the paper's Table 2):
theta1 uniform in (-pi, pi], theta2 uniform in 5..175 deg (face 1), range
0.5..100 m log-uniform, ``T = P + k V`` (eq. 11); the angle error is measured
against the generating pose.  Data sets: the Table 2 grid (3060 targets) and
N random targets (1,000,000 by default).

Methods (one thread each, same targets):

* ``exact``: :func:`ntheo_pin.solve.exact.aim_exact` through ``theo.aim`` (numba
  kernel when installed), and its pure-numpy backend;
* ``linear``: the paper's model, vectorised numpy Gauss-Newton (eq. 24);
* ``pinocchio loop``: a per-target Python loop as a robotics user would write
  it: ``framesForwardKinematics`` + ``computeFrameJacobian``, Gauss-Newton on
  ``r = (T - P) x V`` from the same start (orthogonal estimate, eq. 14),
  ``pin.integrate`` for the step; timed on a subset (it is ~10^4 times slower);
* ``ikpy``: only if importable (skipped otherwise): a chain from our URDF,
  ikpy's orientation-only IK (beam = laser frame +x along ``unit(T - P)``)
  iterated to the fixed point, as ikpy cannot take the on-beam point as a
  position target (the range is unknown); see :func:`ikpy_loop`.

Also times ``ntheo aim`` end to end on an N-row ``.npy`` file (subprocess,
including interpreter start-up, reading, chunked solving and writing).

Columns: time per target (median of ``--rounds`` rounds; ``best``: the
fastest round, less sensitive to other jobs on a shared machine), max angle error
[rad], failures (status not ok, or residual > 1e-9 of the range), peak
memory of one call (tracemalloc, numpy allocations), notes.

Usage::

    python scripts/bench.py            # full run (1,000,000 targets)
    python scripts/bench.py --quick    # smoke run (seconds)
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
import tracemalloc
from typing import Callable, Sequence

import numpy as np

from ntheo_pin import Theodolite
from ntheo_pin.analysis.paper import table2_grid
from ntheo_pin.core.kinematics import wrap_angle
from ntheo_pin.robot.model import InstrumentModel
from ntheo_pin.solve.estimate import orthogonal_estimate
from ntheo_pin.solve.exact import aim_exact


def random_targets(theo: Theodolite, n: int, seed: int = 2026) -> tuple[np.ndarray, np.ndarray]:
    """Targets on the beam at random face-1 poses: ``(T (n, 3) [unit], theta (n, 2) [rad])``."""
    rng = np.random.default_rng(seed)
    th = np.stack([rng.uniform(-np.pi, np.pi, n), np.deg2rad(rng.uniform(5.0, 175.0, n))], axis=1)
    P, V = theo.forward(th)
    k = np.exp(rng.uniform(np.log(0.5), np.log(100.0), n)) / theo.metres_per_unit
    return P + k[:, None] * V, th


def timed(fn: Callable[[], object], rounds: int) -> tuple[float, object]:
    """Median wall time [s] over ``rounds`` calls, and the last result (best in ``timed.best``)."""
    times = []
    out = None
    for _ in range(rounds):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    timed.best = min(times)
    return statistics.median(times), out


def peak_bytes(fn: Callable[[], object]) -> int:
    """Peak traced memory [bytes] of one call."""
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def errors(theo, res_theta, status, T, th_true) -> tuple[float, int]:
    """Max angle error [rad] over ok rows, number of failures (not ok or residual > 1e-9 range)."""
    P, V = theo.forward(res_theta)
    D = T - P
    k = np.einsum("ij,ij->i", D, V)
    r = np.linalg.norm(np.cross(D, V), axis=1)
    ok = (status == "ok") & (k > 0) & (r <= 1e-9 * np.maximum(k, theo.size))
    err = np.abs(wrap_angle(res_theta[ok] - th_true[ok])).max() if ok.any() else float("nan")
    return float(err), int(np.count_nonzero(~ok))


def pinocchio_loop(theo: Theodolite, im, T: np.ndarray, max_iter: int = 50,
                   step_tol: float = 1e-12) -> tuple[np.ndarray, np.ndarray]:
    """Per-target Gauss-Newton with Pinocchio (the robotics user's loop).

    ``im``: :class:`ntheo_pin.robot.model.InstrumentModel` from the
    generated URDF (metres), built once outside the timing.  Per iteration:
    ``framesForwardKinematics``, ``P = oMf.translation``, ``V = oMf.rotation[:, 0]``
    (laser frame +x = beam), ``computeFrameJacobian(LOCAL_WORLD_ALIGNED)`` ->
    ``dP = J_v``, ``dV = J_w x V``; ``dr = -dP x V + (T - P) x dV``; step
    ``-lstsq(dr, r)`` applied with ``pin.integrate``.  Start: the orthogonal
    estimate (eq. 14), as the linear method.

    Returns:
        ``(theta (N, 2), status (N,))``.
    """
    import pinocchio as pin

    model, data, fid = im.model, im.data, im.laser
    cols = [model.joints[j].idx_v for j in (im.vertical, im.horizontal)]
    m = theo.metres_per_unit
    th0, _ = orthogonal_estimate(theo, T, 1)
    out = np.empty_like(th0)
    status = np.empty(T.shape[0], dtype="<U13")
    ref = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    for i in range(T.shape[0]):
        t = T[i] * m
        q = im.q(th0[i])
        conv = False
        for _ in range(max_iter):
            pin.framesForwardKinematics(model, data, q)
            M = data.oMf[fid]
            P = M.translation
            V = M.rotation[:, 0]
            r = np.cross(t - P, V)
            J = pin.computeFrameJacobian(model, data, q, fid, ref)[:, cols]
            dP, w = J[:3], J[3:]
            dV = np.cross(w.T, V).T
            dr = -np.cross(dP.T, V).T + np.cross(t - P, dV.T).T
            step = -np.linalg.lstsq(dr, r, rcond=None)[0]
            v = np.zeros(model.nv)
            v[cols] = step
            q = pin.integrate(model, q, v)
            if np.abs(step).max() <= step_tol:
                conv = True
                break
        out[i] = im.theta(q)
        status[i] = "ok" if conv else "not_converged"
    out[:, 0] = wrap_angle(out[:, 0])
    out[:, 1] = wrap_angle(out[:, 1])
    return out, status


def ikpy_available() -> bool:
    import importlib.util
    return importlib.util.find_spec("ikpy") is not None


def ikpy_chain(theo: Theodolite):
    """ikpy chain of the instrument, built from our URDF (metres; laser frame +x = beam)."""
    import warnings

    import ikpy.chain
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "instrument.urdf")
        theo.to_urdf(path)
        with warnings.catch_warnings():  # ikpy warns about the fixed base/tip links
            warnings.simplefilter("ignore")
            return ikpy.chain.Chain.from_urdf_file(path, base_elements=["base"],
                                                   active_links_mask=[False, True, True, False])


def ikpy_loop(theo: Theodolite, chain, T: np.ndarray, max_outer: int = 50,
              step_tol: float = 1e-12) -> tuple[np.ndarray, np.ndarray]:
    """Per-target aiming with ikpy's orientation-only IK (the pointing formulation it can express).

    ikpy solves for a frame position and/or the direction of one frame axis; the
    target's position on the beam is unknown (the range is), so the beam point
    cannot be a position target.  Instead: the beam direction must be
    ``unit(T - P(theta))``.  Each outer step asks ikpy
    (``inverse_kinematics(target_orientation=d, orientation_mode="X")``, laser
    frame +x = beam, scipy least_squares with ``gtol`` lowered so it reaches
    machine precision) for the pose whose beam points along
    ``d = unit(T - P)`` at the current P; P then moves a little (by the axis
    offsets), and the fixed point (step <= ``step_tol``) puts T on the beam.
    Start: the orthogonal estimate (eq. 14), face 1, as the other methods.

    Returns:
        ``(theta (N, 2), status (N,))``.
    """
    m = theo.metres_per_unit
    th0, _ = orthogonal_estimate(theo, T, 1)
    out = np.empty_like(th0)
    status = np.empty(T.shape[0], dtype="<U13")
    opts = {"gtol": 1e-15}
    for i in range(T.shape[0]):
        t = T[i] * m
        q = np.array([0.0, th0[i, 0], th0[i, 1], 0.0])
        conv = False
        for _ in range(max_outer):
            P = chain.forward_kinematics(q)[:3, 3]
            d = (t - P) / np.linalg.norm(t - P)
            qn = np.asarray(chain.inverse_kinematics(target_orientation=d, orientation_mode="X",
                                                     initial_position=q, tol=1e-15,
                                                     optimizer_kwargs=opts), dtype=float)
            step = np.abs(qn[1:3] - q[1:3]).max()
            q = qn
            if step <= step_tol:
                conv = True
                break
        out[i] = q[1:3]
        status[i] = "ok" if conv else "not_converged"
    out[:, 0] = wrap_angle(out[:, 0])
    out[:, 1] = wrap_angle(out[:, 1])
    return out, status


def cli_seconds(T: np.ndarray, rounds: int) -> float:
    """Median wall time [s] of ``ntheo aim IN.npy -o OUT.npy`` (subprocess) on targets T."""
    with tempfile.TemporaryDirectory() as d:
        src, dst = os.path.join(d, "targets.npy"), os.path.join(d, "angles.npy")
        np.save(src, T)
        cmd = [sys.executable, "-m", "ntheo_pin.cli", "aim", src, "-o", dst]

        def run():
            p = subprocess.run(cmd, capture_output=True, text=True)
            if p.returncode not in (0, 3):
                raise RuntimeError(f"ntheo aim failed ({p.returncode}): {p.stderr}")
            return p.returncode

        t, _ = timed(run, rounds)
        out = np.load(dst)
        if out.shape[0] != T.shape[0]:
            raise RuntimeError("ntheo aim wrote the wrong number of rows")
        return t


def main(argv: Sequence[str] | None = None) -> int:
    """Run the benchmark and print the table; returns 0."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="small smoke run (a few seconds)")
    ap.add_argument("-n", type=int, default=None, help="number of random targets (default 1e6)")
    ap.add_argument("--rounds", type=int, default=None, help="timing rounds (default 5, quick 1)")
    ap.add_argument("--pin-subset", type=int, default=None,
                    help="targets for the Pinocchio loop (default 2000, quick 20)")
    ap.add_argument("--ikpy-subset", type=int, default=None,
                    help="targets for the ikpy loop (default 200, quick 5)")
    ap.add_argument("--no-cli", action="store_true", help="skip the ntheo aim end-to-end timing")
    args = ap.parse_args(argv)
    n = args.n or (5000 if args.quick else 1_000_000)
    rounds = args.rounds or (1 if args.quick else 5)
    nsub = args.pin_subset or (20 if args.quick else 2000)
    nik = args.ikpy_subset or (5 if args.quick else 200)

    theo = Theodolite.paper()
    aim_exact(theo, np.array([[1000.0, 2000.0, 3000.0]]))  # compile / load the numba kernel
    sets = {"table2": table2_grid(theo), "random": random_targets(theo, n)}
    import numba
    print(f"ntheo_pin aiming benchmark: instrument '{theo.name}', numba {numba.__version__}, "
          f"rounds {rounds}, one thread")
    head = (f"{'data':8s}{'method':22s}{'targets':>10s}{'ns/target':>13s}{'best':>9s}"
            f"{'max err rad':>13s}{'failures':>10s}{'peak MB':>9s}  note")
    print(head)
    print("-" * len(head))

    def row(data, method, N, sec, err, fails, peak, note=""):
        def num(x, w):  # one decimal while it fits with a leading space
            return f"{x:{w}.1f}" if x < 10 ** (w - 3) else f"{x:{w}.0f}"

        ns = num(sec / N * 1e9, 13) if sec is not None else f"{'-':>13s}"
        ns += num(timed.best / N * 1e9, 9) if sec is not None else f"{'-':>9s}"
        e = f"{err:13.2e}" if err is not None and np.isfinite(err) else f"{'-':>13s}"
        f = f"{fails:10d}" if fails is not None else f"{'-':>10s}"
        p = f"{peak / 2**20:9.1f}" if peak is not None else f"{'-':>9s}"
        print(f"{data:8s}{method:22s}{N:10d}{ns}{e}{f}{p}  {note}", flush=True)

    for name, (T, th) in sets.items():
        N = T.shape[0]
        nnp = min(N, 200_000)
        methods = [("exact (theo.aim)", N, lambda: theo.aim(T, face=1, method="exact")),
                   ("exact numpy backend", nnp, lambda: aim_exact(theo, T[:nnp], 1, backend="numpy")),
                   ("linear (eq. 24)", N, lambda: theo.aim(T, face=1, method="linear"))]
        for label, n_, fn in methods:
            r_ = rounds if (N <= 10000 or label.startswith("exact (")) else max(1, min(rounds, 2))
            sec, res = timed(fn, r_)
            err, fails = errors(theo, res.theta, res.status, T[:n_], th[:n_])
            note = f"median of {r_}" + (f", first {n_} targets" if n_ < N else "")
            row(name, label, n_, sec, err, fails, peak_bytes(fn), note)
        sub = slice(0, min(nsub, N))
        Ts, ths = T[sub], th[sub]
        try:
            im = InstrumentModel.from_theodolite(theo)
            sec, (pth, pst) = timed(lambda: pinocchio_loop(theo, im, Ts), 1)
            err, fails = errors(theo, pth, pst, Ts, ths)
            row(name, "pinocchio loop", Ts.shape[0], sec, err, fails, None,
                f"subset of {Ts.shape[0]}, 1 round")
        except ImportError as exc:
            row(name, "pinocchio loop", 0, None, None, None, None, f"skipped: {exc}")
        if ikpy_available():
            chain = ikpy_chain(theo)
            sub = slice(0, min(nik, N))
            sec, (ith, ist) = timed(lambda: ikpy_loop(theo, chain, T[sub]), 1)
            err, fails = errors(theo, ith, ist, T[sub], th[sub])
            row(name, "ikpy", T[sub].shape[0], sec, err, fails, None,
                f"subset of {T[sub].shape[0]}, 1 round, orientation-only IK + fixed point")
        else:
            row(name, "ikpy", 0, None, None, None, None, "skipped: ikpy not installed")
    if not args.no_cli:
        T = sets["random"][0]
        sec = cli_seconds(T, 1 if args.quick else 3)
        print(f"\nntheo aim {T.shape[0]}-row .npy -> .npy end to end (subprocess, median of "
              f"{1 if args.quick else 3}): {sec:.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
