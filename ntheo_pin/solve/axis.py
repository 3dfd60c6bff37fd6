"""Targets on the vertical (pan) axis: theta1 is free, theta2 in closed form.

A rotation about the vertical axis leaves a target T on that axis in place,
so the beam passes through T for every theta1 or for none: the aiming problem
of :mod:`ntheo_pin.solve.exact` has a one-parameter family of solutions there
(its scalar equation vanishes identically, ``rho = 0``) and theta1 is taken
from a hint (:func:`theta1_hints`: the caller's ``theta1_hint``, 0 for an
instrument, the pan angle of q for a robot), projected into the pan limits.

For a fixed theta1 the target in the alidade frame, ``T' = R1(-t1)(T - P1) + P1``,
is fixed, and the laser line turned about the horizontal axis (w2, P2) passes
through T' iff a laser point ``PL + s VL`` has the same height and the same
distance from P2 (Paden-Kahan subproblem 1; the notation of
:mod:`ntheo_pin.solve.exact`, ``y0 = PL - P2``, ``c = w2.VL``, ``h0 = w2.y0``,
``b = y0.VL``):

    h0 + c s = w2.(T' - P2)                (height)
    |y0 + s VL|^2 = |T' - P2|^2            (distance)

On the axis both hold at once where a beam reaches T; the candidates are the
two roots ``s = -b +- sqrt(b^2 - |y0|^2 + |T' - P2|^2)`` of the distance
equation and, when ``c != 0``, ``s = (w2.(T' - P2) - h0) / c`` of the height
equation (the tangent and rounding cases).  theta2 of each is the angle about w2
from ``y0 + s VL`` to ``T' - P2`` (``theta2 = atan2(Y, X)``,
``X = x.y - (x.w2)(y.w2)``, ``Y = w2.(x x y)``), and every candidate passes the
forward-kinematics acceptance of every other line (residual at most
``residual_tol * max(|k|, size)``, range ``k > residual_tol * size``, front only).
The same holds near the axis (within ``singular_tol``): the candidate at the
hinted theta1 is accepted when its forward kinematics passes; else the rows
go to the general solver without the axis cut-off (:mod:`ntheo_pin.solve.exact`).

Where no beam reaches an axis target (behind the laser, beyond the tilt
limits, or off the beam's reach), the row gets the best in-limit pointing at
the hinted theta1 (:func:`ntheo_pin.solve.limits.best_pointing` with theta1
held; exact on the axis, where the pointing error does not depend on theta1).

Frames and units: the lines ``L (6, 3)`` = ``w1, p1, w2, p2, vl, pl`` and the
targets in one frame and unit; angles [rad].
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from ..core.kinematics import face_coefficients, forward_params, lines_params, wrap_angle
from ..core.lie import dot
from ..errors import SolverError
from .estimate import orthogonal_estimate
from .kernels.layout import accepted
from .limits import best_pointing, face_interval
from .lines import forward_lines

if TYPE_CHECKING:
    from ..core.instrument import Instrument
    from ..core.types import ArrayLike
    from .result import AimResult

__all__ = [
    "AXIS_SLOTS",
    "theta1_hints",
    "axis_lines",
    "face_codes",
    "HEIGHT_C_MIN",
    "held_best_pointing",
    "axis_face_rows",
    "axis_all_rows",
    "lines_array",
    "AXIS_DEDUP",
]

#: Candidates per target: the two roots of the distance equation and the height equation's.
AXIS_SLOTS = 3
#: ``|c| = |w2.VL|`` below this: the height equation gives no candidate (c s is then rounding).
HEIGHT_C_MIN = 1e-12
#: Two candidates whose theta2 agree to this [rad] are one (as ``DEDUP_TOL`` of the kernels).
AXIS_DEDUP = 1e-8


def theta1_hints(
    hint: float | ArrayLike | None, n: int, default: float = 0.0, limits: Sequence[float] | None = None
) -> np.ndarray:
    """The hinted theta1 of ``n`` rows: ``(n,)`` [rad], in ``limits`` (lo, hi) when given.

    ``hint``: None (``default``), a number or an ``(n,)`` array of finite
    numbers [rad].  A value inside the limits is kept; else it is wrapped to
    (-pi, pi], moved by a multiple of 2 pi into the limits when one lands
    inside, else clipped to the nearer limit.

    Raises:
        SolverError: not finite, not real, or of another length than ``n``.
    """
    if hint is None:
        hint = default
    arr = np.asarray(hint)
    if arr.dtype.kind not in "iuf" or isinstance(hint, bool):
        raise SolverError(f"theta1_hint must be a real number or an (N,) array of them, got {hint!r}")
    arr = arr.astype(float)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    elif arr.shape != (n,):
        raise SolverError(f"theta1_hint must be a number or have shape ({n},) (one per target), got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise SolverError(f"theta1_hint must be finite, got {arr[~np.isfinite(arr)][0]!r}")
    out = arr - 2.0 * math.pi * np.floor((arr + math.pi) / (2.0 * math.pi))
    out = np.where(out == -math.pi, math.pi, out)
    if limits is None:
        return out
    lo, hi = float(limits[0]), float(limits[1])
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return out
    for k in (-1.0, 1.0, -2.0, 2.0):
        moved = out + 2.0 * math.pi * k
        bad = (out < lo) | (out > hi)
        take = bad & (moved >= lo) & (moved <= hi)
        out = np.where(take, moved, out)
    return np.where((arr >= lo) & (arr <= hi), arr, np.clip(out, lo, hi))


def _rotate(w, t, x):
    """Rodrigues: rows of ``x (n, 3)`` turned about unit ``w (3,)`` by ``t (n,)`` [rad]."""
    c, s = np.cos(t)[:, None], np.sin(t)[:, None]
    return x * c + np.cross(w, x) * s + w * (x @ w)[:, None] * (1.0 - c)


def axis_lines(
    L: np.ndarray, T: np.ndarray, theta1: np.ndarray, residual_tol: float, size: float, backend: str = "numba"
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The front lines through targets at a fixed theta1 (module docstring).

    Args:
        L: ``(6, 3)`` lines ``w1, p1, w2, p2, vl, pl``.
        T: ``(n, 3)`` targets, same frame and unit.
        theta1: ``(n,)`` the fixed theta1 [rad].
        residual_tol: Acceptance, relative (as :func:`ntheo_pin.solve.exact.aim_exact`).
        size: The instrument's size (the acceptance floor) [unit of L].
        backend: ``"numba"`` or ``"numpy"`` (the call's backend: the numpy one imports no numba).

    Returns:
        ``(theta2 (n, 3), range (n, 3), residual (n, 3), valid (n, 3))``:
        :data:`AXIS_SLOTS` candidate slots per target, ``valid`` marking distinct
        accepted front lines (by the forward kinematics of ``(theta1, theta2)``).
    """
    w1, p1, w2, p2, vl, pl = (np.asarray(L[i], float) for i in range(6))
    n = T.shape[0]
    y = _rotate(w1, -theta1, T - p1) + p1 - p2  # T' - P2, (n, 3)
    y0 = pl - p2
    c, h0, b = float(w2 @ vl), float(w2 @ y0), float(y0 @ vl)
    Q = b * b - float(y0 @ y0) + np.einsum("ij,ij->i", y, y)
    r = np.sqrt(np.maximum(Q, 0.0))
    hy = y @ w2
    s = np.stack([-b + r, -b - r, (hy - h0) / c if abs(c) > HEIGHT_C_MIN else np.full(n, np.nan)], axis=1)
    x = y0[None, None, :] + s[..., None] * vl  # (n, 3, 3)
    yy = np.broadcast_to(y[:, None, :], x.shape)
    X = np.einsum("ijk,ijk->ij", x, yy) - (x @ w2) * hy[:, None]
    Y = np.cross(x, yy) @ w2
    t2 = np.arctan2(Y, X)
    t2 = np.where(np.isfinite(t2), t2, 0.0)
    th = np.stack([np.repeat(theta1, AXIS_SLOTS), t2.ravel()], axis=1)
    Tr = np.repeat(T, AXIS_SLOTS, axis=0)
    if backend == "numpy":  # the POE in numpy (no compiled kernel for a few rows)
        P, V = forward_params(dict(zip(("w1", "p1", "w2", "p2", "wl", "pl"), (w1, p1, w2, p2, vl, pl))), th)
        D = Tr - P
        k, res = dot(D, V), np.linalg.norm(np.cross(D, V), axis=1)
    else:
        _, _, res, k, _ = forward_lines(L, th, Tr)
    res, k = res.reshape(n, AXIS_SLOTS), k.reshape(n, AXIS_SLOTS)
    valid = np.isfinite(s) & accepted(res, k, residual_tol, size) & (k > 0)
    for a in range(1, AXIS_SLOTS):  # duplicates (the same line twice) merged
        for j in range(a):
            d = np.abs(np.angle(np.exp(1j * (t2[:, a] - t2[:, j]))))
            valid[:, a] &= ~(valid[:, j] & (d <= AXIS_DEDUP))
    return t2, k, res, valid


def face_codes(AB: tuple[float, float], t2: np.ndarray) -> np.ndarray:
    """Faces 1 / 2 / 0 of theta2 values by the face coefficients ``AB = (A, B)`` (sign of A cos + B sin)."""
    g = AB[0] * np.cos(t2) + AB[1] * np.sin(t2)
    return np.where(g > 0, 1, np.where(g < 0, 2, 0)).astype(np.int64)


# --------------------------------------------------------------------------- instrument form
def _t2_into(t2: np.ndarray, lo: float, hi: float) -> tuple[np.ndarray, np.ndarray]:
    """theta2 moved by 2 pi j to its smallest representative >= lo (as :func:`ntheo_pin.solve.result.apply_limits`).

    ``(theta2, inside)``.
    """
    if lo <= -math.pi and hi >= math.pi:
        return t2, np.ones(t2.shape, bool)
    rep = t2 + 2.0 * math.pi * np.ceil((lo - t2) / (2.0 * math.pi))
    rep = np.where(rep < lo, rep + 2.0 * math.pi, rep)
    return rep, rep <= hi


def held_best_pointing(
    params: dict, T: np.ndarray, theta1: np.ndarray, t2_limits: Sequence[float], backend: str = "auto"
) -> tuple[np.ndarray, np.ndarray]:
    """Best pointing with theta1 held at ``theta1 (n,)`` and theta2 in ``t2_limits``.

    One :func:`ntheo_pin.solve.limits.best_pointing` per distinct theta1;
    ``(theta (n, 2), error (n,))``.
    """
    theta, err = np.empty((T.shape[0], 2)), np.empty(T.shape[0])
    for h in np.unique(theta1):
        g = np.flatnonzero(theta1 == h)
        theta[g], err[g] = best_pointing(params, T[g], [(h, h), tuple(t2_limits)], backend=backend)
    return theta, err


def axis_face_rows(
    theo: Instrument,
    theo_c: Instrument,
    C: np.ndarray,
    res: AimResult,
    rows: np.ndarray,
    face: int,
    hints: np.ndarray,
    residual_tol: float,
    resolve: Callable[[np.ndarray], AimResult],
    backend: str = "numba",
) -> None:
    # long: the on-axis rows of a face call, step for step: hinted lines, near-axis solve, best pointing
    """Instrument form, face 1 or 2, in place: the ``singular`` rows of ``res`` made final.

    Args:
        theo, theo_c, C: the instrument, centred, and its centre (:func:`ntheo_pin.solve.result.centred`).
        res: the solver's rows (targets in the base frame).
        rows: the rows whose target is within ``singular_tol`` of the vertical axis.
        face: the requested face.
        hints: ``(len(res),)`` hinted theta1 per row [rad] (:func:`theta1_hints`).
        residual_tol: Line acceptance, relative (as :func:`ntheo_pin.solve.exact.aim_exact`).
        resolve: ``resolve(rows) -> AimResult`` the general solver without the axis cut-off
            (limits applied) on those rows' targets.
        backend: ``"numba"`` or ``"numpy"`` (the call's backend: the numpy one imports no numba).

    A row with a front line on the face at the hinted theta1 inside the limits
    gets it (``ok``, ``theta1_free`` True, the theta2 nearest the orthogonal
    estimate's when the face holds two, ``root_gap`` 0: every theta1 is a
    solution); else ``resolve``'s ``ok`` row if any (near the axis); else the
    best in-limit pointing at the hinted theta1 on the face, ``out_of_limits``
    where a front line on the face lies beyond the limits, else ``unreachable``.
    """
    if rows.size == 0:
        return
    lo, hi = (float(x) for x in theo.horizontal_limits)
    T = res.targets[rows] - C
    h = hints[rows]
    L = lines_array(theo_c)
    t2, k, r, valid = axis_lines(L, T, h, residual_tol, theo_c.size, backend)
    rep, inside = _t2_into(t2, lo, hi)
    onface = valid & (face_codes(face_coefficients(theo_c), t2) == face)
    est = orthogonal_estimate(theo_c, T, face)[0][:, 1]
    d = np.abs(np.angle(np.exp(1j * (t2 - est[:, None]))))
    cost = np.where(onface & inside, d, np.inf)
    j = np.argmin(cost, axis=1)
    i = np.arange(rows.size)
    hit = np.isfinite(cost[i, j])
    st = res.status.copy()
    free = res.extra["theta1_free"]
    dst = rows[hit]
    res.theta[dst, 0], res.theta[dst, 1] = h[hit], rep[i[hit], j[hit]]
    res.range[dst], res.residual[dst] = k[i[hit], j[hit]], r[i[hit], j[hit]]
    res.iterations[dst], res.face[dst], st[dst], free[dst] = 0, face, "ok", True
    res.extra["root_gap"][dst] = 0.0
    res.extra["n_lines"][rows] = res.extra["n_front"][rows] = valid.sum(axis=1)
    miss = ~hit
    near = miss & (res.axis_distance[rows] > 0)
    if near.any():
        sub = resolve(rows[near])
        good = np.flatnonzero(sub.status == "ok")
        dst = rows[near][good]
        res.theta[dst], res.range[dst], res.residual[dst] = sub.theta[good], sub.range[good], sub.residual[good]
        res.iterations[dst], res.face[dst], st[dst] = sub.iterations[good], face, "ok"
        res.extra["root_gap"][dst] = sub.extra["root_gap"][good]
        miss[np.flatnonzero(near)[good]] = False
    if miss.any():
        dst = rows[miss]
        st[dst] = np.where(onface[miss].any(axis=1), "out_of_limits", "unreachable")
        params = lines_params(theo_c)
        free = lo <= -math.pi and hi >= math.pi
        if free:  # no limit: the whole half-turn of the face
            lo, hi = -3.0 * math.pi, 3.0 * math.pi
        theta, _ = held_best_pointing(params, T[miss], h[miss], face_interval(theo, face, lo, hi), backend)
        if free:  # back to (-pi, pi] (AimResult)
            theta[:, 1] = wrap_angle(theta[:, 1])
        P, V = forward_params(params, theta)
        D = T[miss] - P
        res.theta[dst] = theta
        res.range[dst], res.residual[dst] = dot(D, V), np.linalg.norm(np.cross(D, V), axis=1)
        res.iterations[dst], res.face[dst] = 0, 0
        res.extra["root_gap"][dst] = math.pi
    res.status = st


def lines_array(theo: Instrument) -> np.ndarray:
    """``(6, 3)`` lines ``w1, p1, w2, p2, vl, pl`` of an instrument."""
    return np.stack(
        [
            theo.vertical.direction,
            theo.vertical.point,
            theo.horizontal.direction,
            theo.horizontal.point,
            theo.laser.direction,
            theo.laser.point,
        ]
    ).astype(float)


def axis_all_rows(
    theo: Instrument,
    theo_c: Instrument,
    C: np.ndarray,
    res: AimResult,
    hints: np.ndarray,
    residual_tol: float,
    resolve: Callable[[np.ndarray], AimResult],
    backend: str = "numba",
) -> AimResult:
    # long: face "all" on the axis rows: every hinted line as a row, near-axis solve, best pointing, re-sort
    """Instrument form, face "all": ``res`` with its ``singular`` rows replaced (a new result).

    ``hints``: ``(N,)`` hinted theta1 per target [rad]; ``resolve(targets) -> AimResult``
    the general face-"all" solver without the axis cut-off (its ``index`` into
    the given targets).  Each axis target gets one ``ok`` row per front line at
    its hinted theta1 (``theta1_free`` True, root_gap 0), else the near-axis
    solver's ``ok`` rows, else one ``unreachable`` row with the best pointing at
    the hinted theta1 within the limits.  Rows ordered by target, face, theta1.
    """
    rows = np.flatnonzero(res.status == "singular")
    if rows.size == 0:
        return res
    lo, hi = (float(x) for x in theo.horizontal_limits)
    tgt = res.index[rows]
    T = res.targets[rows] - C
    h = hints[tgt]
    t2, k, r, valid = axis_lines(lines_array(theo_c), T, h, residual_tol, theo_c.size, backend)
    a, b = np.nonzero(valid)
    new = {
        "theta": np.stack([h[a], t2[a, b]], axis=1),
        "range": k[a, b],
        "residual": r[a, b],
        "status": np.full(a.size, "ok", dtype="<U13"),
        "face": face_codes(face_coefficients(theo_c), t2[a, b]),
        "src": rows[a],
        "free": np.ones(a.size, bool),
        "gap": np.zeros(a.size),
        "iterations": np.zeros(a.size, np.int64),
    }
    none = np.flatnonzero(~valid.any(axis=1))
    nvalid = valid.sum(axis=1)
    near = none[res.axis_distance[rows[none]] > 0]
    parts = [new]
    if near.size:
        sub = resolve(res.targets[rows[near]])
        g = np.flatnonzero(sub.status == "ok")
        parts.append(
            {
                "theta": sub.theta[g],
                "range": sub.range[g],
                "residual": sub.residual[g],
                "status": sub.status[g],
                "face": sub.face[g],
                "src": rows[near][sub.index[g]],
                "free": np.zeros(g.size, bool),
                "gap": sub.extra["root_gap"][g],
                "iterations": sub.iterations[g],
            }
        )
        none = np.setdiff1d(none, near[np.unique(sub.index[g])])
    if none.size:
        params = lines_params(theo_c)
        theta, _ = held_best_pointing(params, T[none], h[none], (lo, hi), backend)
        P, V = forward_params(params, theta)
        D = T[none] - P
        parts.append(
            {
                "theta": theta,
                "range": dot(D, V),
                "residual": np.linalg.norm(np.cross(D, V), axis=1),
                "status": np.full(none.size, "unreachable", dtype="<U13"),
                "face": np.zeros(none.size, np.int64),
                "src": rows[none],
                "free": np.zeros(none.size, bool),
                "gap": np.full(none.size, math.pi),
                "iterations": np.zeros(none.size, np.int64),
            }
        )
    keep = np.flatnonzero(res.status != "singular")
    src = np.concatenate([keep] + [p["src"] for p in parts])
    cat = np.concatenate

    def col(name, mine):
        return cat([mine[keep]] + [p[name] for p in parts])

    theta = col("theta", res.theta)
    face = col("face", res.face)
    index = res.index[src]
    order = np.lexsort((theta[:, 0], face, index))
    lines_per_row = np.zeros(len(res), np.int64)
    lines_per_row[rows] = nvalid
    extra = {
        key: (val[src] if isinstance(val, np.ndarray) and val.shape[:1] == (len(res),) else val)
        for key, val in res.extra.items()
    }
    extra["root_gap"] = col("gap", res.extra["root_gap"])
    extra["theta1_free"] = col("free", res.extra["theta1_free"])
    for key in ("n_lines", "n_front"):
        extra[key] = np.where(np.isin(src, rows), lines_per_row[src], extra[key])
    out = type(res)(
        theta=theta,
        residual=col("residual", res.residual),
        range=col("range", res.range),
        iterations=col("iterations", res.iterations),
        status=col("status", res.status),
        face=face,
        index=index,
        axis_distance=res.axis_distance[src],
        targets=res.targets[src],
        method=res.method,
        extra={
            key: (v[order] if isinstance(v, np.ndarray) and v.shape[:1] == src.shape else v) for key, v in extra.items()
        },
    )
    for name in ("theta", "residual", "range", "iterations", "status", "face", "index", "axis_distance", "targets"):
        setattr(out, name, getattr(out, name)[order])
    return out
