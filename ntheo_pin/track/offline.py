"""Offline tracking: :func:`track` runs the online :class:`~ntheo_pin.track.tracker.Tracker`
over given times and targets and returns the :class:`Trajectory`.

The targets are solved in one batch (the exact solver's face-"all" pass over
all K targets), then each sample is one :meth:`Tracker.advance` from the
previous one, so the offline result is the online one sample for sample.
Sample 0 is the start state (at rest) against target 0.  Pointing errors
are the lines' POE at the returned angles (:func:`ntheo_pin.track.solutions.pointing_errors`).

Units: the aimer's (instrument unit, or metres for a chain), radians, seconds.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import SolverError
from ..solve.result import check_targets
from .solutions import pointing_errors
from .tracker import TRACK_STATUSES, TRACKING_TOL, Tracker

__all__ = ["Trajectory", "track", "TRAJECTORY_COLUMNS", "check_times"]

#: Columns of a trajectory file (``ntheo track -o``, :meth:`Trajectory.columns`).
TRAJECTORY_COLUMNS = ["t", "theta1", "theta2", "dtheta1", "dtheta2", "pointing_error", "status"]


@dataclass
class Trajectory:
    """Samples of a tracked or traced motion (K samples).

    Attributes:
        t: ``(K,)`` times [s], increasing.
        theta, dtheta, ddtheta: ``(K, 2)`` joint angles [rad], velocities [rad/s],
            accelerations [rad/s^2].
        pointing_error: ``(K,)`` angle [rad] between the ray and the direction to the target.
        status: ``(K,)`` strings of :data:`~ntheo_pin.track.tracker.TRACK_STATUSES`.
        targets: ``(K, 3)`` the target (or spot on the path) of each sample [aimer unit].
        q: ``(K, nq)`` the chain's configurations (None for an instrument).
        goal: ``(K, 2)`` the solution (or best in-limit pose) each sample moved towards [rad].
        goal_error: ``(K,)`` the goal's pointing error [rad] (0 for a solution).
        extra: method-specific values (``trace``: the path parameter, speeds, the report).
    """

    t: np.ndarray
    theta: np.ndarray
    dtheta: np.ndarray
    ddtheta: np.ndarray
    pointing_error: np.ndarray
    status: np.ndarray
    targets: np.ndarray
    q: np.ndarray | None = None
    goal: np.ndarray | None = None
    goal_error: np.ndarray | None = None
    extra: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def tracking(self) -> np.ndarray:
        """``(K,)`` mask of the samples on the target."""
        return self.status == "tracking"

    def counts(self) -> dict:
        """Number of samples per status."""
        return {s: int(np.count_nonzero(self.status == s)) for s in TRACK_STATUSES
                if np.any(self.status == s)}

    def columns(self) -> dict:
        """The file columns :data:`TRAJECTORY_COLUMNS` as arrays."""
        return {"t": self.t, "theta1": self.theta[:, 0], "theta2": self.theta[:, 1],
                "dtheta1": self.dtheta[:, 0], "dtheta2": self.dtheta[:, 1],
                "pointing_error": self.pointing_error, "status": self.status}


def check_times(times, n: int | None = None) -> np.ndarray:
    """Times ``(K,)`` [s]: finite, strictly increasing (``n`` of them when given).

    Raises:
        SolverError: naming the first bad sample.
    """
    t = np.asarray(times, dtype=float).reshape(-1)
    if n is not None and t.shape[0] != n:
        raise SolverError(f"{t.shape[0]} times for {n} targets")
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise SolverError(f"time {bad[0]} is not finite: {t[bad[0]]}")
    back = np.flatnonzero(np.diff(t) <= 0)
    if back.size:
        i = int(back[0]) + 1
        raise SolverError(f"time {i} ({t[i]!r} s) is not after time {i - 1} ({t[i - 1]!r} s)")
    return t


def track(aimer, times, targets, *, q=None, theta=None, v_max=None, a_max=None, j_max=None,
          face: int | str = "nearest") -> Trajectory:
    """Track ``targets (K, 3)`` at ``times (K,)`` [s] with a :class:`Tracker` (module docstring).

    Args:
        aimer: a Theodolite/Instrument or a ChainAimer.
        times: ``(K,)`` strictly increasing [s].
        targets: ``(K, 3)`` [aimer unit, aimer frame].
        q: the chain's posture (fixed over the motion).
        theta, v_max, a_max, j_max, face: as :class:`Tracker`.

    Returns:
        :class:`Trajectory`; ``status`` ``tracking`` where the pointing error is
        at most :data:`~ntheo_pin.track.tracker.TRACKING_TOL`.

    Raises:
        SolverError: bad times, targets or limits.
    """
    T = check_targets(targets)
    t = check_times(times, T.shape[0])
    if T.shape[0] == 0:
        raise SolverError("no samples to track")
    tr = Tracker(aimer, q=q, theta=theta, v_max=v_max, a_max=a_max, j_max=j_max, face=face,
                 t0=float(t[0]), dt=1.0)
    lines = tr._lines
    res = lines.solve(T)
    cut = np.searchsorted(res.index, np.arange(T.shape[0] + 1))
    K = T.shape[0]
    P, V, A, G = np.empty((K, 2)), np.empty((K, 2)), np.empty((K, 2)), np.empty((K, 2))
    gerr = np.zeros(K)
    kinds = np.empty(K, dtype="<U13")
    first = tr.observe(T[0])
    P[0], V[0], A[0], G[0], kinds[0] = first.theta, 0.0, 0.0, first.theta, first.status
    keep = (res.face != 0) if face == "nearest" else (res.face == face)
    rows = res.theta.tolist()
    keep_l, cut_l = keep.tolist(), cut.tolist()
    first_status = res.status[cut[:-1]].tolist()
    any_ok = np.logical_or.reduceat(res.status == "ok", cut[:-1]).tolist()
    dts = np.diff(t).tolist()
    advance = tr.advance_rows
    out = []
    for k in range(1, K):
        a, b = cut_l[k], cut_l[k + 1]
        sols = [rows[i] for i in range(a, b) if keep_l[i]]
        out.append((advance(lines, T[k], sols, first_status[k], any_ok[k], dts[k - 1]),
                    tr.p, tr.v, tr.a))
    if K > 1:
        kinds[1:] = [o[0][0] for o in out]
        G[1:] = [o[0][1] for o in out]
        gerr[1:] = [o[0][2] for o in out]
        P[1:], V[1:], A[1:] = [o[1] for o in out], [o[2] for o in out], [o[3] for o in out]
    err = pointing_errors(lines.L, P, T)
    on = kinds == "ok"
    kinds[on] = np.where(err[on] <= TRACKING_TOL, "tracking", "slewing")
    Q = None
    if tr.chain:
        Q = np.stack([aimer.with_head(lines.q_base, p) for p in P])
    return Trajectory(t=t, theta=P, dtheta=V, ddtheta=A, pointing_error=err,
                      status=kinds.astype("<U13"), targets=T, q=Q, goal=G, goal_error=gerr)
