"""The paper's results to compare against: the Table 2 simulation and the Table 3 experiment.

Table 2 (section 4): poses theta1 = 0..350 deg and theta2 = 10..170 deg in
10 deg steps; at each pose, targets on the beam at 2, 4, 6, 8 and 10 m from the
moved laser point (``T = P + k V``, eq. 11); aim at each target and compare
the computed angles with the generating ones.  Errors in mrad (theta1
compared modulo 2 pi).

Table 3 (section 5): the experiment simulated with the error sources of
:mod:`ntheo_pin.analysis.error_model`, propagated by
:mod:`ntheo_pin.analysis.accuracy`: computed angles minus turntable readings.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..core.instrument import Instrument
from ..core.kinematics import face_of, lines_params, wrap_angle
from ..core.types import Method
from ..errors import ErrorModelError
from ..solve.dispatch import aim
from .accuracy import (
    angle_covariance,
    check_axes_separable,
    distance_m,
    instrument_frame,
    perturbed_instrument,
    rng_for,
    solve_rows,
)
from .error_model import DISTRIBUTIONS, SOURCES, ErrorModel, draw

__all__ = [
    "PAPER_TABLE2",
    "TABLE2_RANGES_M",
    "table2_grid",
    "table2_errors",
    "PAPER_TABLE3",
    "ExperimentResult",
    "experiment_targets",
    "simulate_experiment",
    "experiment_report",
]

#: The paper's Table 2 [mrad].
PAPER_TABLE2 = {"theta1_mean": 1.68e-11, "theta2_mean": 8.18e-15, "theta1_rmse": 5.95e-11, "theta2_rmse": 3.32e-11}

TABLE2_RANGES_M = (2.0, 4.0, 6.0, 8.0, 10.0)


def table2_grid(theo: Instrument) -> tuple[np.ndarray, np.ndarray]:
    """Targets and generating angles of the Table 2 grid.

    Returns:
        ``(targets (3060, 3) [instrument unit], theta (3060, 2) [rad])``.
    """
    t1 = np.deg2rad(np.arange(0.0, 360.0, 10.0))
    t2 = np.deg2rad(np.arange(10.0, 171.0, 10.0))
    T1, T2 = np.meshgrid(t1, t2, indexing="ij")
    th = np.stack([T1.ravel(), T2.ravel()], axis=1)
    P, V = theo.forward(th)
    k = np.asarray(TABLE2_RANGES_M) / theo.metres_per_unit
    targets = (P[:, None, :] + k[None, :, None] * V[:, None, :]).reshape(-1, 3)
    return targets, np.repeat(th, len(k), axis=0)


def table2_errors(theo: Instrument, method: Method | None = None) -> dict:
    """Angle errors on the Table 2 grid [mrad].

    Each target is aimed on the face of its generating pose
    (:func:`ntheo_pin.core.kinematics.face_of`; face 1 for every pose of the paper's
    instrument), so the comparison is on the same solution branch.

    Returns:
        Dict with ``theta{1,2}_mean`` (signed), ``theta{1,2}_mean_abs``,
        ``theta{1,2}_rmse``, ``max_abs``, ``n``, ``ok``, ``max_iterations`` and
        ``other_solution``: rows that reached the target by another solution of
        the same face (left out of the statistics).
    """
    targets, th = table2_grid(theo)
    faces = face_of(theo, th)
    theta = np.zeros_like(th)
    ok = np.zeros(len(th), dtype=bool)
    iterations = np.zeros(len(th), dtype=np.int64)
    for f in (1, 2):
        rows = np.flatnonzero(faces == f)
        if rows.size:
            r = aim(theo, targets[rows], face=f, method=method)
            theta[rows], ok[rows], iterations[rows] = r.theta, r.status == "ok", r.iterations
    e = wrap_angle(theta - th) * 1e3
    # A pose near the face boundary can share its target with another solution
    # on the same face (never on the paper's grid): such a row is a valid aim,
    # just not the generating pose; count it apart instead of as an error.
    P, V = theo.forward(theta)
    D = targets - P
    k = np.einsum("ij,ij->i", D, V)
    valid = ok & (k > 0) & (np.linalg.norm(np.cross(D, V), axis=1) <= 1e-9 * np.maximum(k, theo.size))
    other = valid & (np.abs(e).max(axis=1) > 1e-3)  # > 1 urad from the generating pose
    e = e[~other]
    out = {
        "n": int(len(th)),
        "ok": int(np.count_nonzero(ok)),
        "other_solution": int(np.count_nonzero(other)),
        "max_iterations": int(iterations.max()),
        "max_abs": float(np.abs(e).max()) if e.size else 0.0,
    }
    for i in (0, 1):
        out[f"theta{i + 1}_mean"] = float(e[:, i].mean())
        out[f"theta{i + 1}_mean_abs"] = float(np.abs(e[:, i]).mean())
        out[f"theta{i + 1}_rmse"] = float(np.sqrt((e[:, i] ** 2).mean()))
    return out


#: The paper's Table 3, computed angles minus turntable readings [mrad].
PAPER_TABLE3 = {"theta1_mean": 0.019, "theta2_mean": 0.013, "theta1_rmse": 0.021, "theta2_rmse": 0.016}


@dataclass
class ExperimentResult:
    """One simulated run of the paper's experiment (section 5).

    Attributes:
        targets: ``(N, 3)`` true spot points on the true beam [instrument unit].
        theta_true: ``(N, 2)`` true turntable angles [rad].
        readings: ``(N, 2)`` turntable readings = true + reading error [rad].
        measured: ``(N, 3)`` tracker/PSD-measured spot points [instrument unit].
        computed: ``(N, 2)`` angles computed by the calibrated model [rad].
        error_mrad: ``(N, 2)`` computed minus readings [mrad] (theta1 wrapped).
        status: ``(N,)`` status of the computation on the readings' branch
            (:func:`solve_rows`: ok, behind, far_from_start, singular, not_converged).
        range_m: ``(N,)`` beam range of the true spot [m].
        predicted_rmse_mrad: ``(2,)`` first-order RMS error over these targets and
            over calibration draws [mrad].
        calibrated: the calibrated instrument used.
    """

    targets: np.ndarray
    theta_true: np.ndarray
    readings: np.ndarray
    measured: np.ndarray
    computed: np.ndarray
    error_mrad: np.ndarray
    status: np.ndarray
    range_m: np.ndarray
    predicted_rmse_mrad: np.ndarray
    calibrated: object = field(repr=False, default=None)

    def stats(self) -> dict:
        """Mean, mean |e|, RMSE, max |e| per angle over the ``ok`` rows [mrad]."""
        ok = self.status == "ok"
        e = self.error_mrad[ok]
        out = {
            "n": int(len(ok)),
            "ok": int(np.count_nonzero(ok)),
            "status_counts": {str(k): int(c) for k, c in zip(*np.unique(self.status, return_counts=True))},
        }
        for i in (0, 1):
            x = e[:, i]
            out[f"theta{i + 1}"] = {
                "mean_mrad": float(x.mean()) if x.size else None,
                "mean_abs_mrad": float(np.abs(x).mean()) if x.size else None,
                "rmse_mrad": float(np.sqrt((x**2).mean())) if x.size else None,
                "max_abs_mrad": float(np.abs(x).max()) if x.size else None,
                "predicted_rmse_mrad": float(self.predicted_rmse_mrad[i]),
            }
        return out


def experiment_targets(
    theo: Instrument,
    n_targets: int,
    seed: int,
    *,
    range_m: tuple[float, float] = (2.0, 10.0),
    zenith_deg: tuple[float, float] = (10.0, 170.0),
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Random poses and spots of the experiment: ``(theta_true (N, 2), targets (N, 3), k_m (N,))``.

    theta1 uniform in (-pi, pi]; theta2 with cos(theta2) uniform between the
    cosines of ``zenith_deg`` (beam directions uniform over that band of the
    sphere for the paper's instrument); the spot at range k uniform in ``range_m`` along the true
    beam: ``T = P + k V`` (eq. 11).  "Random positions within 10 m" (section 5).
    """
    rng = rng_for(seed, "targets")
    t1 = wrap_angle(rng.uniform(-math.pi, math.pi, n_targets))
    c = rng.uniform(math.cos(math.radians(zenith_deg[1])), math.cos(math.radians(zenith_deg[0])), n_targets)
    th = np.stack([t1, np.arccos(c)], axis=1)
    k_m = rng.uniform(range_m[0], range_m[1], n_targets)
    P, V = theo.forward(th)
    return th, P + (k_m / theo.metres_per_unit)[:, None] * V, k_m


def simulate_experiment(
    theo: Instrument,
    model: ErrorModel,
    n_targets: int = 100,
    seed: int = 0,
    *,
    range_m: tuple[float, float] = (2.0, 10.0),
    zenith_deg: tuple[float, float] = (10.0, 170.0),
) -> ExperimentResult:
    """Simulate the paper's experiment (section 5, Table 3) once.

    The nominal ``theo`` is the truth.  One calibrated instrument is drawn from
    the axis errors (it is used for all targets, as one calibration is in a
    real run); the turntable goes to random true angles and reads them with its
    error; the spot on the true beam is measured with tracker and PSD errors;
    the calibrated model computes the angles from the measured spot (eq. 24
    iterated, the paper's linear model, :func:`solve_rows` started at the
    readings, so the computed angles are on the solution branch the turntable
    is on, whatever the face convention) and the readings are subtracted.
    Rows that could not be computed on that branch keep their status
    (``behind``, ``far_from_start``, ``singular``, ``not_converged``) and are
    left out of :meth:`ExperimentResult.stats`; the caller must report them.
    Each source draws from its own seeded stream, so a run with one source
    alone uses the same draws as the full run; vector errors are drawn in
    :func:`instrument_frame`, so the run is invariant under a rigid motion.

    Args:
        theo: True instrument.
        model: Error model.
        n_targets: Number of random targets (>= 1).
        seed: Seed of every draw.
        range_m, zenith_deg: Target sampling (:func:`experiment_targets`).

    Returns:
        :class:`ExperimentResult`.

    Raises:
        ErrorModelError: ``n_targets < 1`` or bad ranges.
        InstrumentError: vertical and horizontal axes (nearly) parallel.
    """
    check_axes_separable(theo)
    if int(n_targets) < 1:
        raise ErrorModelError(f"the number of targets must be >= 1, got {n_targets}")
    if not (0 < range_m[0] <= range_m[1]) or not (0 < zenith_deg[0] <= zenith_deg[1] < 180):
        raise ErrorModelError(f"bad target ranges {range_m} m / zenith {zenith_deg} deg")
    n = int(n_targets)
    unit = theo.metres_per_unit
    th, T, k_m = experiment_targets(theo, n, seed, range_m=range_m, zenith_deg=zenith_deg)
    e_tt = draw(rng_for(seed, "turntable"), model.turntable_distribution, (n, 2)) * (
        model.turntable_sigma() / DISTRIBUTIONS[model.turntable_distribution]
    )
    readings = th + e_tt
    sd_tr = model.point_sigma("tracker", distance_m(theo, T)) / DISTRIBUTIONS[model.tracker_distribution]
    sd_psd = model.point_sigma("psd", k_m) / DISTRIBUTIONS[model.psd_distribution]
    dT = (
        (
            draw(rng_for(seed, "tracker"), model.tracker_distribution, (n, 3)) * sd_tr[:, None]
            + draw(rng_for(seed, "psd"), model.psd_distribution, (n, 3)) * sd_psd[:, None]
        )
        @ instrument_frame(theo)
        / unit
    )
    measured = T + dT
    cal = perturbed_instrument(theo, model, seed)
    # eq. 24 iterated from the readings: the computed angles are on the solution
    # branch the turntable is on, whatever the face convention (a solution of
    # another branch minus the readings would be meaningless)
    computed, status = solve_rows(lines_params(cal), measured, readings)
    computed = np.stack([wrap_angle(computed[:, 0]), wrap_angle(computed[:, 1])], axis=1)
    err = wrap_angle(computed - readings) * 1e3
    cov = angle_covariance(theo, model, T, theta=th).total
    pred = np.sqrt(np.mean(cov[:, [0, 1], [0, 1]], axis=0)) * 1e3
    return ExperimentResult(
        targets=T,
        theta_true=th,
        readings=readings,
        measured=measured,
        computed=computed,
        error_mrad=err,
        status=status,
        range_m=k_m,
        predicted_rmse_mrad=pred,
        calibrated=cal,
    )


def experiment_report(theo: Instrument, model: ErrorModel, n_targets: int = 100, seed: int = 0) -> dict:
    """Experiment with all sources, and the budget with each source alone (same seed).

    Returns:
        A dict with the keys ``theta1``, ``theta2`` (per-angle statistics),
        ``budget`` (per source: ``ok``, ``status_counts``, ``theta1_rmse_mrad``,
        ``theta2_rmse_mrad``, ...), ``paper_table3``, ``n``, ``ok``,
        ``status_counts``, ``all_ok``, ``seed``, ``error_model``; the per-angle dicts are
        :meth:`ExperimentResult.stats` entries; ``all_ok`` is False when any row of
        any run (full or budget) could not be computed.
    """
    full = simulate_experiment(theo, model, n_targets, seed)
    out = full.stats()
    out["seed"] = int(seed)
    budget = {}
    for src in SOURCES:
        st = simulate_experiment(theo, model.only(src), n_targets, seed).stats()
        budget[src] = {
            "ok": st["ok"],
            "status_counts": st["status_counts"],
            "theta1_rmse_mrad": st["theta1"]["rmse_mrad"],
            "theta2_rmse_mrad": st["theta2"]["rmse_mrad"],
            "theta1_predicted_rmse_mrad": st["theta1"]["predicted_rmse_mrad"],
            "theta2_predicted_rmse_mrad": st["theta2"]["predicted_rmse_mrad"],
        }
    out["budget"] = budget
    out["all_ok"] = out["ok"] == out["n"] and all(b["ok"] == out["n"] for b in budget.values())
    out["paper_table3"] = {
        "theta1": {"mean_mrad": PAPER_TABLE3["theta1_mean"], "rmse_mrad": PAPER_TABLE3["theta1_rmse"]},
        "theta2": {"mean_mrad": PAPER_TABLE3["theta2_mean"], "rmse_mrad": PAPER_TABLE3["theta2_rmse"]},
    }
    out["error_model"] = model.to_dict()
    return out
