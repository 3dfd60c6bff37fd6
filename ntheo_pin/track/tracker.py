"""Online tracking: a moving target followed within position, velocity, acceleration and jerk limits.

:class:`Tracker` does one :meth:`Tracker.update` per control tick.

Each tick (target T at time t, state (p, v, a) of the two joints at the previous tick):

1. the exact solutions of T (:class:`ntheo_pin.track.solutions.Lines`): every
   front solution (both faces unless ``face`` is 1 or 2), a target on the pan
   axis with theta1 = the current one, each at every 2 pi wrap within the
   limits (:func:`ntheo_pin.track.solutions.wraps`);
2. the candidate reachable soonest from (p, v, a): the smallest ruckig
   duration (:class:`ntheo_pin.track.motion.JerkLimited`), not the nearest in
   angle; candidates are visited by a lower bound of that duration,
   ``max_j max(|g_j - p_j| / v_max_j, |gv_j - v_j| / a_max_j)``, and one whose
   bound is not below the best duration found is skipped (it cannot be sooner);
   the goal velocity gv is the candidate's change since the previous goal over
   the tick (the same branch moving on; 0 on a new branch), within v_max and
   within the speed from which the joint can stop before its position limits;
3. no candidate (every solution outside the limits, or none): the goal is the
   in-limit pose of smallest pointing error
   (:func:`ntheo_pin.solve.limits.best_pointing`; theta1 kept on the pan axis);
4. one ruckig step of the tick's length towards the goal: reached exactly at t
   when the limits allow it, else the state at t along the time-optimal
   trajectory.  The returned position is checked inside the position limits.

Statuses (:data:`TRACK_STATUSES`), of the state after the step: ``tracking``
(on the target: pointing error <= :data:`TRACKING_TOL`), ``slewing`` (a
solution within the limits exists and the joints are on their way),
``out_of_limits`` (solutions exist, none within the limits: the goal is the
best in-limit pointing), ``unreachable`` (no front solution: best pointing too).

Units: the aimer's (instrument unit, or metres for a chain), radians, seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, cast

import numpy as np

from ..errors import SolverError
from ..solve.result import MAX_TARGET_COORD, check_targets
from .limits import LIMIT_SLACK, MotionLimits, is_chain, motion_limits, stop_distance, stop_velocity
from .motion import JerkLimited
from .solutions import TWO_PI, Lines, wraps

if TYPE_CHECKING:
    from ..core.types import ArrayLike
    from ..robot.chain import ChainAimer
    from .limits import Aimer, Limit

__all__ = ["Tracker", "TrackState", "TRACK_STATUSES", "TRACKING_TOL", "FACES"]

TRACK_STATUSES = ("tracking", "slewing", "out_of_limits", "unreachable")
#: Largest pointing error [rad] of a ``tracking`` sample.
TRACKING_TOL = 1e-9
#: Face choices of a tracker: a fixed face, or the solution reachable soonest of either.
FACES = (1, 2, "nearest")
#: A candidate this much nearer than v_max x tick [1] to the previous goal continues its branch.
BRANCH_FACTOR = 2.0
#: Rounds of the intercept of a moving goal (:meth:`Tracker._intercept_time`).
INTERCEPT_ROUNDS = 12
#: Longest look-ahead [s] of the intercept.
INTERCEPT_HORIZON = 30.0
#: Fraction [1] of the stopping speed allowed at a goal near a position limit (room for the acceleration).
STOP_MARGIN = 0.9
#: Relative margin [1] of a goal's velocity room below v_max (:meth:`Tracker._feasible_acc`): at the
#: exact bound ruckig's own check of the target state may fail by rounding.
GOAL_MARGIN = 1e-9


@dataclass
class TrackState:
    """The state after one tick.

    Attributes:
        t: time [s].
        theta, dtheta, ddtheta: ``(2,)`` joint positions [rad], velocities [rad/s],
            accelerations [rad/s^2].
        q: ``(nq,)`` the chain's configuration with the head at theta (None for an instrument).
        pointing_error: angle [rad] between the ray and the direction to the target.
        status: one of :data:`TRACK_STATUSES`.
        goal: ``(2,)`` the chosen solution (or best in-limit pose) [rad].
        goal_error: pointing error of the goal [rad] (0 for a solution).
    """

    t: float
    theta: np.ndarray
    dtheta: np.ndarray
    ddtheta: np.ndarray
    q: np.ndarray | None
    pointing_error: float
    status: str
    goal: np.ndarray
    goal_error: float


class Tracker:
    """Follow a moving target with a pan-tilt instrument or URDF chain (module docstring).

    Args:
        aimer: a :class:`~ntheo_pin.Theodolite` (or Instrument) or a
            :class:`~ntheo_pin.robot.chain.ChainAimer`.
        q: the chain's posture (full configuration; default ``q_home``); the
            head joints' values are the start angles unless ``theta`` is given.
        theta: ``(2,)`` start angles [rad] (default: the head's in q, or 0), at rest.
        v_max, a_max, j_max: limits per joint (:func:`ntheo_pin.track.limits.motion_limits`).
        dt: tick [s] when :meth:`update` is given no time.
        face: 1 or 2 (solutions of that face only) or ``"nearest"`` (either face).
        t0: time [s] of the start state.

    Raises:
        SolverError: missing or bad limits, bad face or dt, start outside the limits,
            ruckig not installed.
    """

    def __init__(
        self,
        aimer: Aimer,
        *,
        q: ArrayLike | None = None,
        theta: ArrayLike | None = None,
        v_max: Limit = None,
        a_max: Limit = None,
        j_max: Limit = None,
        dt: float = 0.01,
        face: int | str = "nearest",
        t0: float = 0.0,
    ) -> None:
        if isinstance(face, bool) or face not in FACES:
            raise SolverError(f"face must be 1, 2 or 'nearest', got {face!r}")
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
            raise SolverError(f"dt must be a positive number of seconds, got {dt!r}")
        self.aimer, self.face, self.dt = aimer, face, float(dt)
        self.limits: MotionLimits = motion_limits(aimer, v_max, a_max, j_max)
        self.chain = is_chain(aimer)
        self._lines = Lines(aimer, q)
        if theta is None:
            theta = aimer.posture(q).head if is_chain(aimer) else np.zeros(2)
        th = np.asarray(theta, dtype=float).reshape(-1)
        if th.shape != (2,) or not np.all(np.isfinite(th)):
            raise SolverError(f"theta must be two finite angles [rad], got {theta!r}")
        lo, hi = self.limits.lower, self.limits.upper
        if np.any(th < lo) or np.any(th > hi):
            raise SolverError(f"start angles {th.tolist()} are outside the joint limits {self.limits.box().tolist()}")
        self.t = float(t0)
        self.p, self.v, self.a = th.tolist(), [0.0, 0.0], [0.0, 0.0]
        self._hist: list[list[float]] = []  # the last three goals of the branch, newest first
        self._gen = JerkLimited(self.limits)
        self._box = self.limits.box()
        self._vmax = self.limits.v_max.tolist()
        self._amax = self.limits.a_max.tolist()
        self._jmax = self.limits.j_max.tolist()
        self._lo, self._hi = lo.tolist(), hi.tolist()
        cont = self.limits.continuous
        #: a duration [s] from which the further wraps of a continuous joint may be sooner
        self._far = min([math.pi / self._vmax[j] for j in range(2) if cont[j]], default=math.inf)
        self._bounded = not bool(cont.all())
        self._free = not self._bounded  # both joints continuous: no position limit
        #: a bound [rad] of each joint's stopping distance from any state: from full speed, plus
        #: v_max x A / J travelled while a full acceleration is ramped down (farther: always safe)
        self._stop_full = [
            stop_distance(self._vmax[j], self._amax[j], self._jmax[j]) + self._vmax[j] * self._amax[j] / self._jmax[j]
            for j in range(2)
        ]

    def __repr__(self) -> str:
        return (
            f"Tracker({type(self.aimer).__name__}, face={self.face!r}, dt={self.dt}, "
            f"v_max={self._vmax}, a_max={self._amax}, j_max={self._jmax})"
        )

    # ------------------------------------------------------------------ API
    def update(self, target: ArrayLike, t: float | None = None, q: ArrayLike | None = None) -> TrackState:
        """One tick: the state at time ``t`` (default: previous time + dt) following ``target (3,)``.

        Args:
            target: the target point now [aimer unit, aimer frame].
            t: time [s], after the previous tick.
            q: the chain's posture now (default: the tracker's).

        Raises:
            SolverError: bad target or time, or a step that would leave the
                position limits (none is known).
        """
        T = _target(target)
        step = self._step_length(t)
        lines = self._lines_at(q)
        th, fc, status0, any_ok = lines.solve_one(T[None])
        want = self.face
        sols = th if want == "nearest" else [x for x, f in zip(th, fc) if f == want]
        kind, goal, goal_err = self.advance_rows(lines, T, sols, status0, any_ok, step)
        return self._state(lines, T, kind, goal, goal_err)

    @property
    def state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(theta, dtheta, ddtheta)`` now, each ``(2,)``."""
        return np.array(self.p), np.array(self.v), np.array(self.a)

    @property
    def goals(self) -> list:
        """The last (up to three) goals of the current branch [rad], newest first."""
        return [list(g) for g in self._hist]

    @property
    def on_goal(self) -> bool:
        """True when the state is on its goal (the last tick reached it) with three goals of the branch."""
        return len(self._hist) == 3 and self.p == self._hist[0]

    def resume(self, p: list, v: list, a: list, goals: list, t: float) -> None:
        """Set the state ``(p, v, a)`` (two floats each) at time ``t`` [s] and the branch's last goals.

        ``goals`` newest first: as after ticks that ended on them (:func:`ntheo_pin.track.track`).
        """
        self.p, self.v, self.a = list(p), list(v), list(a)
        self._hist = [list(g) for g in goals[:3]]
        self.t = float(t)

    # ------------------------------------------------------------------ one tick
    def _step_length(self, t) -> float:
        if t is None:
            return self.dt
        step = float(t) - self.t
        if not (math.isfinite(step) and step > 0):
            raise SolverError(f"time {t!r} is not after the previous tick's {self.t!r}")
        return step

    def _lines_at(self, q) -> Lines:
        if q is None or not self.chain:
            return self._lines
        post = cast("ChainAimer", self.aimer).posture(q)
        if post.key != self._lines.key:
            self._lines = Lines(self.aimer, q)
        return self._lines

    def _state(self, lines: Lines, T: np.ndarray, kind: str, goal, goal_err: float) -> TrackState:
        """The :class:`TrackState` after :meth:`advance_rows`: the pointing error by the lines' POE."""
        p = self.p
        err = float(lines.errors(np.array([p]), T[None])[0])
        if kind == "ok":
            kind = "tracking" if err <= TRACKING_TOL else "slewing"
        qn = lines.head_config(p) if self.chain else None
        return TrackState(
            t=self.t,
            theta=np.array(p),
            dtheta=np.array(self.v),
            ddtheta=np.array(self.a),
            q=qn,
            pointing_error=err,
            status=kind,
            goal=np.array(goal),
            goal_error=goal_err,
        )

    def advance(
        self, lines: Lines, T: np.ndarray, theta: np.ndarray, status: np.ndarray, face: np.ndarray, step: float
    ) -> tuple[str, list, float]:
        """Move the state one tick of ``step`` [s] towards target ``T (3,)`` given the solver's rows.

        The rows are ``theta (m, 2)``, ``status (m,)``, ``face (m,)``, as :meth:`Lines.solve` gives them.

        Returns:
            ``(kind, goal, goal_error)``: kind ``"ok"`` (a solution within the limits is the
            goal), ``"out_of_limits"`` or ``"unreachable"``; the goal [rad] and its pointing
            error [rad].
        """
        ok = (face != 0) if self.face == "nearest" else (face == self.face)  # face 0: no solution
        return self.advance_rows(lines, T, theta[ok].tolist(), str(status[0]), bool((status == "ok").any()), step)

    def advance_rows(
        self, lines: Lines, T: np.ndarray, sols: list, status0: str, any_ok: bool, step: float
    ) -> tuple[str, list, float]:
        """:meth:`advance` from the solutions of the tracker's face as a list ``[[t1, t2], ...]``.

        Also given: the status of the target's first row and whether any row is ``ok`` (of either face).
        """
        if not sols and status0 == "singular":
            th, f = lines.on_axis(T, self._theta1_now(step))
            sols = (th if self.face == "nearest" else th[f == self.face]).tolist()
        found = self._soonest(sols, step) if len(sols) else None
        if found is not None:
            goal, gv, (p, v, a, _) = found
            kind, goal_err = "ok", 0.0
        else:
            goal, goal_err = self._best(lines, T, status0 == "singular")
            goal, gv, (p, v, a, _) = self._soonest_of([goal], step)
            kind = "out_of_limits" if sols or any_ok else "unreachable"
        p, v, a = self._checked(p, v, a, goal, step)
        self.p, self.v, self.a = p, v, a
        self._hist = [goal] + self._hist[:2] if self._continues(goal, step) else [goal]
        self.t += step
        return kind, goal, goal_err

    def _theta1_now(self, step: float) -> float:
        """theta1 for a target on the pan axis (free there).

        The branch's, carried on to now (the quadratic through the last three goals), else the
        current angle.
        """
        h = self._hist
        if len(h) < 2:
            return self.p[0]
        if len(h) == 2:
            return 2.0 * h[0][0] - h[1][0]
        return 3.0 * h[0][0] - 3.0 * h[1][0] + h[2][0]

    def observe(self, target: ArrayLike) -> TrackState:
        """The state now (no motion) against ``target (3,)``: its pointing error and status."""
        T = _target(target)
        lines = self._lines
        res = lines.solve(T[None])
        sols = res.theta[(res.face != 0) if self.face == "nearest" else (res.face == self.face)]
        inside = bool(len(sols)) and bool(wraps(sols, self.p, self.limits, nearest=True))
        p = self.p
        err = float(lines.errors(np.array([p]), T[None])[0])
        kind = (
            ("tracking" if err <= TRACKING_TOL else "slewing")
            if inside
            else ("out_of_limits" if len(sols) else "unreachable")
        )
        qn = lines.head_config(p) if self.chain else None
        return TrackState(
            t=self.t,
            theta=np.array(p),
            dtheta=np.array(self.v),
            ddtheta=np.array(self.a),
            q=qn,
            pointing_error=err,
            status=kind,
            goal=np.array(p),
            goal_error=0.0,
        )

    def _goal_motion(self, goal, step: float):
        """The goal's velocity and acceleration ``(gv, ga)`` on its branch.

        The derivatives at the goal of the quadratic through it and the two previous goals (one
        previous: the difference quotient, ga None), within v_max, a_max and the speed that can
        still stop before a position limit; ``([0, 0], None)`` on a new branch (a jump above
        :data:`BRANCH_FACTOR` v_max x tick).
        """
        h = self._hist
        if not self._continues(goal, step):
            return [0.0, 0.0], None
        g1 = h[0]
        if len(h) == 1:
            gv = [(goal[j] - g1[j]) / step for j in range(2)]
            ga = None
        else:
            g2 = h[1]
            gv = [(3.0 * goal[j] - 4.0 * g1[j] + g2[j]) / (2.0 * step) for j in range(2)]
            ga = [(goal[j] - 2.0 * g1[j] + g2[j]) / (step * step) for j in range(2)]
        gv = [max(-self._vmax[j], min(self._vmax[j], gv[j])) for j in range(2)]
        capped = self._stoppable(goal, gv)
        if ga is not None:
            ga = None if (capped != gv or self._near_limit(goal, capped, ga)) else self._feasible_acc(capped, ga)
        return capped, ga

    def _feasible_acc(self, gv, ga) -> list[float]:
        """``ga`` [rad/s^2] within a_max and within ``sqrt(2 j_max (v_max - |gv|))``.

        A goal state ``(gv, ga)`` ruckig can arrive in (arriving decelerating at ``|ga|`` from
        ``|gv|``, the speed just before was ``|gv| + ga^2 / (2 j_max)``; bounded on either side, as
        the offline stretches check it), less :data:`GOAL_MARGIN` of v_max.  Units: rad/s, rad/s^2.
        """
        out = []
        for j in range(2):
            room = self._vmax[j] * (1.0 - GOAL_MARGIN) - abs(gv[j])
            cap = min(self._amax[j], math.sqrt(2.0 * self._jmax[j] * room) if room > 0.0 else 0.0)
            out.append(max(-cap, min(cap, ga[j])))
        return out

    def _continues(self, goal, step: float) -> bool:
        """True when ``goal`` continues the previous goal's branch (moved <= BRANCH_FACTOR v_max tick).

        :data:`BRANCH_FACTOR` x v_max x tick is the largest move of a continued branch.
        """
        if not self._hist:
            return False
        g1 = self._hist[0]
        return (
            abs(goal[0] - g1[0]) <= BRANCH_FACTOR * self._vmax[0] * step
            and abs(goal[1] - g1[1]) <= BRANCH_FACTOR * self._vmax[1] * step
        )

    def _near_limit(self, goal, gv, ga) -> bool:
        """True when a goal moving at ``gv``, accelerating at ``ga``, is near a position limit.

        Near: within twice its stopping distance (the goal then gets no acceleration).
        """
        if self._free:
            return False
        for j in range(2):
            room = min(self._hi[j] - goal[j], goal[j] - self._lo[j])
            if math.isfinite(room):
                fast = abs(gv[j]) + abs(ga[j]) * self._amax[j] / self._jmax[j]
                if room < 2.0 * stop_distance(fast, self._amax[j], self._jmax[j]):
                    return True
        return False

    def _stoppable(self, goal, gv) -> list[float]:
        """``gv`` [rad/s] within the speed from which each joint stops before its limit from ``goal``."""
        if self._free:
            return gv
        out = list(gv)
        for j in range(2):
            g = out[j]
            room = (self._hi[j] - goal[j]) if g > 0 else (goal[j] - self._lo[j])
            if math.isfinite(room):
                cap = STOP_MARGIN * stop_velocity(room, self._amax[j], self._jmax[j])
                out[j] = max(-cap, min(cap, g))
        return out

    def _soonest(self, sols: list, step: float):
        """The wrap of ``sols`` of smallest ruckig duration, its goal velocity and the step towards it.

        ``sols`` is ``[[t1, t2], ...]``; ``None`` when no wrap lies within the limits.

        Candidates are visited by the lower bound ``max_j |g_j - p_j| / v_max_j`` of their
        duration; the first one's step (reaching it at the tick's end or later) bounds the
        others', and only those below the bound are timed.  A continuous joint's wraps other
        than the nearest one are at least pi away: they are added only when the best
        duration found is not below ``pi / v_max``.
        """
        goals = self._near_wraps(sols) if self._free else wraps(sols, self.p, self.limits, nearest=True)
        if not goals:
            return None
        found = self._soonest_of(goals, step)
        if found[2][3] >= self._far:
            found = self._soonest_of(wraps(sols, self.p, self.limits), step)
        return found

    def _near_wraps(self, sols: list) -> list:
        """:func:`wraps` with ``nearest`` for two continuous joints: each angle nearest the current."""
        p0, p1 = self.p
        tp = TWO_PI
        return [[x + tp * round((p0 - x) / tp), y + tp * round((p1 - y) / tp)] for x, y in sols]

    def _soonest_of(self, goals: list, step: float):
        """:meth:`_soonest` over the candidates ``goals``: ``(goal, goal velocity, step)``.

        Tracking (the nearest candidate by the lower bound reachable within the tick): its
        step, unless a rival's ruckig duration is shorter.  Slewing: every candidate's
        intercept time (:meth:`_intercept_time`: the goals move), the soonest one's plan.
        """
        p, v, a, gen = self.p, self.v, self.a, self._gen
        iv0, iv1 = 1.0 / self._vmax[0], 1.0 / self._vmax[1]
        p0, p1 = p
        lbs = [max(abs(g[0] - p0) * iv0, abs(g[1] - p1) * iv1) for g in goals]
        order = sorted(range(len(goals)), key=lbs.__getitem__)
        first = order[0]
        gv, ga = self._goal_motion(goals[first], step)
        stepped = gen.step(p, v, a, goals[first], gv, step, goal_a=ga)
        if stepped[3] > step * (1.0 + 1e-12):
            return self._soonest_moving(goals, step)
        rivals = [i for i in order[1:] if lbs[i] < stepped[3]]
        if not rivals:
            return goals[first], gv, stepped
        best, best_d, best_m = first, gen.duration(p, v, a, goals[first], gv), (gv, ga)
        for i in rivals:
            if lbs[i] >= best_d:
                continue
            m = self._goal_motion(goals[i], step)
            d = gen.duration(p, v, a, goals[i], m[0])
            if d < best_d:
                best, best_d, best_m = i, d, m
        if best != first:
            stepped = gen.step(p, v, a, goals[best], best_m[0], step, goal_a=best_m[1])
        return goals[best], best_m[0], stepped

    def _soonest_moving(self, goals: list, step: float):
        """The candidate of the earliest intercept, and the step of its intercept plan."""
        best = None
        for g in goals:
            gv, ga = self._goal_motion(g, step)
            tau, plan = self._intercept_time(g, gv, ga, step)
            if best is None or tau < best[0]:
                best = (tau, g, gv, plan)
        assert best is not None
        tau, g, gv, plan = best
        if math.isinf(tau):  # beyond the horizon: towards where the goal is now
            return g, gv, self._gen.step(self.p, self.v, self.a, g, gv, step)
        gt, w, wa = plan
        return g, gv, self._gen.step(self.p, self.v, self.a, gt, w, step, arrive=tau, goal_a=wa)

    def _intercept_time(self, goal, gv, ga, step: float):
        """When a goal moving at ``gv``, accelerating at ``ga`` can be reached.

        Returns ``(tau, (g(tau), its velocity, its acceleration))``; ``ga`` None means 0.

        The goal at time tau after the previous tick is ``g(tau) = goal + gv d + ga d^2 / 2``,
        ``d = tau - tick`` (within the limits; velocity ``gv + ga d`` within v_max and the
        stopping speed); tau is the smallest time whose time-optimal duration to that state is at
        most tau (doubling, then :data:`INTERCEPT_ROUNDS` bisections; ``inf`` beyond
        :data:`INTERCEPT_HORIZON` s).  A goal at rest: its duration.
        """
        p, v, a, gen = self.p, self.v, self.a, self._gen
        if not (gv[0] or gv[1]):
            return max(step, gen.duration(p, v, a, goal, gv)), (goal, gv, None)
        lo, hi, vm = self._lo, self._hi, self._vmax
        acc = ga or [0.0, 0.0]

        def at(tau):
            d = tau - step
            g = [min(max(goal[j] + (gv[j] + 0.5 * acc[j] * d) * d, lo[j]), hi[j]) for j in range(2)]
            w = [max(-vm[j], min(vm[j], gv[j] + acc[j] * d)) for j in range(2)]
            w2 = self._stoppable(g, w)
            wa = None if (ga is None or w2 != w or self._near_limit(g, w2, acc)) else self._feasible_acc(w2, acc)
            return g, w2, wa

        def reached(tau):
            g, w, wa = at(tau)
            gen.step(p, v, a, g, w, step, arrive=tau, goal_a=wa)
            return gen.last_duration <= tau * (1.0 + 1e-12)

        t_lo, t_hi = step, 2.0 * step
        while not reached(t_hi):
            t_lo, t_hi = t_hi, 2.0 * t_hi
            if t_hi > INTERCEPT_HORIZON:
                return math.inf, None
        for _ in range(INTERCEPT_ROUNDS):
            mid = 0.5 * (t_lo + t_hi)
            if reached(mid):
                t_hi = mid
            else:
                t_lo = mid
        return t_hi, at(t_hi)

    def _best(self, lines: Lines, T: np.ndarray, on_axis: bool) -> tuple[list[float], float]:
        """The in-limit pose of smallest pointing error (theta1 kept on the pan axis).

        Wrapped nearest the current angles on continuous joints.
        """
        box = self._box.copy()
        if on_axis:
            box[0] = (self.p[0], self.p[0])
        th, err = lines.best(T, box)
        goal = th.tolist()
        for j in range(2):
            if self.limits.continuous[j]:
                goal[j] += TWO_PI * round((self.p[j] - goal[j]) / TWO_PI)
        return goal, err

    def _checked(self, p, v, a, goal, step: float):
        """The stepped state if it lies within the position limits and can still stop there.

        Else the state after a tick of the shortest stop from the current one.

        The invariant: every accepted state can stop within the limits (the start at rest
        can), so the stop is always available.  "Can stop" is checked by the stop's own
        trajectory (ruckig, velocity control to 0) unless the joint is farther from its limits
        than its stopping distance at full speed.

        Raises:
            SolverError: a sample outside the limits even so (none is known).
        """
        lo, hi = self._lo, self._hi
        if self._bounded and not self._can_stop(p, v, a):
            p, v, a, _ = self._gen.brake(self.p, self.v, self.a, step)
        for j in range(2):
            if not (lo[j] - LIMIT_SLACK <= p[j] <= hi[j] + LIMIT_SLACK):
                raise SolverError(
                    f"joint {j + 1} would leave its position limits [{lo[j]}, "
                    f"{hi[j]}] at {p[j]} rad (velocity {self.v[j]} rad/s)"
                )
            p[j] = min(max(p[j], lo[j]), hi[j])
        return p, v, a

    def _can_stop(self, p, v, a) -> bool:
        """True when the state ``(p, v, a)`` lies within the limits and can stop within them."""
        lo, hi = self._lo, self._hi
        near = False
        for j in range(2):
            if not (lo[j] <= p[j] <= hi[j]):
                return False
            if min(p[j] - lo[j], hi[j] - p[j]) <= self._stop_full[j]:
                near = True
        if not near:
            return True
        self._gen.brake(p, v, a, 0.0)
        ext = self._gen.extrema()
        return all(ext[j][0] >= lo[j] - LIMIT_SLACK and ext[j][1] <= hi[j] + LIMIT_SLACK for j in range(2))


def _target(target) -> np.ndarray:
    """The target as a finite ``(3,)`` float array (a float64 (3,) array costs one check)."""
    if type(target) is np.ndarray and target.dtype == np.float64 and target.shape == (3,):
        x, y, z = target.tolist()
        if abs(x) <= MAX_TARGET_COORD and abs(y) <= MAX_TARGET_COORD and abs(z) <= MAX_TARGET_COORD:
            return target
    return check_targets(np.asarray(target).reshape(1, 3) if np.size(target) == 3 else target)[0]
