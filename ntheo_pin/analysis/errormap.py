"""Error maps: grids of targets and the first-order errors over them.

:func:`plane_grid` and :func:`sphere_grid` lay out targets (base frame,
instrument unit); :func:`error_map` propagates the error model to every target
to first order (:func:`ntheo_pin.analysis.accuracy.pointing_covariance`,
:func:`ntheo_pin.analysis.accuracy.angle_covariance`).  Drawing the map is
:func:`ntheo_pin.viz.plots.plot_error_map`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..core.geometry import instrument_centre
from ..core.instrument import Instrument
from ..solve.dispatch import aim
from .accuracy import angle_covariance, check_axes_separable, pointing_covariance, sensitivities
from .error_model import SOURCES, ErrorModel

__all__ = [
    "plane_grid",
    "sphere_frame",
    "sphere_grid",
    "error_map",
]


# =========================================================================== grids
def plane_grid(
    axis: str, value: float, extent: Sequence[float], resolution: Sequence[int]
) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple]:
    """Targets on the plane ``axis = value`` (base frame).

    The grid spans the two other coordinates in order (x: y, z; y: x, z; z: x, y).

    Args:
        axis: ``"x"``, ``"y"`` or ``"z"``.
        value: Plane offset [instrument unit].
        extent: ``(u_min, u_max, v_min, v_max)`` [instrument unit].
        resolution: ``(n_u, n_v)`` points, each >= 2.

    Returns:
        ``(targets (n_v, n_u, 3), u (n_u,), v (n_v,), (u_name, v_name))``.
    """
    idx = "xyz".index(axis)
    ui, vi = [i for i in range(3) if i != idx]
    u = np.linspace(extent[0], extent[1], int(resolution[0]))
    v = np.linspace(extent[2], extent[3], int(resolution[1]))
    U, Vg = np.meshgrid(u, v)
    T = np.empty(U.shape + (3,))
    T[..., idx] = value
    T[..., ui] = U
    T[..., vi] = Vg
    return T, u, v, ("xyz"[ui], "xyz"[vi])


def sphere_frame(theo: Instrument) -> np.ndarray:
    """Rows ``(e1, e2, up)``: up = vertical axis, e1 = base x (or z) made perpendicular to it."""
    up = theo.vertical.direction
    e = np.array([1.0, 0.0, 0.0]) if abs(up[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    e1 = e - up * float(e @ up)
    e1 /= np.linalg.norm(e1)
    return np.stack([e1, np.cross(up, e1), up])


def sphere_grid(
    theo: Instrument, radius: float, extent_deg: Sequence[float], resolution: Sequence[int]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Targets on a sphere about :func:`instrument_centre`, by azimuth and elevation.

    Elevation is measured from the plane normal to the vertical axis, azimuth
    about it from the frame of :func:`sphere_frame`.

    Args:
        theo: Instrument.
        radius: [instrument unit].
        extent_deg: ``(az_min, az_max, el_min, el_max)`` [deg].
        resolution: ``(n_az, n_el)``.

    Returns:
        ``(targets (n_el, n_az, 3), az_deg (n_az,), el_deg (n_el,))``.
    """
    az = np.linspace(extent_deg[0], extent_deg[1], int(resolution[0]))
    el = np.linspace(extent_deg[2], extent_deg[3], int(resolution[1]))
    A, E = np.meshgrid(np.radians(az), np.radians(el))
    d = np.stack([np.cos(E) * np.cos(A), np.cos(E) * np.sin(A), np.sin(E)], axis=-1)
    check_axes_separable(theo)
    return instrument_centre(theo) + radius * (d @ sphere_frame(theo)), az, el


# =========================================================================== first-order map
def error_map(theo: Instrument, model: ErrorModel, targets: np.ndarray) -> dict:
    """First-order pointing and measurement errors at many targets (fast, vectorised).

    Targets that cannot be aimed at (status not ``ok``) get NaN values and their
    status; the caller must report them.

    Args:
        theo: Nominal instrument.
        model: Error model.
        targets: ``(M, 3)`` [instrument unit].

    Raises:
        InstrumentError: vertical and horizontal axes (nearly) parallel
            (:data:`ntheo_pin.analysis.accuracy.MIN_AXIS_ANGLE`).

    Returns:
        Dict of ``(M,)`` arrays: ``status``, ``range_m``, ``miss_um`` (RMS miss
        distance at the target when aiming), ``angle_urad`` (miss / range),
        ``theta1_urad``, ``theta2_urad`` (standard deviation of the computed
        angles minus readings, the experiment's error), and ``miss_um_<source>``
        per source.
    """
    check_axes_separable(theo)
    T = np.asarray(targets, dtype=float).reshape(-1, 3)
    M = T.shape[0]
    res = aim(theo, T, face=1)
    ok = res.ok
    unit = theo.metres_per_unit
    out: dict[str, np.ndarray] = {"status": res.status.copy()}
    nan = np.full(M, np.nan)
    names = ["range_m", "miss_um", "angle_urad", "theta1_urad", "theta2_urad"] + [f"miss_um_{s}" for s in SOURCES]
    for k in names:
        out[k] = nan.copy()
    if np.any(ok):
        Tk, th = T[ok], res.theta[ok]
        s = sensitivities(theo, th, Tk)
        pc = pointing_covariance(theo, model, Tk, theta=th, sens=s)
        ac = angle_covariance(theo, model, Tk, theta=th, sens=s).total
        rng_m = s.beam_range * unit
        miss = np.sqrt(np.trace(pc.total, axis1=-2, axis2=-1)) * unit * 1e6
        out["range_m"][ok] = rng_m
        out["miss_um"][ok] = miss
        out["angle_urad"][ok] = miss / rng_m
        out["theta1_urad"][ok] = np.sqrt(ac[:, 0, 0]) * 1e6
        out["theta2_urad"][ok] = np.sqrt(ac[:, 1, 1]) * 1e6
        for src in SOURCES:
            out[f"miss_um_{src}"][ok] = np.sqrt(np.trace(pc[src], axis1=-2, axis2=-1)) * unit * 1e6
    return out
