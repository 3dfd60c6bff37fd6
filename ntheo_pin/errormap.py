"""Error maps: grids of targets, first-order errors over them, and their drawing.

:func:`plane_grid` and :func:`sphere_grid` lay out targets (base frame,
instrument unit); :func:`error_map` propagates the error model to every target
to first order (:func:`ntheo_pin.accuracy.pointing_covariance`,
:func:`ntheo_pin.accuracy.angle_covariance`); :func:`plot_error_map` only draws
what :func:`error_map` computed (matplotlib, Agg canvas; no pyplot, no global
backend state) and returns PNG bytes so the caller can write them atomically.
matplotlib is imported inside the drawing function only, so importing this
module stays light.
"""

from __future__ import annotations

import io
from typing import Sequence

import numpy as np

from .accuracy import (check_axes_separable, angle_covariance, instrument_centre,
                       pointing_covariance, sensitivities)
from .error_model import SOURCES, ErrorModel
from .instrument import Theodolite

__all__ = [
    "instrument_centre",  # re-exported from ntheo_pin.accuracy
    "plane_grid",
    "sphere_frame",
    "sphere_grid",
    "error_map",
    "QUANTITIES",
    "plot_error_map",
]


# =========================================================================== grids
def plane_grid(axis: str, value: float, extent: Sequence[float],
               resolution: Sequence[int]) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple]:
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


def sphere_frame(theo: Theodolite) -> np.ndarray:
    """Rows ``(e1, e2, up)``: up = vertical axis, e1 = base x (or z) made perpendicular to it."""
    up = theo.vertical.direction
    e = np.array([1.0, 0.0, 0.0]) if abs(up[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    e1 = e - up * float(e @ up)
    e1 /= np.linalg.norm(e1)
    return np.stack([e1, np.cross(up, e1), up])


def sphere_grid(theo: Theodolite, radius: float, extent_deg: Sequence[float],
                resolution: Sequence[int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Targets on a sphere about :func:`instrument_centre`, by azimuth and elevation.

    Elevation is measured from the plane normal to the vertical axis, azimuth
    about it from the frame of :func:`sphere_frame`.

    Args:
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
    return instrument_centre(theo) + radius * (d @ sphere_frame(theo)), az, el


# =========================================================================== first-order map
def error_map(theo: Theodolite, model: ErrorModel, targets: np.ndarray) -> dict:
    """First-order pointing and measurement errors at many targets (fast, vectorised).

    Targets that cannot be aimed at (status not ``ok``) get NaN values and their
    status; the caller must report them.

    Args:
        theo: Nominal instrument.
        model: Error model.
        targets: ``(M, 3)`` [instrument unit].

    Raises:
        InstrumentError: vertical and horizontal axes (nearly) parallel
            (:data:`ntheo_pin.accuracy.MIN_AXIS_ANGLE`).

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
    res = theo.aim(T, face=1)
    ok = res.ok
    unit = theo.metres_per_unit
    out: dict[str, np.ndarray] = {"status": res.status.copy()}
    nan = np.full(M, np.nan)
    names = ["range_m", "miss_um", "angle_urad", "theta1_urad", "theta2_urad"] + \
        [f"miss_um_{s}" for s in SOURCES]
    for k in names:
        out[k] = nan.copy()
    if np.any(ok):
        Tk, th = T[ok], res.theta[ok]
        s = sensitivities(theo, th, Tk)
        pc = pointing_covariance(theo, model, Tk, theta=th, sens=s)
        ac = angle_covariance(theo, model, Tk, theta=th, sens=s)["all"]
        rng_m = s["range"] * unit
        miss = np.sqrt(np.trace(pc["all"], axis1=-2, axis2=-1)) * unit * 1e6
        out["range_m"][ok] = rng_m
        out["miss_um"][ok] = miss
        out["angle_urad"][ok] = miss / rng_m
        out["theta1_urad"][ok] = np.sqrt(ac[:, 0, 0]) * 1e6
        out["theta2_urad"][ok] = np.sqrt(ac[:, 1, 1]) * 1e6
        for src in SOURCES:
            out[f"miss_um_{src}"][ok] = np.sqrt(np.trace(pc[src], axis1=-2, axis2=-1)) * unit * 1e6
    return out


# =========================================================================== drawing
#: Map quantities: key -> colour-bar label (with unit).
QUANTITIES = {
    "miss_um": "RMS miss distance of the beam at the target [µm]",
    "angle_urad": "RMS angular pointing error [µrad]",
    "theta1_urad": "std of computed theta1 minus reading [µrad]",
    "theta2_urad": "std of computed theta2 minus reading [µrad]",
}


def plot_error_map(u: np.ndarray, v: np.ndarray, values: np.ndarray, *, quantity: str,
                   xlabel: str, ylabel: str, title: str,
                   instrument_uv: Sequence[float] | None = None,
                   instrument_label: str = "instrument",
                   singular_uv: Sequence[float] | None = None,
                   note: str | None = None, equal_aspect: bool = True,
                   dpi: int = 120) -> bytes:
    """Heat map of ``values`` over the grid ``(u, v)`` with a colour bar; returns PNG bytes.

    Args:
        u: ``(n_u,)`` grid coordinates along the horizontal plot axis.
        v: ``(n_v,)`` grid coordinates along the vertical plot axis.
        values: ``(n_v, n_u)`` map values; NaN cells (targets that could not be
            aimed at) are drawn grey and counted in the legend.
        quantity: Key of :data:`QUANTITIES` (the colour-bar label and unit).
        xlabel, ylabel, title: Axis labels (with units) and title.
        instrument_uv: Where to mark the instrument (plot coordinates), or None.
        instrument_label: Legend text of that marker.
        singular_uv: Where the vertical axis crosses the map (theta1 undefined), or None.
        note: Extra line of text under the title.
        equal_aspect: Same scale on both axes (plane maps); False for az/el maps.
        dpi: Resolution.

    Raises:
        KeyError: unknown ``quantity``.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    label = QUANTITIES[quantity]
    vals = np.ma.masked_invalid(np.asarray(values, dtype=float))
    fig = Figure(figsize=(7.2, 6.0), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    ax.set_facecolor("0.8")
    mesh = ax.pcolormesh(u, v, vals, shading="nearest", cmap="viridis")
    cb = fig.colorbar(mesh, ax=ax)
    cb.set_label(label)
    if instrument_uv is not None:
        ax.plot([instrument_uv[0]], [instrument_uv[1]], marker="*", markersize=16,
                color="red", markeredgecolor="white", linestyle="none", label=instrument_label)
    if singular_uv is not None:
        ax.plot([singular_uv[0]], [singular_uv[1]], marker="x", markersize=10, color="white",
                linestyle="none", label="vertical axis crosses (theta1 undefined)")
    n_bad = int(np.count_nonzero(np.ma.getmaskarray(vals)))
    if n_bad:
        ax.plot([], [], marker="s", color="0.8", linestyle="none",
                label=f"not aimable ({n_bad} cells)")
    if instrument_uv is not None or singular_uv is not None or n_bad:
        ax.legend(loc="upper right", fontsize=8, framealpha=0.8)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_aspect("equal" if equal_aspect else "auto")
    ax.set_title(title if note is None else f"{title}\n{note}", fontsize=10)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()

