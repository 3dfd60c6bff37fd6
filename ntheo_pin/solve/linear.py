"""The paper's linear model of aiming (inverse kinematics), eqs. 11-24.

The paper's linear model (section 3, eqs. 11-24, Fig. 6) is implemented by
:func:`aim_linear`:

1. Initial estimate theta0 from the orthogonal approximation (eq. 14), made
   general with Paden-Kahan subproblem 2: the zero-offset direction problem
   ``R1(theta1) R2(theta2) VL = unit(T - C)`` solved exactly, C being the point
   of the horizontal axis nearest the vertical axis.  Its two solutions are the
   two faces.
2. Repeated linear correction ``theta <- theta + (J^T J)^-1 J^T r0`` (eq. 24)
   with J of eq. 22 and ``r0 = (T - P) x V`` (eq. 12), until the applied step is
   below ``step_tol`` (quadratic convergence: the error left is of the order of
   the square of the last step) or ``max_iter`` is reached.

Faces (the general definition, :func:`ntheo_pin.core.kinematics.face_of`): with
``w1`` the vertical axis direction, ``R1 w2`` the horizontal axis direction
after the vertical turn and ``V = R1 R2 VL`` the beam direction, face 1 is
the solution with

    V . ((R1 w2) x w1) > 0,

the beam on the positive side of the plane spanned by the vertical axis and
the moved horizontal axis; face 2 has ``< 0`` (0, on the plane, is neither).
R1 fixes w1, so
``V . ((R1 w2) x w1) = (R2 VL) . (w2 x w1) = A cos(theta2) + B sin(theta2)`` with
the instrument constants ``A = VL . n``, ``B = (w2 x VL) . n``,
``n = w2 x w1``: the face depends on theta2 only, face 1 <=> sin(theta2 + phi) > 0,
``phi = atan2(A, B)``.  For an
instrument whose home beam lies in the plane of the two rotation axes (phi = 0)
this is theta2 in (0, pi); for the paper's Table 1 it is theta2 in
(-0.031 deg, 179.969 deg), which always puts the two solutions near the zenith
on different faces; for a laser horizontal at home (VL perpendicular to w1 and
w2) the home pose is on face 2.  theta1 is wrapped to (-pi, pi], theta2 too
unless ``horizontal_limits`` reach beyond it (then theta2 is the value inside
the limits, see :func:`~ntheo_pin.solve.result.apply_limits`).  A solution must have the target in
front of the laser (range k > 0, eq. 11).

Frames: every solver works in the instrument-centred frame (the base frame
translated so that the point of the horizontal axis nearest the vertical axis
is the origin, :func:`~ntheo_pin.core.geometry.instrument_centre`), so results do not depend on where
the base frame's origin is (an instrument at map coordinates 5e6 m away loses
no digits beyond the rounding of its input); targets, ranges and residuals
are reported unchanged, in the base frame.

Statuses: those of :mod:`ntheo_pin.solve.result` (never a silent NaN).  For
this method, ``not_converged`` means a solution exists on the requested face
(exact diagnosis) but the iteration did not reach it (too many iterations, a
back-solution with k <= 0, or the other face); when the face holds two
solutions, the one nearest the orthogonal estimate counts (as for the exact
method).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..core.kinematics import axis_distance, face_of, forward, lines_params, residual_jacobian, wrap_angle
from ..core.lie import dot
from ..errors import SolverError
from .axis import theta1_hints
from .estimate import orthogonal_estimate
from .exact import (
    STATUS_NAMES,
    aim_exact,
    aim_exact_centred,
    centred_cached,
    check_threads,
    kernel_params_cached,
)
from .kernels.layout import SQRT_FLOOR
from .limits import best_effort_rows
from .options import check_aim_options
from .result import (
    BRANCH_TOL,
    MAX_ITER,
    RESIDUAL_TOL,
    SINGULAR_TOL,
    STEP_TOL,
    AimResult,
    apply_limits,
    check_targets,
    close_range,
    set_pointing_error,
)

if TYPE_CHECKING:
    from ..core.instrument import Instrument

__all__ = ["gauss_newton", "aim_linear", "exact_diagnosis", "finish_rows", "ROUNDING_FLOOR"]

#: ``rounding_floor`` of :func:`gauss_newton`: a step below this times ``(|T| + |P|) / |T - P|``
#: [rad] is lost in the rounding of coordinates far from the origin (a few ulps).
ROUNDING_FLOOR = 1e-15


def gauss_newton(
    params: dict,
    targets: np.ndarray,
    theta0: np.ndarray,
    *,
    step_tol: float = STEP_TOL,
    max_iter: int = MAX_ITER,
    det_rel: float = 0.0,
    rounding_floor: bool = False,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The paper's linear correction, eq. 24 iterated (Fig. 6), vectorised over rows.

    ``theta <- theta + (J^T J)^-1 J^T r0`` with ``r0 = (T - P) x V`` (eq. 12) and
    J of eq. 22 (:func:`ntheo_pin.core.kinematics.residual_jacobian`), as the
    2 x 2 normal equations in component arithmetic.  A row stops when its
    largest step is at most the tolerance (converged), when ``J^T J`` is
    singular (``det <= det_rel * a * d``, ``a, d`` its diagonal; exactly
    singular for ``det_rel = 0``), or when the step is not finite.

    Args:
        params: Axis lines ``w1, p1, w2, p2, wl, pl`` (:func:`~ntheo_pin.core.kinematics.lines_params`),
            arrays broadcastable to ``targets``: one instrument or one per row.
        targets: ``(..., 3)`` [instrument unit].
        theta0: ``(..., 2)`` start [rad], broadcastable against the targets.
        step_tol: Convergence threshold on the largest step component [rad].
        max_iter: Iteration limit.
        det_rel: Relative singularity threshold of ``J^T J``.
        rounding_floor: Raise the tolerance of each step to the rounding floor
            ``1e-15 (|T| + |P|) / |T - P|`` of coordinates far from the origin.

    Returns:
        ``(theta (..., 2) not wrapped, iterations (...), converged (...), singular (...))``.
    """
    T = np.asarray(targets, dtype=float)
    shape = np.broadcast_shapes(np.shape(theta0)[:-1], T.shape[:-1])
    theta = np.array(np.broadcast_to(theta0, shape + (2,)), dtype=float).reshape(-1, 2)
    T = np.broadcast_to(T, shape + (3,)).reshape(-1, 3)
    prm = {k: np.broadcast_to(v, shape + (3,)).reshape(-1, 3) for k, v in params.items()}
    N = theta.shape[0]
    iters = np.zeros(N, dtype=np.int64)
    conv = np.zeros(N, dtype=bool)
    sing = np.zeros(N, dtype=bool)
    active = np.arange(N)
    for _ in range(max_iter):
        if active.size == 0:
            break
        th = theta[active]
        Tn = T[active]
        r, J1, J2, P = residual_jacobian({k: v[active] for k, v in prm.items()}, th, Tn)
        a, b, d = dot(J1, J1), dot(J1, J2), dot(J2, J2)
        g1, g2 = dot(J1, r), dot(J2, r)
        det = a * d - b * b
        good = np.isfinite(det) & (det > (det_rel * a * d if det_rel else 0.0))
        det = np.where(good, det, 1.0)
        s1 = np.where(good, (d * g1 - b * g2) / det, 0.0)
        s2 = np.where(good, (a * g2 - b * g1) / det, 0.0)
        step = np.maximum(np.abs(s1), np.abs(s2))
        tol = step_tol
        if rounding_floor:
            tol = np.maximum(
                step_tol,
                ROUNDING_FLOOR
                * (np.linalg.norm(Tn, axis=-1) + np.linalg.norm(P, axis=-1))
                / np.maximum(np.linalg.norm(Tn - P, axis=-1), SQRT_FLOOR),
            )
        theta[active, 0] = th[:, 0] + s1
        theta[active, 1] = th[:, 1] + s2
        iters[active] += 1
        done = good & (step <= tol)
        conv[active[done]] = True
        sing[active[~good]] = True
        active = active[~(done | ~good | ~np.isfinite(step))]
    return (theta.reshape(shape + (2,)), iters.reshape(shape), conv.reshape(shape), sing.reshape(shape))


def aim_linear(
    theo: Instrument,
    targets: np.ndarray,
    face: int = 1,
    *,
    step_tol: float = STEP_TOL,
    residual_tol: float = RESIDUAL_TOL,
    singular_tol: float = SINGULAR_TOL,
    max_iter: int = MAX_ITER,
    theta0: np.ndarray | None = None,
    diagnose: bool = True,
    backend: str = "auto",
    threads: int | None = None,
    theta1_hint: float | np.ndarray | None = None,
) -> AimResult:
    # long: options, the compiled or numpy iteration, the post-passes of its rows
    """Aim by the paper's linear model (eqs. 11-24, Fig. 6), vectorised over targets.

    Args:
        theo: Instrument.
        targets: ``(N, 3)`` target points in the base frame [instrument unit].
        face: 1 or 2 (general face definition, :func:`ntheo_pin.core.kinematics.face_of`).
        step_tol: Convergence when the applied correction's largest component
            is at most this [rad].
        residual_tol: ``ok`` needs residual <= residual_tol x max(range, size).
        singular_tol: ``singular`` when axis_distance <= singular_tol x
            max(distance from P1, size).
        max_iter: Iteration limit.
        theta0: Optional ``(N, 2)`` start instead of the orthogonal estimate.
        diagnose: Take the statuses ``singular`` / ``unreachable`` from the
            exact diagnosis (:func:`ntheo_pin.solve.exact.aim_exact`), and report
            ``not_converged`` where a solution exists but the iteration missed it.
        backend: ``"auto"``/``"numba"``: one compiled pass per target
            (``solve/kernels/linear.py``); ``"numpy"``: the vectorised
            reference (:func:`gauss_newton`, :func:`finish_rows`,
            :func:`exact_diagnosis`).  Same statuses, angles equal to rounding.
        threads: Threads of the compiled kernel (None: every core); results are
            bit-for-bit the same for every count.
        theta1_hint: theta1 [rad] for targets on the vertical axis (number or
            ``(N,)``, default 0): there the iteration's Jacobian is singular and
            the rows are those of the exact solver (:mod:`ntheo_pin.solve.axis`).

    Solved in the instrument-centred frame (:func:`~ntheo_pin.solve.result.centred`);
    ``ok`` rows with theta2 outside ``theo.horizontal_limits`` become
    ``out_of_limits`` (:func:`~ntheo_pin.solve.result.apply_limits`) and carry
    the best in-limit pointing, face 0 (:func:`~ntheo_pin.solve.limits.best_effort_rows`);
    so do ``unreachable`` rows.

    Returns:
        :class:`AimResult` with one row per target (targets, ranges, residuals
        in the base frame).

    Raises:
        SolverError: bad targets shape, non-finite targets, face not 1 or 2,
            unknown backend, bad thread count.
    """
    check_aim_options(face, "linear")
    T0 = check_targets(targets)
    N = T0.shape[0]
    threads = check_threads(threads)
    if backend == "python":  # the compiled kernels' source run as plain Python: their results
        from .kernels import run_interpreted

        return run_interpreted(
            lambda: aim_linear(
                theo,
                targets,
                face,
                step_tol=step_tol,
                residual_tol=residual_tol,
                singular_tol=singular_tol,
                max_iter=max_iter,
                theta0=theta0,
                diagnose=diagnose,
                backend="numba",
                threads=threads,
                theta1_hint=theta1_hint,
            )
        )
    if backend not in ("auto", "numba", "numpy"):
        raise SolverError(f"unknown backend {backend!r}; use 'auto', 'numba', 'python' or 'numpy'")
    theo0 = theo
    theo, C = centred_cached(theo0)  # origin invariance (module docstring)
    if backend != "numpy":
        from .kernels import load

        aim_linear_numba = load("linear").aim_linear_numba
        out = aim_linear_numba(
            kernel_params_cached(theo),
            T0,
            C,
            face,
            step_tol=step_tol,
            max_iter=max_iter,
            residual_tol=residual_tol,
            singular_tol=singular_tol,
            diagnose=diagnose,
            branch_tol=BRANCH_TOL,
            theta0=theta0,
            threads=threads,
        )
        status = STATUS_NAMES[out["code"]]
        res = AimResult(
            theta=out["theta"],
            residual=out["residual"],
            range=out["range"],
            iterations=out["iterations"],
            status=status,
            face=out["face"],
            index=np.arange(N),
            axis_distance=out["axis_distance"],
            targets=T0.copy(),
            method="linear",
        )
        if diagnose:
            res.extra["other_branch"] = out["other_branch"]
            if N > 4096 and np.array_equal(out["code"], out["exact_code"]):  # no second big U13 array
                status = status.view()
                status.flags.writeable = False
                res.extra["exact_status"] = status
            else:
                res.extra["exact_status"] = STATUS_NAMES[out["exact_code"]]
        return _axis_rows(theo0, T0, face, _limited(theo0, res, face), theta1_hint, residual_tol, singular_tol)
    T = T0 - C
    if theta0 is None:
        theta0, _ = orthogonal_estimate(theo, T, face)
    else:
        theta0 = np.asarray(theta0, dtype=float).reshape(N, 2)
    theta, iters, conv, _ = gauss_newton(lines_params(theo), T, theta0, step_tol=step_tol, max_iter=max_iter)
    bad = ~np.isfinite(theta).all(axis=1)
    theta[bad] = theta0[bad]
    conv &= ~bad
    theta = np.stack([wrap_angle(theta[:, 0]), wrap_angle(theta[:, 1])], axis=1)
    res = finish_rows(theo, T, theta, iters, conv, face, "linear", residual_tol=residual_tol, singular_tol=singular_tol)
    if diagnose:
        exact_diagnosis(theo, T, face, res, residual_tol=residual_tol, singular_tol=singular_tol, backend="numpy")
    res.targets = T0.copy()  # not the caller's array
    return _axis_rows(
        theo0, T0, face, _limited(theo0, res, face, "numpy"), theta1_hint, residual_tol, singular_tol, backend="numpy"
    )


def _limited(theo, res: AimResult, face: int, backend: str = "auto") -> AimResult:
    """``horizontal_limits`` applied (:func:`~ntheo_pin.solve.result.apply_limits`), in place.

    The ``out_of_limits`` rows carry the best in-limit pointing, face 0, as the exact method's
    (:func:`~ntheo_pin.solve.limits.best_effort_rows`).
    """
    apply_limits(theo, res)
    best_effort_rows(theo, res, np.flatnonzero(res.status == "out_of_limits"), int(face), backend)
    return res


def _axis_rows(theo, T0, face, res, theta1_hint, residual_tol, singular_tol, backend="auto") -> AimResult:
    """Rows on the vertical axis (``singular``) replaced by the exact solver's, and every row's pointing error.

    theta1 from the hint (:mod:`ntheo_pin.solve.axis`); ``pointing_error`` by
    :func:`set_pointing_error`.
    """
    hints = None if theta1_hint is None else theta1_hints(theta1_hint, T0.shape[0])
    res.extra["theta1_free"] = np.zeros(len(res), bool)
    if not res.face.all():  # unreachable rows: the best pointing (out_of_limits ones have it: _limited)
        best_effort_rows(theo, res, np.flatnonzero(res.status == "unreachable"), face, backend)
    rows = np.flatnonzero(res.status == "singular") if not res.face.all() else np.zeros(0, np.int64)
    if rows.size:
        ex = aim_exact(
            theo,
            T0[rows],
            face,
            residual_tol=residual_tol,
            singular_tol=singular_tol,
            backend=backend,
            theta1_hint=None if hints is None else hints[rows],
        )
        res.theta[rows], res.residual[rows], res.range[rows] = ex.theta, ex.residual, ex.range
        res.iterations[rows], res.face[rows] = ex.iterations, ex.face
        res.extra["theta1_free"][rows] = ex.extra["theta1_free"]
        st = res.status.copy()
        st[rows] = ex.status
        res.status = st
        if "exact_status" in res.extra:
            es = np.array(res.extra["exact_status"], copy=True)
            es[rows] = ex.status
            res.extra["exact_status"] = es
            res.extra["other_branch"][rows] = False
    return set_pointing_error(close_range(theo, res))


def exact_diagnosis(
    theo: Instrument,
    T: np.ndarray,
    face: int | str,
    res: AimResult,
    *,
    residual_tol: float,
    singular_tol: float,
    backend: str = "auto",
) -> None:
    """Make the linear method's statuses those of the exact diagnosis (in place).

    ``theo`` is the centred instrument and ``T`` the targets in its frame.

    Where the exact solver (:mod:`ntheo_pin.solve.exact`) finds the target singular
    or without a front solution on ``face``, the row gets that status whatever
    the iteration did (it cannot have found a valid solution); where the exact
    solver finds one but the iteration did not reach a valid one, the row is
    ``not_converged``.  When a face holds two solutions (near the instrument,
    or with strongly skewed axes) the face's solution is defined as the one
    nearest the orthogonal estimate (eq. 14), as in the exact solver; an
    iteration that ended on the other one is ``not_converged`` too, so the two
    methods agree wherever both report ``ok``.  ``backend``: that of the exact solver.
    """
    ex = aim_exact_centred(theo, T, face, residual_tol=residual_tol, singular_tol=singular_tol, backend=backend)
    st = res.status.copy()
    bad = ex.status != "ok"
    st[bad] = ex.status[bad]
    st[~bad & (st != "ok")] = "not_converged"
    d = np.abs(wrap_angle(res.theta - ex.theta)).max(axis=1)
    other = (st == "ok") & (ex.status == "ok") & (d > BRANCH_TOL)
    st[other] = "not_converged"
    res.extra["other_branch"] = other
    res.status = st
    res.face = np.where(st == "ok", res.face, 0)
    res.extra["exact_status"] = ex.status


def finish_rows(
    theo: Instrument,
    T: np.ndarray,
    theta: np.ndarray,
    iters: np.ndarray,
    conv: np.ndarray,
    face: int | str,
    method: str,
    *,
    residual_tol: float,
    singular_tol: float,
    index: np.ndarray | None = None,
) -> AimResult:
    """Residual, range, face and status of candidate solutions (:mod:`.result` statuses)."""
    P, V = forward(theo, theta)
    D = T - P
    k = dot(D, V)
    res = np.linalg.norm(np.cross(D, V), axis=1)
    size = theo.size
    ad = axis_distance(theo, T)
    dist = np.linalg.norm(T - theo.vertical.point, axis=1)
    singular = ad <= singular_tol * np.maximum(dist, size)
    scale = np.maximum(np.abs(k), size)
    fits = res <= residual_tol * scale
    f = face_of(theo, theta)
    status = np.full(T.shape[0], "not_converged", dtype="<U13")
    ok = conv & fits & (k > residual_tol * size) & (f == face)
    status[ok] = "ok"
    status[conv & ~fits] = "unreachable"
    status[singular] = "singular"
    return AimResult(
        theta=theta,
        residual=res,
        range=k,
        iterations=iters,
        status=status,
        face=np.where(status == "ok", f, 0) if face != "all" else f,
        index=np.arange(T.shape[0]) if index is None else index,
        axis_distance=ad,
        targets=T,
        method=method,
    )
