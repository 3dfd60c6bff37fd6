"""Exact all-branch aiming: every laser line through a target, in closed form.

Derivation (frames: instrument base frame at home, instrument unit, radians).
A point x lies on the moved laser line iff ``x = g(theta)(PL + s VL)`` for some
s (eqs. 9-10); g is rigid and VL is unit, so then ``s = (x - P).V = k``, the
range of eq. 11.  Write ``g = exp(xi1 t1) exp(xi2 t2)`` and move the target
into the alidade frame, ``T'(t1) = R1(-t1)(T - P1) + P1``.  The condition is
``R2(t2)(PL + s VL - P2) + P2 = T'(t1)``: a rotation about the horizontal axis
(w2, P2) taking the laser point at distance s onto T'.  Such a rotation exists
iff both points have the same height ``h(x) = w2.(x - P2)`` and the same
distance ``|x - P2|`` from P2 (Paden-Kahan subproblem 1 solvability).  With
``y0 = PL - P2``, ``c = w2.VL``, ``h0 = w2.y0``, ``b = y0.VL``:

    h0 + c s = H(t1) := w2.(T'(t1) - P2)                      (height)
    |y0 + s VL|^2 = D(t1) := |T'(t1) - P2|^2                  (distance)

With ``q = T - P1 = qa w1 + q_perp``, ``m = w1 x q`` and
``e = P1 - P2 + qa w1``, ``T'(t1) - P2 = e + q_perp cos t1 - m sin t1``, so H
and D are first-order trigonometric polynomials.  The distance equation gives
``s = -b + sigma sqrt(Q(t1))``, ``Q = b^2 - |y0|^2 + D`` (``|y0|^2 - b^2`` is
the squared distance from P2 to the home laser line, so ``Q < 0`` where the
target is nearer to P2 than the laser line ever comes), sigma = +-1 (the
branch; sigma = +1 is the far, usual one).  Substituting in the height
equation gives one scalar equation per branch,

    phi_sigma(t1) = u(t1) - sigma c sqrt(Q(t1)) = 0,   u = H - h0 + c b
                  = alpha + rho cos(tau) with tau = t1 - phase,

where ``rho = |w2 x w1| * axis distance of T``.  Squaring gives
``F = u^2 - c^2 Q = 0``, a trigonometric polynomial of degree 2; with
``z = exp(i tau)`` it is the self-inversive quartic
``z^4 + beta z^3 + a z^2 + conj(beta) z + 1 = 0`` (leading coefficient rho^2/4,
non-zero away from the vertical axis): at most 4 lines through a target, real
solutions on |z| = 1.  For the paper's instrument c = w2.VL ~ 0.004, so the
two roots near each zero of u (one per branch) are only ~2c apart and a
quartic root is accurate to ~sqrt(eps) only; each quartic root (Ferrari,
complex arithmetic) is therefore used as the start of Newton's method on the
unsquared branch function phi_sigma, whose roots are simple, to reach machine
precision.  The branch of a root is the sign of ``u / c`` there; where the two
branches cannot be told apart (``|c| sqrt(Q)`` below ``AMBIGUOUS`` times the
scale of u, e.g. c = 0) the root is polished on both.  Then
``s = -b + sigma sqrt(Q)`` and theta2 in closed form (subproblem 1): the angle
about w2 from ``PL + s VL - P2`` to ``T'(t1) - P2``.

Every candidate is checked independently with the forward kinematics: a line
is accepted when the perpendicular distance of the target from the beam is at
most ``residual_tol * max(|k|, size)`` and the target is not at the laser
point itself (``|k| > residual_tol * size``); duplicates (angles equal to
``DEDUP_TOL``) are merged.  A front solution has k > 0.

Statuses: ``ok`` (a front solution on the requested face);
``unreachable`` (no laser line through the target has it in front on that
face: e.g. nearer to the horizontal axis than the laser line comes, inside
the cone of half-angle ~asin(c) about the vertical axis that the beam never
sweeps, or behind the laser only); ``out_of_limits`` (no front solution of
the face has theta2 inside ``theo.horizontal_limits``; the row carries the
best in-limit pointing, face 0, and its ``pointing_error``).  On the vertical axis (axis distance
<= ``singular_tol * max(distance from P1, size)``) every theta1 is a solution
or none is, and the scalar equation above vanishes (``rho = 0``): those rows,
which the kernels flag ``singular``, are solved afterwards at the hinted
theta1 (``theta1_hint``, :mod:`ntheo_pin.solve.axis`; ``ok`` with
``extra["theta1_free"]``, or the best pointing at that theta1); the row's
``axis_distance`` tells how close a target is, theta1's sensitivity to a
target error being ~1 / axis_distance [rad per unit].  ``pointing_error`` is
``atan2(residual, range)`` of every row's angles.

Faces (general definition, :mod:`ntheo_pin.solve.result`): face 1 <=>
``V . ((R1 w2) x w1) > 0``, which for a candidate with ``theta2 = atan2(Y, X)``
is the sign of ``A X + B Y`` with two instrument constants
(:func:`ntheo_pin.core.kinematics.face_coefficients`), one multiply-add per candidate.
Face selection: face 1 or 2 returns the front solution of that face; where a face holds two (near the instrument,
or near the vertical axis) the one nearest (in angle) to the orthogonal
estimate of eq. 14, i.e. the one a nominal instrument would point to.
``face="all"`` returns every front solution (one row each, ``index`` naming
the target; a target with none gets one row with its status, face 0).
``extra`` holds ``n_lines`` (lines through the target, front or back),
``n_front`` (front solutions) and ``root_gap`` (distance in theta1 [rad] to the
nearest other front solution, pi if none: small near the edge of the reachable
region, where two solutions merge and the angles become ill-conditioned).

Frames: the base frame is translated to the instrument centre before solving
(:func:`ntheo_pin.solve.result.centred`): every quantity above is then of the size
of the target distance, so an instrument at map coordinates (5e6 m from the
origin) keeps all digits but those lost to the rounding of its input.
Near-parallel vertical and horizontal axes: ``1 - (w1.w2)^2`` enters only as
``|w1 x w2|^2`` (orthogonal estimate, centre), ``rho`` is a projection, and
every candidate is checked by the forward kinematics, so degenerate cases
end in a status with finite angles and residual, never NaN.

Implementation: two backends with the same statuses, agreeing to rounding (tested).
``backend="numba"`` (also ``"auto"``, the default): compiled kernels (the package
:mod:`ntheo_pin.solve.kernels`; numba is a required dependency, imported at the first
call that runs a kernel); one pass per target, no temporaries; for face 1/2 a certified
quartic-free fast path (``kernels.fast``) with the quartic path as fallback
(``kernels.general``).  ``backend="numpy"``: the same algorithm in vectorised numpy
(:mod:`._reference`), which never imports numba (nor do the post-passes of its rows:
targets on the vertical axis, best in-limit pointing), so that a few rows cost no
compiler start-up.  The numpy path works in chunks of ``CHUNK`` targets to
bound memory; ``face="all"`` is one compiled pass straight into the result rows
(``aim_all_serial_numba``), on several threads one such pass per contiguous part
of the targets written at two rows a target, the parts then joined in place
(``aim_all_numba``): the same per-target code and the same rows.  Face 1/2 run
the face kernel saved as machine code by ``ntheo warmup`` where it is
(:mod:`.kernels.snapshot`: no numba import), else numba's.
"""

from __future__ import annotations

import math

import numpy as np

from ..core.geometry import instrument_centre
from ..core.instrument import Instrument
from ..core.kinematics import face_coefficients, faces_of_theta2, forward
from ..core.lie import dot
from ..errors import SolverError
from . import kernels  # numba-free: the loader (kernels.load) and the layout
from ._reference import candidate_gap, select_numpy, solve_numpy
from .axis import axis_all_rows, axis_face_rows, theta1_hints
from .estimate import orthogonal_estimate
from .kernels import snapshot  # numba-free: the face kernel's saved machine code
from .kernels.layout import AMBIGUOUS, CIRCLE_TOL, DEDUP_TOL, OK_CODE, PAR_CHUNK, SINGULAR_CODE, UNREACHABLE_CODE
from .limits import best_effort_rows, missed_rows
from .options import check_aim_options, check_face
from .result import (
    RESIDUAL_TOL,
    SINGULAR_TOL,
    STATUSES,
    AimResult,
    apply_limits,
    centred,
    check_targets,
    close_range,
    default_limits,
    set_pointing_error,
)

__all__ = [
    "aim_exact",
    "aim_exact_centred",
    "solve_lines",
    "kernel_params",
    "BACKENDS",
    "check_face",
    "check_threads",
    "centred_cached",
    "kernel_params_cached",
    "AMBIGUOUS",
    "DEDUP_TOL",
    "CIRCLE_TOL",
]

#: Backends of the exact solver: the compiled kernels (default) and the numpy reference.
BACKENDS = ("numba", "numpy")

#: Targets per chunk on the candidate-slot path (face="all" or the numpy backend).
CHUNK = 65536

#: Status names indexed by the kernels' status codes.
STATUS_NAMES = np.array(STATUSES, dtype="<U13")
#: ``FACE_OF_CODE[face][code]``: the face of a row of status ``code`` (0 unless ok).
FACE_OF_CODE = {f: np.array([f if s == "ok" else 0 for s in STATUSES], np.int64) for f in (1, 2)}


def _drivers():
    """The compiled kernels' entry points (:mod:`.kernels.drivers`), imported at the first call that runs one.

    Importing numba costs about 0.3 s, the numpy backend never pays it (nor the interpreted kernels,
    :func:`ntheo_pin.solve.kernels.interpreted`).
    """
    return kernels.load("drivers")


def kernel_params(theo: Instrument) -> np.ndarray:
    """Instrument constants packed for the kernels, (40,) float.

    ``w1 p1 w2 p2 vl pl``, ``size, c = w2.VL, h0 = w2.y0, b = y0.VL``,
    ``C, w1 x w2, w1.w2, |w1 x w2|^2``, ``A, B``, then the length of ``y0``,
    ``sn = |w1 x w2|``, ``nn = (w1 x w2) / sn`` and ``nn x w1``, with ``y0 = PL - P2``, C the centre used by the
    orthogonal estimate and (A, B) the unit face coefficients
    (:func:`ntheo_pin.core.kinematics.face_coefficients`: face 1 <=> ``A X + B Y > 0``
    for ``theta2 = atan2(Y, X)``).  Pass the centred instrument (:func:`centred`).
    """
    w1, p1 = theo.vertical.direction, theo.vertical.point
    w2, p2 = theo.horizontal.direction, theo.horizontal.point
    vl, pl = theo.laser.direction, theo.laser.point
    y0 = pl - p2
    n12 = np.cross(w1, w2)
    sn = math.sqrt(float(n12 @ n12))
    nn = n12 / sn
    return np.concatenate(
        [
            w1,
            p1,
            w2,
            p2,
            vl,
            pl,
            [theo.size, float(w2 @ vl), float(w2 @ y0), float(y0 @ vl)],
            instrument_centre(theo),
            n12,
            [float(w1 @ w2), float(n12 @ n12)],
            face_coefficients(theo),
            [float(np.linalg.norm(y0)), sn],
            nn,
            np.cross(nn, w1),
        ]
    ).astype(float)


#: Per-instrument constants by identity (:func:`centred_cached`); bounded.
_CENTRED: dict[int, tuple] = {}
_PARAMS: dict[int, tuple] = {}
CACHE_SIZE = 32


def _cached(table: dict, theo, make):
    """``make(theo)`` memoised by identity for frozen :class:`Instrument` objects (read-only arrays)."""
    if not isinstance(theo, Instrument):
        return make(theo)
    hit = table.get(id(theo))
    if hit is not None and hit[0] is theo:
        return hit[1]
    value = make(theo)
    if len(table) >= CACHE_SIZE:
        table.clear()
    table[id(theo)] = (theo, value)  # the reference keeps the id from being reused
    return value


def centred_cached(theo: Instrument) -> tuple[Instrument, np.ndarray]:
    """:func:`ntheo_pin.solve.result.centred` of ``theo``, computed once per instrument object."""
    return _cached(_CENTRED, theo, centred)


def kernel_params_cached(theo: Instrument) -> np.ndarray:
    """:func:`kernel_params` of ``theo``, computed once per instrument object (callers must not write it)."""
    return _cached(_PARAMS, theo, kernel_params)


# --------------------------------------------------------------------------- API
def solve_lines(
    theo: Instrument,
    targets: np.ndarray,
    *,
    residual_tol: float = RESIDUAL_TOL,
    singular_tol: float = SINGULAR_TOL,
    backend: str = "auto",
) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
    """Every laser line through each target (front and back), before face selection.

    Args:
        theo: Instrument.
        targets: ``(N, 3)`` [instrument unit], base frame.
        residual_tol, singular_tol: as in :func:`aim_exact`.
        backend: ``"auto"`` (numba when installed), ``"numba"`` or ``"numpy"``.

    Returns:
        ``(out, axis_distance (N,), singular (N,))``; ``out`` maps
        ``t1, t2, k, res, valid, it`` to ``(N, 8)`` arrays of candidate slots (``valid`` marks
        distinct accepted lines; k is the range, negative behind the laser).
        The numba backend also gives ``gap (N, 8)`` and ``n_lines (N,)``: its
        certified fast path (``solve/kernels/fast.py``) may leave out the lines
        it proves to be behind the laser, which ``n_lines`` still counts.

    Raises:
        SolverError: bad targets, unknown backend, numba requested but missing.
    """
    theo, C = centred(theo)  # origin invariance: solve in the instrument-centred frame
    return _lines(theo, check_targets(targets) - C, residual_tol, singular_tol, _backend(backend))


def _lines(theo, T, residual_tol, singular_tol, backend):
    """:func:`solve_lines` for a centred instrument and targets in its frame."""
    prm = kernel_params(theo)
    if backend == "numba":
        return _drivers().solve_numba(prm, T, residual_tol, singular_tol)
    return solve_numpy(prm, T, residual_tol, singular_tol)


def _range_residual(theo, theta, T):
    """Range k and residual |(T - P) x V| at theta by the forward kinematics (eqs. 9-12)."""
    P, V = forward(theo, theta)
    D = T - P
    return dot(D, V), np.linalg.norm(np.cross(D, V), axis=1)


def _concat(parts: list, starts: list) -> AimResult:
    """Join chunk results; ``index`` shifted by each chunk's first target."""
    cat = np.concatenate
    return AimResult(
        theta=cat([p.theta for p in parts]),
        residual=cat([p.residual for p in parts]),
        range=cat([p.range for p in parts]),
        iterations=cat([p.iterations for p in parts]),
        status=cat([p.status for p in parts]),
        face=cat([p.face for p in parts]),
        index=cat([p.index + s for p, s in zip(parts, starts)]),
        axis_distance=cat([p.axis_distance for p in parts]),
        targets=cat([p.targets for p in parts]),
        method="exact",
        extra={k: cat([p.extra[k] for p in parts]) for k in parts[0].extra},
    )


def check_threads(threads: object) -> int | None:
    """``threads`` as the kernels take it: None (every core) or a positive int.

    Raises:
        SolverError: not None and not a positive integer.
    """
    if threads is None:
        return None
    if isinstance(threads, (bool, np.bool_)) or not isinstance(threads, (int, np.integer)) or threads < 1:
        raise SolverError(f"threads must be a positive integer or None, got {threads!r}")
    return int(threads)


def _backend(backend: str) -> str:
    if backend == "auto":
        return "numba"
    if backend not in BACKENDS:
        raise SolverError(f"unknown backend {backend!r}; use 'auto', 'numba', 'python' or 'numpy'")
    return backend


def aim_exact(
    theo: Instrument,
    targets: np.ndarray,
    face: int | str = 1,
    *,
    residual_tol: float = RESIDUAL_TOL,
    singular_tol: float = SINGULAR_TOL,
    backend: str = "auto",
    threads: int | None = None,
    theta1_hint: float | np.ndarray | None = None,
) -> AimResult:
    """Aim exactly: every front solution, or the one of a face (module docstring).

    Solved in the instrument-centred frame (:func:`ntheo_pin.solve.result.centred`),
    so the result does not depend on the base frame's origin; targets, ranges
    and residuals are reported in the base frame.  ``theo.horizontal_limits``
    are respected (:func:`ntheo_pin.solve.result.apply_limits`): a solution with
    theta2 outside them is ``out_of_limits``; for face 1/2 a second solution
    of the same face inside the limits is taken instead when there is one,
    else the row gets the in-limit angles that point nearest the target
    (:func:`ntheo_pin.solve.limits.best_effort_rows`, its ``pointing_error``
    > 0, face 0); ``unreachable`` rows of face 1/2 get the best pointing too,
    with limits or without.  Angles are in (-pi, pi] (theta2 inside the limits
    where these reach beyond).

    Args:
        theo: Instrument.
        targets: ``(N, 3)`` target points in the base frame [instrument unit].
        face: 1, 2 (general face definition, :func:`ntheo_pin.core.kinematics.face_of`)
            or ``"all"``.
        residual_tol: A line is accepted when the target's distance from it is
            at most ``residual_tol * max(|range|, size)`` [relative].
        singular_tol: A target is on the vertical axis (theta1 from
            ``theta1_hint``) when its axis distance
            <= ``singular_tol * max(distance from P1, size)``.
        backend: ``"auto"`` or ``"numba"`` (the compiled kernels), ``"python"`` (their source
            run as plain Python: the same results bit for bit, numba not imported; about
            0.1 ms per target) or ``"numpy"`` (the vectorised reference: the same results
            to rounding).
        threads: Threads of the compiled kernels: None (default) every core,
            1 the calling thread only.  Results are bit-for-bit the same for
            every count (each target's rows depend on that target only; no
            reductions).
        theta1_hint: theta1 [rad] for targets on the vertical axis (within
            ``singular_tol``), where every theta1 is a solution or none is: a
            number or an ``(N,)`` array; default 0 (:mod:`ntheo_pin.solve.axis`).

    Returns:
        :class:`~ntheo_pin.solve.result.AimResult`: N rows for face 1/2; for "all",
        one row per front solution, ordered by target, face, theta1 (a target
        without one gets one row with its status, face 0).  Rows without a
        solution carry the orthogonal estimate (eq. 14) as theta, never NaN.

    Raises:
        SolverError: bad targets, bad face, bad backend, bad thread count.
    """
    check_aim_options(face, "exact")
    if backend == "python":  # the compiled kernels' source run as plain Python: their results
        from .kernels import run_interpreted

        return run_interpreted(
            lambda: aim_exact(
                theo,
                targets,
                face,
                residual_tol=residual_tol,
                singular_tol=singular_tol,
                backend="numba",
                threads=threads,
                theta1_hint=theta1_hint,
            )
        )
    T0 = check_targets(targets)
    backend = _backend(backend)
    threads = check_threads(threads)
    hints = None if theta1_hint is None else theta1_hints(theta1_hint, T0.shape[0])
    theo_c, C = centred_cached(theo)
    res = aim_exact_centred(
        theo_c,
        T0,
        face,
        residual_tol=residual_tol,
        singular_tol=singular_tol,
        backend=backend,
        shift=C,
        threads=threads,
    )
    if face != "all":
        res.targets = T0.copy()  # not the caller's array
    elif backend != "numba":  # the numba path's rows already carry T0[index]
        res.targets = T0[res.index]
    res.extra["theta1_free"] = np.zeros(len(res), bool)
    # rows on the vertical axis (rare): every one has face 0, so an all-solved call costs one compare
    axis = np.flatnonzero(res.status == "singular") if not res.face.all() else np.zeros(0, np.int64)
    if axis.size:
        hints = theta1_hints(0.0 if hints is None else hints, T0.shape[0])
        if face == "all":
            res = axis_all_rows(
                theo,
                theo_c,
                C,
                res,
                hints,
                residual_tol,
                lambda T: aim_exact_centred(
                    theo_c, T, "all", residual_tol=residual_tol, singular_tol=0.0, backend=backend, shift=C
                ),
                backend,
            )
            axis = np.zeros(0, np.int64)
    _finite(theo_c, T0, C, res)
    apply_limits(theo, res)
    if face != "all" and not default_limits(theo):
        _other_in_limits(theo, theo_c, T0, C, face, res, residual_tol, singular_tol, backend)
    elif face == "all" and not default_limits(theo):
        res = _all_in_limits(theo, res, backend)
    if face != "all" and not (res.face.all() and default_limits(theo)):  # missed rows: the best pointing
        best_effort_rows(theo, res, missed_rows(res), int(face), backend)
    if axis.size:
        assert hints is not None
        axis_face_rows(
            theo,
            theo_c,
            C,
            res,
            axis,
            int(face),
            hints,
            residual_tol,
            lambda rows: _near_axis(theo, theo_c, C, T0[rows], face, residual_tol, backend),
            backend,
        )
    close_range(theo, res)
    set_pointing_error(res)
    return res


def _all_in_limits(theo, res: AimResult, backend: str) -> AimResult:
    """``face="all"`` with limits.

    The in-limit solutions only; a target whose solutions all lie outside gets one ``out_of_limits``
    row with the best in-limit pointing of either face, face 0 (as the URDF chain's ``face="all"``).
    """
    out = res.status == "out_of_limits"
    if not out.any():
        return res
    has_ok = np.zeros(int(res.index.max()) + 1, bool)
    has_ok[res.index[res.status == "ok"]] = True
    first = np.r_[True, res.index[1:] != res.index[:-1]]  # rows are ordered by target
    keep = ~out | (~has_ok[res.index] & first)
    M = len(res)
    for name in (
        "theta",
        "residual",
        "range",
        "iterations",
        "status",
        "face",
        "index",
        "axis_distance",
        "targets",
        "pointing_error",
    ):
        setattr(res, name, getattr(res, name)[keep])
    for key, col in list(res.extra.items()):
        if isinstance(col, np.ndarray) and col.shape[:1] == (M,):
            res.extra[key] = col[keep]
    best_effort_rows(theo, res, np.flatnonzero(res.status == "out_of_limits"), 0, backend)
    return res


def _near_axis(theo, theo_c, C, T, face, residual_tol, backend) -> AimResult:
    """The general face solver on targets near the vertical axis (no axis cut-off), limits applied."""
    sub = aim_exact_centred(theo_c, T, face, residual_tol=residual_tol, singular_tol=0.0, backend=backend, shift=C)
    apply_limits(theo, sub)
    return sub


def _finite(theo_c, T0, C, res) -> None:
    """Safety net, in place.

    A row with a non-finite angle, range or residual (none is known) gets the orthogonal estimate,
    its range and residual, and a non-ok status.
    """
    if len(res) <= 32:  # small calls: Python floats cost less than three reductions
        if math.isfinite(sum(res.theta.ravel().tolist()) + sum(res.residual.tolist()) + sum(res.range.tolist())):
            return
    elif math.isfinite(float(res.theta.sum() + res.residual.sum() + res.range.sum())):
        return  # one pass, no temporaries (an overflowing sum only costs the full check)
    bad = ~(np.isfinite(res.theta).all(axis=1) & np.isfinite(res.residual) & np.isfinite(res.range))
    if not bad.any():
        return
    i = np.flatnonzero(bad)
    Ti = T0[res.index[i]] - C
    res.theta[i] = orthogonal_estimate(theo_c, Ti, 1)[0]
    res.range[i], res.residual[i] = _range_residual(theo_c, res.theta[i], Ti)
    st = res.status.copy()
    st[i[st[i] == "ok"]] = "unreachable"
    res.status = st
    res.face[i] = 0


def _other_in_limits(theo, theo_c, T, C, face, res, residual_tol, singular_tol, backend) -> None:
    """For ``out_of_limits`` rows of a face holding two front solutions, take the other if inside."""
    rows = np.flatnonzero((res.status == "out_of_limits") & (res.extra["n_front"] >= 2))
    if rows.size == 0:
        return
    alt = aim_exact_centred(
        theo_c, T[rows], "all", residual_tol=residual_tol, singular_tol=singular_tol, backend=backend, shift=C
    )
    apply_limits(theo, alt)
    take = np.flatnonzero((alt.status == "ok") & (alt.face == face))
    _, first = np.unique(alt.index[take], return_index=True)
    take = take[first]
    dst = rows[alt.index[take]]
    res.theta[dst] = alt.theta[take]
    res.residual[dst], res.range[dst] = alt.residual[take], alt.range[take]
    res.iterations[dst] = alt.iterations[take]
    res.extra["root_gap"][dst] = alt.extra["root_gap"][take]
    st = res.status.copy()
    st[dst] = "ok"
    res.status = st


def aim_exact_centred(
    theo: Instrument,
    T: np.ndarray,
    face: int | str,
    *,
    residual_tol: float = RESIDUAL_TOL,
    singular_tol: float = SINGULAR_TOL,
    backend: str = "auto",
    shift: np.ndarray | None = None,
    threads: int | None = None,
) -> AimResult:
    """:func:`aim_exact` for an instrument already centred, on targets ``T - shift``.

    ``shift`` (3,) [instrument unit] is the centre (None: T is in the centred
    frame); the face kernel subtracts it per target, the other paths once.
    ``threads``: numba threads of the compiled kernels (None: all cores).
    No limits applied; ``targets`` of the result are ``T``.
    """
    N = T.shape[0]
    backend = _backend(backend)
    if backend == "numba":
        return _aim_numba(theo, T, face, residual_tol, singular_tol, shift, threads)
    if shift is not None:
        T, shift = T - shift, None
    if N > CHUNK:
        # the candidate-slot path holds (n, 8) arrays: bound memory by chunks
        parts = [
            aim_exact_centred(
                theo, T[i : i + CHUNK], face, residual_tol=residual_tol, singular_tol=singular_tol, backend=backend
            )
            for i in range(0, N, CHUNK)
        ]
        return _concat(parts, [min(i, N) for i in range(0, N, CHUNK)])
    return _aim_numpy(theo, T, face, residual_tol, singular_tol)


def _aim_numba(theo, T, face, residual_tol, singular_tol, shift, threads) -> AimResult:
    """The compiled kernels: face 1/2 one row per target; "all" in one pass (one part per thread on threads)."""
    N = T.shape[0]
    prm = kernel_params_cached(theo)
    if face != "all":
        # the face kernel as machine code saved by `ntheo warmup` (no numba import), else numba's
        # (also for a few targets once numba's are loaded: its dispatch costs less than ctypes')
        small = N <= PAR_CHUNK and kernels.is_loaded("drivers")
        rows = None if small else snapshot.aim_face(prm, T, face, residual_tol, singular_tol, shift, threads)
        if rows is None:
            rows = _drivers().aim_face_numba(prm, T, face, residual_tol, singular_tol, shift=shift, threads=threads)
        th, res, k, it, code, ad, nl, nf, gap = rows
        return AimResult(
            theta=th,
            residual=res,
            range=k,
            iterations=it,
            status=STATUS_NAMES[code],
            face=FACE_OF_CODE[face][code],
            index=np.arange(N),
            axis_distance=ad,
            targets=T,
            method="exact",
            extra={"n_lines": nl, "n_front": nf, "root_gap": gap},
        )
    # one serial pass straight into the rows on one thread (and for small inputs); on more, one
    # pass per thread over its part of the targets from row 2 * start, the parts joined in place
    drivers = _drivers()
    r = drivers.aim_all_numba(prm, T, shift, residual_tol, singular_tol, threads=threads)
    targets = r["targets"]
    return AimResult(
        theta=r["theta"],
        residual=r["residual"],
        range=r["range"],
        iterations=r["iterations"],
        status=drivers.status_names(r["code"], STATUS_NAMES, threads),  # a kernel: numpy take of <U13 is slow
        face=r["face"],
        index=r["index"],
        axis_distance=r["axis_distance"],
        targets=targets,
        method="exact",
        extra={"n_lines": r["n_lines"], "n_front": r["n_front"], "root_gap": r["root_gap"]},
    )


def _aim_numpy(theo, T, face, residual_tol, singular_tol) -> AimResult:
    # long: face selection and the face-"all" row layout of the numpy reference, step for step
    """The numpy reference backend on centred targets ``T`` (at most :data:`CHUNK` of them)."""
    N = T.shape[0]
    backend = "numpy"
    status_names = STATUS_NAMES
    out, ad, sing = _lines(theo, T, residual_tol, singular_tol, backend)
    front = out["valid"] & (out["k"] > 0)
    n_lines = out["n_lines"] if "n_lines" in out else out["valid"].sum(axis=1)
    n_front = front.sum(axis=1)
    gap = out["gap"] if "gap" in out else candidate_gap(out)
    if face == "all":
        rows, cols = np.nonzero(front)
        none = np.flatnonzero(n_front == 0)
        idx = np.concatenate([rows, none])
        t2 = np.concatenate([out["t2"][rows, cols], np.zeros(none.size)])
        t1s = np.concatenate([out["t1"][rows, cols], np.zeros(none.size)])
        fpre = faces_of_theta2(theo, t2)
        order = np.lexsort((t1s, fpre, idx))  # by target, face, then theta1
        idx = idx[order]
        M = idx.size
        theta = np.zeros((M, 2))
        nfr = rows.size
        theta[:nfr, 0] = out["t1"][rows, cols]
        theta[:nfr, 1] = out["t2"][rows, cols]
        kk = np.concatenate([out["k"][rows, cols], np.zeros(none.size)])
        rr = np.concatenate([out["res"][rows, cols], np.zeros(none.size)])
        if none.size:
            theta[nfr:] = orthogonal_estimate(theo, T[none], 1)[0]
            kk[nfr:], rr[nfr:] = _range_residual(theo, theta[nfr:], T[none])
        theta, kk, rr = theta[order], kk[order], rr[order]
        code = np.concatenate([np.full(nfr, OK_CODE), np.where(sing[none], SINGULAR_CODE, UNREACHABLE_CODE)])[order]
        it = np.concatenate([out["it"][rows, cols], np.zeros(none.size, np.int64)])[order]
        g = np.concatenate([gap[rows, cols], np.full(none.size, np.pi)])[order]
        f = np.where(code == OK_CODE, faces_of_theta2(theo, theta[:, 1]), 0)
    else:
        j = select_numpy(out, face, theo, T)
        has = j >= 0
        jj = np.where(has, j, 0)
        r = np.arange(N)
        theta = np.stack([out["t1"][r, jj], out["t2"][r, jj]], axis=1)
        kk, rr = out["k"][r, jj], out["res"][r, jj]
        if not has.all():
            theta[~has] = orthogonal_estimate(theo, T[~has], face)[0]
            kk[~has], rr[~has] = _range_residual(theo, theta[~has], T[~has])
        code = np.where(has, OK_CODE, np.where(sing, SINGULAR_CODE, UNREACHABLE_CODE))
        it = np.where(has, out["it"][r, jj], 0)
        g = np.where(has, gap[r, jj], np.pi)
        f = np.where(has, face, 0)
        idx = r
    # solution rows carry the range and residual of their forward-kinematics check
    Tr = T[idx]
    return AimResult(
        theta=theta,
        residual=rr,
        range=kk,
        iterations=it.astype(np.int64),
        status=status_names[code],
        face=f.astype(np.int64),
        index=idx,
        axis_distance=ad[idx],
        targets=Tr,
        method="exact",
        extra={"n_lines": n_lines[idx], "n_front": n_front[idx], "root_gap": g},
    )
