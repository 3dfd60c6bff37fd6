"""Lie-group helpers for SE(3): hat, Rodrigues, exponential of a twist, adjoint.

Twists follow the paper's order ``xi = [omega; v]`` (eq. 2), with
``v = p x omega`` for a unit rotation twist through the point ``p``.
Pinocchio orders motions ``[v; omega]``: use :func:`swap_twist_order` at the
boundary.  All functions are vectorised over leading batch axes.

Rotations come in two forms: matrices (:func:`rotation`, eq. 7) and the
component form of Rodrigues' formula applied to vectors (:func:`rotate_vector`,
:func:`rotate_about_line`), which needs no 3x3 matrix per sample and is the one
the batched kinematics uses.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "dot",
    "hat",
    "rotation",
    "rotate_vector",
    "rotate_about_line",
    "adjoint_about_line",
    "adjoint_apply",
    "exp_twist",
    "adjoint",
    "unit_twist",
    "swap_twist_order",
]


def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Dot product over the last axis of ``(..., 3)`` arrays, shape ``(...)`` (no temporaries)."""
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def hat(w: ArrayLike) -> np.ndarray:
    """Skew matrix of a vector (eq. 5): ``hat(w) @ x == cross(w, x)``.

    Args:
        w: Vectors, shape ``(..., 3)``.

    Returns:
        Skew-symmetric matrices, shape ``(..., 3, 3)``.
    """
    w = np.asarray(w, dtype=float)
    out = np.zeros(w.shape + (3,))
    out[..., 0, 1] = -w[..., 2]
    out[..., 0, 2] = w[..., 1]
    out[..., 1, 0] = w[..., 2]
    out[..., 1, 2] = -w[..., 0]
    out[..., 2, 0] = -w[..., 1]
    out[..., 2, 1] = w[..., 0]
    return out


def rotation(w: ArrayLike, theta: ArrayLike) -> np.ndarray:
    """Rodrigues' formula (eq. 7) for a unit axis.

    ``R = I + sin(theta) hat(w) + (1 - cos(theta)) hat(w)^2``.

    Args:
        w: Unit axis direction, shape ``(3,)`` or ``(..., 3)``.
        theta: Angle [rad], shape ``(...)`` broadcastable against ``w[..., 0]``.

    Returns:
        Rotation matrices, shape ``(..., 3, 3)``.
    """
    w = np.asarray(w, dtype=float)
    theta = np.asarray(theta, dtype=float)
    W = hat(w)
    s = np.sin(theta)[..., None, None]
    c = np.cos(theta)[..., None, None]
    return np.eye(3) + s * W + (1.0 - c) * (W @ W)


def rotate_vector(w: ArrayLike, theta: ArrayLike, x: ArrayLike) -> np.ndarray:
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
    return x * c + np.cross(w, x) * s + w * (dot(w, x)[..., None] * (1.0 - c))


def rotate_about_line(w: ArrayLike, p: ArrayLike, theta: ArrayLike, x: ArrayLike) -> np.ndarray:
    """Rotate points about the line through ``p`` along unit ``w``: ``R (x - p) + p`` (eqs. 6-8).

    Shapes as in :func:`rotate_vector`; ``p`` is ``(3,)`` or ``(..., 3)``.
    """
    p = np.asarray(p, dtype=float)
    return rotate_vector(w, theta, np.asarray(x, dtype=float) - p) + p


def exp_twist(xi: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Exponential of a unit rotation twist (eqs. 6-8).

    ``exp(hat(xi) theta) = [[R, b], [0, 1]]`` with R from eq. 7 and
    ``b = (theta I + (1 - cos theta) hat(w) + (theta - sin theta) hat(w)^2) v`` (eq. 8).

    Args:
        xi: Unit twists ``[omega; v]`` with ``|omega| = 1``, shape ``(..., 6)``.
        theta: Angles [rad], shape ``(...)``.

    Returns:
        Homogeneous transforms, shape ``(..., 4, 4)``.
    """
    xi = np.asarray(xi, dtype=float)
    theta = np.asarray(theta, dtype=float)
    w, v = xi[..., :3], xi[..., 3:]
    W = hat(w)
    W2 = W @ W
    t = theta[..., None, None]
    R = np.eye(3) + np.sin(t) * W + (1.0 - np.cos(t)) * W2
    B = t * np.eye(3) + (1.0 - np.cos(t)) * W + (t - np.sin(t)) * W2
    b = np.einsum("...ij,...j->...i", B, np.broadcast_to(v, B.shape[:-1]))
    shape = np.broadcast_shapes(R.shape[:-2], b.shape[:-1])
    g = np.zeros(shape + (4, 4))
    g[..., :3, :3] = R
    g[..., :3, 3] = b
    g[..., 3, 3] = 1.0
    return g


def adjoint(g: np.ndarray) -> np.ndarray:
    """Adjoint of a rigid motion in the paper's ``[omega; v]`` order (eq. 18).

    ``Ad(g) = [[R, 0], [hat(b) R, R]]`` so that ``Ad(g) xi`` is the twist ``xi``
    moved by ``g``.

    Args:
        g: Homogeneous transforms, shape ``(..., 4, 4)``.

    Returns:
        Adjoint matrices, shape ``(..., 6, 6)``.
    """
    g = np.asarray(g, dtype=float)
    R = g[..., :3, :3]
    b = g[..., :3, 3]
    out = np.zeros(g.shape[:-2] + (6, 6))
    out[..., :3, :3] = R
    out[..., 3:, 3:] = R
    out[..., 3:, :3] = hat(b) @ R
    return out


def adjoint_about_line(
    w: np.ndarray, p: np.ndarray, theta: np.ndarray, om: np.ndarray, v: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Adjoint (eq. 18) of the rotation about the line (w, p) by theta, applied to twists ``[om; v]``.

    ``Ad(g) [om; v] = [R om; R v + b x R om]`` with ``b = (I - R) p``
    (component form, :func:`rotate_vector`; shapes broadcast over ``(..., 3)``).

    Returns:
        ``(R om, R v + b x R om)``, each ``(..., 3)``.
    """
    Rom = rotate_vector(w, theta, om)
    Rv = rotate_vector(w, theta, v)
    b = p - rotate_vector(w, theta, np.broadcast_to(p, Rom.shape))
    return Rom, Rv + np.cross(b, Rom)


def adjoint_apply(R: np.ndarray, b: np.ndarray, eta: np.ndarray) -> np.ndarray:
    """``Ad(g) eta`` (eq. 18) for many motions g = [R b] and a set of twists (matrix form).

    Args:
        R: ``(M, 3, 3)`` rotations.
        b: ``(M, 3)`` translations.
        eta: ``(K, 6)`` twists ``[omega; v]``.

    Returns:
        ``(M, K, 6)`` moved twists ``[R omega; R v + b x R omega]``.
    """
    w = np.einsum("mij,kj->mki", R, eta[:, :3])
    v = np.einsum("mij,kj->mki", R, eta[:, 3:]) + np.cross(b[:, None, :], w)
    return np.concatenate([w, v], axis=-1)


def unit_twist(direction: np.ndarray, point: np.ndarray) -> np.ndarray:
    """Unit rotation twist of an axis line (eq. 2): ``[omega; p x omega]``.

    Args:
        direction: Unit axis direction, shape ``(..., 3)``.
        point: Any point of the axis line, shape ``(..., 3)``, length unit of the instrument.

    Returns:
        Twist ``[omega; v]``, shape ``(..., 6)``.
    """
    w = np.asarray(direction, dtype=float)
    p = np.asarray(point, dtype=float)
    w, p = np.broadcast_arrays(w, p)
    return np.concatenate([w, np.cross(p, w)], axis=-1)


def swap_twist_order(x: np.ndarray, axis: int = -2) -> np.ndarray:
    """Swap the two 3-blocks of a twist or Jacobian: ``[a; b] -> [b; a]``.

    Converts between the paper's ``[omega; v]`` and Pinocchio's ``[v; omega]``.

    Args:
        x: Array whose dimension ``axis`` has length 6 (e.g. ``(..., 6, n)``).
        axis: The length-6 axis (default -2, the row axis of a Jacobian).

    Returns:
        Array of the same shape with the blocks swapped.
    """
    x = np.asarray(x)
    idx = np.r_[3:6, 0:3]
    return np.take(x, idx, axis=axis)
