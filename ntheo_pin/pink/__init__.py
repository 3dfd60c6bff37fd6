"""Whole-body gaze with pink (pip ``pin-pink``): a look-at task and a solver around it.

- :class:`~ntheo_pin.pink.look_at.LookAtTask`: a ``pink.tasks.Task`` pointing an axis of a
  frame at a world point (two error components, roll free), for ``pink.solve_ik`` beside any
  other task and limit.
- :class:`~ntheo_pin.pink.gaze.GazeSolver`: the chosen joints of a robot (the others fixed)
  iterated with pink to a pointing tolerance, optionally seeded by the exact pan-tilt answer
  of :meth:`ntheo_pin.robot.chain.ChainAimer.seed`, frames held in place.

Needs the optional extra: ``pip install ntheo_pin[pink]`` (pin-pink and the QP solver daqp).
``import pink`` in these modules is the pink library (absolute imports), not this package.
"""

from __future__ import annotations

try:
    import pink as _pink  # noqa: F401  (the library; checked here for a clear message)
except ImportError as exc:  # pragma: no cover - depends on the installation
    raise ImportError(
        f"ntheo_pin.pink needs the pink library: pip install 'ntheo_pin[pink]' (pin-pink and daqp) ({exc})"
    ) from exc

from .gaze import GazeResult, GazeSolver
from .look_at import LookAtTask

__all__ = ["LookAtTask", "GazeSolver", "GazeResult"]
