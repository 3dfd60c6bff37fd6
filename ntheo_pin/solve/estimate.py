"""The initial estimate of eq. 14: the orthogonal, zero-offset aim (Paden-Kahan subproblem 2)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..core.geometry import direction_solution, instrument_centre
from ..core.kinematics import wrap_angle

if TYPE_CHECKING:
    from ..core.instrument import Instrument

__all__ = ["orthogonal_estimate"]


def orthogonal_estimate(theo: Instrument, targets: np.ndarray, face: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Initial estimate theta0 by the orthogonal, zero-offset approximation (eq. 14).

    Treats the three axes as lines through one centre C (:func:`instrument_centre`)
    and solves ``R1(theta1) R2(theta2) VL = u``, ``u = unit(T - C)`` exactly
    (Paden-Kahan subproblem 2, :func:`ntheo_pin.core.geometry.direction_solution`,
    whose two branches are the two faces of the general face definition,
    :func:`ntheo_pin.core.kinematics.face_of`).

    Args:
        theo: Instrument.
        targets: ``(N, 3)`` [instrument unit], base frame.
        face: 1 or 2 (general face definition, :func:`face_of`).

    Returns:
        ``(theta0 (N, 2), exact (N,) bool)`` [rad], finite: ``exact`` is False
        where no direction solution exists (g^2 < 0 was clamped to 0).
    """
    T = np.asarray(targets, dtype=float)
    w1, w2, vl = theo.vertical.direction, theo.horizontal.direction, theo.laser.direction
    u = T - instrument_centre(theo)
    n = np.linalg.norm(u, axis=-1)
    n = np.where(n > 0, n, 1.0)
    u = u / n[..., None]
    t1, t2, exact = direction_solution(w1, w2, vl, u, -1.0 if face == 1 else 1.0)
    th = np.stack([wrap_angle(t1), wrap_angle(t2)], axis=-1)
    return np.where(np.isfinite(th), th, 0.0), exact
