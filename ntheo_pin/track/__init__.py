"""Tracking: follow moving targets and trace paths within joint limits.

The path of one call:

* :class:`~ntheo_pin.track.tracker.Tracker` (online): per tick
  :class:`~ntheo_pin.track.solutions.Lines` (the exact solver's front solutions,
  the pan-axis case, 2 pi wraps) -> the candidate reachable soonest -> one step of
  :class:`~ntheo_pin.track.motion.JerkLimited` (our adapter over ruckig);
* :func:`~ntheo_pin.track.offline.track` (offline): the same samples as those ticks
  over given times and targets, the targets solved in one batch, stretches on
  the target taken in whole arrays, into a
  :class:`~ntheo_pin.track.offline.Trajectory`;
* :func:`~ntheo_pin.track.trace.trace` (offline): a polyline sampled densely,
  one continuous branch of exact solutions, time-parameterized by
  :func:`~ntheo_pin.track.timing.parameterize` (our adapter over toppra).

Limits: :mod:`ntheo_pin.track.limits`.
"""

from .limits import MotionLimits, motion_limits
from .offline import TRAJECTORY_COLUMNS, Trajectory, track
from .trace import trace
from .tracker import TRACK_STATUSES, Tracker, TrackState

__all__ = [
    "Tracker",
    "TrackState",
    "Trajectory",
    "track",
    "trace",
    "MotionLimits",
    "motion_limits",
    "TRACK_STATUSES",
    "TRAJECTORY_COLUMNS",
]
