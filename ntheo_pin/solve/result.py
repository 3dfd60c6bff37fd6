"""Aiming results and statuses, target validation, limits and the instrument-centred frame.

Statuses (never a silent NaN):

``ok``
    a solution on the requested face: residual <= ``residual_tol`` x
    max(range, instrument size), range k > ``residual_tol`` x size (in front,
    and not at the laser point itself).
``not_converged``
    a solution exists on the requested face (exact diagnosis) but the
    iteration of the linear model did not reach it.
``unreachable``
    no laser line through the target has it in front on the requested face.
``singular``
    not returned by the solvers any more; kept so that files and callers that
    know it still read.  A target within ``singular_tol`` (axis distance /
    distance) of the vertical axis line, where theta1 is free, is solved at a
    hinted theta1 (:mod:`ntheo_pin.solve.axis`): ``ok`` with
    ``extra["theta1_free"]``, else ``unreachable`` / ``out_of_limits`` with
    the best pointing.
``out_of_limits``
    no solution of the requested face lies inside ``theo.horizontal_limits``
    (URDF chains: the joint limits).  The row carries the best in-limit
    pointing, face 0, and its ``pointing_error`` (both methods; ``face="all"``:
    one such row for a target without any in-limit solution).

Every row's ``pointing_error`` is the angle of its own angles' beam to the
target (:func:`set_pointing_error`).

Frames: every solver works in the instrument-centred frame (:func:`centred`),
so results do not depend on where the base frame's origin is; targets, ranges
and residuals are reported in the base frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..core.geometry import instrument_centre
from ..core.types import ArrayLike
from ..errors import SolverError

if TYPE_CHECKING:
    from ..core.instrument import Instrument

__all__ = [
    "AimResult",
    "close_range",
    "STATUSES",
    "STEP_TOL",
    "RESIDUAL_TOL",
    "SINGULAR_TOL",
    "MAX_ITER",
    "MAX_TARGET_COORD",
    "BRANCH_TOL",
    "check_targets",
    "first_out_of_range",
    "centred",
    "default_limits",
    "apply_limits",
    "set_pointing_error",
    "pointing_angles",
    "ATAN_LINEAR_MAX",
]

STATUSES = ("ok", "not_converged", "unreachable", "singular", "out_of_limits")

#: Default tolerances (documented in :func:`aim_linear`).
STEP_TOL = 1e-12
RESIDUAL_TOL = 1e-10
SINGULAR_TOL = 1e-9
MAX_ITER = 50
#: Largest accepted target coordinate [instrument unit] (1e9 m in mm): squares of
#: larger ones approach the float range and nothing real is that far.
MAX_TARGET_COORD = 1e12
#: Two solutions farther apart than this [rad] are different branches.
BRANCH_TOL = 1e-6


@dataclass
class AimResult:
    """Result of aiming at N targets (one row per returned solution).

    Attributes:
        theta: ``(M, 2)`` angles [rad]; theta1 wrapped to (-pi, pi], theta2 too
            (or inside ``horizontal_limits`` when these reach beyond (-pi, pi]).
        residual: ``(M,)`` perpendicular distance target-beam [instrument unit].
        range: ``(M,)`` signed distance k along the beam from the moved laser point (eq. 11).
        iterations: ``(M,)`` iterations used (0 for closed-form steps).
        status: ``(M,)`` strings from :data:`STATUSES`.
        face: ``(M,)`` 1 or 2 by the general face definition (module docstring,
            :func:`face_of`; for the usual instrument 1 is theta2 in (0, pi)),
            0 if the row has no solution (``unreachable``; ``out_of_limits``,
            whose row carries the best in-limit pointing).
        index: ``(M,)`` index of the target each row belongs to.
        axis_distance: ``(M,)`` distance of the target from the vertical axis line
            [instrument unit] (theta1 is undefined at 0; its sensitivity to target
            errors grows as 1 / axis_distance).
        targets: ``(M, 3)`` the target of each row [instrument unit].
        method: ``"exact"`` (the default method) or ``"linear"``.
        extra: Method-specific arrays and values.
        pointing_error: ``(M,)`` angle [rad] between the row's ray and the
            direction from the ray's origin to the target,
            ``atan2(residual, range)`` of the row's angles (rounding on ``ok``
            rows; on ``out_of_limits`` rows that of the best in-limit angles,
            :mod:`ntheo_pin.solve.limits`).  Default zeros (set by the solvers).
        q: ``(M, nq)`` Pinocchio configurations of the rows (URDF chains), else None.
    """

    theta: np.ndarray
    residual: np.ndarray
    range: np.ndarray
    iterations: np.ndarray
    status: np.ndarray
    face: np.ndarray
    index: np.ndarray
    axis_distance: np.ndarray
    targets: np.ndarray
    method: str = "exact"
    extra: dict = field(default_factory=dict)
    pointing_error: np.ndarray | None = None
    q: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.pointing_error is None:
            self.pointing_error = np.zeros(len(self.status))

    @property
    def ok(self) -> np.ndarray:
        """``(M,)`` boolean mask of rows with status ``ok``."""
        return self.status == "ok"

    def __len__(self) -> int:
        return int(self.theta.shape[0])

    def counts(self) -> dict:
        """Number of rows per status."""
        return {s: int(np.count_nonzero(self.status == s)) for s in STATUSES if np.any(self.status == s)}


def check_targets(targets: ArrayLike) -> np.ndarray:
    """Validate targets: real numbers, finite, shape ``(N, 3)`` (a single ``(3,)`` is promoted).

    Only real numbers (numpy kinds ``i``, ``u``, ``f``) are accepted: complex
    values (whose imaginary part numpy would drop with a warning), booleans,
    strings and objects are refused.  A float64 array costs two reductions
    (microseconds for a few targets): it is returned as is, not copied.

    Returns:
        ``(N, 3)`` float64 [instrument unit].

    Raises:
        SolverError: not real numbers, wrong shape, non-finite values or
            coordinates beyond :data:`MAX_TARGET_COORD` (index given).
    """
    if type(targets) is np.ndarray and targets.dtype == np.float64:
        T = targets
    else:
        try:
            T = np.asarray(targets)
        except (ValueError, TypeError) as exc:  # ragged nested lists
            raise SolverError(f"targets must be an (N, 3) array of real numbers: {exc}") from None
        if T.dtype.kind not in "iuf":
            raise SolverError(
                f"targets must be real numbers, got dtype {T.dtype}"
                + (" (complex values are refused, not truncated)" if T.dtype.kind == "c" else "")
            )
        T = T.astype(np.float64, copy=False)
    if T.ndim == 1:
        T = T[None, :]
    if T.ndim != 2 or T.shape[1] != 3:
        raise SolverError(f"targets must have shape (N, 3), got {np.shape(targets)}")
    bad = first_out_of_range(T)
    if bad is None:
        return T
    i = bad[0]
    if not np.isfinite(T[i]).all():
        raise SolverError(f"target {i} is not finite: {T[i]}")
    raise SolverError(f"target {i} is out of range (|coordinate| <= {MAX_TARGET_COORD:g} instrument units): {T[i]}")


def first_out_of_range(T: np.ndarray) -> tuple[int, int] | None:
    """``(row, column)`` of the first unusable coordinate of ``T`` (N, 3), or None.

    Unusable: NaN, infinite or beyond :data:`MAX_TARGET_COORD`.

    The usual all-good case costs two reductions (NaN fails the comparison).
    """
    if T.size == 0:
        return None
    if T.size <= 96:  # small calls: a Python loop costs less than two reductions (NaN fails it)
        if all(-MAX_TARGET_COORD <= x <= MAX_TARGET_COORD for x in T.ravel().tolist()):
            return None
    elif T.min() >= -MAX_TARGET_COORD and T.max() <= MAX_TARGET_COORD:
        return None
    i, j = np.argwhere(~(np.abs(T) <= MAX_TARGET_COORD))[0]
    return int(i), int(j)


def centred(theo: Instrument) -> tuple[Instrument, np.ndarray]:
    """The instrument in its centred frame: ``(theo_c, C)``, points moved by ``-C``.

    ``C = instrument_centre(theo)`` (3,) [instrument unit]; a target T of the
    base frame is ``T - C`` in the centred frame, angles are the same in both
    (rotations about lines commute with the translation).  Directions, unit,
    name and limits are unchanged.
    """
    C = instrument_centre(theo)
    if not C.any():
        return theo, C
    return theo.moved(-C), C


def default_limits(theo: Instrument) -> bool:
    """True when ``theo.horizontal_limits`` admit every wrapped theta2 (no limit in effect)."""
    lo, hi = theo.horizontal_limits
    return lo <= -math.pi and hi >= math.pi


def apply_limits(theo: Instrument, res: AimResult) -> AimResult:
    """Respect ``theo.horizontal_limits`` (lo, hi) [rad] on ``ok`` rows, in place.

    A row whose theta2 has a representative ``theta2 + 2 pi j`` in [lo, hi]
    keeps status ``ok`` and gets the smallest such value; other ``ok`` rows get
    ``out_of_limits`` (theta, residual, range and face of the solution kept here;
    the solvers then give them the best in-limit pointing and face 0,
    :func:`ntheo_pin.solve.limits.best_effort_rows`).
    The default limits (-pi, pi) contain every wrapped theta2: nothing changes.
    """
    if default_limits(theo):
        return res
    lo, hi = (float(x) for x in theo.horizontal_limits)
    ok = np.flatnonzero(res.status == "ok")
    t2 = res.theta[ok, 1]
    rep = t2 + 2.0 * np.pi * np.ceil((lo - t2) / (2.0 * np.pi))
    rep = np.where(rep < lo, rep + 2.0 * np.pi, rep)  # rounding of the ceil
    inside = rep <= hi
    res.theta[ok[inside], 1] = rep[inside]
    st = res.status.copy()
    st[ok[~inside]] = "out_of_limits"
    res.status = st
    return res


#: Below this ratio residual / range, atan2(residual, range) = residual / range to rounding
#: (the next term of the series, ratio^3 / 3, is below half an ulp of the ratio).
ATAN_LINEAR_MAX = 1e-8


def pointing_angles(residual: np.ndarray, rng: np.ndarray) -> np.ndarray:
    """``atan2(residual, range)`` [rad] of ``(M,)`` rows.

    The angle between a beam and the direction from its origin to the target, when
    ``residual = |(T - P) x V|`` and ``range = (T - P) . V`` (V unit), in [0, pi]; 0 only where the
    beam passes through the target in front.  Computed as ``residual / range`` where that ratio is
    below :data:`ATAN_LINEAR_MAX` and the range positive (equal to rounding; the usual hit rows),
    else by ``atan2``.
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        out = residual / rng
    near = (out < ATAN_LINEAR_MAX) & (rng > 0)
    if not near.all():
        far = ~near
        out[far] = np.arctan2(residual[far], rng[far])
    return out


def close_range(theo: Instrument, res: AimResult) -> AimResult:
    """Angles of exactly -pi (``atan2(-0.0, x < 0)``) made pi, in place.

    Theta1 always, theta2 without limits, so the angles lie in (-pi, pi] (:class:`AimResult`).
    """
    for j in (0, 1) if default_limits(theo) else (0,):
        col = res.theta[:, j]
        col[col == -math.pi] = math.pi
    return res


def set_pointing_error(res: AimResult) -> AimResult:
    """``res.pointing_error = atan2(residual, range)`` (:func:`pointing_angles`), in place, on every row.

    From the residual and range of the returned angles' forward kinematics.
    """
    res.pointing_error = pointing_angles(res.residual, res.range)
    return res
