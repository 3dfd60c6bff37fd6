"""Exact aiming of an N-theodolite given as three raw lines: the fast path for changing postures.

A URDF pan-tilt chain at a posture q is an N-theodolite whose lines move with
q (:class:`ntheo_pin.robot.chain.ChainAimer`).  Building and validating an
:class:`~ntheo_pin.core.instrument.Instrument` for every new q costs about
0.1 ms in Python; here the packed constants of the exact solver's face kernel
(the layout of :func:`ntheo_pin.solve.exact.kernel_params` for the instrument
centred by :func:`ntheo_pin.solve.result.centred`) are computed from the six
arrays in one compiled call, and the face kernel is run on them.  The
results are those of :func:`ntheo_pin.solve.exact.aim_exact` on the same
lines with default limits (tested to rounding).

Lines: ``L (6, 3)`` = ``w1, p1, w2, p2, vl, pl`` (unit directions, points)
in any length unit; ``min_size`` the floor of the characteristic size (1 mm
in that unit).
"""

from __future__ import annotations

import math

import numpy as np

from ..core.geometry import CENTRE_MAX_SIZES
from . import kernels  # numba-free: the loader (kernels.load) and the layout
from .kernels.layout import OTHER_FACE_PREF, P_FACE_A, P_FACE_B
from .result import RESIDUAL_TOL, SINGULAR_TOL

__all__ = [
    "line_params",
    "aim_face_lines",
    "forward_lines",
    "into_limits",
    "check_lines",
    "frame_lines",
    "reachable_face",
    "limit_representatives",
    "aim_limits_rows",
    "OTHER_FACE_PREF",
]


def _kernels():
    """The compiled kernels of this module (:mod:`.kernels.lines`), imported at the first call that needs them.

    Importing numba costs about 0.3 s; interpreted in :func:`ntheo_pin.solve.kernels.interpreted`.
    """
    return kernels.load("lines")


def line_params(L: np.ndarray, min_size: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """Packed kernel constants of the centred lines, and the centre.

    Args:
        L: ``(6, 3)`` float array ``w1, p1, w2, p2, vl, pl``.
        min_size: Floor of the characteristic size [length unit of L].

    Returns:
        ``(prm (40,), C (3,))``: targets are solved as ``T - C`` (the layout of
        :func:`ntheo_pin.solve.exact.kernel_params`).
    """
    return _kernels().params(np.ascontiguousarray(L, dtype=float), float(min_size), float(CENTRE_MAX_SIZES))


def aim_face_lines(
    prm: np.ndarray,
    T: np.ndarray,
    face: int,
    shift: np.ndarray,
    *,
    residual_tol: float = RESIDUAL_TOL,
    singular_tol: float = SINGULAR_TOL,
) -> tuple[np.ndarray, ...]:
    """The exact solver's face kernel on targets ``T - shift``.

    Returns:
        the arrays ``theta``, ``residual``, ``range``, ``iterations``, ``code``,
        ``axis_distance``, ``n_lines``, ``n_front``, ``root_gap``; ``code`` indexes
        :data:`ntheo_pin.solve.result.STATUSES`.
    """
    return kernels.load("drivers").aim_face_numba(prm, T, face, residual_tol, singular_tol, shift=shift, threads=None)


def aim_limits_rows(
    prm: np.ndarray,
    T: np.ndarray,
    face: int,
    shift: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    head: np.ndarray,
    *,
    residual_tol: float = RESIDUAL_TOL,
    singular_tol: float = SINGULAR_TOL,
) -> tuple[np.ndarray, ...]:
    """In-limit exact aiming of targets ``T - shift``.

    The face kernel, then the other face, then every line, per target in one compiled pass (URDF
    chains with joint limits).

    Per target: the face kernel's solution of ``face`` (:func:`aim_face_lines`) when it lies in
    ``[lo, hi]`` (moved by multiples of 2 pi, :func:`limit_rows`); else, where each face holds
    one front line, the other face's kernel answer when inside; else every line
    (the solver of :func:`ntheo_pin.solve.exact.solve_lines`) and the in-limit front line on
    ``face`` first, then on the other face, nearest to ``head`` (summed wrapped angles) among
    equals.  Same selection as taking every line at once; the fast path costs one face
    kernel for most targets and two where the other face is used.

    Args:
        prm, T, shift: as :func:`aim_face_lines` (``T (N, 3)`` float, contiguous).
        face: 1 or 2.
        lo, hi: ``(2,)`` joint limits [rad] (infinite: free).
        head: ``(2,)`` the head's angles in q [rad] (the tie-break; of a solution's in-limit
            representatives the nearest is taken).
        residual_tol, singular_tol: as :func:`ntheo_pin.solve.exact.aim_exact`.

    Returns:
        ``(theta (N, 2), residual, range, iterations, code, axis_distance, face (N,))``:
        code ``ok`` (theta in the limits, residual and range of its check), ``out_of_limits``
        (front lines, none inside), ``unreachable`` or ``singular`` (on the pan axis).
    """
    N = T.shape[0]
    th, res, k, ad = np.empty((N, 2)), np.empty(N), np.empty(N), np.empty(N)
    it, code, fc = np.empty(N, np.int64), np.empty(N, np.int64), np.empty(N, np.int64)
    if not (T.dtype == np.float64 and T.flags.c_contiguous):
        T = np.ascontiguousarray(T, dtype=np.float64)
    _kernels().limits_rows(
        prm, T, shift, int(face), lo, hi, head, float(residual_tol), float(singular_tol), th, res, k, it, code, ad, fc
    )
    return th, res, k, it, code, ad, fc


def forward_lines(
    L: np.ndarray, theta: np.ndarray, T: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """POE of the lines (eqs. 9-12), compiled: ``(P, V, residual, range, axis_distance)``.

    At ``theta (N, 2)``: ``P = g(theta) pl``, ``V = R1 R2 vl``; residual
    ``|(T - P) x V|``, range ``(T - P) . V`` and the distance of ``T`` from the
    first axis line, for targets ``T (N, 3)``.  Same as
    :func:`ntheo_pin.core.kinematics.forward` to rounding (tested).
    """
    theta = np.ascontiguousarray(theta, dtype=float).reshape(-1, 2)
    N = theta.shape[0]
    P, V, res, k, ad = np.empty((N, 3)), np.empty((N, 3)), np.empty(N), np.empty(N), np.empty(N)
    _kernels().forward_rows(
        np.ascontiguousarray(L, dtype=float),
        theta,
        np.ascontiguousarray(T, dtype=float).reshape(-1, 3),
        P,
        V,
        res,
        k,
        ad,
    )
    return P, V, res, k, ad


def into_limits(theta: np.ndarray, limits: np.ndarray, near: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Angles ``(N, 2)`` wrapped to (-pi, pi], then moved into ``limits (2, 2)`` where they can be.

    Moved by a multiple of 2 pi when one lands inside; ``(theta, inside (N,) bool)``.

    Where several multiples land inside (limits spanning more than 2 pi), the angle nearest
    ``near (2,)`` [rad] (default 0) is taken.  Infinite limits (continuous joints) keep the
    wrapped angle.
    """
    th = np.ascontiguousarray(theta, dtype=float).reshape(-1, 2)
    ref = np.zeros(2) if near is None else np.ascontiguousarray(near, dtype=float).reshape(2)
    out, inside = np.empty_like(th), np.empty(th.shape[0], dtype=np.bool_)
    _kernels().limit_rows(
        th,
        np.ascontiguousarray(limits[:, 0], dtype=float),
        np.ascontiguousarray(limits[:, 1], dtype=float),
        out,
        inside,
        ref,
    )
    return out, inside


def limit_representatives(theta: np.ndarray, limits: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every representative ``theta + 2 pi (j1, j2)`` of angles ``theta (N, 2)`` inside ``limits (2, 2)`` [rad].

    ``(rows (M,), angles (M, 2))``, ``rows`` naming the input row.

    A joint with infinite limits (continuous) has one, its angle wrapped to (-pi, pi]; a row
    with no representative inside gives none.
    """
    two_pi = 2.0 * math.pi
    w = np.asarray(theta, dtype=float).reshape(-1, 2)
    w = w - two_pi * np.floor((w + math.pi) / two_pi)
    w = np.where(w == -math.pi, math.pi, w)
    per = []
    for j in range(2):
        lo, hi = float(limits[j, 0]), float(limits[j, 1])
        if not (math.isfinite(lo) and math.isfinite(hi)):
            per.append((w[:, j : j + 1], np.ones((w.shape[0], 1), bool)))
            continue
        ks = np.arange(math.floor((lo - math.pi) / two_pi), math.ceil((hi + math.pi) / two_pi) + 1, dtype=float)
        a = w[:, j : j + 1] + two_pi * ks  # as _into computes them
        per.append((a, (a >= lo) & (a <= hi)))
    (a1, v1), (a2, v2) = per
    ok = v1[:, :, None] & v2[:, None, :]
    rows, i1, i2 = np.nonzero(ok)
    return rows, np.stack([a1[rows, i1], a2[rows, i2]], axis=-1)


def check_lines(L: np.ndarray, theta: np.ndarray, got: np.ndarray) -> tuple[float, float]:
    """Largest differences between the lines' POE and rays ``got (n, 6)`` (point, direction) at ``theta (n, 2)``.

    ``(point / max(1, |P|), direction)``.
    """
    return _kernels().check_rows(
        np.ascontiguousarray(L, dtype=float), np.ascontiguousarray(theta, float), np.ascontiguousarray(got, dtype=float)
    )


def frame_lines(
    H: np.ndarray,
    axes: np.ndarray,
    beam_index: int,
    beam_sign: float,
    theta: np.ndarray,
    L: np.ndarray,
    min_size: float = 1e-3,
) -> tuple[np.ndarray, np.ndarray, float, float]:
    """A pan-tilt chain's lines from frame placements, and their POE checked, in one compiled call.

    Args:
        H: ``(3 + n, 4, 4)`` homogeneous placements in the world frame, head at
            0: the pan joint, the tilt joint, the ray's frame; then the ray's
            frame with the head at each ``theta[i]``.
        axes: ``(2, 3)`` the joints' unit axes in their own frames.
        beam_index, beam_sign: the ray is ``beam_sign`` times column
            ``beam_index`` of the frame's rotation.
        theta: ``(n, 2)`` the head angles of the check placements [rad].
        L: ``(6, 3)`` output: ``w1, p1, w2, p2, vl, pl``.
        min_size: Floor of the characteristic size [length unit of L] (as :func:`line_params`).

    Returns:
        ``(prm (40,), C (3,), dp, dv)``: :func:`line_params` of ``L`` and
        :func:`check_lines` of the POE of ``L`` at ``theta`` against the check placements.
    """
    return _kernels().frame_rows(
        H, axes, int(beam_index), float(beam_sign), theta, float(min_size), float(CENTRE_MAX_SIZES), L
    )


def reachable_face(prm: np.ndarray, lo: float, hi: float, face: int) -> int:
    """``face``, or the other one when the tilt limits ``[lo, hi]`` [rad] lie wholly on the other.

    Face 1 is ``cos(theta2 - phi) > 0`` with ``(cos phi, sin phi)`` the face coefficients
    ``prm[P_FACE_A], prm[P_FACE_B]``; a face is reachable when its half-turn of theta2 (any
    multiple of 2 pi away, ``|k| <= 3``) overlaps the limits.  Limits a half turn wide or more,
    or infinite, reach both faces.  Once per posture, in Python.
    """
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi - lo >= math.pi:
        return face
    phi = math.atan2(float(prm[P_FACE_B]), float(prm[P_FACE_A]))
    centre = phi if face == 1 else phi + math.pi
    for k in range(-3, 4):
        c = centre + 2 * math.pi * k
        top, bottom = c + 0.5 * math.pi, c - 0.5 * math.pi
        if (top if top < hi else hi) > (bottom if bottom > lo else lo):
            return face
    return 3 - face
