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

import numpy as np

from .errors import SolverError

__all__ = [
    "rotate_about_line",
    "rotate_vector",
    "forward",
    "spatial_jacobian",
    "aim_residual",
    "aim_jacobian",
    "beam_range",
    "wrap_angle",
]


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def rotate_vector(w: np.ndarray, theta: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Rotate vectors about a unit direction through the origin (Rodrigues, eq. 7).

    ``R x = x cos(theta) + (w x x) sin(theta) + w (w . x)(1 - cos(theta))``.

    Args:
        w: Unit axis, shape ``(3,)`` or ``(..., 3)``.
        theta: Angles [rad], shape ``(...)``.
        x: Vectors, shape ``(..., 3)``.

    Returns:
        Rotated vectors, broadcast shape ``(..., 3)``.
    """
    w = np.asarray(w, dtype=float)
    x = np.asarray(x, dtype=float)
    t = np.asarray(theta, dtype=float)[..., None]
    c, s = np.cos(t), np.sin(t)
    return x * c + np.cross(w, x) * s + w * (_dot(w, x)[..., None] * (1.0 - c))


def rotate_about_line(w: np.ndarray, p: np.ndarray, theta: np.ndarray,
                      x: np.ndarray) -> np.ndarray:
    """Rotate points about the line through ``p`` along unit ``w``: ``R (x - p) + p`` (eqs. 6-8).

    Shapes as in :func:`rotate_vector`; ``p`` is ``(3,)`` or ``(..., 3)``.
    """
    p = np.asarray(p, dtype=float)
    return rotate_vector(w, theta, np.asarray(x, dtype=float) - p) + p


def _split_theta(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    theta = np.asarray(theta, dtype=float)
    if theta.shape[-1:] != (2,):
        raise SolverError(f"theta must have shape (..., 2), got {theta.shape}")
    if not np.isfinite(theta).all():
        raise SolverError("theta holds NaN or infinity")
    return theta[..., 0], theta[..., 1]


def forward(theo, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Moved laser line at angles theta (eqs. 9-10).

    Args:
        theo: :class:`~ntheo_pin.instrument.Theodolite`.
        theta: ``(..., 2)`` angles [rad] ``(theta1, theta2)``.

    Returns:
        ``(P, V)``, each ``(..., 3)``: ``P = g(theta) PL`` the image of the laser's
        point [instrument unit] and ``V = R1 R2 VL`` the unit beam direction, in
        the base frame.
    """
    t1, t2 = _split_theta(theta)
    w1, p1 = theo.vertical.direction, theo.vertical.point
    w2, p2 = theo.horizontal.direction, theo.horizontal.point
    pl, vl = theo.laser.point, theo.laser.direction
    P = rotate_about_line(w1, p1, t1, rotate_about_line(w2, p2, t2, np.broadcast_to(pl, t2.shape + (3,))))
    V = rotate_vector(w1, t1, rotate_vector(w2, t2, np.broadcast_to(vl, t2.shape + (3,))))
    return P, V


def spatial_jacobian(theo, theta: np.ndarray) -> np.ndarray:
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


def aim_residual(theo, theta: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Aiming residual ``r = (T - P) x V`` (eq. 12), shape ``(..., 3)`` [instrument unit].

    Its norm is the perpendicular distance of the target from the beam line.
    """
    P, V = forward(theo, theta)
    return np.cross(np.asarray(targets, dtype=float) - P, V)


def beam_range(theo, theta: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Signed distance ``k = (T - P) . V`` along the beam to the target's foot (eq. 11), shape ``(...)``."""
    P, V = forward(theo, theta)
    return _dot(np.asarray(targets, dtype=float) - P, V)


def aim_jacobian(theo, theta: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Jacobian J of the aiming residual, eq. 22, with the paper's sign ``r0 = J dtheta``.

    ``J = A [[-hat(V0), 0], [-hat(P0), I]] [xi1, Ad(exp(xi1^ theta1)) xi2]``,
    which equals ``-d r / d theta`` for ``r = (T - P) x V``.  Per column with
    spatial twist ``(w, v)``: ``dP = w x P + v``, ``dV = w x V`` and
    ``J[:, i] = dP x V - (T - P) x dV``.

    Args:
        theo: Instrument.
        theta: ``(..., 2)`` angles [rad].
        targets: ``(..., 3)`` target points [instrument unit].

    Returns:
        ``(..., 3, 2)`` Jacobian [instrument unit per rad].
    """
    T = np.asarray(targets, dtype=float)
    P, V = forward(theo, theta)
    S = spatial_jacobian(theo, theta)
    shape = np.broadcast_shapes(P.shape, T.shape)[:-1]
    D = T - P
    J = np.empty(shape + (3, 2))
    for i in range(2):
        w, v = S[..., :3, i], S[..., 3:, i]
        dP = np.cross(w, P) + v
        dV = np.cross(w, V)
        J[..., :, i] = np.cross(dP, V) - np.cross(D, dV)
    return J


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Wrap angles to (-pi, pi]."""
    a = np.asarray(a, dtype=float)
    w = np.remainder(a + np.pi, 2.0 * np.pi) - np.pi
    return np.where(w <= -np.pi, w + 2.0 * np.pi, w)
