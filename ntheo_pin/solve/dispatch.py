"""``aim``: one entry point for the two aiming methods (exact, the default; the paper's linear).

The options follow the aiming contract of :mod:`ntheo_pin.solve.options`
(the same as the URDF chain's ``ChainAimer.aim``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..core.instrument import Instrument
from ..core.types import ArrayLike, Backend, FaceOrAll, FaceRule, Method
from ..errors import SolverError
from .exact import aim_exact
from .linear import aim_linear
from .options import METHODS, check_aim_options
from .result import RESIDUAL_TOL, SINGULAR_TOL, AimResult, check_targets

__all__ = ["aim", "METHODS"]


def aim(
    theo: Instrument,
    targets: ArrayLike,
    face: FaceOrAll = 1,
    method: Method | None = None,
    *,
    face_rule: FaceRule = "strict",
    theta1_hint: float | ArrayLike | None = None,
    residual_tol: float = RESIDUAL_TOL,
    singular_tol: float = SINGULAR_TOL,
    backend: Backend = "auto",
    threads: int | None = None,
    step_tol: float | None = None,
    max_iter: int | None = None,
    theta0: ArrayLike | None = None,
    diagnose: bool | None = None,
) -> AimResult:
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
        residual_tol: A line is accepted when the target's distance from it is at most
            ``residual_tol * max(|range|, size)`` [relative] (both methods).
        singular_tol: Axis distance below which a target is on the vertical axis [relative].
        backend: ``"auto"`` (the compiled kernels), ``"numba"`` or ``"numpy"`` (the numpy
            implementation of the same algorithm: no compiled code is loaded).
        threads: Threads of the compiled kernels (None: every core).
        step_tol: Linear method only: stop when the step is below this [rad]
            (default :data:`~ntheo_pin.solve.result.STEP_TOL`).
        max_iter: Linear method only: iteration cap (default :data:`~ntheo_pin.solve.result.MAX_ITER`).
        theta0: Linear method only: ``(N, 2)`` start angles [rad] (default the orthogonal estimate, eq. 14).
        diagnose: Linear method only: name the cause of each failed row (default True).

    Returns:
        :class:`AimResult`.

    Raises:
        SolverError: a bad option (:func:`~ntheo_pin.solve.options.check_aim_options`;
            a linear-only option with the exact method), or as the method.
    """
    chosen = check_aim_options(face, method, face_rule)
    kw: dict[str, Any] = {
        "residual_tol": residual_tol,
        "singular_tol": singular_tol,
        "backend": backend,
        "threads": threads,
    }
    linear_only = {"step_tol": step_tol, "max_iter": max_iter, "theta0": theta0, "diagnose": diagnose}
    given = [k for k, v in linear_only.items() if v is not None]
    if chosen == "exact" and given:
        raise SolverError(f"{given[0]} is an option of method='linear' only")
    kw.update({k: linear_only[k] for k in given})
    solver: Callable[..., AimResult] = aim_exact if chosen == "exact" else aim_linear
    res = solver(theo, targets, face=face, theta1_hint=theta1_hint, **kw)
    if face_rule == "prefer" and face != "all":
        _other_face_rows(theo, solver, targets, int(face), theta1_hint, kw, res)
    return res


#: Rows the other face may improve under ``face_rule="prefer"``.
_RETRY = ("unreachable", "out_of_limits")


def _other_face_rows(theo, solver, targets, face: int, theta1_hint, kw: dict, res: AimResult) -> None:
    """``face_rule="prefer"``, in place.

    Rows without an in-limit solution on ``face`` take the other face's row where that is ``ok``, or
    ``out_of_limits`` where ``face`` was unreachable.
    """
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
    for name in (
        "theta",
        "residual",
        "range",
        "iterations",
        "status",
        "face",
        "axis_distance",
        "targets",
        "pointing_error",
    ):
        getattr(res, name)[dst] = getattr(alt, name)[src]
    for key, col in res.extra.items():
        other = alt.extra.get(key)
        if isinstance(col, np.ndarray) and col.shape[:1] == (n,) and isinstance(other, np.ndarray):
            col[dst] = other[src]
