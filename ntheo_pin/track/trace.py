"""Tracing a path: the spot of the ray moved along a polyline at a given speed.

Time-optimally within the joint limits (laser projection, contour scans).

:func:`trace`, per segment of the polyline (the spot stops at each vertex: the
direction of a sharp corner cannot be turned at speed):

1. the segment sampled every ``spacing`` (default ``speed x``
   :data:`SPACING_TIME`) and each sample solved exactly
   (:class:`ntheo_pin.track.solutions.Lines`; on the pan axis theta1 = the
   previous sample's);
2. one continuous branch: the first sample's solution nearest (in time at
   v_max) the start angles, then each sample's nearest to the previous one
   among every solution and 2 pi wrap within the limits; a sample without one
   is an error naming where on the path, and so is a step above
   :data:`MAX_STEP` (the branch ends: e.g. at the edge of the reachable region);
3. the time-optimal speed along that joint path (:func:`ntheo_pin.track.timing.parameterize`,
   toppra) under the joints' velocity and acceleration limits and the spot
   speed cap;
4. samples every ``dt``: the path parameter s(t) from the parameterization,
   the spot ``X(s)`` on the segment, the angles solved exactly at the spot (the
   branch's solution nearest the parameterized one), velocities
   ``theta'(s) sdot`` and accelerations ``theta''(s) sdot^2 + theta'(s) sddot``
   of the joint path.

The report (``Trajectory.extra``): the spot speed of each sample, and
``slow``: the stretches of the path where the joints' velocity limits keep the
spot below the requested speed, with the speed they allow there
(``min_j v_j / |theta_j'(s)|``, the highest steady speed).

Units: the aimer's (instrument unit, or metres for a chain; speed in that unit
per second), radians, seconds.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ..errors import SolverError
from ..solve.result import check_targets
from .limits import MotionLimits, is_chain, motion_limits
from .offline import Trajectory
from .solutions import Lines, wraps
from .timing import parameterize
from .tracker import TRACKING_TOL

if TYPE_CHECKING:
    from ..core.types import ArrayLike
    from .limits import Aimer, Limit

__all__ = ["trace", "SPACING_TIME", "MAX_STEP", "LIMIT_MARGIN", "SLOW_TOL"]

#: Default spacing of the path samples [s of spot travel at the requested speed].
SPACING_TIME = 0.002
#: Largest joint step [rad] between neighbouring path samples on one branch.
MAX_STEP = 0.05
#: Fraction [1] of the velocity and acceleration limits given to toppra (its constraints hold on
#: its grid points; between them the returned samples may exceed them by a little).
LIMIT_MARGIN = 0.999
#: A stretch is "slow" where the speed allowed is below (1 - SLOW_TOL) x the requested one.
SLOW_TOL = 0.01


def _polyline(points) -> np.ndarray:
    P = check_targets(points)
    if P.shape[0] < 2:
        raise SolverError(f"a path needs at least two points, got {P.shape[0]}")
    seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
    same = np.flatnonzero(seg == 0)
    if same.size:
        raise SolverError(f"path points {same[0]} and {same[0] + 1} are the same point: {P[same[0]]}")
    return P


def _branch(lines: Lines, X: np.ndarray, start: np.ndarray, limits: MotionLimits, face, where: str) -> np.ndarray:
    """One continuous branch of exact solutions along the samples ``X (n, 3)``, from ``start (2,)``.

    Raises:
        SolverError: a sample with no solution within the limits, or a jump above :data:`MAX_STEP`.
    """
    res = lines.solve(X)
    cut = np.searchsorted(res.index, np.arange(X.shape[0] + 1))
    iv = 1.0 / limits.v_max
    out = np.empty((X.shape[0], 2))
    prev = np.asarray(start, dtype=float)
    for k in range(X.shape[0]):
        a, b = cut[k], cut[k + 1]
        fc = res.face[a:b]
        ok = (fc != 0) if face == "nearest" else (fc == face)
        sols = res.theta[a:b][ok]
        if len(sols) == 0 and res.status[a] == "singular":
            sols, f = lines.on_axis(X[k], float(prev[0]))
            if face != "nearest":
                sols = sols[f == face]
        cand = np.array(wraps(sols, prev, limits)).reshape(-1, 2) if len(sols) else np.zeros((0, 2))
        if len(cand) == 0:
            why = (
                "unreachable" if len(sols) == 0 and not (res.status[a:b] == "ok").any() else "outside the joint limits"
            )
            raise SolverError(f"{where}: the spot at {X[k].tolist()} is {why}: the path cannot be traced")
        cost = (np.abs(cand - prev) * iv).max(axis=1)
        j = int(np.argmin(cost))
        if k and np.abs(cand[j] - prev).max() > MAX_STEP:
            raise SolverError(
                f"{where}: no continuous branch at {X[k].tolist()} (the nearest "
                f"solution is {np.abs(cand[j] - prev).max():.3g} rad away)"
            )
        out[k] = prev = cand[j]
    return out


def _samples(timing, dt: float, t0: float):
    """Times ``(n,)`` every dt from 0 to the duration (the end included) and s, sdot, sddot there."""
    n = max(1, int(math.floor(timing.duration / dt)))
    t = np.arange(n + 1) * dt
    if timing.duration - t[-1] > 1e-12:
        t = np.append(t, timing.duration)
    t[-1] = min(t[-1], timing.duration)
    s, sd, sdd = timing.at(t)
    return t + t0, s, sd, sdd


def _exact_at(lines: Lines, X: np.ndarray, near: np.ndarray, limits: MotionLimits) -> np.ndarray:
    """The solution at each spot ``X (n, 3)`` nearest the parameterized angles ``near (n, 2)``."""
    res = lines.solve(X)
    cut = np.searchsorted(res.index, np.arange(X.shape[0] + 1))
    out = near.copy()
    for k in range(X.shape[0]):
        a, b = cut[k], cut[k + 1]
        sols = res.theta[a:b][res.face[a:b] != 0]
        if len(sols) == 0 and res.status[a] == "singular":
            sols, _ = lines.on_axis(X[k], float(near[k, 0]))
        cand = np.array(wraps(sols, near[k], limits)).reshape(-1, 2) if len(sols) else sols
        if len(cand):
            j = int(np.argmin(np.abs(cand - near[k]).max(axis=1)))
            if np.abs(cand[j] - near[k]).max() <= MAX_STEP:
                out[k] = cand[j]
    return out


def _slow_stretches(s: np.ndarray, d1: np.ndarray, v_max: np.ndarray, speed: float, seg: int):
    """``[(segment, s_from, s_to, speed allowed)]`` where the velocity limits cap the spot speed."""
    allowed = np.min(v_max / np.maximum(np.abs(d1), 1e-300), axis=1)
    slow = allowed < (1.0 - SLOW_TOL) * speed
    out = []
    k = 0
    while k < len(s):
        if not slow[k]:
            k += 1
            continue
        j = k
        while j + 1 < len(s) and slow[j + 1]:
            j += 1
        out.append((seg, float(s[k]), float(s[j]), float(allowed[k : j + 1].min())))
        k = j + 1
    return out


def trace(
    aimer: Aimer,
    path_points: ArrayLike,
    beam_speed: float,
    *,
    q: ArrayLike | None = None,
    theta: ArrayLike | None = None,
    v_max: Limit = None,
    a_max: Limit = None,
    face: int | str = "nearest",
    dt: float = 0.01,
    spacing: float | None = None,
) -> Trajectory:
    # long: one pass over the segments: branch, parameterization, samples, report
    """Move the spot along the polyline ``path_points (P, 3)`` at ``beam_speed`` (module docstring).

    Args:
        aimer: a Theodolite/Instrument or a ChainAimer (at posture ``q``).
        path_points: ``(P, 3)`` vertices [aimer unit, aimer frame], P >= 2.
        beam_speed: spot speed along the path [aimer unit/s].
        q: the chain's posture (fixed over the motion); None for an instrument.
        theta: ``(2,)`` start angles the branch begins nearest to (default the head's, or 0).
        v_max, a_max: joint limits (:func:`ntheo_pin.track.limits.motion_limits`; no jerk limit).
        face: 1, 2 or ``"nearest"`` (either face).
        dt: sample period [s].
        spacing: distance between path samples [aimer unit] (default ``beam_speed x``
            :data:`SPACING_TIME`).

    Returns:
        :class:`~ntheo_pin.track.offline.Trajectory`, status ``tracking`` (the spot on the
        path); ``extra``: ``s`` (path length at each sample), ``segment``, ``spot_speed``,
        ``slow`` (module docstring), ``duration`` [s].

    Raises:
        SolverError: bad input; a path point without a solution within the limits; no
            continuous branch; toppra or ruckig missing.
    """
    P = _polyline(path_points)
    if not (isinstance(beam_speed, (int, float)) and math.isfinite(beam_speed) and beam_speed > 0):
        raise SolverError(f"beam_speed must be a positive number, got {beam_speed!r}")
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise SolverError(f"dt must be a positive number of seconds, got {dt!r}")
    spacing = beam_speed * SPACING_TIME if spacing is None else float(spacing)
    if not (math.isfinite(spacing) and spacing > 0):
        raise SolverError(f"spacing must be a positive length, got {spacing!r}")
    limits = motion_limits(aimer, v_max, a_max, jerk=False)
    lines = Lines(aimer, q)
    start = np.asarray(
        aimer.posture(q).head if theta is None and is_chain(aimer) else (np.zeros(2) if theta is None else theta),
        dtype=float,
    ).reshape(2)
    parts: dict[str, list] = {k: [] for k in ("t", "theta", "d", "dd", "X", "s", "seg", "sd")}
    slow: list = []
    t0, s0 = 0.0, 0.0
    for i in range(P.shape[0] - 1):
        A, B = P[i], P[i + 1]
        L = float(np.linalg.norm(B - A))
        n = max(8, int(math.ceil(L / spacing)) + 1)
        u = np.linspace(0.0, 1.0, n)
        X = A + u[:, None] * (B - A)
        where = f"path segment {i} ({A.tolist()} to {B.tolist()})"
        th = _branch(lines, X, start, limits, face, where)
        timing = parameterize(u * L, th, limits.v_max * LIMIT_MARGIN, limits.a_max * LIMIT_MARGIN, beam_speed)
        t, s, sd, sdd = _samples(timing, dt, t0)
        d1, d2 = timing.path(s, 1), timing.path(s, 2)
        near = timing.path(s)
        Xs = A + (s / L)[:, None] * (B - A)
        first = 0 if i == 0 else 1  # the vertex sample is the previous segment's last
        parts["t"].append(t[first:])
        parts["theta"].append(_exact_at(lines, Xs, near, limits)[first:])
        parts["d"].append((d1 * sd[:, None])[first:])
        parts["dd"].append((d2 * (sd * sd)[:, None] + d1 * sdd[:, None])[first:])
        parts["X"].append(Xs[first:])
        parts["s"].append(s[first:] + s0)
        parts["seg"].append(np.full(len(t) - first, i))
        parts["sd"].append(sd[first:])
        slow += _slow_stretches(u * L + s0, timing.path(u * L, 1), limits.v_max, beam_speed, i)
        t0, s0, start = float(t[-1]), s0 + L, th[-1]
    cat = {k: np.concatenate(v) for k, v in parts.items()}
    err = lines.errors(cat["theta"], cat["X"])
    status = np.where(err <= TRACKING_TOL, "tracking", "slewing").astype("<U13")
    Q = np.stack([lines.head_config(p) for p in cat["theta"]]) if lines.chain else None
    return Trajectory(
        t=cat["t"],
        theta=cat["theta"],
        dtheta=cat["d"],
        ddtheta=cat["dd"],
        pointing_error=err,
        status=status,
        targets=cat["X"],
        q=Q,
        goal=cat["theta"],
        goal_error=np.zeros(len(err)),
        extra={
            "s": cat["s"],
            "segment": cat["seg"],
            "spot_speed": cat["sd"],
            "slow": slow,
            "duration": t0,
            "speed": float(beam_speed),
        },
    )
