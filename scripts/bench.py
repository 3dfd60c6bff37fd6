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

The speed section (issue 12) comes first: each timing beside its peer in the
same interleaved rounds, with the machine load (``/proc/loadavg``).  The
peer is an independent numba Gauss-Newton of the paper's linear model
(:func:`_peer_kernel`, one thread, from the orthogonal estimate).

Usage::

    python scripts/bench.py                # full run (1,000,000 targets, 10M-row CSV memory run)
    python scripts/bench.py --speed-only   # the speed floors only
    python scripts/bench.py --quick        # smoke run (seconds)
    python scripts/bench.py --startup-only # one-row ntheo aim, ntheo --help, a cold first run
    python scripts/bench.py --speed-only --instrument my-instrument.json   # another instrument
    python scripts/bench.py --speed-only --no-cli --range 0.05 1 --theta2 1 10   # other targets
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
from collections.abc import Callable, Sequence

import numpy as np

from ntheo_pin import Theodolite
from ntheo_pin.analysis.paper import table2_grid
from ntheo_pin.core.kinematics import face_of, wrap_angle
from ntheo_pin.robot.model import InstrumentModel
from ntheo_pin.solve.estimate import orthogonal_estimate
from ntheo_pin.solve.exact import aim_exact


def random_targets(
    theo: Theodolite,
    n: int,
    seed: int = 2026,
    range_m: Sequence[float] = (0.5, 100.0),
    theta2_deg: Sequence[float] = (5.0, 175.0),
) -> tuple[np.ndarray, np.ndarray]:
    """Targets on the beam at random poses: ``(T (n, 3) [unit], theta (n, 2) [rad])``.

    theta1 uniform in (-pi, pi], theta2 uniform in ``theta2_deg`` [deg] (face 1
    of the paper's instrument), range log-uniform in ``range_m`` [m].
    """
    rng = np.random.default_rng(seed)
    th = np.stack([rng.uniform(-np.pi, np.pi, n), np.deg2rad(rng.uniform(*theta2_deg, n))], axis=1)
    P, V = theo.forward(th)
    k = np.exp(rng.uniform(np.log(range_m[0]), np.log(range_m[1]), n)) / theo.metres_per_unit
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


def pinocchio_loop(
    theo: Theodolite, im, T: np.ndarray, max_iter: int = 50, step_tol: float = 1e-12
) -> tuple[np.ndarray, np.ndarray]:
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
    """Ikpy chain of the instrument, built from our URDF (metres; laser frame +x = beam)."""
    import warnings

    import ikpy.chain

    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "instrument.urdf")
        theo.to_urdf(path)
        with warnings.catch_warnings():  # ikpy warns about the fixed base/tip links
            warnings.simplefilter("ignore")
            return ikpy.chain.Chain.from_urdf_file(
                path, base_elements=["base"], active_links_mask=[False, True, True, False]
            )


def ikpy_loop(
    theo: Theodolite, chain, T: np.ndarray, max_outer: int = 50, step_tol: float = 1e-12
) -> tuple[np.ndarray, np.ndarray]:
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
            qn = np.asarray(
                chain.inverse_kinematics(
                    target_orientation=d, orientation_mode="X", initial_position=q, tol=1e-15, optimizer_kwargs=opts
                ),
                dtype=float,
            )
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


# --------------------------------------------------------------------------- the speed peer
def _peer_kernel():
    """The peer, compiled on first use: an independent numba Gauss-Newton of the paper's linear model.

    Written from the paper, not from the package's kernels: orthogonal estimate
    (eq. 14, zero-offset direction solution about the instrument centre), then
    eq. 24 with J of eq. 22 in the base frame (spatial twists of eq. 17:
    ``dP = w x P + v``, ``dV = w x V``, ``J_i = dP x V - (T - P) x dV``) and
    ``r0 = (T - P) x V`` (eq. 12), until the step is <= 1e-12 rad (at most 50
    iterations); one thread.  Tuned as a competent numba programmer would:
    scalar arithmetic only, cos/sin carried by the angle-addition formulas,
    residual and range from the last iteration.
    """
    import math

    import numba

    @numba.njit(cache=True, nogil=True, inline="always")
    def rot(w0, w1, w2, c, s, x0, x1, x2):
        d = (w0 * x0 + w1 * x1 + w2 * x2) * (1.0 - c)
        return (
            x0 * c + (w1 * x2 - w2 * x1) * s + w0 * d,
            x1 * c + (w2 * x0 - w0 * x2) * s + w1 * d,
            x2 * c + (w0 * x1 - w1 * x0) * s + w2 * d,
        )

    @numba.njit(cache=True, nogil=True, inline="always")
    def about(w0, w1, w2, a0, a1, a2, b0, b1, b2):
        da, db = a0 * w0 + a1 * w1 + a2 * w2, b0 * w0 + b1 * w1 + b2 * w2
        x0, x1, x2 = a0 - w0 * da, a1 - w1 * da, a2 - w2 * da
        y0, y1, y2 = b0 - w0 * db, b1 - w1 * db, b2 - w2 * db
        return math.atan2(
            w0 * (x1 * y2 - x2 * y1) + w1 * (x2 * y0 - x0 * y2) + w2 * (x0 * y1 - x1 * y0), x0 * y0 + x1 * y1 + x2 * y2
        )

    @numba.njit(cache=True, nogil=True, error_model="numpy")
    def kernel(ax, T, face, step_tol, max_iter, th, it, conv, res, rng):
        w10, w11, w12, p10, p11, p12 = ax[0], ax[1], ax[2], ax[3], ax[4], ax[5]
        w20, w21, w22, p20, p21, p22 = ax[6], ax[7], ax[8], ax[9], ax[10], ax[11]
        v0, v1, v2, l0, l1, l2 = ax[12], ax[13], ax[14], ax[15], ax[16], ax[17]
        c12 = w10 * w20 + w11 * w21 + w12 * w22
        n0, n1, n2 = w11 * w22 - w12 * w21, w12 * w20 - w10 * w22, w10 * w21 - w11 * w20
        den = n0 * n0 + n1 * n1 + n2 * n2
        a2 = w20 * v0 + w21 * v1 + w22 * v2
        m10, m11, m12 = p11 * w12 - p12 * w11, p12 * w10 - p10 * w12, p10 * w11 - p11 * w10
        for n in range(T.shape[0]):
            t0, t1, t2 = T[n, 0], T[n, 1], T[n, 2]
            un = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
            un = un if un > 0 else 1.0
            u0, u1, u2 = t0 / un, t1 / un, t2 / un
            a1 = u0 * w10 + u1 * w11 + u2 * w12
            al, be = (a1 - c12 * a2) / den, (a2 - c12 * a1) / den
            g = math.sqrt(max((1.0 - al * al - be * be - 2.0 * al * be * c12) / den, 0.0))
            g = -g if face == 1 else g
            z0, z1, z2 = al * w10 + be * w20 + g * n0, al * w11 + be * w21 + g * n1, al * w12 + be * w22 + g * n2
            q2 = about(w20, w21, w22, v0, v1, v2, z0, z1, z2)
            q1 = about(w10, w11, w12, z0, z1, z2, u0, u1, u2)
            k, ok = 0, False
            c1, s1, c2, s2 = math.cos(q1), math.sin(q1), math.cos(q2), math.sin(q2)
            for _ in range(max_iter):
                x0, x1, x2 = rot(w20, w21, w22, c2, s2, l0 - p20, l1 - p21, l2 - p22)
                P0, P1, P2 = rot(w10, w11, w12, c1, s1, x0 + p20 - p10, x1 + p21 - p11, x2 + p22 - p12)
                P0, P1, P2 = P0 + p10, P1 + p11, P2 + p12
                y0, y1, y2 = rot(w20, w21, w22, c2, s2, v0, v1, v2)
                V0, V1, V2 = rot(w10, w11, w12, c1, s1, y0, y1, y2)
                wm0, wm1, wm2 = rot(w10, w11, w12, c1, s1, w20, w21, w22)
                pm0, pm1, pm2 = rot(w10, w11, w12, c1, s1, p20 - p10, p21 - p11, p22 - p12)
                pm0, pm1, pm2 = pm0 + p10, pm1 + p11, pm2 + p12
                D0, D1, D2 = t0 - P0, t1 - P1, t2 - P2
                r0, r1, r2 = D1 * V2 - D2 * V1, D2 * V0 - D0 * V2, D0 * V1 - D1 * V0
                dp0, dp1, dp2 = w11 * P2 - w12 * P1 + m10, w12 * P0 - w10 * P2 + m11, w10 * P1 - w11 * P0 + m12
                dv0, dv1, dv2 = w11 * V2 - w12 * V1, w12 * V0 - w10 * V2, w10 * V1 - w11 * V0
                J10 = dp1 * V2 - dp2 * V1 - (D1 * dv2 - D2 * dv1)
                J11 = dp2 * V0 - dp0 * V2 - (D2 * dv0 - D0 * dv2)
                J12 = dp0 * V1 - dp1 * V0 - (D0 * dv1 - D1 * dv0)
                dp0 = wm1 * P2 - wm2 * P1 + (pm1 * wm2 - pm2 * wm1)
                dp1 = wm2 * P0 - wm0 * P2 + (pm2 * wm0 - pm0 * wm2)
                dp2 = wm0 * P1 - wm1 * P0 + (pm0 * wm1 - pm1 * wm0)
                dv0, dv1, dv2 = wm1 * V2 - wm2 * V1, wm2 * V0 - wm0 * V2, wm0 * V1 - wm1 * V0
                J20 = dp1 * V2 - dp2 * V1 - (D1 * dv2 - D2 * dv1)
                J21 = dp2 * V0 - dp0 * V2 - (D2 * dv0 - D0 * dv2)
                J22 = dp0 * V1 - dp1 * V0 - (D0 * dv1 - D1 * dv0)
                a = J10 * J10 + J11 * J11 + J12 * J12
                b = J10 * J20 + J11 * J21 + J12 * J22
                d = J20 * J20 + J21 * J21 + J22 * J22
                g1, g2 = J10 * r0 + J11 * r1 + J12 * r2, J20 * r0 + J21 * r1 + J22 * r2
                det = a * d - b * b
                k += 1
                if not (det > 0 and math.isfinite(det)):
                    break
                e1, e2 = (d * g1 - b * g2) / det, (a * g2 - b * g1) / det
                q1, q2 = q1 + e1, q2 + e2
                res[n], rng[n] = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2), D0 * V0 + D1 * V1 + D2 * V2
                if max(abs(e1), abs(e2)) <= step_tol:
                    ok = True
                    break
                for j in range(2):
                    e = e1 if j == 0 else e2
                    if abs(e) < 1e-3:
                        f = e * e
                        cd, sd = 1.0 - 0.5 * f + f * f / 24.0, e * (1.0 - f / 6.0 + f * f / 120.0)
                    else:
                        cd, sd = math.cos(e), math.sin(e)
                    if j == 0:
                        c1, s1 = c1 * cd - s1 * sd, s1 * cd + c1 * sd
                    else:
                        c2, s2 = c2 * cd - s2 * sd, s2 * cd + c2 * sd
            th[n, 0] = (q1 + math.pi) % (2.0 * math.pi) - math.pi
            th[n, 1] = (q2 + math.pi) % (2.0 * math.pi) - math.pi
            it[n], conv[n] = k, ok

    return kernel


_PEER = []


def peer_aim(theo: Theodolite, T: np.ndarray, face: int = 1):
    """The peer on targets T (base frame): ``(theta (N, 2), iterations, converged, residual, range)``."""
    from ntheo_pin.solve.result import centred

    if not _PEER:
        _PEER.append(_peer_kernel())
    tc, C = centred(theo)
    ax = np.concatenate(
        [
            tc.vertical.direction,
            tc.vertical.point,
            tc.horizontal.direction,
            tc.horizontal.point,
            tc.laser.direction,
            tc.laser.point,
        ]
    )
    Tc = np.ascontiguousarray(T - C)
    N = Tc.shape[0]
    out = (np.empty((N, 2)), np.empty(N, np.int64), np.empty(N, np.bool_), np.empty(N), np.empty(N))
    _PEER[0](ax, Tc, face, 1e-12, 50, *out)
    return out


def loadavg() -> str:
    """The 1-minute load average of the machine (``/proc/loadavg``), for beside every number."""
    try:
        with open("/proc/loadavg") as fh:
            return "load " + fh.read().split()[0]
    except OSError:
        return "load ?"


def speed_table(theo: Theodolite, T: np.ndarray, th: np.ndarray, rounds: int, calls: int) -> None:
    # long: every speed floor of issue 12, each number beside its peer, in interleaved rounds
    """The speed floors, each beside its peer measured in the same rounds, with the load."""
    from ntheo_pin.core.kinematics import wrap_angle as wrap

    N = T.shape[0]
    runs = {
        "peer GN (numba, 1 thread)": lambda: peer_aim(theo, T),
        "exact face 1, 1 thread": lambda: theo.aim(T, threads=1),
        "exact face all, 1 thread": lambda: theo.aim(T, face="all", threads=1),
        "linear, 1 thread": lambda: theo.aim(T, method="linear", threads=1),
        "exact face 1, 2 threads": lambda: theo.aim(T, threads=2),
        "exact face all, 2 threads": lambda: theo.aim(T, face="all", threads=2),
        "linear, 2 threads": lambda: theo.aim(T, method="linear", threads=2),
    }
    for fn in runs.values():
        fn()  # compile, load
    times: dict[str, list[float]] = {k: [] for k in runs}
    loads = []
    for _ in range(rounds):
        for k, fn in runs.items():
            t0 = time.perf_counter()
            fn()
            times[k].append(time.perf_counter() - t0)
        loads.append(loadavg())
    med = {k: statistics.median(v) / N * 1e9 for k, v in times.items()}
    best = {k: min(v) / N * 1e9 for k, v in times.items()}
    peer = peer_aim(theo, T)
    pth = peer[0]
    ex1 = theo.aim(T, threads=1)
    same2 = all(
        np.array_equal(getattr(ex1, a), getattr(theo.aim(T, threads=2), a))
        for a in ("theta", "residual", "range", "iterations", "status")
    )
    print(f"\nspeed, {N} random targets, {rounds} interleaved rounds ({', '.join(loads)}); ns/target median (best)")

    def line(label, peer, floor):
        r, rb = med[label] / med[peer], best[label] / best[peer]
        print(
            f"  {label:28s}{med[label]:8.0f} ({best[label]:5.0f})   vs {peer:28s}{med[peer]:6.0f} "
            f"({best[peer]:4.0f}): {r:4.2f}x (best {rb:4.2f}x), floor {floor}"
        )

    line("exact face 1, 1 thread", "peer GN (numba, 1 thread)", "<= 1.0x")
    line("exact face all, 1 thread", "exact face 1, 1 thread", "<= 2.0x")
    line("linear, 1 thread", "peer GN (numba, 1 thread)", "<= 1.5x")
    for lab, one, floor in (
        ("exact face 1, 2 threads", "exact face 1, 1 thread", 1.7),
        ("exact face all, 2 threads", "exact face all, 1 thread", 1.5),
        ("linear, 2 threads", "linear, 1 thread", 1.7),
    ):
        print(
            f"  {lab:28s}{med[lab]:8.0f} ({best[lab]:5.0f})   speed-up over 1 thread {med[one] / med[lab]:4.2f}x "
            f"(best {best[one] / best[lab]:4.2f}x), floor >= {floor}x"
        )
    ok1 = ex1.status == "ok"
    # compared where the same solution is meant: the generating pose and the peer's on face 1
    # (on a skewed instrument theta2 in 5..175 deg is not face 1 everywhere)
    gen1 = face_of(theo, th) == 1
    err = np.abs(wrap(ex1.theta - th)).max(axis=1)
    other = np.flatnonzero(gen1 & (err > 1e-9))  # face 1 holds two: the other is selected?
    alt = theo.aim(T[other], face="all") if other.size else None
    among = np.zeros(other.size, bool)
    for row in range(0 if alt is None else alt.index.size):
        if alt.status[row] == "ok":
            among[alt.index[row]] |= np.abs(wrap(alt.theta[row] - th[other[alt.index[row]]])).max() <= 1e-9
    sel = gen1.copy()
    sel[other[among]] = False
    both = ok1 & peer[2] & (face_of(theo, pth) == 1) & sel
    wide = ex1.extra["root_gap"] >= 1e-2  # two solutions closer than this: ill-conditioned angles
    dpe = np.abs(wrap(pth - ex1.theta)).max(axis=1)
    same = both & (dpe <= 1e-9)
    print(
        f"  2 threads identical to 1 thread (exact face 1): {same2}; exact vs truth max |dtheta| "
        f"{err[sel & wide].max(initial=0.0):.1e} rad on the {sel.mean():.1%} of rows generated on face 1 where "
        f"that is the selected solution ({err[sel].max(initial=0.0):.1e} rad with the "
        f"{np.count_nonzero(sel & ~wide)} rows whose root_gap < 1e-2 rad; {among.sum()} more rows: face 1 "
        f"holds two, the generating pose among face='all' rows: {bool(among.all())}); the peer converged on "
        f"face 1 on {both.mean():.1%} of the rows, to the exact solution (max |dtheta| "
        f"{dpe[same].max(initial=0.0):.1e} rad) on {np.count_nonzero(same)}, to the face's other solution on "
        f"{np.count_nonzero(both & ~same)}"
    )
    print(
        f"  rows: exact ok {ok1.mean():.1%}; peer converged {peer[2].mean():.1%} (a peer that stops "
        "early on a degenerate instrument is fast, not a fair yardstick)"
    )
    one = T[:1].copy()
    for method in ("exact", "linear"):
        theo.aim(one, method=method)
        ts = []
        for _ in range(calls):
            t0 = time.perf_counter()
            theo.aim(one, method=method)
            ts.append(time.perf_counter() - t0)
        print(
            f"  single call, one target, {method:6s}: {statistics.median(ts) * 1e6:6.1f} us median of {calls} "
            f"(floor <= 20 us; {loadavg()})"
        )


def rss_run(cmd: list[str]) -> tuple[float, float, int]:
    """``(wall [s], peak RSS [MB], exit code)`` of a command, by ``/usr/bin/time -v`` when available."""
    t0 = time.perf_counter()
    if os.path.exists("/usr/bin/time"):
        p = subprocess.run(["/usr/bin/time", "-v"] + cmd, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        peak = next(
            (float(ln.split(":")[1]) / 1024 for ln in p.stderr.splitlines() if "Maximum resident set size" in ln),
            float("nan"),
        )
        return wall, peak, p.returncode
    p = subprocess.run(cmd, capture_output=True, text=True)
    return time.perf_counter() - t0, float("nan"), p.returncode


def cli_table(T: np.ndarray, rounds: int, big_rows: int, extra: Sequence[str] = ()) -> None:
    """``ntheo aim`` end to end (subprocess): .npy and CSV in and out, and a big CSV's peak memory.

    ``extra``: more ``ntheo aim`` arguments (e.g. ``--instrument FILE``).  The package's
    bytecode is written first (as a regular ``pip install`` does; an editable install under
    ``PYTHONDONTWRITEBYTECODE=1`` would compile every module at every start).
    """
    import compileall

    import ntheo_pin

    compileall.compile_dir(os.path.dirname(ntheo_pin.__file__), quiet=1)
    with tempfile.TemporaryDirectory() as d:
        npy, csvp = os.path.join(d, "t.npy"), os.path.join(d, "t.csv")
        np.save(npy, T)
        with open(csvp, "w") as fh:
            fh.write("x,y,z\n")
            np.savetxt(fh, T, fmt="%.17g", delimiter=",")
        one = os.path.join(d, "one.csv")
        with open(one, "w") as fh:
            fh.write("x,y,z\n1000,2000,500\n")
        # the start-up of a big run: imports and the compiled kernels loaded (a one-row input alone
        # would take the numpy backend)
        start = [
            sys.executable,
            "-m",
            "ntheo_pin.cli",
            "aim",
            one,
            "-o",
            os.path.join(d, "one-out.csv"),
            "--backend",
            "numba",
            *extra,
        ]
        _wall(start)  # a first run may compile
        from ntheo_pin.files.native import folders

        saved = sorted(p.stem for p in folders()[0].glob("*.json")) if folders() else []
        print(
            f"\nntheo aim end to end, {T.shape[0]} targets (subprocess, /usr/bin/time -v; best and median "
            f"of {rounds}, each round beside a one-row ntheo aim --backend numba: the start-up of the same run; "
            f"machine code saved by ntheo warmup: {', '.join(saved) or 'none'})"
        )
        for src, dst, floor in ((npy, "o.npy", 1.2), (csvp, "o.csv", 2.5)):
            cmd = [sys.executable, "-m", "ntheo_pin.cli", "aim", src, "-o", os.path.join(d, dst), *extra]
            runs, starts, loads = [], [], []
            for _ in range(rounds):
                starts.append(_wall(start))
                runs.append(rss_run(cmd))
                loads.append(loadavg())
            walls = [r[0] for r in runs]
            s0 = statistics.median(starts)
            print(
                f"  {os.path.basename(src)} -> {dst}: best {min(walls):.2f} s, median "
                f"{statistics.median(walls):.2f} s (one-row start-up {s0:.2f} s: "
                f"{statistics.median(walls) - s0:.2f} s beyond it), peak RSS {max(r[1] for r in runs):.0f} MB, "
                f"exit {runs[-1][2]} ({', '.join(loads)}; floor <= {floor} s)"
            )
        if big_rows:
            big = os.path.join(d, "big.csv")
            rng = np.random.default_rng(9)
            with open(big, "w") as fh:
                fh.write("x,y,z\n")
                for i in range(0, big_rows, 1_000_000):
                    np.savetxt(
                        fh, rng.uniform(-1e5, 1e5, size=(min(1_000_000, big_rows - i), 3)), fmt="%.6f", delimiter=","
                    )
            wall, peak, rc = rss_run(
                [sys.executable, "-m", "ntheo_pin.cli", "aim", big, "-o", os.path.join(d, "big-out.csv"), *extra]
            )
            why = " (rows without a solution among these uniform targets)" if rc == 3 else ""
            print(
                f"  {big_rows}-row CSV -> CSV: {wall:.1f} s, peak RSS {peak:.0f} MB, exit {rc}{why} ({loadavg()}; "
                "floor <= 1 GB)"
            )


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


def _wall(cmd: list[str], env: dict | None = None) -> float:
    """Wall time [s] of a command that must exit 0 (subprocess, output discarded)."""
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise RuntimeError(f"{cmd} failed ({p.returncode}): {p.stderr[-500:]}")
    return wall


def _spread(ts: list[float]) -> str:
    return f"median {statistics.median(ts):.3f} s (min {min(ts):.3f}, max {max(ts):.3f})"


def startup_table(rounds: int = 10, cold: bool = True) -> None:
    """Start-up of ``ntheo`` (subprocess).

    A one-row ``ntheo aim`` with a warm kernel cache and ``ntheo --help``, interleaved round by
    round with the peer ``python -c "import numpy"``; then (``cold``) a one-row aim with ``--backend
    numba`` (the compiled kernels; a one-row input is aimed by the numpy backend by default, which
    compiles nothing) with an empty cache folder: the time to its first stderr line (the compile
    notice) and in total.  The package's bytecode is written first (as in :func:`cli_table`).
    """
    import compileall

    import ntheo_pin

    compileall.compile_dir(os.path.dirname(ntheo_pin.__file__), quiet=1)
    ntheo = [sys.executable, "-m", "ntheo_pin.cli"]
    with tempfile.TemporaryDirectory() as d:
        one = os.path.join(d, "one.csv")
        with open(one, "w") as fh:
            fh.write("x,y,z\n1000,2000,500\n")
        aim = ntheo + ["aim", one, "-o", os.path.join(d, "out.csv")]
        _wall(aim)  # fill the cache (a first run compiles)
        aim_numba = aim + ["--backend", "numba"]
        _wall(aim_numba)
        peer, numba_peer, one_row, one_numba, helps = [], [], [], [], []
        for _ in range(rounds):
            peer.append(_wall([sys.executable, "-c", "import numpy"]))
            one_row.append(_wall(aim))
            numba_peer.append(_wall([sys.executable, "-c", "import numba"]))
            one_numba.append(_wall(aim_numba))
            helps.append(_wall(ntheo + ["--help"]))
        med = statistics.median
        ratio = med(one_row) / med(peer)
        imports_numba = (
            subprocess.run(
                [sys.executable, "-c", "import sys, ntheo_pin.solve.exact; print('numba' in sys.modules)"],
                capture_output=True,
                text=True,
            ).stdout.strip()
            == "True"
        )
        print(f"\nntheo start-up, {rounds} interleaved rounds (subprocess; {loadavg()})")
        print(f"  python -c 'import numpy' (peer): {_spread(peer)}")
        print(f"  python -c 'import numba':        {_spread(numba_peer)}")
        print(f"  ntheo aim, one row, warm cache:  {_spread(one_row)}, {ratio:.1f}x the peer (floors <= 0.35 s, <= 3x)")
        if imports_numba:
            rest = med(one_row) - (med(numba_peer) - med(peer))  # numba's own import taken out
            print(
                f"    the solver modules still import numba: without numba's import {rest:.3f} s, "
                f"{rest / med(peer):.1f}x the peer (one-row time - (import numba - import numpy))"
            )
        print(f"  ntheo aim, one row, --backend numba: {_spread(one_numba)}")
        print(f"  ntheo --help:                    {_spread(helps)} (floor <= 0.2 s)")
        if not cold:
            return
        env = dict(os.environ, NUMBA_CACHE_DIR=os.path.join(d, "cold-cache"))
        for k in ("_NTHEO_PIN_NUMBA_CACHE_DIR", "_NTHEO_PIN_USER_NUMBA_CACHE_DIR"):
            env.pop(k, None)
        t0 = time.perf_counter()
        p = subprocess.Popen(aim_numba, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        assert p.stderr is not None
        first = p.stderr.readline()
        t_first = time.perf_counter() - t0
        rest = p.stderr.read()
        rc = p.wait()
        total = time.perf_counter() - t0
        print(
            f"  cold cache, one row, --backend numba: first stderr line after {t_first:.2f} s (floor <= 1 s), "
            f"done in {total:.1f} s, exit {rc}: {first.strip()!r}" + (f" then {rest.strip()!r}" if rest else "")
        )


def main(argv: Sequence[str] | None = None) -> int:
    """Run the benchmark and print the table; returns 0."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="small smoke run (a few seconds)")
    ap.add_argument("-n", type=int, default=None, help="number of random targets (default 1e6)")
    ap.add_argument("--rounds", type=int, default=None, help="timing rounds (default 5, quick 1)")
    ap.add_argument(
        "--pin-subset", type=int, default=None, help="targets for the Pinocchio loop (default 2000, quick 20)"
    )
    ap.add_argument("--ikpy-subset", type=int, default=None, help="targets for the ikpy loop (default 200, quick 5)")
    ap.add_argument("--no-cli", action="store_true", help="skip the ntheo aim end-to-end timing")
    ap.add_argument(
        "--startup-only",
        action="store_true",
        help="only the start-up section (one-row ntheo aim, ntheo --help, a cold cache)",
    )
    ap.add_argument(
        "--no-chain",
        action="store_true",
        help="skip the robot head (scripts/bench_chain.py: TIAGo beside the instrument)",
    )
    ap.add_argument(
        "--speed-only", action="store_true", help="only the speed floors (peer, threads, single call, end to end)"
    )
    ap.add_argument(
        "--big-csv",
        type=int,
        default=None,
        help="rows of the big-CSV memory run (default 10,000,000; quick 0 = skipped)",
    )
    ap.add_argument("--calls", type=int, default=None, help="single-call repetitions (default 1000)")
    ap.add_argument(
        "--instrument",
        metavar="JSON",
        default=None,
        help="instrument file to time (default: the paper's Table 1 instrument)",
    )
    ap.add_argument(
        "--range",
        nargs=2,
        type=float,
        metavar=("LO", "HI"),
        default=(0.5, 100.0),
        help="range of the random targets along the beam [m], log-uniform (default 0.5 100)",
    )
    ap.add_argument(
        "--theta2",
        nargs=2,
        type=float,
        metavar=("LO", "HI"),
        default=(5.0, 175.0),
        help="theta2 of their generating poses [deg], uniform (default 5 175)",
    )
    args = ap.parse_args(argv)
    if not (0 < args.range[0] < args.range[1]) or not args.theta2[0] < args.theta2[1]:
        ap.error("--range needs 0 < LO < HI and --theta2 LO < HI")
    n = args.n or (5000 if args.quick else 1_000_000)
    rounds = args.rounds or (1 if args.quick else 5)
    nsub = args.pin_subset or (20 if args.quick else 2000)
    nik = args.ikpy_subset or (5 if args.quick else 200)

    if args.startup_only:
        startup_table(args.rounds or 10)
        return 0
    theo = Theodolite.from_json(args.instrument) if args.instrument else Theodolite.paper()
    extra = ["--instrument", args.instrument] if args.instrument else []
    print(f"instrument '{theo.name}'" + (f" ({args.instrument})" if args.instrument else " (embedded)"))
    aim_exact(theo, np.array([[1000.0, 2000.0, 3000.0]]))  # compile / load the numba kernel
    sets = {"table2": table2_grid(theo), "random": random_targets(theo, n, range_m=args.range, theta2_deg=args.theta2)}
    if tuple(args.range) != (0.5, 100.0) or tuple(args.theta2) != (5.0, 175.0):
        print(
            f"random targets: range {args.range[0]!r}..{args.range[1]!r} m, theta2 "
            f"{args.theta2[0]!r}..{args.theta2[1]!r} deg"
        )
    speed_table(theo, *sets["random"], rounds=max(rounds, 3), calls=args.calls or (50 if args.quick else 1000))
    if not args.no_cli:
        cli_table(
            sets["random"][0],
            1 if args.quick else 3,
            args.big_csv if args.big_csv is not None else (0 if args.quick else 10_000_000),
            extra,
        )
        startup_table(3 if args.quick else 10, cold=not args.quick)
    if args.speed_only:
        return 0
    import numba

    print(
        f"ntheo_pin aiming benchmark: instrument '{theo.name}', numba {numba.__version__}, "
        f"rounds {rounds}, {numba.get_num_threads()} threads (the default: every core)"
    )
    head = (
        f"{'data':8s}{'method':22s}{'targets':>10s}{'ns/target':>13s}{'best':>9s}"
        f"{'max err rad':>13s}{'failures':>10s}{'peak MB':>9s}  note"
    )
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
        methods = [
            ("exact (theo.aim)", N, lambda: theo.aim(T, face=1, method="exact")),
            ("exact numpy backend", nnp, lambda: aim_exact(theo, T[:nnp], 1, backend="numpy")),
            ("linear (eq. 24)", N, lambda: theo.aim(T, face=1, method="linear")),
        ]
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
            row(name, "pinocchio loop", Ts.shape[0], sec, err, fails, None, f"subset of {Ts.shape[0]}, 1 round")
        except ImportError as exc:
            row(name, "pinocchio loop", 0, None, None, None, None, f"skipped: {exc}")
        if ikpy_available():
            chain = ikpy_chain(theo)
            sub = slice(0, min(nik, N))
            sec, (ith, ist) = timed(lambda: ikpy_loop(theo, chain, T[sub]), 1)
            err, fails = errors(theo, ith, ist, T[sub], th[sub])
            row(
                name,
                "ikpy",
                T[sub].shape[0],
                sec,
                err,
                fails,
                None,
                f"subset of {T[sub].shape[0]}, 1 round, orientation-only IK + fixed point",
            )
        else:
            row(name, "ikpy", 0, None, None, None, None, "skipped: ikpy not installed")
    if not args.no_chain:
        print()
        _bench_chain().main(["--quick"] if args.quick else [])
    return 0


def _bench_chain():
    """scripts/bench_chain.py (the robot head beside the instrument form), as a module."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "bench_chain", os.path.join(os.path.dirname(os.path.abspath(__file__)), "bench_chain.py")
    )
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


if __name__ == "__main__":
    sys.exit(main())
