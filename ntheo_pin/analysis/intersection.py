"""Measuring points by intersecting the beams of two or more stations, and guidance.

A measurement system of K N-theodolites ("stations"), all described in one
common frame and one length unit, measures a point by aiming every beam at it:
station k at angles ``theta_k`` has the beam line ``(P_k, V_k)`` of eqs. 9-10.

Intersection (least squares).  The point X nearest all beams minimises
``sum_k |Pi_k (X - P_k)|^2`` with ``Pi_k = I - V_k V_k^T``:

    A X = b,   A = sum_k Pi_k,   b = sum_k Pi_k P_k.

For two beams X is the midpoint of their common perpendicular.  ``miss`` is
the largest distance of X from any beam (for two stations half the common
perpendicular); ``separation`` is the largest common-perpendicular length of
any two beams (for two stations the common perpendicular itself).

Conditioning.  The eigenvalues of A are in [0, K]; for two beams at angle
alpha the smallest is ``1 - cos(alpha)``.  A row whose smallest eigenvalue is
below ``1 - cos(min_angle)`` is ``ill_conditioned`` (beams parallel or nearly
so): no point is returned (NaN coordinates with that status) instead of a
far-away point.

First-order uncertainty.  Differentiating ``A X = b``:
``A dX = sum_k [Pi_k dP_k - (dV_k V_k^T + V_k dV_k^T)(P_k - X)]``, where an
angle error moves beam k by the spatial twist of eq. 17,
``dP = w x P + v``, ``dV = w x V``.  With independent angle errors of standard
deviation sigma on every angle, ``cov(X) = sigma^2 G G^T``, G = dX/dtheta (3, 2K).

Consistency.  Beams that do not meet are not a measurement of one point.  For
every pair of beams (i, j) not within ``min_angle`` of parallel the signed
separation ``d = (F_j - F_i) . n``, n = unit(V_i x V_j), F the feet of the
common perpendicular, has the first-order change ``dd = n . (dF_j - dF_i)``
with ``dF = w x F + v`` for each angle's twist (the change of n does not enter:
``(F_j - F_i) . dn = d n . dn = 0``), so ``sigma_d^2 = sigma^2 sum (n . dF)^2``
over the 4 angles.  ``separation_sigmas`` is the largest ``|d| / sigma_d`` over
the pairs (sigma_d floored at 1e-12 of the beam lengths, rounding).  A row is
``inconsistent`` when it exceeds ``max_sigmas`` (default 5, as a metrologist's
5-sigma rule: a Gaussian false alarm about 6e-7 per pair).  The test only knows
the stated angle sigma: calibration and target errors widen the real scatter,
so include them in ``angle_sigma`` or raise ``max_sigmas``.

Guidance: :func:`guide` aims every station at each nominal point
(:meth:`ntheo_pin.Theodolite.aim`), so a campaign can be driven from
a list of points; its angles are the input of :func:`intersect`.

Frames and units: the common frame; lengths in the stations' unit; angles rad.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..core.geometry import line_foot
from ..core.instrument import Instrument
from ..core.kinematics import forward, spatial_jacobian
from ..core.types import ArrayLike, Backend, Face, FaceRule, Method
from ..core.units import ARCSEC
from ..errors import SolverError
from ..solve.dispatch import aim
from ..solve.result import RESIDUAL_TOL, SINGULAR_TOL, check_targets

__all__ = [
    "ARCSEC",
    "MIN_ANGLE",
    "MAX_SIGMAS",
    "INTERSECT_STATUSES",
    "IntersectionResult",
    "GuideResult",
    "check_stations",
    "intersect",
    "line_separation",
    "guide",
]

#: Default smallest effective intersection angle [rad] (1 mrad, about 0.057 deg).
MIN_ANGLE = 1e-3
#: Default consistency threshold: separation in standard deviations.
MAX_SIGMAS = 5.0
INTERSECT_STATUSES = ("ok", "ill_conditioned", "behind", "inconsistent")


def check_stations(stations: Sequence[Instrument], minimum: int = 2) -> str:
    """Validate a list of stations: at least ``minimum``, all in one unit.

    Returns:
        The common unit.

    Raises:
        SolverError: too few stations, or stations in different units.
    """
    stations = list(stations)
    if len(stations) < minimum:
        raise SolverError(f"at least {minimum} station(s) are needed, got {len(stations)}")
    units = [s.unit for s in stations]
    if len(set(units)) != 1:
        desc = ", ".join(f"station {i + 1} ({s.name}): {s.unit}" for i, s in enumerate(stations))
        raise SolverError(f"all stations must share one unit; got {desc}")
    return units[0]


def line_separation(P1: np.ndarray, V1: np.ndarray, P2: np.ndarray, V2: np.ndarray) -> np.ndarray:
    """Length of the common perpendicular of two lines (distance of parallel lines), (...).

    Args:
        P1, V1, P2, V2: points and unit directions, shape (..., 3).
    """
    n = np.cross(V1, V2)
    nn = np.linalg.norm(n, axis=-1)
    d = P2 - P1
    skew = np.abs(np.einsum("...i,...i->...", d, n)) / np.where(nn > 0, nn, 1.0)
    par = np.linalg.norm(np.cross(d, V1), axis=-1)
    return np.where(nn > 1e-12, skew, par)


@dataclass
class IntersectionResult:
    """Points measured by intersecting beams (one row per angle set).

    Attributes:
        point: (N, 3) least-squares point [unit]; NaN where ill_conditioned.
        miss: (N,) largest distance of the point from any beam [unit]; NaN where ill_conditioned.
        separation: (N,) largest common-perpendicular length of two beams [unit].
        covariance: (N, 3, 3) first-order covariance of the point [unit^2].
        std: (N, 3) standard deviations of x, y, z [unit].
        std_total: (N,) ``sqrt(trace(covariance))`` [unit].
        range: (N, K) signed distance along each beam to the point's foot [unit].
        min_eigenvalue: (N,) smallest eigenvalue of ``A = sum Pi_k`` (conditioning).
        separation_sigmas: (N,) largest pair separation over its first-order
            standard deviation (module docstring); 0 where no pair qualifies.
        status: (N,) ``ok``, ``ill_conditioned``, ``behind`` (behind some laser)
            or ``inconsistent`` (beams farther apart than ``max_sigmas``).
        angle_sigma: Angle standard deviation used [rad].
    """

    point: np.ndarray
    miss: np.ndarray
    separation: np.ndarray
    covariance: np.ndarray
    std: np.ndarray
    std_total: np.ndarray
    range: np.ndarray
    min_eigenvalue: np.ndarray
    status: np.ndarray
    angle_sigma: float
    separation_sigmas: np.ndarray

    @property
    def ok(self) -> np.ndarray:
        """(N,) rows with status ok."""
        return self.status == "ok"

    def __len__(self) -> int:
        return int(self.point.shape[0])


def _pair_sigmas(P, V, S, i, j, angle_sigma, min_angle):
    """``|d| / sigma_d`` of beams i, j (module docstring), (N,); 0 for near-parallel pairs."""
    n = np.cross(V[:, i], V[:, j])
    nn = np.linalg.norm(n, axis=-1)
    usable = nn > math.sin(min_angle)
    n = n / np.where(usable, nn, 1.0)[:, None]
    # feet of the common perpendicular (near-parallel rows: any point, they count 0)
    Fi, Fj = P[:, i].copy(), P[:, j].copy()
    u = usable
    Fi[u] = line_foot(V[u, i], P[u, i], V[u, j], P[u, j])
    Fj[u] = line_foot(V[u, j], P[u, j], V[u, i], P[u, i])
    d = np.einsum("ni,ni->n", Fj - Fi, n)
    var = np.zeros(len(d))
    for k, F, sign in ((i, Fi, -1.0), (j, Fj, 1.0)):
        for c in range(2):
            w, v = S[k][:, :3, c], S[k][:, 3:, c]
            var += (sign * np.einsum("ni,ni->n", n, np.cross(w, F) + v)) ** 2
    scale = (
        np.linalg.norm(Fi - P[:, i], axis=-1)
        + np.linalg.norm(Fj - P[:, j], axis=-1)
        + np.linalg.norm(P[:, i] - P[:, j], axis=-1)
    )
    sd = np.maximum(angle_sigma * np.sqrt(var), 1e-12 * scale)
    return np.where(usable, np.abs(d) / np.where(sd > 0, sd, 1.0), 0.0)


def intersect(
    stations: Sequence[Instrument],
    angles: np.ndarray,
    *,
    angle_sigma: float = ARCSEC,
    min_angle: float = MIN_ANGLE,
    max_sigmas: float = MAX_SIGMAS,
) -> IntersectionResult:
    # long: the least-squares point, its covariance and the per-station diagnostics
    """Least-squares point nearest the beams of K >= 2 stations (module docstring).

    Args:
        stations: K instruments in one common frame and unit.
        angles: (N, K, 2) angles [rad]: ``angles[n, k] = (theta1, theta2)`` of station k.
        angle_sigma: Standard deviation of every angle reading [rad] for the
            first-order covariance.
        min_angle: Rows whose effective intersection angle is below this [rad]
            (smallest eigenvalue of A below ``1 - cos(min_angle)``) are ``ill_conditioned``.
        max_sigmas: Rows whose beams are farther apart than this many first-order
            standard deviations of their separation are ``inconsistent``.

    Returns:
        :class:`IntersectionResult`.

    Raises:
        SolverError: fewer than 2 stations, mixed units, bad shape, non-finite angles,
            negative sigma.
    """
    stations = list(stations)
    check_stations(stations)
    K = len(stations)
    th = np.asarray(angles, dtype=float)
    if th.ndim == 2 and th.shape == (K, 2):
        th = th[None]
    if th.ndim != 3 or th.shape[1:] != (K, 2):
        raise SolverError(f"angles must have shape (N, {K}, 2) for {K} stations, got {np.shape(angles)}")
    bad = ~np.isfinite(th).all(axis=(1, 2))
    if bad.any():
        raise SolverError(f"angle row {int(np.flatnonzero(bad)[0])} is not finite")
    if not (math.isfinite(angle_sigma) and angle_sigma >= 0):
        raise SolverError(f"angle_sigma must be finite and >= 0, got {angle_sigma!r}")
    if not max_sigmas > 0:
        raise SolverError(f"max_sigmas must be > 0, got {max_sigmas!r}")
    N = th.shape[0]
    P = np.empty((N, K, 3))
    V = np.empty((N, K, 3))
    for k, s in enumerate(stations):
        P[:, k], V[:, k] = forward(s, th[:, k])
    Pi = np.eye(3) - V[..., :, None] * V[..., None, :]  # (N, K, 3, 3)
    A = Pi.sum(axis=1)
    b = np.einsum("nkij,nkj->ni", Pi, P)
    lam, Q = np.linalg.eigh(A)
    lmin = lam[:, 0]
    good = lmin >= 1.0 - math.cos(min_angle)
    inv_lam = np.where(good[:, None], 1.0 / np.where(lam > 0, lam, 1.0), 0.0)
    Ainv = np.einsum("nij,nj,nkj->nik", Q, inv_lam, Q)
    X = np.einsum("nij,nj->ni", Ainv, b)
    D = X[:, None, :] - P
    rng = np.einsum("nki,nki->nk", D, V)
    dist = np.linalg.norm(D - rng[..., None] * V, axis=-1)
    miss = dist.max(axis=1)
    sep = np.zeros(N)
    for i in range(K):
        for j in range(i + 1, K):
            sep = np.maximum(sep, line_separation(P[:, i], V[:, i], P[:, j], V[:, j]))
    # first-order sensitivity G = dX/dtheta (N, 3, 2K)
    G = np.empty((N, 3, 2 * K))
    Sj = [spatial_jacobian(s, th[:, k]) for k, s in enumerate(stations)]  # (N, 6, 2) each
    zsep = np.zeros(N)
    for i in range(K):
        for j in range(i + 1, K):
            zsep = np.maximum(zsep, _pair_sigmas(P, V, Sj, i, j, angle_sigma, min_angle))
    for k in range(K):
        S = Sj[k]
        Pk, Vk = P[:, k], V[:, k]
        PX = Pk - X
        for c in range(2):
            w, v = S[:, :3, c], S[:, 3:, c]
            dP = np.cross(w, Pk) + v
            dV = np.cross(w, Vk)
            rhs = (
                np.einsum("nij,nj->ni", Pi[:, k], dP)
                - dV * np.einsum("ni,ni->n", Vk, PX)[:, None]
                - Vk * np.einsum("ni,ni->n", dV, PX)[:, None]
            )
            G[:, :, 2 * k + c] = np.einsum("nij,nj->ni", Ainv, rhs)
    cov = angle_sigma**2 * np.einsum("nik,njk->nij", G, G)
    std = np.sqrt(np.maximum(np.einsum("nii->ni", cov), 0.0))
    total = np.sqrt(np.maximum(np.einsum("nii->n", cov), 0.0))
    status = np.full(N, "ok", dtype="<U15")
    status[good & (zsep > max_sigmas)] = "inconsistent"
    status[good & (rng <= 0).any(axis=1)] = "behind"
    status[~good] = "ill_conditioned"
    nan = ~good
    X[nan] = np.nan
    miss[nan] = np.nan
    cov[nan] = np.nan
    std[nan] = np.nan
    total[nan] = np.nan
    rng[nan] = np.nan
    return IntersectionResult(
        point=X,
        miss=miss,
        separation=sep,
        covariance=cov,
        std=std,
        std_total=total,
        range=rng,
        min_eigenvalue=lmin,
        status=status,
        angle_sigma=float(angle_sigma),
        separation_sigmas=zsep,
    )


@dataclass
class GuideResult:
    """Angles that aim every station at each nominal point.

    Attributes:
        targets: (N, 3) nominal points [unit].
        theta: (N, K, 2) angles [rad] per point and station.
        status: (N, K) aiming status per station (see :mod:`ntheo_pin.solve.result`).
        residual: (N, K) distance of the point from the aimed beam [unit].
        range: (N, K) distance along the beam [unit].
        extra: Free-form details.
    """

    targets: np.ndarray
    theta: np.ndarray
    status: np.ndarray
    residual: np.ndarray
    range: np.ndarray
    extra: dict = field(default_factory=dict)

    @property
    def ok(self) -> np.ndarray:
        """(N,) points every station aims at with status ok."""
        return (self.status == "ok").all(axis=1)


def guide(
    stations: Sequence[Instrument],
    targets: ArrayLike,
    *,
    face: Face = 1,
    method: Method = "linear",
    face_rule: FaceRule = "strict",
    theta1_hint: float | ArrayLike | None = None,
    residual_tol: float = RESIDUAL_TOL,
    singular_tol: float = SINGULAR_TOL,
    backend: Backend = "auto",
    threads: int | None = None,
    step_tol: float | None = None,
    max_iter: int | None = None,
    diagnose: bool | None = None,
) -> GuideResult:
    """Aim every station at each nominal point (automatic guidance).

    Args:
        stations: K >= 1 instruments in one common frame and unit.
        targets: (N, 3) nominal points [unit].
        face: 1 or 2 (see :mod:`ntheo_pin.solve.result`), the same for every station.
        method: Aiming method (:func:`ntheo_pin.solve.dispatch.aim`, as every keyword below).
        face_rule: ``"strict"`` (every row on ``face``) or ``"prefer"`` (the other face where
            ``face`` has no in-limit solution; per station and row).
        theta1_hint: theta1 [rad] for targets on a station's vertical axis: a number or ``(N,)``.
        residual_tol: Line acceptance tolerance [relative].
        singular_tol: Axis distance below which a target is on the vertical axis [relative].
        backend: ``"auto"``, ``"numba"`` or ``"numpy"`` (the exact method's implementation).
        threads: Threads of the compiled kernels (None: every core).
        step_tol: Linear method only: stop when the step is below this [rad].
        max_iter: Linear method only: iteration cap.
        diagnose: Linear method only: name the cause of each failed row.

    Returns:
        :class:`GuideResult`; ``theta[:, k]`` is station k's aim (one row per target).

    Raises:
        SolverError: no station, mixed units, bad targets, bad face.
    """
    stations = list(stations)
    check_stations(stations, minimum=1)
    T = check_targets(targets)
    N, K = T.shape[0], len(stations)
    theta = np.empty((N, K, 2))
    status = np.empty((N, K), dtype="<U15")
    residual = np.empty((N, K))
    rng = np.empty((N, K))
    for k, s in enumerate(stations):
        res = aim(
            s,
            T,
            face=face,
            method=method,
            face_rule=face_rule,
            theta1_hint=theta1_hint,
            residual_tol=residual_tol,
            singular_tol=singular_tol,
            backend=backend,
            threads=threads,
            step_tol=step_tol,
            max_iter=max_iter,
            diagnose=diagnose,
        )
        if len(res) != N or not np.array_equal(res.index, np.arange(N)):
            raise SolverError("aiming returned other than one row per target")
        theta[:, k] = res.theta
        status[:, k] = res.status
        residual[:, k] = res.residual
        rng[:, k] = res.range
    return GuideResult(targets=T, theta=theta, status=status, residual=residual, range=rng)
