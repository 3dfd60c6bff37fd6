"""Forward kinematics by the product of exponentials, and the aiming Jacobians.

Frames and units: everything is in the instrument's base frame at the home pose
(theta = 0), lengths in the instrument unit, angles in radians.  theta1 turns
about the vertical axis (V1, P1), theta2 about the horizontal axis (V2, P2),
right-hand rule.

* ``g(theta) = exp(xi1^ theta1) exp(xi2^ theta2)`` (eq. 9), each factor a
  rotation about a line: ``x -> R_i (x - P_i) + P_i`` (eqs. 6-8 with b = (I - R) p).
* Moved laser line: ``V = R1 R2 VL``, ``P = g(PL)`` (eq. 10).
* Spatial Jacobian ``[xi1, Ad(exp(xi1^ theta1)) xi2]`` (eqs. 17-18), twists in
  the paper's ``[omega; v]`` order; a twist moves a point x at ``omega x x + v``.
* Aiming residual ``r = (T - P) x V`` (eq. 12) and its Jacobian ``J`` of eq. 22,
  defined by the paper's sign convention ``r0 = J dtheta`` (eq. 23), i.e.
  ``J = -dr/dtheta``; the Gauss-Newton step is ``dtheta = (J^T J)^-1 J^T r0`` (eq. 24).

The functions use component arithmetic (no 3x3 matrices per sample) so they are
cheap over large batches.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ..errors import SolverError
from .lie import dot, rotate_about_line, rotate_vector

if TYPE_CHECKING:  # instrument.py imports this module
    from .instrument import Instrument

__all__ = [
    "lines_params",
    "forward_params",
    "residual_jacobian",
    "forward",
    "spatial_jacobian",
    "aim_residual",
    "aim_jacobian",
    "beam_range",
    "wrap_angle",
    "axis_distance",
    "face_coefficients",
    "faces_of_theta2",
    "face_of",
]


def _split_theta(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    theta = np.asarray(theta, dtype=float)
    if theta.shape[-1:] != (2,):
        raise SolverError(f"theta must have shape (..., 2), got {theta.shape}")
    if not np.isfinite(theta).all():
        raise SolverError("theta holds NaN or infinity")
    return theta[..., 0], theta[..., 1]


def lines_params(theo: Instrument) -> dict[str, np.ndarray]:
    """The instrument's axis lines as a dict ``w1, p1, w2, p2, wl, pl`` of (3,) arrays.

    ``w`` are unit directions, ``p`` points [instrument unit]; the batched
    functions below also take these keys as arrays broadcastable to ``(..., 3)``
    (many instruments at once: Monte Carlo, calibration).
    """
    out = {}
    for (wk, pk), ax in zip((("w1", "p1"), ("w2", "p2"), ("wl", "pl")), (theo.vertical, theo.horizontal, theo.laser)):
        out[wk] = np.array(ax.direction, dtype=float)
        out[pk] = np.array(ax.point, dtype=float)
    return out


def forward_params(params: dict, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Moved laser line (eqs. 9-10) for batches of axis parameters (:func:`lines_params`).

    Args:
        params: ``w1, p1, w2, p2, wl, pl`` arrays broadcastable to ``(..., 3)``.
        theta: ``(..., 2)`` [rad].

    Returns:
        ``(P, V)`` each ``(..., 3)``, base frame: ``P = g(theta) PL``,
        ``V = R1 R2 VL``.
    """
    theta = np.asarray(theta, dtype=float)
    t1, t2 = theta[..., 0], theta[..., 1]
    X = rotate_about_line(params["w2"], params["p2"], t2, params["pl"])
    P = rotate_about_line(params["w1"], params["p1"], t1, X)
    V = rotate_vector(params["w1"], t1, rotate_vector(params["w2"], t2, params["wl"]))
    return P, V


def residual_jacobian(
    params: dict, theta: np.ndarray, targets: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Residual ``r = (T - P) x V`` (eq. 12) and the two columns of J (eq. 22), batched.

    Per column with the spatial twist ``(w, v)`` of eq. 17 (``[w1; p1 x w1]`` and
    the horizontal axis carried by theta1): ``dP = w x P + v``, ``dV = w x V``,
    ``J[:, i] = dP x V - (T - P) x dV`` (the paper's sign, ``J = -dr/dtheta``).

    Args:
        params: axis arrays broadcastable to ``(..., 3)`` (:func:`lines_params`).
        theta: ``(..., 2)`` [rad].
        targets: ``(..., 3)`` [instrument unit].

    Returns:
        ``(r, J1, J2, P)``, each ``(..., 3)``; P the moved laser point.
    """
    theta = np.asarray(theta, dtype=float)
    t1 = theta[..., 0]
    P, V = forward_params(params, theta)
    D = np.asarray(targets, dtype=float) - P
    w1, p1 = params["w1"], params["p1"]
    w2m = rotate_vector(w1, t1, params["w2"])
    p2m = rotate_about_line(w1, p1, t1, params["p2"])
    cols = []
    for w, v in ((w1, np.cross(p1, w1)), (w2m, np.cross(p2m, w2m))):
        dP = np.cross(w, P) + v
        dV = np.cross(w, V)
        cols.append(np.cross(dP, V) - np.cross(D, dV))
    return np.cross(D, V), cols[0], cols[1], P


def forward(theo: Instrument, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Moved laser line at angles theta (eqs. 9-10).

    Args:
        theo: Instrument (:class:`~ntheo_pin.core.instrument.Instrument`).
        theta: ``(..., 2)`` angles [rad] ``(theta1, theta2)``.

    Returns:
        ``(P, V)``, each ``(..., 3)``: ``P = g(theta) PL`` the image of the laser's
        point [instrument unit] and ``V = R1 R2 VL`` the unit beam direction, in
        the base frame.
    """
    t1, t2 = _split_theta(theta)
    prm = lines_params(theo)
    shape = t2.shape + (3,)
    prm["pl"] = np.broadcast_to(prm["pl"], shape)
    prm["wl"] = np.broadcast_to(prm["wl"], shape)
    return forward_params(prm, np.stack([t1, t2], axis=-1))


def spatial_jacobian(theo: Instrument, theta: np.ndarray) -> np.ndarray:
    """Spatial Jacobian of the instrument (eqs. 17-18).

    Column 1 is the home twist ``xi1 = [w1; p1 x w1]``; column 2 is
    ``Ad(exp(xi1^ theta1)) xi2``, the horizontal axis carried by theta1:
    ``[R1 w2; p2' x R1 w2]`` with ``p2' = R1 (p2 - p1) + p1``.  Base frame,
    ``[omega; v]`` order; v in instrument unit per rad.

    Args:
        theo: Instrument.
        theta: ``(..., 2)`` angles [rad].

    Returns:
        ``(..., 6, 2)`` Jacobian; ``J @ dtheta`` is the spatial twist of the telescope.
    """
    t1, _ = _split_theta(theta)
    w1, p1 = theo.vertical.direction, theo.vertical.point
    w2, p2 = theo.horizontal.direction, theo.horizontal.point
    shape = t1.shape
    w2m = rotate_vector(w1, t1, np.broadcast_to(w2, shape + (3,)))
    p2m = rotate_about_line(w1, p1, t1, np.broadcast_to(p2, shape + (3,)))
    J = np.empty(shape + (6, 2))
    J[..., :3, 0] = w1
    J[..., 3:, 0] = np.cross(p1, w1)
    J[..., :3, 1] = w2m
    J[..., 3:, 1] = np.cross(p2m, w2m)
    return J


def aim_residual(theo: Instrument, theta: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Aiming residual ``r = (T - P) x V`` (eq. 12), shape ``(..., 3)`` [instrument unit].

    Its norm is the perpendicular distance of the target from the beam line.
    """
    P, V = forward(theo, theta)
    return np.cross(np.asarray(targets, dtype=float) - P, V)


def beam_range(theo: Instrument, theta: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Signed distance ``k = (T - P) . V`` along the beam to the target's foot (eq. 11), shape ``(...)``."""
    P, V = forward(theo, theta)
    return dot(np.asarray(targets, dtype=float) - P, V)


def aim_jacobian(theo: Instrument, theta: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Jacobian J of the aiming residual, eq. 22, with the paper's sign ``r0 = J dtheta``.

    ``J = A [[-hat(V0), 0], [-hat(P0), I]] [xi1, Ad(exp(xi1^ theta1)) xi2]``,
    which equals ``-d r / d theta`` for ``r = (T - P) x V``; computed per column
    by :func:`residual_jacobian`.

    Args:
        theo: Instrument.
        theta: ``(..., 2)`` angles [rad].
        targets: ``(..., 3)`` target points [instrument unit].

    Returns:
        ``(..., 3, 2)`` Jacobian [instrument unit per rad].
    """
    t1, t2 = _split_theta(theta)
    T = np.asarray(targets, dtype=float)
    shape = np.broadcast_shapes(t1.shape, T.shape[:-1]) + (3,)
    prm = {k: np.broadcast_to(v, shape) for k, v in lines_params(theo).items()}
    _, J1, J2, _ = residual_jacobian(prm, np.stack([t1, t2], axis=-1), T)
    return np.stack([J1, J2], axis=-1)


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Wrap angles to (-pi, pi]."""
    a = np.asarray(a, dtype=float)
    w = np.remainder(a + np.pi, 2.0 * np.pi) - np.pi
    return np.where(w <= -np.pi, w + 2.0 * np.pi, w)


def axis_distance(theo: Instrument, targets: np.ndarray) -> np.ndarray:
    """Distance of points from the vertical axis line, shape ``(N,)`` [instrument unit]."""
    d = np.asarray(targets, dtype=float) - theo.vertical.point
    return np.linalg.norm(np.cross(d, theo.vertical.direction), axis=-1)


def face_coefficients(theo: Instrument) -> tuple[float, float]:
    """``(A, B)`` with ``V . ((R1 w2) x w1) = rho (A cos theta2 + B sin theta2)``, ``rho > 0``.

    ``n = w2 x w1``, ``A = VL . n``, ``B = (w2 x VL) . n`` (as R2 fixes w2,
    ``R2 VL . n = A cos theta2 + B sin theta2``), scaled to ``A^2 + B^2 = 1``
    (``rho = |w1 x w2| |w2 x VL|`` is non-zero for a valid instrument).
    """
    w1, w2, vl = theo.vertical.direction, theo.horizontal.direction, theo.laser.direction
    n = np.cross(w2, w1)
    A, B = float(vl @ n), float(np.cross(w2, vl) @ n)
    r = math.hypot(A, B)
    return A / r, B / r


def faces_of_theta2(theo: Instrument, t2: np.ndarray) -> np.ndarray:
    """Face 1, 2 (0 on the plane) of theta2 values [rad], any shape (see :func:`face_of`)."""
    A, B = face_coefficients(theo)
    s = A * np.cos(t2) + B * np.sin(t2)
    return np.where(s > 0, 1, np.where(s < 0, 2, 0)).astype(np.int64)


def face_of(theo: Instrument, theta: np.ndarray) -> np.ndarray:
    """Face of poses by the general definition: ``(N,)`` int 1, 2 or 0.

    With ``w1`` the vertical axis direction, ``R1 w2`` the horizontal axis
    after the vertical turn and ``V = R1 R2 VL`` the beam, face 1 is
    ``V . ((R1 w2) x w1) > 0`` (the beam on the positive side of the plane
    spanned by the vertical axis and the moved horizontal axis), face 2 is
    ``< 0`` and 0 (on the plane) is neither.  R1 fixes w1, so this is the sign
    of ``A cos theta2 + B sin theta2`` (:func:`face_coefficients`): it depends
    on theta2 only.  For an instrument whose home beam lies in the plane of
    the two axes, face 1 is theta2 in (0, pi); for the paper's Table 1 it is
    theta2 in (-0.031 deg, 179.969 deg).

    Args:
        theo: Instrument.
        theta: ``(N, 2)`` or ``(2,)`` angles [rad] (only theta2 enters).

    Returns:
        ``(N,)`` int64 array (``(1,)`` for a single pose).
    """
    th = np.asarray(theta, dtype=float).reshape(-1, 2)
    return faces_of_theta2(theo, th[:, 1])
