"""Offline tracking: the online tracker run over given times and targets.

:func:`track` runs :class:`~ntheo_pin.track.tracker.Tracker` over the samples and
returns the :class:`Trajectory`.

The targets are solved in one batch (the exact solver's face-"all" pass over
all K targets).  Sample 0 is the start state (at rest) against target 0.  The
others are the tracker's ticks, sample for sample, taken two ways:

* on a stretch where the tracker is on its goal, vectorised (:func:`_stretch`):
  the goals are the branch's solutions (the same face, each at the 2 pi wrap
  nearest the previous goal), their velocity and acceleration the tracker's
  (the three-point differences of the goals, within the limits), and a sample
  is taken as it stands where the tick would certainly end on it: no other
  candidate within v_max x tick, not on the pan axis, no stopping cap active,
  the step reachable in the tick (:func:`steps_reachable`: a jerk profile
  within the limits exists) and the stop available near a position limit;
* from the first sample where one of these is not certain (the target too
  fast, a branch switch, the pan axis, a limit) until the tracker is on its
  goal again, one :meth:`Tracker.advance_rows` (ruckig) per sample.

Both give the same numbers (a tick that ends on its goal returns the goal and
its velocity and acceleration as computed here), so the offline result is the
online one sample for sample.  Pointing errors are the lines' POE at the
returned angles (:func:`ntheo_pin.track.solutions.pointing_errors`).

Units: the aimer's (instrument unit, or metres for a chain), radians, seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..errors import SolverError
from ..solve.result import check_targets
from .limits import MotionLimits
from .solutions import POSITION_TOL, TWO_PI, pointing_errors
from .tracker import STOP_MARGIN, TRACK_STATUSES, TRACKING_TOL, Tracker

if TYPE_CHECKING:
    from ..core.types import ArrayLike
    from .limits import Aimer, Limit

__all__ = ["Trajectory", "track", "TRAJECTORY_COLUMNS", "check_times", "steps_reachable"]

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
        return {s: int(np.count_nonzero(self.status == s)) for s in TRACK_STATUSES if np.any(self.status == s)}

    def columns(self) -> dict:
        """The file columns :data:`TRAJECTORY_COLUMNS` as arrays."""
        return {
            "t": self.t,
            "theta1": self.theta[:, 0],
            "theta2": self.theta[:, 1],
            "dtheta1": self.dtheta[:, 0],
            "dtheta2": self.dtheta[:, 1],
            "pointing_error": self.pointing_error,
            "status": self.status,
        }


def check_times(times: ArrayLike, n: int | None = None) -> np.ndarray:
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


def track(
    aimer: Aimer,
    times: ArrayLike,
    targets: ArrayLike,
    *,
    q: ArrayLike | None = None,
    theta: ArrayLike | None = None,
    v_max: Limit = None,
    a_max: Limit = None,
    j_max: Limit = None,
    face: int | str = "nearest",
) -> Trajectory:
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
    tr = Tracker(aimer, q=q, theta=theta, v_max=v_max, a_max=a_max, j_max=j_max, face=face, t0=float(t[0]), dt=1.0)
    lines = tr._lines
    res = lines.solve(T)
    K = T.shape[0]
    P, V, A, G = np.empty((K, 2)), np.empty((K, 2)), np.empty((K, 2)), np.empty((K, 2))
    gerr = np.zeros(K)
    kinds = np.full(K, "ok", dtype="<U13")
    first = tr.observe(T[0])
    P[0], V[0], A[0], G[0], kinds[0] = first.theta, 0.0, 0.0, first.theta, first.status
    _run(tr, lines, T, t, res, face, (P, V, A, G, gerr, kinds))
    err = pointing_errors(lines.L, P, T)
    on = kinds == "ok"
    kinds[on] = np.where(err[on] <= TRACKING_TOL, "tracking", "slewing")
    Q = None
    if tr.chain:
        Q = np.stack([lines.head_config(p) for p in P])
    return Trajectory(
        t=t,
        theta=P,
        dtheta=V,
        ddtheta=A,
        pointing_error=err,
        status=kinds.astype("<U13"),
        targets=T,
        q=Q,
        goal=G,
        goal_error=gerr,
    )


def _run(tr: Tracker, lines, T: np.ndarray, t: np.ndarray, res, face, out) -> None:
    """Samples 1..K-1 into ``out = (P, V, A, G, gerr, kinds)``.

    Vectorised stretches (:func:`_stretch`) wherever the tracker is on its goal, ticks of the
    tracker elsewhere.
    """
    P, V, A, G, gerr, kinds = out
    K = T.shape[0]
    cut = np.searchsorted(res.index, np.arange(K + 1))
    keep = (res.face != 0) if face == "nearest" else (res.face == face)
    cut_l = cut.tolist()
    status0 = res.status[cut[:-1]]
    any_ok = np.logical_or.reduceat(res.status == "ok", cut[:-1])
    dts = np.diff(t)
    C, simple = _faces_table(res, K, face)
    advance, rows = tr.advance_rows, res.theta
    k, chunk, wait, misses = 1, FAST_CHUNK, 0, 0
    while k < K:
        if wait <= 0 and tr.on_goal:
            f, Pf, Vf, Af = _stretch(tr, C, simple, t, k, chunk)
            if f:
                P[k : k + f], V[k : k + f], A[k : k + f], G[k : k + f] = Pf, Vf, Af, Pf
                chunk = min(2 * chunk, FAST_CHUNK_MAX) if f == chunk else FAST_CHUNK
                misses = 0 if f >= 8 else misses + 1
                k += f
                if k >= K:
                    break
            else:
                misses += 1
            wait = min(64, 1 << misses) if misses else 0
        a, b = cut_l[k], cut_l[k + 1]
        sols = rows[a:b][keep[a:b]].tolist()  # the rows of the ticks only: no list of all
        kinds[k], G[k], gerr[k] = advance(lines, T[k], sols, str(status0[k]), bool(any_ok[k]), float(dts[k - 1]))
        P[k], V[k], A[k] = tr.p, tr.v, tr.a
        k += 1
        wait -= 1


# ------------------------------------------------------------------ the vectorised stretches
#: Largest jerk [1 x j_max] of a jerk profile between two path samples (:func:`steps_reachable`)
#: taken as certainly reachable by ruckig in the tick (a margin against its tolerances).
FAST_JERK = 0.75
#: Relative margin [1] kept from every threshold a vectorised sample is decided by.
FAST_MARGIN = 1e-6
#: Samples of the first vectorised attempt from an on-path state (doubled after a full one).
FAST_CHUNK = 64
#: Longest vectorised attempt [samples].
FAST_CHUNK_MAX = 1 << 16

# Two jerk profiles over a tick u = s / h in [0, 1], each from its three moments
# b = (int j du, int (1 - u) j du, int (1 - u)^2 j du): the quadratic c0 + c1 u + c2 u^2 (the least
# L2 norm) and constant jerks p1, p2, p3 on three pieces (nearer the bang-bang optimum).
_QUADRATIC = np.linalg.inv(
    np.array([[1.0, 1.0 / 2.0, 1.0 / 3.0], [1.0 / 2.0, 1.0 / 6.0, 1.0 / 12.0], [1.0 / 3.0, 1.0 / 12.0, 1.0 / 30.0]])
)


def _pieces(edges) -> np.ndarray:
    """The map from the moments b to the constant jerks on the pieces ``[0, u1, u2, 1]``."""
    e = np.asarray(edges, dtype=float)
    return np.linalg.inv(np.stack([np.diff(e), -np.diff((1.0 - e) ** 2) / 2.0, -np.diff((1.0 - e) ** 3) / 3.0]))


_THIRDS = _pieces([0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0])
# every split [0, u1, u2, 1] on a 1/12 grid: the least peak over them nears the bang-bang optimum
_SPLITS = np.stack([_pieces([0.0, i / 12.0, k / 12.0, 1.0]) for i in range(1, 11) for k in range(i + 1, 12)])


def _faces_table(res, K: int, face) -> tuple[np.ndarray, np.ndarray]:
    """Per target, the raw solution of each face the tracker may take.

    ``C (K, F, 2)`` (NaN: none; F = 2 for ``"nearest"``, else 1) and ``simple (K,)``: at most one
    solution per face, not on the pan axis (the samples a vectorised stretch may hold).
    """
    faces = (1, 2) if face == "nearest" else (face,)
    C = np.full((K, len(faces), 2), np.nan)
    simple = np.ones(K, dtype=bool)
    idx, fc = res.index, res.face
    first = np.searchsorted(idx, np.arange(K))
    simple &= res.status[first] != "singular"
    for s, f in enumerate(faces):
        sel = fc == f
        n = np.bincount(idx[sel], minlength=K)
        simple &= n <= 1
        one = sel & (n[idx] == 1)
        C[idx[one], s] = res.theta[one]
    simple &= np.isfinite(C[:, :, 0]).any(axis=1)
    return C, simple


def _unwrapped(x: np.ndarray, start: float, lo: float, hi: float, cont: bool):
    """The representatives of angles ``x (n,)`` the tracker takes, and where they are unique.

    Each is nearest the previous one (the first nearest ``start``):
    :func:`~ntheo_pin.track.solutions.wraps`, vectorised, and a mask
    of the samples where that is one value (a bounded joint: one representative within the limits).
    """
    if cont:
        prev = np.empty_like(x)
        prev[0] = start
        prev[1:] = x[:-1]
        step = np.round((prev - x) / TWO_PI)  # half to even, as Python's round
        n = np.cumsum(step)
        g = x + TWO_PI * n
        prev[1:] = g[:-1]
        same = np.round((prev - x) / TWO_PI) == n  # the tracker's rounding, from its own previous
        return g, same & np.isfinite(x)
    k_lo = np.ceil((lo - POSITION_TOL - x) / TWO_PI)
    k_hi = np.floor((hi + POSITION_TOL - x) / TWO_PI)
    g = np.minimum(np.maximum(x + TWO_PI * k_lo, lo), hi)
    return g, (k_lo == k_hi) & np.isfinite(x)


def _stop_distance(v: np.ndarray, A: float, J: float) -> np.ndarray:
    """:func:`~ntheo_pin.track.limits.stop_distance` of ``|v|`` (arrays)."""
    v = np.abs(v)
    return np.where(v * J >= A * A, 0.5 * v * (v / A + A / J), v * np.sqrt(v / J))


def _stop_velocity(d: np.ndarray, A: float, J: float) -> np.ndarray:
    """:func:`~ntheo_pin.track.limits.stop_velocity` of ``d`` (arrays)."""
    d = np.maximum(d, 0.0)
    v = 0.5 * (-A * A / J + np.sqrt((A * A / J) ** 2 + 8.0 * A * d))
    return np.where(v * J >= A * A, v, np.cbrt(d * d * J))


def _branch(tr, C: np.ndarray, k: int, e: int, g0: np.ndarray):
    """The branch the tracker continues from its goal ``g0`` over samples ``k..e-1``.

    The face slot nearest ``g0`` by the lower bound at k, its representatives ``G (n, 2)``, the mask
    where they are one value, and the other slots' raw solutions.
    """
    lim, v = tr.limits, tr.limits.v_max
    lo, hi, cont = lim.lower.tolist(), lim.upper.tolist(), lim.continuous.tolist()
    best = None
    for s in range(C.shape[1]):
        cols = [_unwrapped(C[k:e, s, j], float(g0[j]), lo[j], hi[j], cont[j]) for j in range(2)]
        G = np.stack([cols[0][0], cols[1][0]], axis=1)
        ok = cols[0][1] & cols[1][1]
        lb = float(np.max(np.abs(G[0] - g0) / v)) if ok[0] else math.inf
        if best is None or lb < best[0]:
            best = (lb, s, G, ok)
    assert best is not None
    _, s, G, ok = best
    return G, ok, [C[k:e, r] for r in range(C.shape[1]) if r != s]


def _path_motion(tr, H: np.ndarray, dt: np.ndarray):
    """The tracker's goal velocity and acceleration along the goals ``H (n + 3, 2)``.

    ``H`` holds three goals before the stretch, then its n: :meth:`Tracker._goal_motion` on a
    continued branch, vectorised;
    and the mask where the caps near a position limit are decided (by :data:`FAST_MARGIN`).
    """
    lim = tr.limits
    vmax, amax, jmax = lim.v_max, lim.a_max, lim.j_max
    G, G1, G2 = H[3:], H[2:-1], H[1:-2]
    d = dt[:, None]
    gv = (3.0 * G - 4.0 * G1 + G2) / (2.0 * d)
    ga = (G - 2.0 * G1 + G2) / (d * d)
    gv = np.maximum(-vmax, np.minimum(vmax, gv))
    ok = np.ones(len(G), dtype=bool)
    near = np.zeros(len(G), dtype=bool)
    if not tr._free:
        for j in range(2):
            lo, hi = float(lim.lower[j]), float(lim.upper[j])
            if not (math.isfinite(lo) and math.isfinite(hi)):
                continue
            room = np.where(gv[:, j] > 0, hi - G[:, j], G[:, j] - lo)
            cap = STOP_MARGIN * _stop_velocity(room, amax[j], jmax[j])
            ok &= np.abs(gv[:, j]) < cap * (1.0 - FAST_MARGIN)  # the stopping cap is not active
            room = np.minimum(hi - G[:, j], G[:, j] - lo)
            fast = np.abs(gv[:, j]) + np.abs(ga[:, j]) * amax[j] / jmax[j]
            two = 2.0 * _stop_distance(fast, amax[j], jmax[j])
            ok &= np.abs(room - two) > FAST_MARGIN * np.maximum(two, 1e-300)
            near |= room < two
    acc = np.where(near[:, None], 0.0, np.maximum(-amax, np.minimum(amax, ga)))
    ok &= np.all(np.abs(gv) + acc * acc / (2.0 * jmax) <= vmax * (1.0 - FAST_MARGIN), axis=1)
    return gv, acc, ok


def steps_reachable(limits: MotionLimits, P: np.ndarray, V: np.ndarray, A: np.ndarray, h: np.ndarray) -> np.ndarray:
    """``(n,)`` True where state n of ``P, V, A (n + 1, 2)`` is certainly reached from state n - 1.

    Reached in exactly ``h (n,)`` [s] within the limits: a jerk profile matching the change of position,
    velocity and acceleration over the tick (per joint, with ``d = h``:
    ``int j = a1 - a0``, ``int (h - s) j = v1 - v0 - a0 h``,
    ``int (h - s)^2 / 2 j = p1 - p0 - v0 h - a0 h^2 / 2``), the quadratic, or constant on three
    pieces (the thirds, or the best split on a 1/12 grid), stays within :data:`FAST_JERK` j_max,
    and the velocity and acceleration within theirs along it; such a profile exists, so ruckig's
    step of the tick ends on the sample.

    Args:
        limits: the joints' :class:`~ntheo_pin.track.limits.MotionLimits`.
        P, V, A: ``(n + 1, 2)`` positions [rad], velocities [rad/s], accelerations [rad/s^2].
        h: ``(n,)`` the ticks [s] between them.
    """
    lim = limits
    vmax, amax, jmax = lim.v_max, lim.a_max, lim.j_max
    d = h[:, None]
    P0, V0, A0, P1, V1, A1 = P[:-1], V[:-1], A[:-1], P[1:], V[1:], A[1:]
    b = np.stack(
        [(A1 - A0) / d, (V1 - V0 - A0 * d) / (d * d), 2.0 * (P1 - P0 - V0 * d - 0.5 * A0 * d * d) / (d * d * d)],
        axis=-1,
    )
    c = b @ _QUADRATIC.T  # (n, 2, 3)
    c0, c1, c2 = c[..., 0], c[..., 1], c[..., 2]
    quad = np.maximum(np.abs(c0), np.abs(c0 + c1 + c2))
    with np.errstate(divide="ignore", invalid="ignore"):
        u = -c1 / (2.0 * c2)
        inner = (u > 0.0) & (u < 1.0)
        quad = np.where(inner, np.maximum(quad, np.abs(c0 - c1 * c1 / (4.0 * c2))), quad)
    peak = np.minimum(quad, np.abs(b @ _THIRDS.T).max(axis=-1))
    hard = np.flatnonzero((peak > FAST_JERK * jmax).any(axis=1))
    if hard.size:  # the splits, where these two are not enough
        split = np.abs(np.einsum("njk,pik->njpi", b[hard], _SPLITS)).max(axis=-1).min(axis=-1)
        peak[hard] = np.minimum(peak[hard], split)
    a_top = np.maximum(np.abs(A0), np.abs(A1)) + peak * d
    v_top = np.maximum(np.abs(V0), np.abs(V1)) + a_top * d
    ok = (peak <= FAST_JERK * jmax) & (a_top <= amax * (1.0 - FAST_MARGIN)) & (v_top <= vmax * (1.0 - FAST_MARGIN))
    return np.all(ok, axis=1)


def _can_stop(tr, P: np.ndarray, V: np.ndarray, A: np.ndarray) -> np.ndarray:
    """``(n,)`` True where :meth:`Tracker._can_stop` certainly holds at the states.

    Each bounded joint farther from its limits than its stopping distance at full speed, or than
    twice a bound of its stopping distance from the state (the acceleration ramped to 0, then the
    stop).
    """
    ok = np.ones(len(P), dtype=bool)
    if not tr._bounded:
        return ok
    lim = tr.limits
    for j in range(2):
        lo, hi = float(lim.lower[j]), float(lim.upper[j])
        room = np.minimum(P[:, j] - lo, hi - P[:, j])  # inf for a continuous joint
        A_, J = float(lim.a_max[j]), float(lim.j_max[j])
        vv = np.abs(V[:, j]) + A[:, j] * A[:, j] / (2.0 * J)
        bound = _stop_distance(vv, A_, J) + vv * np.abs(A[:, j]) / J
        ok &= (room > tr._stop_full[j]) | (room > 2.0 * bound + 1e-9)
    return ok


def _stretch(tr, C: np.ndarray, simple: np.ndarray, t: np.ndarray, k: int, n: int):
    """Samples ``k..k+f-1`` on the path from the tracker's on-target state.

    ``f`` and their ``(theta, dtheta, ddtheta)`` (each ``(f, 2)``), the first ``f`` of the next
    ``n`` samples where the tracker's tick would certainly end on its goal, the branch continued
    (:func:`_branch`: the same slot, no rival within v_max x tick, no pan axis), the goal's motion
    decided (:func:`_path_motion`), the step reachable (:func:`steps_reachable`) and the stop
    available (:func:`_can_stop`).  The samples are then the goals themselves, as the tracker's
    ticks give them.
    """
    e = min(C.shape[0], k + n)
    h = np.array(tr.goals)  # newest first
    g0 = h[0]
    dt = t[k:e] - t[k - 1 : e - 1]  # as np.diff(t): the ticks' steps
    vmax = tr.limits.v_max
    G, good, rivals = _branch(tr, C, k, e, g0)
    good &= simple[k:e] & (dt < tr._far * (1.0 - FAST_MARGIN))
    prev = np.vstack([g0[None], G[:-1]])
    for R in rivals:  # the nearest wrap: a lower bound of the rival's
        Rw = R + TWO_PI * np.round((prev - R) / TWO_PI)
        lb = np.max(np.abs(Rw - prev) / vmax, axis=1)
        good &= ~(lb <= dt * (1.0 + FAST_MARGIN))  # NaN (no rival) is not near
    G = np.where(good[:, None], G, g0)  # finite beyond the first bad sample
    H = np.vstack([h[::-1], G])
    V, A, ok = _path_motion(tr, H, dt)
    good &= ok
    P_ = np.vstack([g0[None], G])
    V_ = np.vstack([np.array(tr.v)[None], V])
    A_ = np.vstack([np.array(tr.a)[None], A])
    good &= steps_reachable(tr.limits, P_, V_, A_, dt) & _can_stop(tr, G, V, A)
    f = int(np.argmin(good)) if not good.all() else len(good)
    if f:
        tr.resume(
            G[f - 1].tolist(), V[f - 1].tolist(), A[f - 1].tolist(), H[f : f + 3][::-1].tolist(), float(t[k + f - 1])
        )
    return f, G[:f], V[:f], A[:f]
