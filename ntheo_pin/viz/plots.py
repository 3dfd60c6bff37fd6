"""Plots: the error map as a PNG heat map (matplotlib, Agg canvas; no pyplot, no global state).

:func:`plot_error_map` only draws what :func:`ntheo_pin.analysis.errormap.error_map`
computed and returns PNG bytes so the caller can write them atomically.
matplotlib is imported inside the drawing function only, so importing this
module stays light.
"""

from __future__ import annotations

import io
from collections.abc import Sequence

import numpy as np

__all__ = ["QUANTITIES", "plot_error_map"]


#: Map quantities: key -> colour-bar label (with unit).
QUANTITIES = {
    "miss_um": "RMS miss distance of the beam at the target [µm]",
    "angle_urad": "RMS angular pointing error [µrad]",
    "theta1_urad": "std of computed theta1 minus reading [µrad]",
    "theta2_urad": "std of computed theta2 minus reading [µrad]",
}


def plot_error_map(
    u: np.ndarray,
    v: np.ndarray,
    values: np.ndarray,
    *,
    quantity: str,
    xlabel: str,
    ylabel: str,
    title: str,
    instrument_uv: Sequence[float] | None = None,
    instrument_label: str = "instrument",
    singular_uv: Sequence[float] | None = None,
    note: str | None = None,
    equal_aspect: bool = True,
    vertical_uvn: Sequence[float] | None = None,
    dpi: int = 120,
) -> bytes:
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
        vertical_uvn: Direction of the instrument's vertical axis (theta1) along
            the plot's u and v axes and the plane's normal (plane maps): it is
            drawn as an arrow and named under the title ("up", "normal to the
            plot", ...), since it need not be the plot's or the frame's z axis.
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
        ax.plot(
            [instrument_uv[0]],
            [instrument_uv[1]],
            marker="*",
            markersize=16,
            color="red",
            markeredgecolor="white",
            linestyle="none",
            label=instrument_label,
        )
    if singular_uv is not None:
        ax.plot(
            [singular_uv[0]],
            [singular_uv[1]],
            marker="x",
            markersize=10,
            color="white",
            linestyle="none",
            label="vertical axis crosses (theta1 undefined)",
        )
    n_bad = int(np.count_nonzero(np.ma.getmaskarray(vals)))
    if n_bad:
        ax.plot([], [], marker="s", color="0.8", linestyle="none", label=f"not aimable ({n_bad} cells)")
    if instrument_uv is not None or singular_uv is not None or n_bad:
        ax.legend(loc="upper right", fontsize=8, framealpha=0.8)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_aspect("equal" if equal_aspect else "auto")
    lines = [title] + ([note] if note else [])
    if vertical_uvn is not None:
        du, dv, dn = (float(c) for c in vertical_uvn)
        ang = float(np.degrees(np.arctan2(dv, du)))
        where = (
            "normal to this plot"
            if abs(dn) > 0.95
            else next(
                (
                    w
                    for a, w in ((90, "up"), (-90, "down"), (0, "right"), (180, "left"), (-180, "left"))
                    if abs(ang - a) < 5
                ),
                f"{ang:.0f} deg from the {xlabel.split()[0]} axis",
            )
        )
        where += "" if abs(dn) > 0.95 else " in this plot"
        lines.append(f"instrument's vertical axis (theta1): {where}")
        if abs(dn) <= 0.95:
            ax.annotate(
                "vertical axis",
                xy=(0.1 + 0.1 * du / np.hypot(du, dv), 0.1 + 0.1 * dv / np.hypot(du, dv)),
                xytext=(0.1, 0.1),
                xycoords="axes fraction",
                color="white",
                fontsize=8,
                ha="center",
                va="center",
                arrowprops={"arrowstyle": "->", "color": "white"},
            )
    ax.set_title("\n".join(lines), fontsize=10)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()
