"""``ntheo error-map``: spatial distribution of the pointing error, as a PNG heat map.

First-order propagation over a grid of targets on a plane or a sphere
(:func:`ntheo_pin.analysis.errormap.error_map`), Monte Carlo spot checks at a few grid
points, PNG (and optional CSV) written atomically after everything is computed.
Lengths on the command line are in the instrument unit (mm for the paper's).
"""

from __future__ import annotations

import argparse
import math
import re
import sys

import numpy as np

from ..analysis.accuracy import check_axes_separable, monte_carlo_pointing, pointing_covariance
from ..analysis.error_model import ErrorModel
from ..analysis.errormap import error_map, plane_grid, sphere_grid
from ..core.geometry import instrument_centre
from ..errors import NTheoError, SolverError
from ..files.atomic import Outputs
from ..files.tables import TableWriter
from ..viz.plots import QUANTITIES, plot_error_map
from .common import EXIT_NOT_OK, EXIT_OK, add_instrument_arg, exit_codes, load_instrument
from .report import add_quiet_arg, progress_bar, report_summary

__all__ = ["register", "run", "MAX_MC_SAMPLES"]

#: Most Monte Carlo samples per spot check (1e6 take about half a minute each).
MAX_MC_SAMPLES = 1_000_000

CSV_COLUMNS = ["x", "y", "z", "u", "v", "status", "range_m", "miss_um", "angle_urad", "theta1_urad", "theta2_urad"]


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``error-map`` sub-command."""
    p = subparsers.add_parser(
        "error-map",
        help="heat map of the pointing error over a plane or sphere of targets",
        description="First-order pointing error (turntable, tracker, axis calibration) over a "
        "grid of targets, with Monte Carlo spot checks. Lengths in the instrument unit. "
        + exit_codes("some grid point could not be aimed at"),
    )
    add_instrument_arg(p)
    p.add_argument(
        "--error-model", metavar="FILE.json", default=None, help="error model (default: the paper's figures)"
    )
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        "--plane",
        metavar="AXIS=VALUE",
        help="targets on the plane x=V, y=V or z=V of the base frame [instrument unit] (default: the sphere)",
    )
    g.add_argument(
        "--sphere",
        metavar="R",
        type=float,
        help="targets on a sphere of radius R about the instrument [instrument unit] (default: 5 m)",
    )
    p.add_argument(
        "--extent",
        nargs=4,
        type=float,
        metavar=("UMIN", "UMAX", "VMIN", "VMAX"),
        help="plane: the two in-plane coordinates [instrument unit] (default +-10 m "
        "about the instrument); sphere: azimuth and elevation [deg] "
        "(default -180 180 -80 80)",
    )
    p.add_argument(
        "--resolution",
        nargs="+",
        type=int,
        metavar="N",
        help="grid points per side: N or NU NV (default 121; sphere 181 81)",
    )
    p.add_argument("--quantity", choices=sorted(QUANTITIES), default="miss_um", help="what to map (default miss_um)")
    add_quiet_arg(p)
    p.add_argument(
        "--mc-check",
        type=int,
        default=5,
        metavar="K",
        help="Monte Carlo spot checks at K grid points (default 5, 0 to skip)",
    )
    p.add_argument(
        "--mc-samples",
        type=int,
        default=4000,
        metavar="S",
        help=f"samples per spot check, 10 to {MAX_MC_SAMPLES} (default 4000)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the spot checks, >= 0 (default 0)")
    p.add_argument(
        "-o", "--output", required=True, metavar="MAP.png", help="output PNG ('-': standard output, not a terminal)"
    )
    p.add_argument(
        "--csv",
        metavar="OUT.csv",
        help="also write the grid values as CSV ('-': "
        "standard output); written together with the PNG, or neither (default: PNG only)",
    )
    p.set_defaults(func=run)


def _parse_plane(text: str) -> tuple[str, float]:
    m = re.fullmatch(r"\s*([xyzXYZ])\s*=\s*(\S+)\s*", text)
    try:
        value = float(m.group(2)) if m else math.nan
    except ValueError:
        value = math.nan
    if m is None or not math.isfinite(value):
        raise NTheoError(
            f"--plane {text!r}: use AXIS=VALUE with AXIS x, y or z and a finite number, e.g. --plane z=5000"
        )
    return m.group(1).lower(), value


def _grid(args, theo, ext, res, centre):
    """Targets of ``--plane`` or ``--sphere`` and the plot's labels and markers."""
    m_unit, unit = theo.metres_per_unit, theo.unit
    singular_uv = None
    if args.plane is not None:
        axis, value = _parse_plane(args.plane)
        idx = "xyz".index(axis)
        ui, vi = [i for i in range(3) if i != idx]
        if ext is None:
            h = 10.0 / m_unit
            ext = (centre[ui] - h, centre[ui] + h, centre[vi] - h, centre[vi] + h)
        T, u, v, (un, vn) = plane_grid(axis, value, ext, res or (121, 121))
        xlabel, ylabel = f"{un} [{unit}]", f"{vn} [{unit}]"
        inst_uv = (centre[ui], centre[vi])
        inst_label = f"instrument (projected; {axis} = {centre[idx]:.4g} {unit})"
        w1, p1 = theo.vertical.direction, theo.vertical.point
        if abs(w1[idx]) > 1e-9:
            s = (value - p1[idx]) / w1[idx]
            singular_uv = (p1[ui] + s * w1[ui], p1[vi] + s * w1[vi])
        where = f"plane {axis} = {value:g} {unit}"
    else:
        if not (math.isfinite(args.sphere) and args.sphere > 0):
            raise NTheoError(f"--sphere radius must be a positive number, got {args.sphere}")
        if ext is None:
            ext = (-180.0, 180.0, -80.0, 80.0)
        if not (ext[2] >= -90.0 and ext[3] <= 90.0):
            raise NTheoError("--extent elevations must lie in [-90, 90] deg")
        T, u, v = sphere_grid(theo, args.sphere, ext, res or (181, 81))
        xlabel = "azimuth about the vertical axis [deg]"
        ylabel = "elevation from the plane normal to the vertical axis [deg]"
        inst_uv, inst_label = None, ""
        where = f"sphere of radius {args.sphere:g} {unit} about the instrument (at its centre)"
    return T, u, v, xlabel, ylabel, inst_uv, inst_label, singular_uv, where


def _vertical_uvn(plane: str | None, theo) -> tuple | None:
    """The vertical axis direction along the plane map's u, v axes and normal (None: sphere)."""
    if plane is None:
        return None
    idx = "xyz".index(_parse_plane(plane)[0])
    w1 = theo.vertical.direction
    return tuple(w1[i] for i in range(3) if i != idx) + (w1[idx],)


def _mc_checks(args, theo, model, T: np.ndarray, ok: np.ndarray) -> list:
    """Monte Carlo spot checks at ``--mc-check`` aimed grid points: (index, first order, MC, why)."""
    m_unit = theo.metres_per_unit
    checks: list = []
    if not np.any(ok):
        return checks
    rng = np.random.default_rng(int(args.seed))
    pick = rng.choice(np.flatnonzero(ok), size=min(args.mc_check, int(ok.sum())), replace=False)
    bar = progress_bar(len(pick) * args.mc_samples, "Monte Carlo checks", "sample")
    for k, i in enumerate(pick.tolist()):
        Tk = T[i : i + 1]
        pc = pointing_covariance(theo, model, Tk)["all"]
        fo = float(np.sqrt(np.trace(pc[0]))) * m_unit * 1e6
        try:
            miss = monte_carlo_pointing(
                theo, model, Tk, args.mc_samples, seed=args.seed, progress=bar.callback(k * args.mc_samples)
            )
        except SolverError as exc:  # a sample crossed a singularity: say so, go on
            checks.append((i, fo, None, str(exc)))
            continue
        mc = float(np.sqrt((miss**2).sum(-1).mean())) * m_unit * 1e6
        checks.append((i, fo, mc, None))
    bar.close()
    return checks


def run(args: argparse.Namespace) -> int:
    """Compute, draw and write the map; 0 if every grid point was aimed at, else 3.

    Both outputs are checked before any work and committed together (or neither).
    """
    with Outputs() as outs:
        png_out = outs.add(args.output, "-o", suffix=".png", binary=True)
        csv_out = outs.add(args.csv, "--csv", suffix=".csv")
        assert png_out is not None
        vals, png, ok, checks, table, where, theo = _compute(args)
        if csv_out is not None:
            with TableWriter(csv_out, CSV_COLUMNS) as w:
                w.write(table)
        png_out.write(png)
    return _summary(args, vals, ok, checks, table, where, theo, sys.stderr if outs.uses_stdout else sys.stdout)


def _compute(args):
    """Everything before writing: ``(values, png, ok, checks, table, where, instrument)``."""
    if args.mc_check < 0 or not 10 <= args.mc_samples <= MAX_MC_SAMPLES or args.seed < 0:
        raise NTheoError(f"--mc-check must be >= 0, --mc-samples from 10 to {MAX_MC_SAMPLES} and --seed >= 0")
    model = ErrorModel.paper() if args.error_model is None else ErrorModel.from_json(args.error_model)
    theo = load_instrument(args.instrument)
    check_axes_separable(theo)
    centre = instrument_centre(theo)
    if args.plane is None and args.sphere is None:
        args.sphere = 5.0 / theo.metres_per_unit
    res = args.resolution
    if res is not None:
        if len(res) not in (1, 2) or any(n < 2 or n > 2000 for n in res):
            raise NTheoError("--resolution takes N or NU NV, each between 2 and 2000")
        res = (res[0], res[0]) if len(res) == 1 else tuple(res)
    ext = args.extent
    if ext is not None and (not all(math.isfinite(x) for x in ext) or not (ext[0] < ext[1] and ext[2] < ext[3])):
        raise NTheoError("--extent needs finite UMIN < UMAX and VMIN < VMAX")

    T, u, v, xlabel, ylabel, inst_uv, inst_label, singular_uv, where = _grid(args, theo, ext, res, centre)
    shape = T.shape[:2]
    out = error_map(theo, model, T.reshape(-1, 3))
    ok = out["status"] == "ok"
    vals = out[args.quantity].reshape(shape)

    checks = _mc_checks(args, theo, model, T.reshape(-1, 3), ok) if args.mc_check else []

    title = f"{theo.name}: {where}"
    note = "first order; turntable, tracker and axis calibration errors"
    png = plot_error_map(
        u,
        v,
        vals,
        quantity=args.quantity,
        xlabel=xlabel,
        ylabel=ylabel,
        title=title,
        instrument_uv=inst_uv,
        instrument_label=inst_label,
        singular_uv=singular_uv,
        note=note,
        equal_aspect=args.plane is not None,
        vertical_uvn=_vertical_uvn(args.plane, theo),
    )
    flat_u = np.broadcast_to(u[None, :], shape).ravel()
    flat_v = np.broadcast_to(v[:, None], shape).ravel()
    Tf = T.reshape(-1, 3)
    table = {
        "x": Tf[:, 0],
        "y": Tf[:, 1],
        "z": Tf[:, 2],
        "u": flat_u,
        "v": flat_v,
        "status": out["status"],
        **{c: out[c] for c in CSV_COLUMNS[6:]},
    }
    return vals, png, ok, checks, table, where, theo


def _summary(args, vals, ok, checks, table, where, theo, fh) -> int:
    """Print the map's statistics and spot checks on ``fh``; the exit code."""
    unit = theo.unit
    good = vals[np.isfinite(vals)]
    print(f"error map of '{theo.name}' on the {where}: {vals.size} targets, {int(ok.sum())} aimed at", file=fh)
    if good.size:
        print(f"{args.quantity}: min {good.min():.4g}  median {np.median(good):.4g}  max {good.max():.4g}", file=fh)
    for i, fo, mc, why in checks:
        x, y, z = table["x"][i], table["y"][i], table["z"][i]
        if mc is None:
            print(f"MC check at ({x:.1f}, {y:.1f}, {z:.1f}) {unit}: skipped ({why})", file=fh)
            continue
        print(
            f"MC check at ({x:.1f}, {y:.1f}, {z:.1f}) {unit}: RMS miss first-order {fo:.4g} um, "
            f"Monte Carlo {mc:.4g} um ({args.mc_samples} samples), ratio {mc / fo:.4f}",
            file=fh,
        )
    print(f"wrote {args.output}" + (f" and {args.csv}" if args.csv else ""), file=fh)
    if bool(np.all(ok)):
        return EXIT_OK
    report_summary(args, "error-map", f"{int(ok.size - ok.sum())} of {ok.size} grid points not aimed at")
    return EXIT_NOT_OK
