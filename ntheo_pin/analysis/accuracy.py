"""Accuracy simulation: first-order propagation, Monte Carlo and the paper's experiment.

The paper's stated purpose for the inverse model is to "simulate the spatial
distribution of measurement error" (section 6).  This module propagates the
error sources of its experiment (section 5), described by
:class:`ntheo_pin.analysis.error_model.ErrorModel` (sources, figures, distributions), to
the turntable angles and to the beam at the target.

First-order propagation (implicit function theorem).  The aiming condition is
``r(theta, T, p) = (T - P) x V = 0`` (eq. 12), with ``-dr/dtheta = J`` (eq. 22,
:func:`ntheo_pin.core.kinematics.aim_jacobian`), ``dr/dT = -hat(V)`` and
``dr/dp = M_p`` (analytic, :func:`sensitivities`).  Both ``dr/dT dT`` and the
columns of J lie in the plane normal to V, where J has rank 2, so the least
squares ``dtheta = J^+ (dr/dT dT + M_p dp)`` with ``J^+ = (J^T J)^-1 J^T`` is the
exact first-order solution (not an approximation of it).

Two uses are propagated:

* **measurement** (the experiment): angles computed from a tracker-measured spot
  with the calibrated model, minus the turntable readings:
  ``e = J^+ (dr/dT (dT_tracker + dT_psd) + M_p dp) - e_turntable``.
* **pointing** (aiming at a known point): miss vector of the true beam at the
  target when the calibrated model aims at a tracker-measured point and the
  turntable positions with its error: ``m = -J e_turntable - M_p dp - dr/dT dT``
  (its norm is the perpendicular miss distance, ``|m| / k`` the angular error).

Frames and units: base frame of the instrument at home; lengths in the
instrument unit inside the math (error-model figures are converted from um,
urad, arcsec on use); angles in rad.

Invariance.  Nothing depends on where the base frame is: the tracker error
grows with the distance from the instrument centre C (:func:`instrument_centre`,
the point of the horizontal axis nearest the vertical axis; the tracker is
taken to stand at the instrument, the model has no separate tracker station),
and every random vector (tracker and PSD coordinate errors, axis-calibration
errors) is drawn in the instrument frame of :func:`instrument_frame`.  A rigid
motion of the whole set-up (instrument and targets) therefore leaves every
result unchanged up to rounding (tested).

Degenerate instruments.  When the vertical and horizontal axes are less than
:data:`MIN_AXIS_ANGLE` from parallel the two rotations are not separable (the
error amplification is about 1 / angle) and every entry point raises
:class:`~ntheo_pin.errors.InstrumentError` naming the angle.  Grids of targets
and error maps live in :mod:`ntheo_pin.analysis.errormap`, the paper's
experiment (Table 3) in :mod:`ntheo_pin.analysis.paper`, the error model in
:mod:`ntheo_pin.analysis.error_model`.

Progress of long Monte Carlo runs is reported through an optional callback
(``progress(done, total)``), never printed here.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from ..core.geometry import instrument_centre
from ..core.instrument import Axis, Instrument
from ..core.kinematics import aim_jacobian, forward, forward_params, lines_params, wrap_angle
from ..core.lie import adjoint_about_line, dot
from ..errors import InstrumentError, SolverError
from ..solve.dispatch import aim
from ..solve.linear import gauss_newton
from .error_model import AXIS_SOURCES, DISTRIBUTIONS, SOURCES, ErrorModel, draw

__all__ = [
    "MIN_AXIS_ANGLE",
    "check_axes_separable",
    "BRANCH_JUMP",
    "instrument_frame",
    "perpendicular_basis",
    "axis_bases",
    "nominal_params",
    "perturbed_params",
    "perturbed_instrument",
    "solve_rows",
    "solve_params",
    "sensitivities",
    "Sensitivities",
    "SourceCovariance",
    "angle_covariance",
    "pointing_covariance",
    "monte_carlo_angles",
    "monte_carlo_pointing",
    "distance_m",
    "rng_for",
]

#: Smallest angle [rad] between the vertical and horizontal axes accepted by the
#: accuracy simulation: below it one arc second of turntable error becomes
#: radians of computed angle (amplification ~ 1 / angle = 1e6).
MIN_AXIS_ANGLE = 1e-6

#: A batched solve that ends farther than this [rad] from its start (either
#: angle) has left the solution branch it started on (:func:`solve_rows`).
BRANCH_JUMP = 0.1

#: Random-number stream of each part of a simulation (independent, seeded).
_STREAM = {
    "targets": 0,
    "turntable": 1,
    "tracker": 2,
    "psd": 3,
    "vertical_axis": 4,
    "horizontal_axis": 5,
    "laser_axis": 6,
}


def rng_for(seed: int, stream: str, chunk: int | None = None) -> np.random.Generator:
    """The seeded random stream of one part of a simulation (``stream`` a source or ``"targets"``).

    Streams are independent: a run with one error source alone uses the same
    draws as the full run.  ``chunk`` selects the sub-stream of one Monte
    Carlo chunk.
    """
    key = [int(seed), _STREAM[stream]] + ([] if chunk is None else [int(chunk)])
    return np.random.default_rng(key)


# =========================================================================== parameters
def check_axes_separable(theo: Instrument) -> None:
    """Check that the vertical and horizontal axes are at least :data:`MIN_AXIS_ANGLE` from parallel.

    The angle between the lines is ``atan2(|w1 x w2|, |w1 . w2|)`` [rad].

    Raises:
        InstrumentError: naming ``horizontal_axis.direction`` and the angle.
    """
    ang = float(
        np.arctan2(
            np.linalg.norm(np.cross(theo.vertical.direction, theo.horizontal.direction)),
            abs(float(theo.vertical.direction @ theo.horizontal.direction)),
        )
    )
    if not ang >= MIN_AXIS_ANGLE:
        raise InstrumentError(
            f"instrument '{theo.name}': the vertical and horizontal axes are only {ang:.3g} rad "
            f"from parallel (the accuracy simulation needs >= {MIN_AXIS_ANGLE:g} rad): theta1 "
            "and theta2 turn about nearly the same direction and cannot be told apart",
            field="horizontal_axis.direction",
        )


def instrument_frame(theo: Instrument) -> np.ndarray:
    """Orthonormal instrument frame, rows ``(e1, e2, e3)`` in the base frame, (3, 3).

    ``e3`` = vertical axis direction, ``e1`` = the horizontal axis direction made
    perpendicular to it, ``e2 = e3 x e1``.  It turns with the instrument, so
    draws expressed in it are invariant under a rigid motion of the set-up.

    Raises:
        InstrumentError: axes within :data:`MIN_AXIS_ANGLE` of parallel.
    """
    check_axes_separable(theo)
    e3 = np.asarray(theo.vertical.direction, dtype=float)
    w2 = np.asarray(theo.horizontal.direction, dtype=float)
    e1 = w2 - e3 * float(w2 @ e3)
    e1 /= np.linalg.norm(e1)
    return np.stack([e1, np.cross(e3, e1), e3])


def perpendicular_basis(d: np.ndarray, frame: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors ``n1, n2`` with ``(n1, n2, d)`` right-handed orthonormal, for unit d (3,).

    ``n1`` is the first row of ``frame`` (default: the base axes x, y, z) whose
    component perpendicular to d is longer than 0.5, made perpendicular to d;
    with :func:`instrument_frame` the basis turns with the instrument.
    """
    d = np.asarray(d, dtype=float)
    rows = np.eye(3) if frame is None else np.asarray(frame, dtype=float)
    for e in rows:  # at least two rows have |e x d| >= 1/sqrt(2)
        n1 = e - d * float(e @ d)
        if np.linalg.norm(n1) > 0.5:
            break
    n1 = n1 / np.linalg.norm(n1)
    return n1, np.cross(d, n1)


def axis_bases(theo: Instrument) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per axis (vertical, horizontal, laser) the basis ``(n1, n2)`` of its 4 error parameters.

    :func:`perpendicular_basis` in :func:`instrument_frame`; used alike by
    :func:`perturbed_params` and :func:`sensitivities`.
    """
    F = instrument_frame(theo)
    return [perpendicular_basis(ax.direction, F) for ax in (theo.vertical, theo.horizontal, theo.laser)]


_PKEYS = (("w1", "p1"), ("w2", "p2"), ("wl", "pl"))

#: The nominal axis lines as parameters (:func:`ntheo_pin.core.kinematics.lines_params`).
nominal_params = lines_params


def perturbed_params(
    theo: Instrument, model: ErrorModel, rng: Callable[[str], np.random.Generator], shape: tuple
) -> dict:
    """Axis lines with calibration errors drawn from ``model``, arrays of shape ``shape + (3,)``.

    Each line is turned about its point by a direction error ``a1 n1 + a2 n2``
    (then re-normalised) and moved by ``b1 n1 + b2 n2``, with ``n1, n2`` from
    :func:`axis_bases` (instrument frame) of the nominal direction.

    Args:
        theo: Nominal ('true') instrument.
        model: Error model (only the axis figures are used).
        rng: callable ``source name -> np.random.Generator``.
        shape: Batch shape.
    """
    nom = nominal_params(theo)
    sig = model.axis_sigma(theo.metres_per_unit) / DISTRIBUTIONS[model.axes_distribution]
    bases = axis_bases(theo)
    out = {}
    for i, ((wk, pk), src) in enumerate(zip(_PKEYS, AXIS_SOURCES)):
        w, p = nom[wk], nom[pk]
        sd, sp = sig[4 * i], sig[4 * i + 2]
        if sd == 0.0 and sp == 0.0:
            out[wk] = np.broadcast_to(w, tuple(shape) + (3,)).copy()
            out[pk] = np.broadcast_to(p, tuple(shape) + (3,)).copy()
            continue
        n1, n2 = bases[i]
        z = draw(rng(src), model.axes_distribution, tuple(shape) + (4,))
        wd = w + (sd * z[..., 0:1]) * n1 + (sd * z[..., 1:2]) * n2
        out[wk] = wd / np.linalg.norm(wd, axis=-1, keepdims=True)
        out[pk] = p + (sp * z[..., 2:3]) * n1 + (sp * z[..., 3:4]) * n2
    return out


def perturbed_instrument(theo: Instrument, model: ErrorModel, seed: int) -> Instrument:
    """One calibrated instrument: ``theo`` with one draw of the axis errors (seeded, same class)."""
    p = perturbed_params(theo, model, lambda s: rng_for(seed, s), ())
    return replace(
        theo,
        name=f"{theo.name}-calibrated",
        vertical=Axis(p["w1"], p["p1"]),
        horizontal=Axis(p["w2"], p["p2"]),
        laser=Axis(p["wl"], p["pl"]),
    )


# =========================================================================== solving
def solve_rows(
    params: dict,
    targets: np.ndarray,
    theta0: np.ndarray,
    *,
    step_tol: float = 1e-14,
    max_iter: int = 30,
    max_jump: float = BRANCH_JUMP,
) -> tuple[np.ndarray, np.ndarray]:
    """Iterate eq. 24 from ``theta0`` for batches of instruments and targets, with a status per row.

    :func:`ntheo_pin.solve.linear.gauss_newton` (the paper's eq. 24): every row
    runs until its largest step is below ``step_tol`` [rad] (or below the
    rounding floor ``1e-15 (|T| + |P|) / |T - P|`` of coordinates far from the
    base origin).  The iteration stays on the solution branch of its start
    or says so: a row is

    * ``ok``: converged, target in front (range k > 0, eq. 11) and within
      ``max_jump`` [rad] of ``theta0`` in both angles (theta1 wrapped);
    * ``behind``: converged to the back solution of the same line (k <= 0);
    * ``far_from_start``: converged farther than ``max_jump`` from the start
      (possibly another branch, e.g. the other face: it cannot be told apart);
    * ``singular``: singular J (target on the vertical axis);
    * ``not_converged``: no convergence in ``max_iter`` iterations.

    Args:
        params: Axis arrays broadcastable to ``(..., 3)`` (:func:`nominal_params`).
        targets: ``(..., 3)`` [instrument unit].
        theta0: ``(..., 2)`` start [rad], e.g. the nominal solution or the readings.
        step_tol: Convergence threshold on the step [rad].
        max_iter: Iteration limit.
        max_jump: Largest accepted distance from the start [rad].

    Returns:
        ``(theta (..., 2) [rad] not wrapped, status (...) str)``.
    """
    start = np.broadcast_to(theta0, np.broadcast_shapes(np.shape(theta0), np.shape(targets)[:-1] + (2,)))
    T = np.asarray(targets, dtype=float)
    th, _, done, sing = gauss_newton(
        params, T, start, step_tol=step_tol, max_iter=max_iter, det_rel=1e-24, rounding_floor=True
    )
    P, V = forward_params(params, th)
    k = dot(T - P, V)
    jump = np.max(np.abs(wrap_angle(th - start)), axis=-1)
    status = np.full(th.shape[:-1], "not_converged", dtype="<U13")
    status[done] = "ok"
    status[done & (jump > max_jump)] = "far_from_start"
    status[done & ~(k > 0)] = "behind"
    status[sing] = "singular"
    return th, status


def solve_params(
    params: dict,
    targets: np.ndarray,
    theta0: np.ndarray,
    *,
    step_tol: float = 1e-14,
    max_iter: int = 30,
    max_jump: float = BRANCH_JUMP,
) -> np.ndarray:
    """Aim batches of instruments at batches of targets by iterating eq. 24 from ``theta0``.

    Meant for small perturbations of a solved pose (Monte Carlo): :func:`solve_rows`,
    raising unless every row is ``ok`` (so a sample can never be counted on
    another solution branch, behind the laser, or unconverged).

    Args:
        params: Axis arrays broadcastable to ``(..., 3)``.
        targets: ``(..., 3)`` [instrument unit].
        theta0: ``(..., 2)`` start [rad], e.g. the nominal solution.
        step_tol: Stop when every step is below this [rad].
        max_iter: Iteration cap.
        max_jump: Largest accepted distance of a solution from its start [rad].

    Returns:
        ``(..., 2)`` angles [rad] (not wrapped).

    Raises:
        SolverError: some sample did not converge, hit a singular J, converged
            behind the laser or more than ``max_jump`` from its start.
    """
    th, status = solve_rows(params, targets, theta0, step_tol=step_tol, max_iter=max_iter, max_jump=max_jump)
    bad = status != "ok"
    if np.any(bad):
        kinds = {str(k): int(n) for k, n in zip(*np.unique(status[bad], return_counts=True))}
        raise SolverError(
            f"Monte Carlo solve failed for {int(bad.sum())} of {bad.size} samples "
            f"({kinds}; far_from_start: farther than {max_jump} rad from the start, "
            "singular: target on the vertical axis)"
        )
    return th


# =========================================================================== first order
@dataclass(frozen=True)
class Sensitivities:
    """First-order sensitivities of the aiming residual ``r = (T - P) x V`` (eq. 12) at solved poses.

    Shapes for N poses (or any leading shape ``...`` of the inputs); base frame,
    instrument unit, radians.

    Attributes:
        J: ``(N, 3, 2)`` ``-dr/dtheta`` (eq. 22) [unit/rad].
        J_pinv: ``(N, 2, 3)`` its least-squares inverse ``(J^T J)^-1 J^T`` [rad/unit].
        M_T: ``(N, 3, 3)`` ``dr/dT = -hat(V)`` [dimensionless].
        M_p: ``(N, 3, 12)`` ``dr/dp`` of the 12 axis parameters (two direction tilts [unit/rad]
            and two point shifts [dimensionless] per axis: vertical, horizontal, laser).
        P: ``(N, 3)`` laser point at the pose [unit].
        V: ``(N, 3)`` unit laser direction at the pose.
        beam_range: ``(N,)`` range ``(T - P).V`` of the target [unit].
    """

    J: np.ndarray
    J_pinv: np.ndarray
    M_T: np.ndarray
    M_p: np.ndarray
    P: np.ndarray
    V: np.ndarray
    beam_range: np.ndarray


@dataclass(frozen=True)
class SourceCovariance:
    """A first-order covariance per error source and of all of them together.

    The sources are :data:`~ntheo_pin.analysis.error_model.SOURCES`.

    Each field is ``(N, 2, 2)`` [rad^2] for angles (:func:`angle_covariance`) or
    ``(N, 3, 3)`` [instrument unit^2] for miss vectors (:func:`pointing_covariance`).
    ``cov["tracker"]`` (a source name, or ``"all"`` for ``total``) reads the same
    field; iterating gives the names, ``"all"`` included.

    Attributes:
        turntable, tracker, psd, vertical_axis, horizontal_axis, laser_axis: One source each.
        total: Their sum (the sources are independent).
    """

    turntable: np.ndarray
    tracker: np.ndarray
    psd: np.ndarray
    vertical_axis: np.ndarray
    horizontal_axis: np.ndarray
    laser_axis: np.ndarray
    total: np.ndarray

    def __getitem__(self, source: str) -> np.ndarray:
        """The covariance of ``source`` (one of :data:`SOURCES`, or ``"all"``)."""
        if source == "all":
            return self.total
        if source not in SOURCES:
            raise KeyError(f"unknown error source {source!r}; one of {', '.join(SOURCES)} or 'all'")
        return getattr(self, source)

    def __iter__(self):
        """The source names, then ``"all"``."""
        return iter(SOURCES + ("all",))

    def keys(self) -> tuple[str, ...]:
        """The source names, then ``"all"``."""
        return SOURCES + ("all",)


def _source_covariance(parts: dict[str, np.ndarray]) -> SourceCovariance:
    """A :class:`SourceCovariance` of the per-source arrays ``parts`` (their sum as ``total``)."""
    return SourceCovariance(**parts, total=np.sum([parts[k] for k in SOURCES], axis=0))


def sensitivities(theo: Instrument, theta: np.ndarray, targets: np.ndarray) -> Sensitivities:
    """Derivatives of the aiming residual ``r = (T - P) x V`` (eq. 12) at a solved pose.

    Parameters p (12): for each of the vertical, horizontal and laser axes
    ``[direction n1, direction n2, point n1, point n2]`` (bases of
    :func:`axis_bases`): a direction change ``delta d = a n`` is the
    small rotation ``phi = d x delta d`` of the line about its point, a point
    change ``b n`` a translation.  Each is the small rigid motion ``eta`` (twist
    ``[phi; p x phi]`` or ``[0; n]``) applied to that line; it moves the
    laser line by the spatial twist (eq. 18 adjoints, E_i = exp(xi_i^ theta_i))

    * vertical:   ``Delta = eta - Ad(E1) eta``
    * horizontal: ``Delta = Ad(E1) (eta - Ad(E2) eta)``
    * laser:      ``Delta = Ad(E1 E2) eta``

    and ``dP = w x P + v``, ``dV = w x V``, ``dr = -dP x V + (T - P) x dV``.

    Args:
        theo: Nominal instrument.
        theta: ``(N, 2)`` angles [rad] (normally the solution for ``targets``).
        targets: ``(N, 3)`` [instrument unit].

    Returns:
        :class:`Sensitivities`: ``J`` (N, 3, 2) = -dr/dtheta (eq. 22, [unit/rad]), ``J_pinv``
        (N, 2, 3), ``M_T`` (N, 3, 3) = dr/dT, ``M_p`` (N, 3, 12) = dr/dp
        ([unit/rad] for directions, dimensionless for points), ``P``, ``V``
        (N, 3) and ``beam_range`` (N,) = (T - P).V [instrument unit].
    """
    theta = np.asarray(theta, dtype=float)
    T = np.asarray(targets, dtype=float)
    P, V = forward(theo, theta)
    D = T - P
    J = aim_jacobian(theo, theta, T)
    JtJ = np.swapaxes(J, -1, -2) @ J
    det = JtJ[..., 0, 0] * JtJ[..., 1, 1] - JtJ[..., 0, 1] * JtJ[..., 1, 0]
    bad = ~(det > 1e-24 * JtJ[..., 0, 0] * JtJ[..., 1, 1])
    if np.any(bad):
        i = int(np.flatnonzero(np.ravel(bad))[0])
        raise SolverError(
            f"singular aiming Jacobian at target {i} {np.reshape(T, (-1, 3))[i].tolist()} (on the vertical axis?)"
        )
    Jpinv = np.linalg.solve(JtJ, np.swapaxes(J, -1, -2))
    hatV = np.zeros(V.shape[:-1] + (3, 3))
    hatV[..., 0, 1], hatV[..., 0, 2] = -V[..., 2], V[..., 1]
    hatV[..., 1, 0], hatV[..., 1, 2] = V[..., 2], -V[..., 0]
    hatV[..., 2, 0], hatV[..., 2, 1] = -V[..., 1], V[..., 0]
    M_T = -hatV
    # twists eta of the 12 parameters, (12, 3) each
    etas_om, etas_v = [], []
    for ax, (n1, n2) in zip((theo.vertical, theo.horizontal, theo.laser), axis_bases(theo)):
        for n in (n1, n2):
            phi = np.cross(ax.direction, n)
            etas_om.append(phi)
            etas_v.append(np.cross(ax.point, phi))
        for n in (n1, n2):
            etas_om.append(np.zeros(3))
            etas_v.append(n)
    eo = np.broadcast_to(np.asarray(etas_om), theta.shape[:-1] + (12, 3))
    ev = np.broadcast_to(np.asarray(etas_v), theta.shape[:-1] + (12, 3))
    t1 = theta[..., 0][..., None]
    t2 = theta[..., 1][..., None]
    w1, p1 = theo.vertical.direction, theo.vertical.point
    w2, p2 = theo.horizontal.direction, theo.horizontal.point
    # vertical (columns 0-3): eta - Ad(E1) eta
    a_om, a_v = adjoint_about_line(w1, p1, t1, eo, ev)
    d_om, d_v = eo - a_om, ev - a_v
    # horizontal (4-7): Ad(E1) (eta - Ad(E2) eta)
    b_om, b_v = adjoint_about_line(w2, p2, t2, eo, ev)
    h_om, h_v = adjoint_about_line(w1, p1, t1, eo - b_om, ev - b_v)
    # laser (8-11): Ad(E1) Ad(E2) eta
    l_om, l_v = adjoint_about_line(w1, p1, t1, b_om, b_v)
    sel = np.repeat(np.arange(3), 4)
    om = np.where((sel == 0)[:, None], d_om, np.where((sel == 1)[:, None], h_om, l_om))
    v = np.where((sel == 0)[:, None], d_v, np.where((sel == 1)[:, None], h_v, l_v))
    Pb, Vb, Db = P[..., None, :], V[..., None, :], D[..., None, :]
    dP = np.cross(om, Pb) + v
    dV = np.cross(om, Vb)
    dr = -np.cross(dP, Vb) + np.cross(Db, dV)  # (N, 12, 3)
    return Sensitivities(J=J, J_pinv=Jpinv, M_T=M_T, M_p=np.swapaxes(dr, -1, -2), P=P, V=V, beam_range=dot(D, V))


def _sandwich(A: np.ndarray, s2: np.ndarray) -> np.ndarray:
    """``A diag(s2) A^T`` over a batch: A (..., m, k), s2 (k,) or (..., k)."""
    return (A * s2[..., None, :]) @ np.swapaxes(A, -1, -2)


def distance_m(theo: Instrument, T: np.ndarray) -> np.ndarray:
    """Distance [m] of points ``(..., 3)`` from the instrument centre (the tracker's ``d``).

    Raises:
        InstrumentError: axes within :data:`MIN_AXIS_ANGLE` of parallel.
    """
    check_axes_separable(theo)
    return np.linalg.norm(T - instrument_centre(theo), axis=-1) * theo.metres_per_unit


def angle_covariance(
    theo: Instrument,
    model: ErrorModel,
    targets: np.ndarray,
    theta: np.ndarray | None = None,
    sens: Sensitivities | None = None,
) -> SourceCovariance:
    """First-order covariance of computed angles minus turntable readings, per source.

    ``e = J^+ (M_T (dT_tracker + dT_psd) + M_p dp) - e_turntable`` (module docstring).

    Args:
        theo: Nominal instrument.
        model: Error model.
        targets: ``(N, 3)`` [instrument unit].
        theta: ``(N, 2)`` solution for the targets (default: the exact solver's face 1).
        sens: Precomputed :func:`sensitivities` (optional).

    Returns:
        :class:`SourceCovariance`: ``(N, 2, 2)`` [rad^2] for each of :data:`SOURCES`,
        and ``total`` (``cov["all"]``: their sum; the sources are independent).

    Raises:
        SolverError: when ``theta`` is not given and some target cannot be aimed at.
    """
    T = np.asarray(targets, dtype=float)
    if theta is None:
        theta = _aim_ok(theo, T)
    s = sens if sens is not None else sensitivities(theo, theta, T)
    N = T.shape[0]
    G = s.J_pinv @ s.M_T  # (N, 2, 3)
    GGt = G @ np.swapaxes(G, -1, -2)
    out = {"turntable": np.broadcast_to(np.diag(model.turntable_sigma() ** 2), (N, 2, 2)).copy()}
    unit = theo.metres_per_unit
    out["tracker"] = GGt * ((model.point_sigma("tracker", distance_m(theo, T)) / unit) ** 2)[:, None, None]
    out["psd"] = GGt * ((model.point_sigma("psd", s.beam_range * unit) / unit) ** 2)[:, None, None]
    H = s.J_pinv @ s.M_p  # (N, 2, 12)
    sig2 = model.axis_sigma(unit) ** 2
    for i, src in enumerate(AXIS_SOURCES):
        m = np.zeros(12)
        m[4 * i : 4 * i + 4] = 1.0
        out[src] = _sandwich(H, sig2 * m)
    return _source_covariance(out)


def pointing_covariance(
    theo: Instrument,
    model: ErrorModel,
    targets: np.ndarray,
    theta: np.ndarray | None = None,
    sens: Sensitivities | None = None,
) -> SourceCovariance:
    """First-order covariance of the miss vector at the target when aiming, per source.

    ``m = -J e_turntable - M_p dp - M_T dT_tracker`` (module docstring): the
    calibrated model aims at the tracker-measured target and the turntable
    positions with its error.  The PSD term is zero here (no spot is measured).

    Returns:
        :class:`SourceCovariance`: ``(N, 3, 3)`` [instrument unit^2] for each of
        :data:`SOURCES` and ``total`` (``cov["all"]``); the RMS miss distance is
        ``sqrt(trace)``, the RMS angular error ``sqrt(trace) / range``.
    """
    T = np.asarray(targets, dtype=float)
    if theta is None:
        theta = _aim_ok(theo, T)
    s = sens if sens is not None else sensitivities(theo, theta, T)
    N = T.shape[0]
    unit = theo.metres_per_unit
    out = {"turntable": _sandwich(s.J, np.broadcast_to(model.turntable_sigma() ** 2, (N, 2)))}
    MMt = s.M_T @ np.swapaxes(s.M_T, -1, -2)
    out["tracker"] = MMt * ((model.point_sigma("tracker", distance_m(theo, T)) / unit) ** 2)[:, None, None]
    out["psd"] = np.zeros((N, 3, 3))
    sig2 = model.axis_sigma(unit) ** 2
    for i, src in enumerate(AXIS_SOURCES):
        m = np.zeros(12)
        m[4 * i : 4 * i + 4] = 1.0
        out[src] = _sandwich(s.M_p, sig2 * m)
    return _source_covariance(out)


def _aim_ok(theo, T: np.ndarray) -> np.ndarray:
    res = aim(theo, T, face=1)
    if not np.all(res.ok):
        bad = int(np.flatnonzero(~res.ok)[0])
        raise SolverError(f"target {bad} {T[bad].tolist()} cannot be aimed at (status {res.status[bad]})")
    return res.theta


# =========================================================================== Monte Carlo
#: ``progress(done, total)``: called after each Monte Carlo chunk (samples done, samples in all).
Progress = Callable[[int, int], None]


def monte_carlo_angles(
    theo: Instrument,
    model: ErrorModel,
    targets: np.ndarray,
    n_samples: int,
    seed: int = 0,
    *,
    chunk: int = 5000,
    progress: Progress | None = None,
) -> np.ndarray:
    """Monte Carlo of the experiment's angle error at fixed targets (seeded, vectorised).

    Per sample: a calibrated instrument (axis errors), the spot measured with
    tracker and PSD errors, the turntable reading with its error; the
    calibrated model is solved for the measured spot (eq. 24 iterated to
    convergence) and the reading subtracted.  No linearisation.

    Args:
        theo: Nominal ('true') instrument.
        model: Error model.
        targets: ``(N, 3)`` points on the true beam [instrument unit].
        n_samples: Number of samples.
        seed: Seed of all draws.
        chunk: Samples per vectorised chunk (bounds memory).
        progress: Optional callback ``progress(done, total)`` after each chunk.

    Returns:
        ``(n_samples, N, 2)`` errors computed minus reading [rad].
    """
    T = np.asarray(targets, dtype=float)
    theta = _aim_ok(theo, T)
    out = np.empty((n_samples, T.shape[0], 2))
    for a, b, e_tt, dT, params in _mc_draws(theo, model, T, theta, n_samples, seed, chunk, progress, with_psd=True):
        th = solve_params(params, T + dT, theta)
        out[a:b] = wrap_angle(th - theta - e_tt)
    return out


def _mc_draws(
    theo,
    model: ErrorModel,
    T: np.ndarray,
    theta: np.ndarray,
    n_samples: int,
    seed: int,
    chunk: int,
    progress: Progress | None,
    *,
    with_psd: bool,
):
    """Yield ``(a, b, e_tt, dT, params)`` per chunk of Monte Carlo samples ``a:b``.

    ``e_tt`` ``(n, N, 2)`` turntable errors [rad]; ``dT`` ``(n, N, 3)`` tracker
    (and, with ``with_psd``, PSD) point errors drawn along the instrument frame
    [instrument unit]; ``params`` the perturbed axis parameters, shape (n, 1).
    Each source draws from its own seeded stream per chunk.
    """
    N = T.shape[0]
    unit = theo.metres_per_unit
    F = instrument_frame(theo)  # coordinate errors drawn along its axes
    sd_tr = model.point_sigma("tracker", distance_m(theo, T)) / unit / DISTRIBUTIONS[model.tracker_distribution]
    if with_psd:
        s = sensitivities(theo, theta, T)
        sd_psd = model.point_sigma("psd", s.beam_range * unit) / unit / DISTRIBUTIONS[model.psd_distribution]
    sd_tt = model.turntable_sigma() / DISTRIBUTIONS[model.turntable_distribution]
    for k, a in enumerate(range(0, n_samples, chunk)):
        b = min(n_samples, a + chunk)

        def rng(src: str, k: int = k) -> np.random.Generator:
            return rng_for(seed, src, k)

        n = b - a
        e_tt = draw(rng("turntable"), model.turntable_distribution, (n, N, 2)) * sd_tt
        d = draw(rng("tracker"), model.tracker_distribution, (n, N, 3)) * sd_tr[:, None]
        if with_psd:
            d = d + draw(rng("psd"), model.psd_distribution, (n, N, 3)) * sd_psd[:, None]
        yield a, b, e_tt, d @ F, perturbed_params(theo, model, rng, (n, 1))
        if progress is not None:
            progress(b, n_samples)


def monte_carlo_pointing(
    theo: Instrument,
    model: ErrorModel,
    targets: np.ndarray,
    n_samples: int,
    seed: int = 0,
    *,
    chunk: int = 5000,
    progress: Progress | None = None,
) -> np.ndarray:
    """Monte Carlo of the miss vector when aiming at fixed targets (seeded, vectorised).

    Per sample: a calibrated instrument aims (eq. 24 iterated) at the
    tracker-measured target; the true turntable angle adds the turntable error;
    the miss is ``(T - P) x V`` of the true beam at the true target.

    Returns:
        ``(n_samples, N, 3)`` miss vectors [instrument unit].
    """
    T = np.asarray(targets, dtype=float)
    theta = _aim_ok(theo, T)
    nom = nominal_params(theo)
    out = np.empty((n_samples, T.shape[0], 3))
    for a, b, e_tt, dT, params in _mc_draws(theo, model, T, theta, n_samples, seed, chunk, progress, with_psd=False):
        th_cmd = solve_params(params, T + dT, theta)
        P, V = forward_params(nom, th_cmd + e_tt)
        out[a:b] = np.cross(T - P, V)
    return out
