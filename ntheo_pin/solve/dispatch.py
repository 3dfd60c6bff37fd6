"""``aim``: one entry point for the two aiming methods (exact, the default; the paper's linear)."""

from __future__ import annotations

import numpy as np

from ..errors import SolverError
from .exact import aim_exact, check_face
from .linear import aim_linear
from .result import AimResult

__all__ = ["aim", "METHODS"]

#: Aiming methods; the first is the default.
METHODS = ("exact", "linear")


def aim(theo, targets: np.ndarray, face: int | str = 1, method: str | None = None, *,
        theta1_hint: float | np.ndarray | None = None, **kw) -> AimResult:
    """Aim the instrument at targets.

    Args:
        theo: Instrument.
        targets: ``(N, 3)`` target points [instrument unit], base frame.
        face: 1, 2, or ``"all"`` (every front solution; exact method only).
        method: ``"exact"`` (closed-form all-branch solver, :mod:`ntheo_pin.solve.exact`;
            the default, also for ``None``) or ``"linear"`` (the paper's model,
            :func:`aim_linear`).
        theta1_hint: theta1 [rad] for targets on the vertical axis, where every
            theta1 is a solution or none is: a number or ``(N,)``; default 0
            (:mod:`ntheo_pin.solve.axis`).
        **kw: Tolerances passed to the method.

    Returns:
        :class:`AimResult`.
    """
    if method is None:
        method = "exact"
    if method == "linear":
        if face == "all":
            raise SolverError("face='all' needs method='exact'")
        check_face(face, (1, 2))  # so that True or 1.0 are refused, not turned into 1
        return aim_linear(theo, targets, face=int(face), theta1_hint=theta1_hint, **kw)
    if method == "exact":
        return aim_exact(theo, targets, face=face, theta1_hint=theta1_hint, **kw)
    raise SolverError(f"unknown method {method!r}; use 'linear' or 'exact'")
