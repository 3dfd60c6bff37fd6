"""Joint limits of a tracking motion: position box, continuous joints, velocity, acceleration, jerk.

Units: radians, rad/s, rad/s^2, rad/s^3; index 0 the pan joint (theta1), 1 the tilt (theta2).

Where they come from (:func:`motion_limits`):

* a :class:`~ntheo_pin.robot.chain.ChainAimer`: positions ``aimer.limits``
  (the URDF ``<limit lower upper>``), continuous joints ``aimer.continuous``
  (a URDF ``continuous`` joint, Pinocchio's unbounded revolute), velocity
  Pinocchio's ``model.velocityLimit`` (the URDF ``<limit velocity>``) unless
  ``v_max`` is given; URDF has no acceleration or jerk limit, so ``a_max`` and
  ``j_max`` are required;
* an instrument (:class:`~ntheo_pin.Theodolite` or
  :class:`~ntheo_pin.core.instrument.Instrument`): theta1 continuous, theta2
  within ``horizontal_limits`` (continuous when these are the default
  (-pi, pi), which admit every angle); ``v_max``, ``a_max`` and ``j_max`` are
  all required (an instrument file carries none).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, TypeGuard

import numpy as np

from ..core.instrument import Instrument
from ..errors import SolverError
from ..solve.result import default_limits

if TYPE_CHECKING:
    from ..core.instrument import Instrument
    from ..core.types import ArrayLike
    from ..robot.chain import ChainAimer

    #: What a tracker moves: an instrument or a URDF chain.
    Aimer = Instrument | ChainAimer
    #: A joint limit given by the caller: one number for both joints, two, or None (the aimer's).
    Limit = float | ArrayLike | None

__all__ = ["MotionLimits", "motion_limits", "is_chain", "stop_distance", "stop_velocity", "LIMIT_SLACK"]

#: Relative slack [1] allowed on a returned sample against a limit (rounding of the generator).
LIMIT_SLACK = 1e-9


@dataclass(frozen=True)
class MotionLimits:
    """The limits of both joints.

    Attributes:
        lower, upper: ``(2,)`` position limits [rad] (+-inf for continuous joints).
        continuous: ``(2,)`` bool, joints without position limits (angles taken modulo 2 pi).
        v_max, a_max, j_max: ``(2,)`` positive [rad/s], [rad/s^2], [rad/s^3].
    """

    lower: np.ndarray
    upper: np.ndarray
    continuous: np.ndarray
    v_max: np.ndarray
    a_max: np.ndarray
    j_max: np.ndarray

    def box(self) -> np.ndarray:
        """``(2, 2)`` [[lo1, hi1], [lo2, hi2]] [rad] (infinite for continuous joints)."""
        return np.stack([self.lower, self.upper], axis=1)


def is_chain(aimer: object) -> TypeGuard[ChainAimer]:
    """True for a URDF chain (:class:`~ntheo_pin.robot.chain.ChainAimer`-like: ``posture``, ``joint_ids``)."""
    return hasattr(aimer, "posture") and hasattr(aimer, "joint_ids")


def _per_joint(value, name: str, default=None) -> np.ndarray:
    """``value`` (scalar or two numbers) as a positive finite ``(2,)`` array, or ``default``."""
    if value is None:
        if default is None:
            raise SolverError(f"{name} is required")
        value = default
    try:
        arr = np.broadcast_to(np.asarray(value, dtype=float), (2,)).copy()
    except (TypeError, ValueError):
        raise SolverError(f"{name} must be a number or two numbers (pan, tilt), got {value!r}") from None
    if not (np.all(np.isfinite(arr)) and np.all(arr > 0)):
        raise SolverError(f"{name} must be positive and finite, got {arr.tolist()}")
    return arr


def motion_limits(
    aimer: Aimer, v_max: Limit = None, a_max: Limit = None, j_max: Limit = None, *, jerk: bool = True
) -> MotionLimits:
    """The :class:`MotionLimits` of ``aimer`` with the given overrides (module docstring).

    Args:
        aimer: a ChainAimer or an instrument.
        v_max, a_max, j_max: a number (both joints) or ``(pan, tilt)`` [rad/s, rad/s^2, rad/s^3].
        jerk: False when no jerk limit is used (``trace``): ``j_max`` may be omitted (then inf).

    Raises:
        SolverError: a required limit missing (the message says which and why),
            a limit not positive and finite.
    """
    if is_chain(aimer):
        lo, hi = aimer.limits[:, 0].astype(float), aimer.limits[:, 1].astype(float)
        cont = np.asarray(aimer.continuous, dtype=bool).copy()
        urdf_v = np.array([aimer.model.velocityLimit[i] for i in aimer.idx_v], dtype=float)
        if v_max is None and not (np.all(np.isfinite(urdf_v)) and np.all(urdf_v > 0)):
            raise SolverError(
                f"the URDF gives joints {aimer.joints} no usable velocity limit ({urdf_v.tolist()} rad/s): give v_max"
            )
        for name, value in (("a_max", a_max), ("j_max", j_max if jerk else 1.0)):
            if value is None:
                raise SolverError(
                    f"{name} is required for a URDF chain (URDF joints carry no acceleration or jerk limit)"
                )
        v = _per_joint(v_max, "v_max", urdf_v)
    elif isinstance(aimer, Instrument):
        for name, value in (("v_max", v_max), ("a_max", a_max), ("j_max", j_max if jerk else 1.0)):
            if value is None:
                raise SolverError(
                    f"{name} is required for an instrument (its file carries no velocity, acceleration or jerk limit)"
                )
        free2 = default_limits(aimer)
        h_lo, h_hi = (float(x) for x in aimer.horizontal_limits)
        lo = np.array([-math.inf, -math.inf if free2 else h_lo])
        hi = np.array([math.inf, math.inf if free2 else h_hi])
        cont = np.array([True, free2])
        v = _per_joint(v_max, "v_max")
    else:
        raise SolverError(f"cannot track with {type(aimer).__name__}: give a Theodolite, an Instrument or a ChainAimer")
    j = _per_joint(j_max, "j_max") if (jerk or j_max is not None) else np.full(2, math.inf)
    return MotionLimits(lower=lo, upper=hi, continuous=cont, v_max=v, a_max=_per_joint(a_max, "a_max"), j_max=j)


def stop_distance(v: float, a_max: float, j_max: float) -> float:
    """Shortest distance [rad] to stop from velocity ``v`` at zero acceleration, jerk-limited.

    With ``A = a_max``, ``J = j_max``: for ``|v| >= A^2 / J`` (the acceleration
    reaches A) ``d = |v| (|v| / A + A / J) / 2``, else ``d = |v| sqrt(|v| / J)``.
    """
    v = abs(v)
    if v * j_max >= a_max * a_max:
        return 0.5 * v * (v / a_max + a_max / j_max)
    return v * math.sqrt(v / j_max)


def stop_velocity(d: float, a_max: float, j_max: float) -> float:
    """Largest speed [rad/s] from which :func:`stop_distance` is at most ``d`` [rad] (its inverse)."""
    if d <= 0.0:
        return 0.0
    A, J = a_max, j_max
    v = 0.5 * (-A * A / J + math.sqrt((A * A / J) ** 2 + 8.0 * A * d))
    if v * J >= A * A:
        return v
    return (d * d * J) ** (1.0 / 3.0)
