"""Calibration of the three axis lines from laser-tracker points on the beam.

Observations: at each turntable pose ``theta_i = (theta1, theta2)`` (encoder
readings, rad) a tracker measures one or more points ``X_ij`` on the beam (a PSD
target moved along it), all in the tracker frame [length unit].  The model is
the paper's forward kinematics (eqs. 9-10): the beam at ``theta`` is the line
through ``P(theta) = g(theta) PL`` along ``V(theta) = R1 R2 VL``.  The residual
of one point is its perpendicular offset from the beam,

    r = D - (D . V) V,   D = X - P(theta),          (3,), |r| = distance,

and the three home lines are found by Levenberg-Marquardt on ``sum |r|^2``.

Parameters (12, minimal).  Each line has 4 degrees of freedom.  At every
iteration each line is written as a unit direction ``d`` and the point ``p`` of
the line nearest the current instrument centre C (the point of the horizontal
axis nearest the vertical axis), with a tangent basis ``e1, e2`` perpendicular
to ``d``; the update ``(a, b, c, e)`` turns ``d`` by the small rotation about
``p`` that takes it towards ``a e1 + b e2`` (great-circle step of angle
``|(a, b)|``) and moves ``p`` by ``c e1 + e e2``.  The lines are re-centred
after each step, so the parametrisation stays minimal and local.

Gauge and identifiability.  The encoder zero offsets are not parameters: an
offset ``c1`` on theta1 gives
``exp(xi1 (t1 + c1)) exp(xi2 t2) L = exp(xi1 t1) exp(xi2' t2) L'`` with
``xi2' = Ad(exp(xi1 c1)) xi2`` and ``L' = exp(xi1 c1) L``,
and an offset on theta2 is ``exp(xi2 c2) L``: both are absorbed by the home
lines, and adding them would make the normal matrix singular.  With the angle
readings as labels, the remaining 12 parameters are identifiable when both
angles take at least two distinct values (generic instrument): at fixed theta1
the beams sweep a hyperboloid about the horizontal axis with known angles,
which fixes that axis and the laser line; the horizontal axis seen at two
theta1 values fixes the vertical axis.  A single theta2 value leaves the
horizontal axis and the home laser line confounded (only ``exp(xi2 t2) L``
is seen: 4 null directions), a single theta1 value leaves the vertical axis
free; both are rejected.  Two values are identifiable but weak, and give a
warning.  The directions' signs follow from the right-hand rule and from the
points lying in front of the laser.

Uncertainty.  ``cov = s^2 (J^T J)^-1`` with ``s^2 = sum |r|^2 / (2 M - 12)``
(each point gives two independent residual components), J the analytic
Jacobian at the solution.

Start.  Either a given instrument or the orthogonal instrument estimated from
the data: beams fitted per pose, the centre C as the point nearest all beams,
then the orthogonal, intersecting model ``u = Q Rz(t1) Rx(t2 + c) e_y`` fitted to
the beam directions by a scan over ``c`` with Kabsch rotations ``Q``.

Frames and units: tracker frame (the base frame of the result); lengths in
the observations' unit (``"mm"`` or ``"m"``), angles in radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..core.geometry import instrument_centre, line_foot, point_foot
from ..core.lie import adjoint_apply, rotate_vector, rotation
from ..core.units import UNITS
from ..errors import SolverError
from ..theodolite import Theodolite
from .accuracy import check_axes_separable

__all__ = [
    "N_PARAMS",
    "PARAM_NAMES",
    "CalibrationResult",
    "calibrate",
    "group_poses",
    "distinct_angles",
    "orthogonal_start",
    "residuals_and_jacobian",
    "apply_update",
    "line_parameters",
    "simulate_observations",
    "pose_spread",
    "chi2_quantile",
]

N_PARAMS = 12
_AXES = ("vertical", "horizontal", "laser")
_COMPONENTS = ("rot_e1", "rot_e2", "move_e1", "move_e2")
#: Names of the 12 parameters (rotations [rad], moves [unit]) in order.
PARAM_NAMES = tuple(f"{a}.{c}" for a in _AXES for c in _COMPONENTS)

#: Two angle readings closer than this [rad] count as the same value.
DISTINCT_TOL = 1e-6
#: A warning is given when an angle takes fewer distinct values than this.
MIN_DISTINCT = 3
#: ... or spans less than this [rad].
MIN_SPAN = math.radians(20.0)
#: ... or the column-scaled Jacobian's condition number exceeds this.
MAX_CONDITION = 1e8
#: ... or two parameters correlate more than this.
MAX_CORRELATION = 0.999
#: ... or the points of a typical pose span less than this fraction of their
#: distance from the instrument along the beam (median over multi-point poses).
MIN_SPREAD = 0.1
#: ... or, with a stated tracker noise, the residuals are outside the central
#: ``1 - 2 * CHI2_ALPHA`` of their chi-square distribution.
CHI2_ALPHA = 1e-3


# ---------------------------------------------------------------- small helpers
def _tangent_basis(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal ``e1, e2`` with ``e1 x e2 = d`` (d unit, (3,))."""
    k = int(np.argmin(np.abs(d)))
    a = np.zeros(3)
    a[k] = 1.0
    e1 = np.cross(d, a)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(d, e1)
    return e1, e2


def _lines_of(theo: Theodolite) -> np.ndarray:
    """(3, 2, 3) array: [axis][direction, point]."""
    return np.array([[a.direction, a.point] for a in (theo.vertical, theo.horizontal, theo.laser)], dtype=float)


def _recentre(lines: np.ndarray) -> np.ndarray:
    """Unit directions, points moved to the feet from the instrument centre C."""
    out = lines.copy()
    for k in range(3):
        out[k, 0] /= np.linalg.norm(out[k, 0])
    C = line_foot(out[1, 0], out[1, 1], out[0, 0], out[0, 1])  # instrument centre
    for k in range(3):
        out[k, 1] = point_foot(out[k, 0], out[k, 1], C)
    return out


def _theo(lines: np.ndarray, unit: str, name: str) -> Theodolite:
    return Theodolite.from_axes(
        lines[0, 0], lines[0, 1], lines[1, 0], lines[1, 1], lines[2, 0], lines[2, 1], unit=unit, name=name
    )


def line_parameters(lines: np.ndarray) -> np.ndarray:
    """Parameter twists of the 12 parameters at the home pose, shape (12, 6) ``[omega; v]``.

    For a line ``(d, p)`` with tangent basis ``e1, e2``: ``rot_ei`` is the
    rotation about ``p`` with ``omega = d x ei`` (so ``dd = ei``), ``move_ei``
    the translation ``v = ei``.
    """
    H = np.zeros((N_PARAMS, 6))
    for k in range(3):
        d, p = lines[k]
        e1, e2 = _tangent_basis(d)
        for j, e in enumerate((e1, e2)):
            w = np.cross(d, e)
            H[4 * k + j, :3] = w
            H[4 * k + j, 3:] = np.cross(p, w)
            H[4 * k + 2 + j, 3:] = e
    return H


def apply_update(lines: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """Apply a 12-parameter step to the lines (retraction), then re-centre.

    Direction: ``d' = cos(s) d + sin(s) u / s`` with ``u = a e1 + b e2``,
    ``s = |u|``; point: ``p' = p + c e1 + e e2``.

    Args:
        lines: (3, 2, 3) [axis][direction, point], points [unit].
        delta: (12,) step in :data:`PARAM_NAMES` order.

    Returns:
        New (3, 2, 3) lines, re-centred.
    """
    out = lines.copy()
    for k in range(3):
        d, p = lines[k]
        e1, e2 = _tangent_basis(d)
        a, b, c, e = delta[4 * k : 4 * k + 4]
        u = a * e1 + b * e2
        s = math.hypot(a, b)
        out[k, 0] = d * math.cos(s) + (u / s * math.sin(s) if s > 0 else 0.0)
        out[k, 1] = p + c * e1 + e * e2
    return _recentre(out)


def residuals_and_jacobian(lines: np.ndarray, theta: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Point-to-beam residuals and their analytic Jacobian w.r.t. the 12 parameters.

    ``r = D - (D.V) V`` with ``D = X - P(theta)`` (eqs. 9-10).  A parameter
    moves the beam by a spatial twist ``zeta = [w; v]``: perturbing the vertical
    axis by the home twist eta gives ``zeta = eta - Ad(G1) eta``, the horizontal
    axis ``Ad(G1) eta - Ad(g) eta``, the laser line ``Ad(g) eta`` (eq. 18; from
    ``d/de exp(Ad(e^{e eta}) xi t) = (eta - Ad(exp(xi t)) eta)^ exp(xi t)``), with
    ``G1 = exp(xi1 t1)``, ``g = G1 G2``.  Then ``dP = w x P + v``, ``dV = w x V``
    and ``dr = -dP + (dP.V) V - (D.dV) V - (D.V) dV``.

    Args:
        lines: (3, 2, 3) home lines [axis][direction, point] (as re-centred by
            :func:`apply_update`; the parameters refer to their tangent bases).
        theta: (M, 2) angles [rad].
        points: (M, 3) tracker points [unit].

    Returns:
        ``(r (M, 3), J (M, 3, 12))``; J = d r / d delta.
    """
    (w1, p1), (w2, p2), (vl, pl) = lines
    t1, t2 = theta[:, 0], theta[:, 1]
    R1 = rotation(w1, t1)
    R2 = rotation(w2, t2)
    b1 = p1 - R1 @ p1
    b2 = p2 - R2 @ p2
    R = R1 @ R2
    b = np.einsum("mij,mj->mi", R1, b2) + b1
    P = R @ pl + b
    V = R @ vl
    D = points - P
    k = np.einsum("mi,mi->m", D, V)
    r = D - k[:, None] * V
    H = line_parameters(lines)
    M = theta.shape[0]
    Z = np.empty((M, N_PARAMS, 6))
    Ad1 = adjoint_apply(R1, b1, H)
    Adg = adjoint_apply(R, b, H)
    Z[:, 0:4] = H[None, 0:4] - Ad1[:, 0:4]
    Z[:, 4:8] = Ad1[:, 4:8] - Adg[:, 4:8]
    Z[:, 8:12] = Adg[:, 8:12]
    w, v = Z[..., :3], Z[..., 3:]
    dP = np.cross(w, P[:, None, :]) + v
    dV = np.cross(w, V[:, None, :])
    dPV = np.einsum("mki,mi->mk", dP, V)
    DdV = np.einsum("mi,mki->mk", D, dV)
    dr = -dP + (dPV - DdV)[..., None] * V[:, None, :] - k[:, None, None] * dV
    return r, np.transpose(dr, (0, 2, 1))


# ---------------------------------------------------------------- data checks
def group_poses(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Group rows with identical angle pairs into poses.

    Returns:
        ``(pose_theta (K, 2), pose_index (M,))``, pose_index[i] the pose of row i.
    """
    uniq, inv = np.unique(np.asarray(theta, dtype=float), axis=0, return_inverse=True)
    return uniq, inv.reshape(-1)


def distinct_angles(a: np.ndarray, tol: float = DISTINCT_TOL) -> tuple[int, float]:
    """Number of distinct values of an angle (circular, clusters closer than ``tol``) and their span.

    Args:
        a: (K,) angles [rad].
        tol: Values closer than this [rad] (on the circle) are the same value.

    Returns:
        ``(count, span)``: span [rad] is 2 pi minus the largest circular gap
        between sorted values (0 for a single value).
    """
    s = np.sort(np.remainder(np.asarray(a, dtype=float), 2.0 * np.pi))
    if s.size == 0:
        return 0, 0.0
    gaps = np.diff(np.concatenate([s, [s[0] + 2.0 * np.pi]]))
    count = int(np.count_nonzero(gaps > tol))
    count = max(count, 1)
    span = 0.0 if count == 1 else float(2.0 * np.pi - gaps.max())
    return count, span


def _check_inputs(theta: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    theta = np.asarray(theta, dtype=float)
    points = np.asarray(points, dtype=float)
    if theta.ndim != 2 or theta.shape[1] != 2:
        raise SolverError(f"theta must have shape (M, 2), got {theta.shape}")
    if points.shape != (theta.shape[0], 3):
        raise SolverError(f"points must have shape ({theta.shape[0]}, 3) to match theta, got {points.shape}")
    for name, arr in (("theta", theta), ("points", points)):
        bad = ~np.isfinite(arr).all(axis=1)
        if bad.any():
            raise SolverError(f"observation row {int(np.flatnonzero(bad)[0])}: {name} is not finite")
    return theta, points


def pose_spread(theo: Theodolite, theta: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Per multi-point pose: span of its points along the beam over their distance from C.

    ``(max - min of (X - P) . V) / max |X - C|`` with the beam (P, V) of ``theo``
    at the pose (eqs. 9-10) and C its instrument centre
    (:func:`ntheo_pin.core.geometry.instrument_centre`).  Points 1-2 mm apart 200 mm
    from the instrument give 0.01: the beam directions are then fixed only by
    the model, and a wrong local minimum fits them almost as well.

    Returns:
        ``(K',)`` ratios, one per pose with two or more points (empty if none).
    """
    pose_theta, idx = group_poses(theta)
    check_axes_separable(theo)
    C = instrument_centre(theo)
    P, V = theo.forward(pose_theta)
    out = []
    for i in range(pose_theta.shape[0]):
        X = points[idx == i]
        if X.shape[0] < 2:
            continue
        along = (X - P[i]) @ V[i]
        out.append(float(np.ptp(along)) / max(float(np.linalg.norm(X - C, axis=1).max()), 1e-300))
    return np.asarray(out)


def chi2_quantile(p: float, dof: int) -> float:
    """Quantile of the chi-square distribution (Wilson-Hilferty approximation).

    Relative error (against scipy, tested) below 0.5 % in the upper tail for
    dof >= 12 and a few per cent at the 1e-3 lower tail for dof = 12.

    ``dof (1 - 2/(9 dof) + z sqrt(2/(9 dof)))^3`` with z the standard normal
    quantile of p (Acklam's rational approximation, 1e-9).

    Raises:
        SolverError: p outside (0, 1).
    """
    if not 0.0 < p < 1.0:
        raise SolverError(f"probability must be in (0, 1), got {p}")
    # Acklam's inverse normal
    a = (
        -3.969683028665376e01,
        2.209460984245205e02,
        -2.759285104469687e02,
        1.383577518672690e02,
        -3.066479806614716e01,
        2.506628277459239e00,
    )
    b = (
        -5.447609879822406e01,
        1.615858368580409e02,
        -1.556989798598866e02,
        6.680131188771972e01,
        -1.328068155288572e01,
    )
    c = (
        -7.784894002430293e-03,
        -3.223964580411365e-01,
        -2.400758277161838e00,
        -2.549732539343734e00,
        4.374664141464968e00,
        2.938163982698783e00,
    )
    d = (7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e00, 3.754408661907416e00)
    lo = 0.02425
    if lo <= p <= 1.0 - lo:
        u = p - 0.5
        r = u * u
        z = (
            (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5])
            * u
            / (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1.0)
        )
    else:
        t = math.sqrt(-2.0 * math.log(min(p, 1.0 - p)))
        z = (((((c[0] * t + c[1]) * t + c[2]) * t + c[3]) * t + c[4]) * t + c[5]) / (
            (((d[0] * t + d[1]) * t + d[2]) * t + d[3]) * t + 1.0
        )
        z = z if p < 0.5 else -z
    h = 2.0 / (9.0 * dof)
    return dof * max(1.0 - h + z * math.sqrt(h), 0.0) ** 3


# ---------------------------------------------------------------- start
def orthogonal_start(theta: np.ndarray, points: np.ndarray, unit: str = "mm") -> Theodolite:
    """The orthogonal, intersecting instrument that best explains the observed beams.

    1. Per pose with 2+ distinct points: beam line by SVD (centroid, principal direction).
    2. Centre C: least-squares point nearest all beams, ``(sum Pi_i) C = sum Pi_i c_i``
       with ``Pi_i = I - d_i d_i^T``.
    3. Beam directions signed to point from C towards the points.
    4. Orthogonal model ``u_i = Q Rz(t1_i) Rx(t2_i + c) e_y``: for each ``c`` on a
       grid (refined), ``Q`` by Kabsch (orthogonal Procrustes); the best ``c`` wins.
       Then ``V1 = Q e_z``, ``V2 = Q e_x``, ``VL = Q Rx(c) e_y``, all lines through C.

    Args:
        theta: (M, 2) angles [rad].
        points: (M, 3) [unit].
        unit: Unit of the points.

    Returns:
        Instrument named ``"orthogonal-start"``.

    Raises:
        SolverError: fewer than 3 poses with two or more distinct points.
    """
    theta, points = _check_inputs(theta, points)
    pose_theta, idx = group_poses(theta)
    scale = float(np.ptp(points, axis=0).max()) or 1.0
    cents, dirs, th = [], [], []
    for i in range(pose_theta.shape[0]):
        X = points[idx == i]
        if X.shape[0] < 2:
            continue
        c = X.mean(axis=0)
        _, s, vt = np.linalg.svd(X - c)
        if s[0] <= 1e-9 * scale:
            continue
        cents.append(c)
        dirs.append(vt[0])
        th.append(pose_theta[i])
    if len(dirs) < 3:
        raise SolverError(
            f"only {len(dirs)} pose(s) have two or more distinct points on the beam; "
            "the orthogonal start needs 3 (measure several points per pose, or give --initial)"
        )
    cents_a, dirs_a, th_a = np.array(cents), np.array(dirs), np.array(th)
    Pi = np.eye(3)[None] - dirs_a[:, :, None] * dirs_a[:, None, :]
    A = Pi.sum(axis=0)
    rhs = np.einsum("kij,kj->i", Pi, cents_a)
    C = np.linalg.lstsq(A, rhs, rcond=None)[0]
    sgn = np.sign(np.einsum("ki,ki->k", cents_a - C, dirs_a))
    u = dirs_a * np.where(sgn == 0, 1.0, sgn)[:, None]
    ez, ex, ey = np.array([0.0, 0, 1]), np.array([1.0, 0, 0]), np.array([0.0, 1, 0])

    def fit(c: float) -> tuple[float, np.ndarray]:
        m = rotate_vector(ez, th_a[:, 0], rotate_vector(ex, th_a[:, 1] + c, np.broadcast_to(ey, u.shape)))
        B = u.T @ m
        U, _, Wt = np.linalg.svd(B)
        Dg = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Wt)) or 1.0])
        Q = U @ Dg @ Wt
        cost = float(np.sum((u - m @ Q.T) ** 2))
        return cost, Q

    grid = np.linspace(-np.pi, np.pi, 73)[:-1]
    costs = [fit(c)[0] for c in grid]
    c0 = float(grid[int(np.argmin(costs))])
    lo, hi = c0 - np.pi / 36, c0 + np.pi / 36
    for _ in range(60):  # golden-section refinement of c
        m1 = hi - (hi - lo) * 0.618033988749895
        m2 = lo + (hi - lo) * 0.618033988749895
        if fit(m1)[0] < fit(m2)[0]:
            hi = m2
        else:
            lo = m1
    c = 0.5 * (lo + hi)
    Q = fit(c)[1]
    v1, v2 = Q @ ez, Q @ ex
    vl = Q @ rotate_vector(ex, c, ey)
    return Theodolite.from_axes(v1, C, v2, C, vl, C, unit=unit, name="orthogonal-start")


# ---------------------------------------------------------------- result
@dataclass
class CalibrationResult:
    """Result of :func:`calibrate`.

    Attributes:
        instrument: Calibrated instrument (tracker frame, observation unit), points
            re-centred to the feet from the instrument centre.
        residuals: (M,) distance of each point from its beam [unit].
        rms: Root mean square of ``residuals`` [unit].
        max: Largest residual [unit].
        sigma0: A-posteriori standard deviation of one residual component [unit].
        std: (12,) parameter standard deviations (:data:`PARAM_NAMES`; rad or unit).
        covariance: (12, 12) parameter covariance.
        correlation: (12, 12) parameter correlations.
        basis: (3, 2, 3) tangent bases ``e1, e2`` of the three axes the parameters use.
        direction_std: (3, 3) std of the Cartesian direction components per axis.
        point_std: (3, 3) std of the Cartesian point components per axis [unit]
            (moves perpendicular to the axis only; along it the point is a convention).
        condition_number: Of the column-scaled Jacobian at the solution.
        iterations: Accepted LM steps.
        converged: Whether the step fell below the tolerance.
        n_observations, n_poses: Rows and distinct angle pairs.
        distinct_theta1, distinct_theta2: Distinct values (see :func:`distinct_angles`).
        span_theta1, span_theta2: Their circular spans [rad].
        warnings: Human-readable warnings (poor conditioning, poorly spread
            points, implausible residuals, no convergence).
        start: The starting instrument.
        spread_median: Median :func:`pose_spread` (0 without multi-point poses).
        sigma: The stated tracker noise [unit], or None.
        sigma_ratio: ``sigma0 / sigma`` (None without sigma).
        chi2_bounds: Accepted range of ``sum |r|^2 / sigma^2`` (None without sigma).
    """

    instrument: Theodolite
    residuals: np.ndarray
    rms: float
    max: float
    sigma0: float
    std: np.ndarray
    covariance: np.ndarray
    correlation: np.ndarray
    basis: np.ndarray
    direction_std: np.ndarray
    point_std: np.ndarray
    condition_number: float
    iterations: int
    converged: bool
    n_observations: int
    n_poses: int
    distinct_theta1: int
    distinct_theta2: int
    span_theta1: float
    span_theta2: float
    warnings: list = field(default_factory=list)
    start: Theodolite | None = None
    spread_median: float = 0.0
    sigma: float | None = None
    sigma_ratio: float | None = None
    chi2_bounds: tuple | None = None

    @property
    def ok(self) -> bool:
        """Converged and no warning."""
        return self.converged and not self.warnings

    def to_report(self) -> dict:
        """JSON-ready report (floats at round-trip precision)."""

        def fl(a):
            return np.asarray(a, dtype=float).tolist()

        return {
            "unit": self.instrument.unit,
            "instrument": self.instrument.to_dict(),
            "n_observations": self.n_observations,
            "n_poses": self.n_poses,
            "distinct_theta1": self.distinct_theta1,
            "distinct_theta2": self.distinct_theta2,
            "span_theta1_rad": self.span_theta1,
            "span_theta2_rad": self.span_theta2,
            "residual_rms": self.rms,
            "residual_max": self.max,
            "sigma0": self.sigma0,
            "iterations": self.iterations,
            "converged": self.converged,
            "condition_number": self.condition_number,
            "parameters": list(PARAM_NAMES),
            "parameter_units": ["rad", "rad", "unit", "unit"] * 3,
            "std": fl(self.std),
            "correlation": fl(self.correlation),
            "basis": {a: {"e1": fl(self.basis[k, 0]), "e2": fl(self.basis[k, 1])} for k, a in enumerate(_AXES)},
            "direction_std": {a: fl(self.direction_std[k]) for k, a in enumerate(_AXES)},
            "point_std": {a: fl(self.point_std[k]) for k, a in enumerate(_AXES)},
            "spread_median": self.spread_median,
            "sigma": self.sigma,
            "sigma_ratio": self.sigma_ratio,
            "chi2_bounds": None if self.chi2_bounds is None else list(self.chi2_bounds),
            "warnings": list(self.warnings),
        }


# ---------------------------------------------------------------- solver
def _levenberg_marquardt(
    lines: np.ndarray, theta: np.ndarray, points: np.ndarray, scale: np.ndarray, max_iter: int, step_tol: float
):
    """Levenberg-Marquardt (Marquardt's diagonal scaling) on ``sum |r|^2`` from ``lines``.

    Returns ``(lines, r, J, cost, converged, steps)`` at the solution (steps: accepted steps).
    """
    r, J = residuals_and_jacobian(lines, theta, points)
    cost = float(np.sum(r * r))
    lam = 1e-3
    converged = False
    steps = 0  # accepted LM steps
    for _it in range(max_iter):
        Jf = J.reshape(-1, N_PARAMS)
        A = Jf.T @ Jf
        g = Jf.T @ r.reshape(-1)
        # the undamped Gauss-Newton step measures the distance from the minimum
        gn = -np.linalg.lstsq(A, g, rcond=None)[0]
        gn_step = float(np.max(np.abs(gn) / scale))
        if gn_step < step_tol or cost == 0.0:
            # converged; one last Gauss-Newton step polishes to rounding level
            new = apply_update(lines, gn)
            r_new, J_new = residuals_and_jacobian(new, theta, points)
            c_new = float(np.sum(r_new * r_new))
            if np.isfinite(c_new) and c_new <= cost:
                lines, r, J, cost = new, r_new, J_new, c_new
            converged = True
            break
        dA = np.diag(A).copy()
        dA[dA <= 0] = 1e-300
        accepted = False
        for _ in range(40):
            try:
                delta = -np.linalg.solve(A + lam * np.diag(dA), g)
            except np.linalg.LinAlgError:
                lam *= 10.0
                continue
            new = apply_update(lines, delta)
            r_new, J_new = residuals_and_jacobian(new, theta, points)
            c_new = float(np.sum(r_new * r_new))
            if np.isfinite(c_new) and c_new <= cost:
                lines, r, J, cost = new, r_new, J_new, c_new
                lam = max(lam / 10.0, 1e-12)
                accepted = True
                steps += 1
                break
            lam *= 10.0
        if not accepted:
            # no step lowers the cost: at the minimum to rounding if Gauss-Newton
            # only asks for a tiny step, else stuck
            converged = gn_step < 1e-8
            break
        if float(np.max(np.abs(delta) / scale)) < step_tol:
            converged = True
            break

    return lines, r, J, cost, converged, steps


def _covariance(J: np.ndarray, cost: float, M: int):
    """Condition number, sigma0, covariance, std and correlations of the 12 parameters.

    ``cov = s^2 (J^T J)^-1`` with ``s^2 = cost / (2 M - 12)``.

    Raises:
        SolverError: a parameter without effect, or condition number >= 1e12.
    """
    Jf = J.reshape(-1, N_PARAMS)
    col = np.linalg.norm(Jf, axis=0)
    if not np.all(col > 0):
        raise SolverError("some parameters do not affect the residuals: not identifiable")
    sv = np.linalg.svd(Jf / col, compute_uv=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
    if not cond < 1e12:
        raise SolverError(
            f"the poses do not determine the 12 line parameters (condition number {cond:.3g}); "
            "use more distinct, well-spread theta1 and theta2 values"
        )
    dof = 2 * M - N_PARAMS
    sigma0 = math.sqrt(cost / dof) if dof > 0 else math.nan
    Ainv = np.linalg.inv(Jf.T @ Jf)
    cov = sigma0**2 * Ainv
    std = np.sqrt(np.maximum(np.diag(cov), 0.0))
    sc = np.sqrt(np.diag(Ainv))
    corr = Ainv / np.outer(sc, sc)

    return cond, dof, sigma0, cov, std, corr


def _axis_stds(lines: np.ndarray, cov: np.ndarray):
    """Tangent bases (3, 2, 3) and Cartesian direction and point std (3, 3) per axis."""
    basis = np.empty((3, 2, 3))
    dstd = np.empty((3, 3))
    pstd = np.empty((3, 3))
    for k in range(3):
        e1, e2 = _tangent_basis(lines[k, 0])
        basis[k] = (e1, e2)
        E = np.stack([e1, e2], axis=1)
        dstd[k] = np.sqrt(np.maximum(np.diag(E @ cov[4 * k : 4 * k + 2, 4 * k : 4 * k + 2] @ E.T), 0))
        pstd[k] = np.sqrt(np.maximum(np.diag(E @ cov[4 * k + 2 : 4 * k + 4, 4 * k + 2 : 4 * k + 4] @ E.T), 0))

    return basis, dstd, pstd


def _warnings(
    theo,
    theta: np.ndarray,
    points: np.ndarray,
    counts,
    cond: float,
    corr: np.ndarray,
    converged: bool,
    steps: int,
    sigma: float | None,
    cost: float,
    dof: int,
    sigma0: float,
    unit: str,
):
    """Human-readable warnings of a calibration, and ``(spread_median, sigma_ratio, chi2_bounds)``."""
    n1, span1, n2, span2 = counts
    warnings = []
    if np.abs(theta).max() > 2.0 * np.pi + 1e-9:
        warnings.append("some angles exceed 2 pi in magnitude: degrees read as radians? (use --degrees)")
    for nm, n, span in (("theta1", n1, span1), ("theta2", n2, span2)):
        if n < MIN_DISTINCT:
            warnings.append(
                f"only {n} distinct {nm} values: poorly conditioned (use at least {MIN_DISTINCT}, well spread)"
            )
        elif span < MIN_SPAN:
            warnings.append(
                f"{nm} spans only {math.degrees(span):.3g} deg: poorly conditioned "
                f"(spread the poses over at least {math.degrees(MIN_SPAN):.0f} deg)"
            )
    if cond > MAX_CONDITION:
        warnings.append(
            f"condition number {cond:.3g} of the scaled Jacobian exceeds {MAX_CONDITION:.0e}: poorly conditioned"
        )
    iu = np.triu_indices(N_PARAMS, 1)
    high = np.abs(corr[iu]) > MAX_CORRELATION
    for i, j in zip(iu[0][high], iu[1][high]):
        warnings.append(
            f"parameters {PARAM_NAMES[i]} and {PARAM_NAMES[j]} correlate {corr[i, j]:+.6f}: poorly conditioned"
        )
    P, V = theo.forward(theta)
    behind = int(np.count_nonzero(np.einsum("mi,mi->m", points - P, V) <= 0))
    if behind:
        warnings.append(
            f"{behind} point(s) lie behind the laser of the calibrated instrument (wrong start? give --initial)"
        )
    if not converged:
        warnings.append(f"Levenberg-Marquardt did not converge in {steps} iterations")
    spread = pose_spread(theo, theta, points)
    spread_median = float(np.median(spread)) if spread.size else 0.0
    if spread_median < MIN_SPREAD:
        warnings.append(
            f"points poorly spread along the beams: a pose's points span {spread_median:.3g} "
            f"of their distance from the instrument (median over {spread.size} multi-point "
            f"poses; want >= {MIN_SPREAD:g}): the fit may be a wrong local minimum even if it "
            "converged; measure each beam near and far"
        )
    sigma_ratio = chi2_lo = chi2_hi = None
    if sigma is not None and dof > 0:
        sigma_ratio = sigma0 / sigma
        stat = cost / sigma**2
        chi2_lo, chi2_hi = chi2_quantile(CHI2_ALPHA, dof), chi2_quantile(1.0 - CHI2_ALPHA, dof)
        if stat > chi2_hi:
            warnings.append(
                f"residuals implausibly large for tracker noise {sigma:g} {unit}: sigma0 "
                f"{sigma0:.4g} {unit} is {sigma_ratio:.3g} x sigma (chi-square {stat:.4g} > "
                f"{chi2_hi:.4g}, the {1 - CHI2_ALPHA:g} quantile for {dof} dof): wrong solution "
                "(local minimum), outliers, or --sigma too small"
            )
        elif stat < chi2_lo:
            warnings.append(
                f"residuals implausibly small for tracker noise {sigma:g} {unit}: sigma0 "
                f"{sigma0:.4g} {unit} is {sigma_ratio:.3g} x sigma (chi-square {stat:.4g} < "
                f"{chi2_lo:.4g}, the {CHI2_ALPHA:g} quantile): --sigma too large?"
            )

    return warnings, spread_median, sigma_ratio, (None if chi2_lo is None else (chi2_lo, chi2_hi))


def calibrate(
    theta: np.ndarray,
    points: np.ndarray,
    unit: str = "mm",
    initial: Theodolite | None = None,
    *,
    name: str = "calibrated",
    max_iter: int = 200,
    step_tol: float = 1e-13,
    sigma: float | None = None,
) -> CalibrationResult:
    """Estimate the three home axis lines from tracker points on the beam (12 parameters).

    Levenberg-Marquardt (Marquardt's diagonal scaling) on ``sum |r|^2`` with
    ``r = D - (D.V) V`` (module docstring), analytic Jacobian
    :func:`residuals_and_jacobian`.

    Args:
        theta: (M, 2) encoder angles [rad], one row per point.
        points: (M, 3) tracker points on the beam [unit], tracker frame.
        unit: Unit of the points, ``"mm"`` or ``"m"``; the result uses it.
        initial: Starting instrument (converted to ``unit``); default the
            orthogonal start :func:`orthogonal_start`.
        name: Name of the calibrated instrument.
        max_iter: Iteration limit.
        step_tol: Converged when the largest step component (rotations [rad],
            moves divided by the data's size) is below this.
        sigma: Expected tracker noise per coordinate [unit], optional.  Then
            ``(2M - 12) sigma0^2 / sigma^2`` is tested against its chi-square
            distribution; outside the central ``1 - 2 CHI2_ALPHA`` a warning is
            given (a wrong local minimum, outliers, or a wrong sigma).

    Warnings (in the result and its report) also flag poorly spread points:
    the median :func:`pose_spread` below :data:`MIN_SPREAD` (or no pose with
    two points), where a converged fit may still be a wrong local minimum.

    Returns:
        :class:`CalibrationResult`.

    Raises:
        SolverError: shapes, non-finite rows, fewer than 12 poses, a single
            theta1 or theta2 value, too few multi-point poses for the start, or a
            rank-deficient Jacobian (parameters not identifiable from the poses).
    """
    if unit not in UNITS:
        raise SolverError(f"unknown unit {unit!r}; use one of {sorted(UNITS)}")
    if sigma is not None and not (math.isfinite(sigma) and sigma > 0):
        raise SolverError(f"sigma (expected tracker noise) must be a finite number > 0, got {sigma!r}")
    theta, points = _check_inputs(theta, points)
    M = theta.shape[0]
    pose_theta, _ = group_poses(theta)
    K = pose_theta.shape[0]
    if K < N_PARAMS:
        raise SolverError(
            f"only {K} distinct pose(s) (theta1, theta2); at least {N_PARAMS} are needed, one per parameter"
        )
    n1, span1 = distinct_angles(pose_theta[:, 0])
    n2, span2 = distinct_angles(pose_theta[:, 1])
    for nm, n in (("theta1", n1), ("theta2", n2)):
        if n < 2:
            raise SolverError(
                f"all poses have a single {nm} value; the axis lines are not identifiable "
                f"(turn {nm} to at least 3 well-spread values)"
            )
    start = initial.in_unit(unit) if initial is not None else orthogonal_start(theta, points, unit)
    lines = _recentre(_lines_of(start))
    length = float(np.sqrt(np.mean(np.sum((points - lines[1, 1]) ** 2, axis=1)))) or 1.0
    scale = np.array([1.0, 1.0, length, length] * 3)  # rad, rad, unit, unit

    lines, r, J, cost, converged, steps = _levenberg_marquardt(lines, theta, points, scale, max_iter, step_tol)
    cond, dof, sigma0, cov, std, corr = _covariance(J, cost, M)
    res = np.linalg.norm(r, axis=1)
    basis, dstd, pstd = _axis_stds(lines, cov)
    theo = _theo(lines, unit, name)
    warnings, spread_median, sigma_ratio, chi2_bounds = _warnings(
        theo, theta, points, (n1, span1, n2, span2), cond, corr, converged, steps, sigma, cost, dof, sigma0, unit
    )
    return CalibrationResult(
        instrument=theo,
        residuals=res,
        rms=float(np.sqrt(np.mean(res**2))),
        max=float(res.max()),
        sigma0=sigma0,
        std=std,
        covariance=cov,
        correlation=corr,
        basis=basis,
        direction_std=dstd,
        point_std=pstd,
        condition_number=cond,
        iterations=steps,
        converged=converged,
        n_observations=M,
        n_poses=K,
        distinct_theta1=n1,
        distinct_theta2=n2,
        span_theta1=span1,
        span_theta2=span2,
        warnings=warnings,
        start=start,
        spread_median=spread_median,
        sigma=sigma,
        sigma_ratio=sigma_ratio,
        chi2_bounds=chi2_bounds,
    )


# ---------------------------------------------------------------- simulation
def simulate_observations(
    theo: Theodolite,
    theta: np.ndarray,
    distances: np.ndarray,
    noise: float = 0.0,
    rng: np.random.Generator | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Tracker points on the beam: ``X = P(theta) + s V(theta) + noise`` (eqs. 9-10).

    Args:
        theo: Instrument (its unit applies to ``distances`` and ``noise``).
        theta: (K, 2) poses [rad].
        distances: (K, n) or (n,) distances along the beam from P [unit].
        noise: Isotropic Gaussian standard deviation per coordinate [unit].
        rng: Random generator (needed when noise > 0).

    Returns:
        ``(theta_rows (K*n, 2), points (K*n, 3))``.
    """
    theta = np.asarray(theta, dtype=float)
    s = np.broadcast_to(np.asarray(distances, dtype=float), (theta.shape[0], np.shape(distances)[-1]))
    P, V = theo.forward(theta)
    X = P[:, None, :] + s[..., None] * V[:, None, :]
    if noise > 0:
        if rng is None:
            raise SolverError("simulate_observations: noise > 0 needs rng")
        X = X + rng.normal(scale=noise, size=X.shape)
    th = np.repeat(theta, s.shape[1], axis=0)
    return th, X.reshape(-1, 3)
