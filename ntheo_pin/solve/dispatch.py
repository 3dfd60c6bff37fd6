"""``aim``: one entry point for the two aiming methods (exact, the default; the paper's linear).

The options follow the aiming contract of :mod:`ntheo_pin.solve.options`
(the same as the URDF chain's ``ChainAimer.aim``).
"""

from __future__ import annotations

import numpy as np

from .exact import aim_exact
from .linear import aim_linear
from .options import METHODS, check_aim_options
from .result import AimResult, check_targets

__all__ = ["aim", "METHODS"]


def aim(theo, targets: np.ndarray, face: int | str = 1, method: str | None = None, *,
        face_rule: str = "strict", theta1_hint: float | np.ndarray | None = None,
        **kw) -> AimResult:
    """Aim the instrument at targets.

    Args:
        theo: Instrument.
        targets: ``(N, 3)`` target points [instrument unit], base frame.
        face: 1, 2, or ``"all"`` (every front solution; exact method only).
        method: ``"exact"`` (closed-form all-branch solver, :mod:`ntheo_pin.solve.exact`;
            the default, also for ``None``) or ``"linear"`` (the paper's model,
            :func:`aim_linear`).
        face_rule: ``"strict"`` (default: every row on ``face``, else
            ``unreachable`` / ``out_of_limits``) or ``"prefer"`` (where the
            face has no in-limit solution, the other face's is taken; the row's
            ``face`` says which), :mod:`ntheo_pin.solve.options`.
        theta1_hint: theta1 [rad] for targets on the vertical axis, where every
            theta1 is a solution or none is: a number or ``(N,)``; default 0
            (:mod:`ntheo_pin.solve.axis`).
        **kw: Tolerances passed to the method.

    Returns:
        :class:`AimResult`.

    Raises:
        SolverError: a bad option (:func:`~ntheo_pin.solve.options.check_aim_options`),
            or as the method.
    """
    method = check_aim_options(face, method, face_rule)
    solver = aim_exact if method == "exact" else aim_linear
    res = solver(theo, targets, face=face, theta1_hint=theta1_hint, **kw)  # type: ignore[arg-type]
    if face_rule == "prefer" and face != "all":
        _other_face_rows(theo, solver, targets, int(face), theta1_hint, kw, res)
    return res


#: Rows the other face may improve under ``face_rule="prefer"``.
_RETRY = ("unreachable", "out_of_limits")


def _other_face_rows(theo, solver, targets, face: int, theta1_hint, kw: dict, res: AimResult) -> None:
    """``face_rule="prefer"``, in place: rows without an in-limit solution on ``face`` take the
    other face's row where that is ``ok``, or ``out_of_limits`` where ``face`` was unreachable."""
    rows = np.flatnonzero(np.isin(res.status, _RETRY))
    if rows.size == 0:
        return
    T = check_targets(targets)[rows]
    hint = theta1_hint
    if hint is not None and np.ndim(hint) == 1:
        hint = np.asarray(hint, dtype=float)[rows]
    alt = solver(theo, T, face=3 - face, theta1_hint=hint, **kw)
    take = (alt.status == "ok") | ((alt.status == "out_of_limits") & (res.status[rows] == "unreachable"))
    src, dst = np.flatnonzero(take), rows[take]
    n = len(res)
    for name in ("theta", "residual", "range", "iterations", "status", "face", "axis_distance",
                 "targets", "pointing_error"):
        getattr(res, name)[dst] = getattr(alt, name)[src]
    for key, col in res.extra.items():
        other = alt.extra.get(key)
        if isinstance(col, np.ndarray) and col.shape[:1] == (n,) and isinstance(other, np.ndarray):
            col[dst] = other[src]
