"""Our one adapter over ruckig: jerk-limited time-optimal steps of the two head joints.

Ruckig (``pip install ruckig``; Berscheid and Kroeger, "Jerk-limited real-time
trajectory generation with arbitrary target states", RSS 2021) computes, from
a current state (position, velocity, acceleration per joint) to a target
state (position, velocity, acceleration 0), the time-optimal trajectory within
``|v| <= v_max``, ``|a| <= a_max``, ``|j| <= j_max``, both joints synchronised
to end together.  Two uses here:

* :meth:`JerkLimited.duration`: the time of that trajectory (how soon a goal
  is reachable: the tracker's choice among candidate solutions);
* :meth:`JerkLimited.step`: the state after ``dt`` along the trajectory to a
  goal that is not reached before ``dt`` (ruckig's ``minimum_duration``): a
  goal reachable within ``dt`` is reached exactly at ``dt``.

Position limits are ours (the open-source ruckig does not keep them): the
goal lies within the limits, its velocity lets the joint stop before a
limit (:func:`ntheo_pin.track.limits.stop_distance`), and the step is
checked on the returned sample.  A target state ruckig refuses (its check: a
goal velocity or acceleration it cannot arrive with; the tracker's goals
respect these, so none is known) falls back to the goal with acceleration 0,
then at rest, then the shortest stop: every returned state stays within
v_max, a_max and j_max.  Units: rad, rad/s, rad/s^2, rad/s^3.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..errors import SolverError
from .limits import MotionLimits

__all__ = ["JerkLimited", "ARRIVAL_TOL", "FALLBACKS"]

_ZERO = [0.0, 0.0]
#: Largest distance [rad] of ruckig's final sample from the goal taken as the goal itself
#: (ruckig reaches a target to about 1e-9 rad; the tracker's "on target" needs 1e-9 rad of pointing).
ARRIVAL_TOL = 1e-7
#: What a plan fell back to where ruckig refused the target state (:attr:`JerkLimited.fallback`):
#: the goal with acceleration 0, the goal at rest, the shortest stop (:meth:`JerkLimited.step`),
#: no plan at all (:meth:`JerkLimited.duration` then gives inf).
FALLBACKS = ("goal_acceleration", "goal_at_rest", "brake", "no_plan")


class JerkLimited:
    """Time-optimal jerk-limited trajectories of the two joints (ruckig), one object per tracker.

    Raises:
        SolverError: ruckig is not installed (``pip install ruckig``, extra ``track``).
    """

    def __init__(self, limits: MotionLimits) -> None:
        try:
            import ruckig
        except ImportError:
            raise SolverError("tracking needs ruckig: pip install ruckig (extra 'track')") from None
        self._r = ruckig.Ruckig(2)
        self._inp = ruckig.InputParameter(2)
        self._traj = ruckig.Trajectory(2)
        inp = self._inp
        inp.max_velocity = limits.v_max.tolist()
        inp.max_acceleration = limits.a_max.tolist()
        inp.max_jerk = limits.j_max.tolist()
        inp.target_acceleration = [0.0, 0.0]
        self._ok = (ruckig.Result.Working, ruckig.Result.Finished)
        self._error = ruckig.RuckigError
        self._position, self._velocity = ruckig.ControlInterface.Position, ruckig.ControlInterface.Velocity
        #: duration [s] of the last :meth:`step`'s trajectory (inf after a :meth:`brake` fallback)
        self.last_duration = 0.0
        #: None when the last plan reached the requested target state, else one of :data:`FALLBACKS`
        self.fallback: str | None = None

    def _try(self, goal_v, goal_a) -> bool:
        """One ruckig plan to ``(target position, goal_v, goal_a)``; False where ruckig refuses it."""
        inp = self._inp
        inp.target_velocity, inp.target_acceleration = goal_v, goal_a
        try:
            return self._r.calculate(inp, self._traj) in self._ok
        except self._error:  # a target state ruckig finds infeasible (its own check)
            return False

    def _calc(self, p, v, a, goal, goal_v, minimum: float | None, goal_a=None) -> bool:
        """Plan from ``(p, v, a)`` to ``(goal, goal_v, goal_a)``.

        Where ruckig refuses that target state, to it with acceleration 0, then at rest
        (:data:`FALLBACKS`, in :attr:`fallback`).  Returns False when even the goal at rest is
        refused (no plan). The state after every plan is within v_max, a_max and j_max (ruckig's).
        """
        inp = self._inp
        inp.current_position, inp.current_velocity, inp.current_acceleration = p, v, a
        inp.target_position = goal
        inp.minimum_duration = minimum
        tries: list[tuple[list, list, str | None]] = [(goal_v, _ZERO if goal_a is None else goal_a, None)]
        if goal_a is not None and any(goal_a):
            tries.append((goal_v, _ZERO, "goal_acceleration"))
        if any(goal_v):
            tries.append((_ZERO, _ZERO, "goal_at_rest"))
        for gv, ga, fallback in tries:
            if self._try(gv, ga):
                self.fallback = fallback
                return True
        self.fallback = "no_plan"
        return False

    def duration(
        self, p: Sequence[float], v: Sequence[float], a: Sequence[float], goal: Sequence[float], goal_v: Sequence[float]
    ) -> float:
        """Time [s] of the time-optimal trajectory from ``(p, v, a)`` to ``(goal, goal_v, 0)``.

        To the goal at rest where ruckig refuses ``goal_v``; inf where it refuses that too (a
        goal never sooner than another, and :meth:`step` towards it brakes).
        """
        if not self._calc(p, v, a, goal, goal_v, None):
            return math.inf
        return float(self._traj.duration)

    def step(
        self,
        p: Sequence[float],
        v: Sequence[float],
        a: Sequence[float],
        goal: Sequence[float],
        goal_v: Sequence[float],
        dt: float,
        arrive: float | None = None,
        goal_a: Sequence[float] | None = None,
    ) -> tuple[list[float], list[float], list[float], float]:
        """The state ``(p, v, a)`` (lists) after ``dt`` [s] towards the goal, and the trajectory's duration.

        The goal state is ``(goal, goal_v, 0)``; the duration is ``arrive`` (default ``dt``) when the
        goal can be reached then, more when only later (the time-optimal trajectory).
        ``goal_a``: the goal's acceleration (default 0).  Where ruckig refuses the goal's state,
        the goal with acceleration 0, then at rest; where it refuses even that, :meth:`brake`
        (:attr:`fallback` says which).

        Raises:
            SolverError: ruckig plans no stop either (none is known).
        """
        if not self._calc(p, v, a, goal, goal_v, dt if arrive is None else arrive, goal_a):
            q, qd, qdd, duration = self.brake(p, v, a, dt)
            self.fallback = "brake"
            self.last_duration = math.inf  # the goal is not reached on this plan
            return q, qd, qdd, self.last_duration
        q, qd, qdd = self._traj.at_time(dt)
        duration = self.last_duration = float(self._traj.duration)
        if duration <= dt and max(abs(q[0] - goal[0]), abs(q[1] - goal[1])) <= ARRIVAL_TOL:
            # the trajectory ends at the goal: its state, not ruckig's rounding of it (~1e-9 rad)
            gv, ga = self._inp.target_velocity, self._inp.target_acceleration
            return list(goal), [float(gv[0]), float(gv[1])], [float(ga[0]), float(ga[1])], duration
        return list(q), list(qd), list(qdd), duration

    def brake(
        self, p: Sequence[float], v: Sequence[float], a: Sequence[float], dt: float
    ) -> tuple[list[float], list[float], list[float], float]:
        """The state ``(p, v, a)`` after ``dt`` [s] of the shortest stop, and the stop's duration [s].

        The stop is jerk-limited (ruckig's velocity control to 0).

        Raises:
            SolverError: ruckig plans no stop from ``(p, v, a)`` (a state beyond the limits).
        """
        inp = self._inp
        inp.control_interface = self._velocity
        inp.current_position, inp.current_velocity, inp.current_acceleration = p, v, a
        inp.minimum_duration = None
        try:
            ok = self._try(_ZERO, _ZERO)
        finally:
            inp.control_interface = self._position
        if not ok:
            raise SolverError(f"ruckig cannot stop from position {p}, velocity {v}, acceleration {a}")
        q, qd, qdd = self._traj.at_time(dt)
        return list(q), list(qd), list(qdd), float(self._traj.duration)

    def extrema(self) -> np.ndarray:
        """``(2, 2)`` [[min, max] per joint] of the position along the last trajectory [rad]."""
        return np.array([[e.min, e.max] for e in self._traj.position_extrema])
