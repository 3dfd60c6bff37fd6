"""Aiming (inverse kinematics): angles that put the beam through a target point.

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

Faces (the general definition, shared with :mod:`ntheo_pin.chain`): with
``w1`` the vertical axis direction, ``R1 w2`` the horizontal axis direction
after the vertical turn and ``V = R1 R2 VL`` the beam direction, face 1 is
the solution with

    V . ((R1 w2) x w1) > 0,

the beam on the positive side of the plane spanned by the vertical axis and
the moved horizontal axis; face 2 has ``< 0`` (0, on the plane, is neither).
R1 fixes w1, so ``V . ((R1 w2) x w1) = (R2 VL) . (w2 x w1) = A cos(theta2) +
B sin(theta2)`` with the instrument constants ``A = VL . n``, ``B = (w2 x VL) . n``,
``n = w2 x w1``: the face depends on theta2 only, face 1 <=> sin(theta2 + phi) > 0,
``phi = atan2(A, B)`` (:func:`face_of`, :func:`face_coefficients`).  For an
instrument whose home beam lies in the plane of the two rotation axes (phi = 0)
this is theta2 in (0, pi); for the paper's Table 1 it is theta2 in
(-0.031 deg, 179.969 deg), which always puts the two solutions near the zenith
on different faces; for a laser horizontal at home (VL perpendicular to w1 and
w2) the home pose is on face 2.  theta1 is wrapped to (-pi, pi], theta2 too
unless ``horizontal_limits`` reach beyond it (then theta2 is the value inside
the limits, see :func:`apply_limits`).  A solution must have the target in
front of the laser (range k > 0, eq. 11).

Frames: every solver works in the instrument-centred frame (the base frame
translated so that the point of the horizontal axis nearest the vertical axis
is the origin, :func:`instrument_centre`), so results do not depend on where
the base frame's origin is (an instrument at map coordinates 5e6 m away loses
no digits beyond the rounding of its input); targets, ranges and residuals
are reported unchanged, in the base frame.

Statuses (never a silent NaN):

``ok``
    converged, residual <= ``residual_tol`` x max(range, instrument size),
    range k > ``residual_tol`` x size (in front, and not at the laser point
    itself), on the requested face.  When the face holds two solutions, the one
    nearest the orthogonal estimate (both methods).
``not_converged``
    a solution exists on the requested face (exact diagnosis) but the
    iteration did not reach it (too many iterations, a back-solution with
    k <= 0, or the other face).
``unreachable``
    no laser line through the target has it in front on the requested face
    (exact diagnosis, :mod:`ntheo_pin.exact`).
``singular``
    the target is within ``singular_tol`` (angle seen from the vertical axis,
    i.e. axis distance / distance) of the vertical axis line, where theta1 is
    undefined.
``out_of_limits``
    the solution of the requested face has theta2 outside
    ``theo.horizontal_limits`` (URDF chains: no solution lies within the joint
    limits).  The row carries that solution (theta, residual, range, face).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .errors import SolverError
from .geometry import instrument_centre
from .kinematics import _dot, rotate_about_line, rotate_vector, wrap_angle

__all__ = [
    "AimResult",
    "STATUSES",
    "aim",
    "aim_linear",
    "orthogonal_estimate",
    "axis_distance",
    "check_targets",
    "face_of",
    "face_coefficients",
    "instrument_centre",
    "centred",
    "apply_limits",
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
            0 if the row has no solution (``out_of_limits`` rows keep theirs).
        index: ``(M,)`` index of the target each row belongs to.
        axis_distance: ``(M,)`` distance of the target from the vertical axis line
            [instrument unit] (theta1 is undefined at 0; its sensitivity to target
            errors grows as 1 / axis_distance).
        targets: ``(M, 3)`` the target of each row [instrument unit].
        method: ``"linear"`` or ``"exact"``.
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
    method: str = "linear"
    extra: dict = field(default_factory=dict)

    @property
    def ok(self) -> np.ndarray:
        """``(M,)`` boolean mask of rows with status ``ok``."""
        return self.status == "ok"

    def __len__(self) -> int:
        return int(self.theta.shape[0])

    def counts(self) -> dict:
        """Number of rows per status."""
        return {s: int(np.count_nonzero(self.status == s)) for s in STATUSES
                if np.any(self.status == s)}


def check_targets(targets: np.ndarray) -> np.ndarray:
    """Validate targets: finite, shape ``(N, 3)`` (a single ``(3,)`` is promoted).

    Raises:
        SolverError: wrong shape, non-finite values or coordinates beyond
            :data:`MAX_TARGET_COORD` (index given).
    """
    T = np.asarray(targets, dtype=float)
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
    raise SolverError(f"target {i} is out of range "
                      f"(|coordinate| <= {MAX_TARGET_COORD:g} instrument units): {T[i]}")


def first_out_of_range(T: np.ndarray) -> tuple[int, int] | None:
    """``(row, column)`` of the first coordinate that is NaN, infinite or beyond
    :data:`MAX_TARGET_COORD` in ``T`` (N, 3), or None.

    The usual all-good case costs two reductions (NaN fails the comparison).
    """
    lo, hi = (float(T.min()), float(T.max())) if T.size else (0.0, 0.0)
    if -MAX_TARGET_COORD <= lo and hi <= MAX_TARGET_COORD:
        return None
    i, j = np.argwhere(~(np.abs(T) <= MAX_TARGET_COORD))[0]
    return int(i), int(j)


def axis_distance(theo, targets: np.ndarray) -> np.ndarray:
    """Distance of points from the vertical axis line, shape ``(N,)`` [instrument unit]."""
    d = np.asarray(targets, dtype=float) - theo.vertical.point
    return np.linalg.norm(np.cross(d, theo.vertical.direction), axis=-1)




def centred(theo):
    """The instrument in its centred frame: ``(theo_c, C)``, points moved by ``-C``.

    ``C = instrument_centre(theo)`` (3,) [instrument unit]; a target T of the
    base frame is ``T - C`` in the centred frame, angles are the same in both
    (rotations about lines commute with the translation).  Directions, unit,
    name and limits are unchanged.
    """
    from .instrument import Axis, Theodolite
    C = instrument_centre(theo)
    if not C.any():
        return theo, C
    return Theodolite(theo.name, theo.unit,
                      Axis(theo.vertical.direction, theo.vertical.point - C),
                      Axis(theo.horizontal.direction, theo.horizontal.point - C),
                      Axis(theo.laser.direction, theo.laser.point - C),
                      tuple(theo.horizontal_limits)), C


def face_coefficients(theo) -> tuple[float, float]:
    """``(A, B)`` with ``V . ((R1 w2) x w1) = rho (A cos theta2 + B sin theta2)``, ``rho > 0``.

    ``n = w2 x w1``, ``A = VL . n``, ``B = (w2 x VL) . n`` (as R2 fixes w2,
    ``R2 VL . n = A cos theta2 + B sin theta2``), scaled to ``A^2 + B^2 = 1``
    (``rho = |w1 x w2| |w2 x VL|`` is non-zero for a valid instrument).
    """
    w1, w2, vl = theo.vertical.direction, theo.horizontal.direction, theo.laser.direction
    n = np.cross(w2, w1)
    A, B = float(vl @ n), float(np.cross(w2, vl) @ n)
    r = math.hypot(A, B)
    return A / r, B / r


def face_of(theo, theta: np.ndarray) -> np.ndarray:
    """Face of poses by the general definition (module docstring): ``(N,)`` int 1, 2 or 0.

    1 where ``V . ((R1 w2) x w1) > 0`` (beam on the positive side of the plane
    of the vertical axis and the moved horizontal axis), 2 where ``< 0``, 0 on
    the plane; computed as the sign of ``A cos theta2 + B sin theta2``
    (:func:`face_coefficients`).

    Args:
        theo: Instrument.
        theta: ``(N, 2)`` or ``(2,)`` angles [rad] (only theta2 enters).

    Returns:
        ``(N,)`` int64 array (``(1,)`` for a single pose).
    """
    th = np.asarray(theta, dtype=float).reshape(-1, 2)
    A, B = face_coefficients(theo)
    s = A * np.cos(th[:, 1]) + B * np.sin(th[:, 1])
    return np.where(s > 0, 1, np.where(s < 0, 2, 0)).astype(np.int64)


def _default_limits(theo) -> bool:
    lo, hi = theo.horizontal_limits
    return lo <= -math.pi and hi >= math.pi


def apply_limits(theo, res: AimResult) -> AimResult:
    """Respect ``theo.horizontal_limits`` (lo, hi) [rad] on ``ok`` rows, in place.

    A row whose theta2 has a representative ``theta2 + 2 pi j`` in [lo, hi]
    keeps status ``ok`` and gets the smallest such value; other ``ok`` rows get
    ``out_of_limits`` (theta, residual, range and face of the solution kept).
    The default limits (-pi, pi) contain every wrapped theta2: nothing changes.
    """
    if _default_limits(theo):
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


def _angle_about(w: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle [rad] of the rotation about unit w taking a's projection to b's (subproblem 1)."""
    ap = a - w * _dot(a, w)[..., None]
    bp = b - w * _dot(b, w)[..., None]
    return np.arctan2(_dot(np.broadcast_to(w, ap.shape), np.cross(ap, bp)), _dot(ap, bp))


def orthogonal_estimate(theo, targets: np.ndarray, face: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Initial estimate theta0 by the orthogonal, zero-offset approximation (eq. 14).

    Treats the three axes as lines through one centre C (:func:`instrument_centre`)
    and solves ``R1(theta1) R2(theta2) VL = u``, ``u = unit(T - C)`` exactly
    (Paden-Kahan subproblem 2): the intermediate ``z = R2 VL = R1^T u``
    satisfies ``w1.z = w1.u``, ``w2.z = w2.VL``, ``|z| = 1``, so
    ``z = a w1 + b w2 + g (w1 x w2)``, ``g = -+ sqrt(g^2)``: the two faces,
    since ``z . (w2 x w1) = -g |w1 x w2|^2`` is the face sign of the general
    definition (module docstring): face 1 takes ``g <= 0``, face 2 ``g >= 0``.
    ``1 - (w1.w2)^2`` is computed as ``|w1 x w2|^2`` (no cancellation for
    nearly parallel axes).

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
    c = float(w1 @ w2)
    n12 = np.cross(w1, w2)
    den = float(n12 @ n12)
    a1 = u @ w1
    a2 = float(w2 @ vl)
    alpha = (a1 - c * a2) / den
    beta = (a2 - c * a1) / den
    g2 = (1.0 - alpha * alpha - beta * beta - 2.0 * alpha * beta * c) / den
    exact = g2 >= 0.0
    g = np.sqrt(np.maximum(g2, 0.0)) * (-1.0 if face == 1 else 1.0)
    z = alpha[..., None] * w1 + beta[..., None] * w2 + g[..., None] * n12
    t2 = _angle_about(w2, vl, z)
    t1 = _angle_about(w1, z, u)
    th = np.stack([wrap_angle(t1), wrap_angle(t2)], axis=-1)
    return np.where(np.isfinite(th), th, 0.0), exact


def _gauss_newton(theo, T: np.ndarray, theta: np.ndarray, step_tol: float,
                  max_iter: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vectorised iteration of eq. 24 (component arithmetic).

    Returns ``(theta (N, 2), iterations (N,), converged (N,))``.
    """
    w1, p1 = theo.vertical.direction, theo.vertical.point
    w2, p2 = theo.horizontal.direction, theo.horizontal.point
    pl, vl = theo.laser.point, theo.laser.direction
    m1 = np.cross(p1, w1)
    theta = theta.copy()
    N = theta.shape[0]
    iters = np.zeros(N, dtype=np.int64)
    conv = np.zeros(N, dtype=bool)
    active = np.arange(N)
    for _ in range(max_iter):
        if active.size == 0:
            break
        th = theta[active]
        t1, t2 = th[:, 0], th[:, 1]
        Tn = T[active]
        # forward (eqs. 9-10)
        X = rotate_about_line(w2, p2, t2, np.broadcast_to(pl, (active.size, 3)))
        P = rotate_about_line(w1, p1, t1, X)
        V = rotate_vector(w1, t1, rotate_vector(w2, t2, np.broadcast_to(vl, (active.size, 3))))
        # spatial twists (eq. 17)
        w2m = rotate_vector(w1, t1, np.broadcast_to(w2, (active.size, 3)))
        p2m = rotate_about_line(w1, p1, t1, np.broadcast_to(p2, (active.size, 3)))
        v2m = np.cross(p2m, w2m)
        D = Tn - P
        r = np.cross(D, V)
        # eq. 22: J[:, i] = dP x V - D x dV
        dP1 = np.cross(w1, P) + m1
        dV1 = np.cross(w1, V)
        J1 = np.cross(dP1, V) - np.cross(D, dV1)
        dP2 = np.cross(w2m, P) + v2m
        dV2 = np.cross(w2m, V)
        J2 = np.cross(dP2, V) - np.cross(D, dV2)
        a = _dot(J1, J1)
        b = _dot(J1, J2)
        d = _dot(J2, J2)
        g1 = _dot(J1, r)
        g2 = _dot(J2, r)
        det = a * d - b * b
        good = np.isfinite(det) & (det > 0)
        det = np.where(good, det, 1.0)
        s1 = np.where(good, (d * g1 - b * g2) / det, 0.0)
        s2 = np.where(good, (a * g2 - b * g1) / det, 0.0)
        step = np.maximum(np.abs(s1), np.abs(s2))
        theta[active, 0] = t1 + s1
        theta[active, 1] = t2 + s2
        iters[active] += 1
        done = good & (step <= step_tol)
        conv[active[done]] = True
        stop = done | ~good | ~np.isfinite(step)
        active = active[~stop]
    return theta, iters, conv


def aim_linear(theo, targets: np.ndarray, face: int = 1, *, step_tol: float = STEP_TOL,
               residual_tol: float = RESIDUAL_TOL, singular_tol: float = SINGULAR_TOL,
               max_iter: int = MAX_ITER, theta0: np.ndarray | None = None,
               diagnose: bool = True) -> AimResult:
    """Aim by the paper's linear model (eqs. 11-24, Fig. 6), vectorised over targets.

    Args:
        theo: Instrument.
        targets: ``(N, 3)`` target points in the base frame [instrument unit].
        face: 1 or 2 (general face definition, :func:`face_of`).
        step_tol: Convergence when the applied correction's largest component
            is at most this [rad].
        residual_tol: ``ok`` needs residual <= residual_tol x max(range, size).
        singular_tol: ``singular`` when axis_distance <= singular_tol x
            max(distance from P1, size).
        max_iter: Iteration limit.
        theta0: Optional ``(N, 2)`` start instead of the orthogonal estimate.
        diagnose: Take the statuses ``singular`` / ``unreachable`` from the
            exact diagnosis (:func:`ntheo_pin.exact.aim_exact`), and report
            ``not_converged`` where a solution exists but the iteration missed it.

    Solved in the instrument-centred frame (:func:`centred`); ``ok`` rows with
    theta2 outside ``theo.horizontal_limits`` become ``out_of_limits``
    (:func:`apply_limits`).

    Returns:
        :class:`AimResult` with one row per target (targets, ranges, residuals
        in the base frame).

    Raises:
        SolverError: bad targets shape, non-finite targets, face not 1 or 2.
    """
    if face not in (1, 2):
        raise SolverError(f"face must be 1 or 2 for the linear method, got {face!r}")
    T0 = check_targets(targets)
    N = T0.shape[0]
    theo0 = theo
    theo, C = centred(theo0)  # origin invariance (module docstring)
    T = T0 - C
    if theta0 is None:
        theta0, _ = orthogonal_estimate(theo, T, face)
    else:
        theta0 = np.asarray(theta0, dtype=float).reshape(N, 2)
    theta, iters, conv = _gauss_newton(theo, T, theta0, step_tol, max_iter)
    bad = ~np.isfinite(theta).all(axis=1)
    theta[bad] = theta0[bad]
    conv &= ~bad
    theta = np.stack([wrap_angle(theta[:, 0]), wrap_angle(theta[:, 1])], axis=1)
    res = _finish(theo, T, theta, iters, conv, face, "linear",
                  residual_tol=residual_tol, singular_tol=singular_tol)
    if diagnose:
        _diagnose(theo, T, face, res, residual_tol=residual_tol, singular_tol=singular_tol)
    res.targets = T0
    return apply_limits(theo0, res)


def _diagnose(theo, T, face, res, *, residual_tol, singular_tol) -> None:
    """Make the linear method's statuses those of the exact diagnosis (in place).

    Where the exact solver (:mod:`ntheo_pin.exact`) finds the target singular
    or without a front solution on ``face``, the row gets that status whatever
    the iteration did (it cannot have found a valid solution); where the exact
    solver finds one but the iteration did not reach a valid one, the row is
    ``not_converged``.  When a face holds two solutions (near the instrument,
    or with strongly skewed axes) the face's solution is defined as the one
    nearest the orthogonal estimate (eq. 14), as in the exact solver; an
    iteration that ended on the other one is ``not_converged`` too, so the two
    methods agree wherever both report ``ok``.
    """
    from .exact import _aim_exact_centred
    ex = _aim_exact_centred(theo, T, face, residual_tol=residual_tol, singular_tol=singular_tol)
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


def _finish(theo, T, theta, iters, conv, face, method, *, residual_tol, singular_tol,
            index=None) -> AimResult:
    """Residual, range, face and status of candidate solutions."""
    from .kinematics import forward
    P, V = forward(theo, theta)
    D = T - P
    k = _dot(D, V)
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
    return AimResult(theta=theta, residual=res, range=k, iterations=iters, status=status,
                     face=np.where(status == "ok", f, 0) if face != "all" else f,
                     index=np.arange(T.shape[0]) if index is None else index,
                     axis_distance=ad, targets=T, method=method)


def aim(theo, targets: np.ndarray, face: int | str = 1, method: str | None = None,
        **kw) -> AimResult:
    """Aim the instrument at targets.

    Args:
        theo: Instrument.
        targets: ``(N, 3)`` target points [instrument unit], base frame.
        face: 1, 2, or ``"all"`` (every front solution; exact method only).
        method: ``"exact"`` (closed-form all-branch solver, :mod:`ntheo_pin.exact`;
            the default, also for ``None``) or ``"linear"`` (the paper's model,
            :func:`aim_linear`).
        **kw: Tolerances passed to the method.

    Returns:
        :class:`AimResult`.
    """
    if method is None:
        method = "exact"
    if method == "linear":
        if face == "all":
            raise SolverError("face='all' needs method='exact'")
        return aim_linear(theo, targets, face=face, **kw)
    if method == "exact":
        from .exact import aim_exact
        return aim_exact(theo, targets, face=face, **kw)
    raise SolverError(f"unknown method {method!r}; use 'linear' or 'exact'")
