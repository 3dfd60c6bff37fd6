"""Our one adapter over toppra.

The time-optimal speed along a joint path under velocity and acceleration limits and a cap on the
speed of the path parameter.

TOPP-RA (``pip install toppra``; Pham and Pham, "A new approach to time-optimal path
parameterization based on reachability analysis", IEEE T-RO 2018) finds, for a
geometric path ``theta(s)``, ``s in [0, S]``, the fastest ``s(t)`` with
``|theta_j'(s) sdot| <= v_j`` and ``|theta_j'(s) sddot + theta_j''(s) sdot^2| <= a_j``
at its grid points.  The spot-speed cap ``sdot <= c`` (s is the arc length of the
traced path) is one more "joint" of the path, ``s`` itself, with velocity limit c and
no acceleration limit.  The path starts and ends at rest.

Units: s [path length unit], theta [rad], t [s].
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import SolverError

__all__ = ["parameterize", "Timing", "FREE_ACCELERATION", "GRID_POINTS"]

#: Acceleration limit of the path coordinate [1/s, times its speed cap]: none in effect.
FREE_ACCELERATION = 1e3
#: Grid points of one path (toppra's constraints hold on them).
GRID_POINTS = 1000


class Timing:
    """The time parameterization of one path: ``s(t)``, ``sdot(t)``, ``sddot(t)`` and the joint path.

    Attributes:
        duration: [s].
        S: the path length [unit]; :meth:`path` the joint path ``theta(s)`` and its derivatives.
    """

    def __init__(self, traj: Any, path: Any, S: float) -> None:
        self._traj, self._path, self.S = traj, path, S
        self.duration = float(traj.duration)

    def at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(s, sdot, sddot)`` each ``(n,)`` at times ``t (n,)`` in ``[0, duration]``."""
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        S = self.S
        s = np.clip(self._traj(t)[:, 2], 0.0, 1.0) * S
        return s, self._traj(t, 1)[:, 2] * S, self._traj(t, 2)[:, 2] * S

    def path(self, s: np.ndarray, order: int = 0) -> np.ndarray:
        """The joint path's ``order``-th derivative with respect to s at ``s (n,)``: ``(n, 2)``."""
        return self._path(np.asarray(s, dtype=float) / self.S, order)[:, :2] / self.S**order


def parameterize(
    s: np.ndarray, theta: np.ndarray, v_max: np.ndarray, a_max: np.ndarray, speed: float, grid: int = GRID_POINTS
) -> Timing:
    """Time-optimal ``s(t)`` along the joint path through ``(s (n,), theta (n, 2))``, from and to rest.

    Args:
        s: increasing path parameter (arc length) [unit], from 0.
        theta: ``(n, 2)`` joint angles at s [rad] (one continuous branch).
        v_max, a_max: ``(2,)`` [rad/s], [rad/s^2].
        speed: cap on ``sdot`` [unit/s].
        grid: number of toppra grid points.

    Raises:
        SolverError: toppra missing, or no parameterization found.
    """
    try:
        import toppra
        import toppra.algorithm as algo
        import toppra.constraint as constraint
    except ImportError:
        raise SolverError("trace needs toppra: pip install toppra (extra 'track')") from None
    toppra.setup_logging("WARNING")
    S = float(s[-1])
    sigma = s / S  # toppra's parameter in [0, 1]: a well-scaled problem
    way = np.column_stack([theta, sigma])
    path = toppra.SplineInterpolator(sigma, way)
    cap = speed / S
    vlim = np.array([[-v_max[0], v_max[0]], [-v_max[1], v_max[1]], [-cap, cap]])
    free = FREE_ACCELERATION * cap
    alim = np.array([[-a_max[0], a_max[0]], [-a_max[1], a_max[1]], [-free, free]])
    cons = [constraint.JointVelocityConstraint(vlim), constraint.JointAccelerationConstraint(alim)]
    inst = algo.TOPPRA(cons, path, gridpoints=np.linspace(0.0, 1.0, grid), parametrizer="ParametrizeConstAccel")
    traj = inst.compute_trajectory(0.0, 0.0)
    if traj is None:
        raise SolverError("toppra found no time parameterization of the path")
    return Timing(traj, path, S)
