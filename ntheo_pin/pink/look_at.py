"""A pink task that points an axis of a robot frame at a point of the world: :class:`LookAtTask`.

Notation: frame ``f`` at ``oMf = (R, o)`` (rotation, origin) in the world
``o``; ``a`` the unit axis in ``f`` (the camera's optical axis, a laser);
``B = [b1; b2]`` (2 x 3) two unit vectors of ``f`` across it (``b1 x b2 = a``);
``p`` the target [m] in the world.  The target in ``f`` and its direction:

::

    x = R^T (p - o)   (3,) [m],   r = |x|,   d = x / r

The error (2,) [rad] is the Riemannian logarithm on the unit sphere at ``a``,
written in ``B``: with ``s = B d`` (the direction's components across the
axis), ``sigma = |s|``, ``c = a . d`` and ``phi = atan2(sigma, c)`` the pointing
angle:

::

    e(q) = phi s / sigma        |e| = phi in [0, pi]

``e`` is smooth everywhere except at ``d = -a`` (exactly behind, where any
continuous error on the sphere that vanishes only in front must break), and
vanishes only at ``d = a``: a Gauss-Newton step on it turns the axis toward the
target (it decreases ``phi`` by ``phi`` to first order) and never settles on the
line pointing away from it, as the bare cross components ``s`` would (they also
vanish at ``d = -a``).  Roll about ``a`` is free: ``e`` depends on ``d`` only.

Jacobian (2 x nv), from Pinocchio's LOCAL frame Jacobian ``J = [Jv; Jw]``
(body twist, linear first):

::

    dx/dt = x x w - v  ->  X = [x]x Jw - Jv                      (3 x nv)
    D = (I - d d^T) X / r                                        (dd/dq, 3 x nv)
    J_e = h B D + m s (s^T B D) - s (a^T D) / (sigma^2 + c^2)

with ``h = phi / sigma`` and ``m = (dh / dsigma) / sigma``, that is
``(c sigma / (sigma^2 + c^2) - phi) / sigma^3``
(both by their series in ``t = sigma / c`` near the axis,
:data:`SERIES_TOL`).  Within :data:`BACK_TOL` of the back line the direction of
``s`` is kept and only the change of ``phi`` is linearised.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from pink.configuration import Configuration  # the pink library (absolute import)
from pink.exceptions import TargetNotSet
from pink.tasks import Task

from ..errors import SolverError
from ..robot.urdf import BEAM_AXES

__all__ = ["LookAtTask", "across_basis", "SERIES_TOL", "BACK_TOL"]

#: Below ``t = sigma / c`` = this (in front), ``h`` and ``m`` come from their Taylor series
#: (1 - t^2/3 + t^4/5) / c and (-2/3 + 4 t^2/5 - 6 t^4/7) / c^3: the closed forms lose digits
#: there, the series' first neglected terms are ~ t^6 = 1e-12 relative.
SERIES_TOL = 1e-2
#: Within this sigma [-] of the line behind the frame (c < 0) the direction of the error is
#: kept (b1 at sigma = 0) and only phi is linearised: h = phi / sigma would exceed 1e9.
BACK_TOL = 1e-9


def across_basis(axis: np.ndarray) -> np.ndarray:
    """Two unit vectors ``(2, 3)`` across the unit ``axis``, right-handed (``b1 x b2 = axis``).

    For the frame axes, the next two axes in cyclic order (x: y, z; z: x, y), with b2 negated
    for a negative axis.
    """
    a = np.asarray(axis, dtype=float)
    k = int(np.argmax(np.abs(a)))
    e = np.zeros(3)
    e[(k + 1) % 3] = 1.0
    b1 = e - a * (a @ e)
    b1 /= np.linalg.norm(b1)
    return np.stack([b1, np.cross(a, b1)])


def _axis_vector(axis) -> np.ndarray:
    if isinstance(axis, str):
        if axis not in BEAM_AXES:
            raise SolverError(f"unknown axis {axis!r}; use one of {list(BEAM_AXES)} or a 3-vector")
        return BEAM_AXES[axis].copy()
    a = np.asarray(axis, dtype=float)
    n = float(np.linalg.norm(a)) if a.shape == (3,) else 0.0
    if not (a.shape == (3,) and math.isfinite(n) and n > 0):
        raise SolverError(f"axis must be one of {list(BEAM_AXES)} or a non-zero finite 3-vector, got {axis!r}")
    return a / n


def _cost(cost) -> float | np.ndarray:
    if isinstance(cost, bool):
        raise SolverError(f"cost must be a number or 2 numbers >= 0, got {cost!r}")
    if isinstance(cost, (int, float)):
        out: float | np.ndarray = float(cost)
    else:
        out = np.array(cost, dtype=float)
        if out.shape != (2,):
            raise SolverError(f"cost must be a number or 2 numbers >= 0, got {cost!r}")
    if not np.all(np.isfinite(out) & (np.asarray(out) >= 0)):
        raise SolverError(f"cost must be finite and >= 0, got {cost!r}")
    return out


class LookAtTask(Task):
    r"""Point the axis ``axis`` of frame ``frame`` at a world point; roll about it left free.

    Error :math:`e(q) \in \mathbb{R}^2` [rad] (module docstring): the pointing
    angle times the unit direction of the target across the axis, in the
    frame's basis :attr:`basis`; Jacobian :math:`J(q) \in \mathbb{R}^{2 \times n_v}`
    analytic from Pinocchio's LOCAL frame Jacobian.  Usable in
    ``pink.solve_ik`` beside any other task, limit or barrier.

    Attributes:
        frame: Frame name.
        axis: ``(3,)`` unit axis in the frame.
        basis: ``(2, 3)`` the error's directions in the frame (:func:`across_basis`).
        target: ``(3,)`` target point [m] in the world frame, or None.
    """

    def __init__(
        self,
        frame: str,
        axis: str | Sequence[float] | np.ndarray = "z",
        target: Sequence[float] | np.ndarray | None = None,
        *,
        cost: float | Sequence[float] = 1.0,
        gain: float = 1.0,
        lm_damping: float = 0.0,
    ) -> None:
        """Args: frame: Frame of the robot description (link, joint or fixed-joint frame).

        axis: ``x``, ``y``, ``z``, ``-x``, ``-y``, ``-z`` or a 3-vector in the frame. target: World
        point [m]; or set later (:meth:`set_target`). cost: [cost] / [rad], one number or one per
        error component. gain: Task gain in [0, 1] (1: dead-beat). lm_damping: Levenberg-Marquardt
        damping (pink's :class:`~pink.tasks.Task`).

        Raises:
            SolverError: a bad frame name, axis, target, cost or gain.
        """
        if not isinstance(frame, str) or not frame:
            raise SolverError(f"frame must be a frame name, got {frame!r}")
        if isinstance(gain, bool) or not (isinstance(gain, (int, float)) and 0.0 <= gain <= 1.0):
            raise SolverError(f"gain must be a number in [0, 1], got {gain!r}")
        if isinstance(lm_damping, bool) or not (isinstance(lm_damping, (int, float)) and 0.0 <= lm_damping < math.inf):
            raise SolverError(f"lm_damping must be a finite number >= 0, got {lm_damping!r}")
        super().__init__(cost=_cost(cost), gain=float(gain), lm_damping=float(lm_damping))
        self.frame = frame
        self.axis = _axis_vector(axis)
        self.basis = across_basis(self.axis)
        self._rows = (tuple(self.basis[0].tolist()), tuple(self.basis[1].tolist()), tuple(self.axis.tolist()))
        self.target: np.ndarray | None = None
        if target is not None:
            self.set_target(target)

    # ------------------------------------------------------------------ targets
    def set_target(self, target: Sequence[float] | np.ndarray) -> None:
        """Set the target point ``(3,)`` [m] in the world frame.

        Raises:
            SolverError: not three finite numbers.
        """
        p = np.array(target, dtype=float) if np.asarray(target).dtype.kind in "iuf" else None
        if p is None or p.shape != (3,) or not np.isfinite(p).all():
            raise SolverError(f"target must be three finite numbers [m], got {target!r}")
        self.target = p

    def set_target_from_configuration(self, configuration: Configuration, distance: float = 1.0) -> None:
        """Set the target on the axis as it points at ``configuration``: ``o + distance R a``.

        The error is then zero at that configuration.  ``distance`` [m] > 0.
        """
        if not (isinstance(distance, (int, float)) and 0.0 < distance < math.inf):
            raise SolverError(f"distance must be a positive number [m], got {distance!r}")
        M = configuration.get_transform_frame_to_world(self.frame)
        self.set_target(M.translation + distance * (M.rotation @ self.axis))

    # ------------------------------------------------------------------ error
    def _geometry(self, configuration: Configuration):
        """``(x, r, d, s, c, sigma, phi)`` in Python floats (3-tuples, a 2-tuple ``s``).

        The target in the frame [m], its distance, direction, components across and along the axis,
        and the pointing angle.  Plain floats: these 3-vectors cost less than numpy calls.
        """
        if self.target is None:
            raise TargetNotSet(f"no target set for frame '{self.frame}'")
        M = configuration.get_transform_frame_to_world(self.frame)
        x0, x1, x2 = M.actInv(self.target).tolist()  # R^T (p - o)
        r = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
        if not r > 0.0:
            raise SolverError(
                f"the target {self.target.tolist()} is at the origin of frame '{self.frame}': no direction to look in"
            )
        d = (x0 / r, x1 / r, x2 / r)
        (b0, b1, b2), (b3, b4, b5), (a0, a1, a2) = self._rows
        s = (b0 * d[0] + b1 * d[1] + b2 * d[2], b3 * d[0] + b4 * d[1] + b5 * d[2])
        c = a0 * d[0] + a1 * d[1] + a2 * d[2]
        sigma = math.hypot(s[0], s[1])
        return (x0, x1, x2), r, d, s, c, sigma, math.atan2(sigma, c)

    def pointing_error(self, configuration: Configuration) -> float:
        """Angle ``phi`` [rad] between the axis and the direction to the target, in [0, pi]."""
        return self._geometry(configuration)[6]

    def compute_error(self, configuration: Configuration) -> np.ndarray:
        r"""Task error :math:`e(q) = \phi\, s / |s|` (2,) [rad] (module docstring).

        Raises:
            TargetNotSet: no target.
            SolverError: the target at the frame's origin.
        """
        _, _, _, s, c, sigma, phi = self._geometry(configuration)
        if c < 0.0 and sigma < BACK_TOL:
            u = (s[0] / sigma, s[1] / sigma) if sigma > 0.0 else (1.0, 0.0)
            return np.array([phi * u[0], phi * u[1]])
        h = _h(sigma, c, phi)
        return np.array([h * s[0], h * s[1]])

    def compute_jacobian(self, configuration: Configuration) -> np.ndarray:
        r"""Task Jacobian :math:`J(q) = \partial e / \partial q` (2, nv) (module docstring).

        Computed as one product ``[-K, K [x]x] J6`` with ``K = G (I - d d^T) / r`` (2 x 3,
        ``de/dx``) and ``G = de/dd`` (module docstring); row ``k`` of ``K [x]x`` is ``k x x``.

        Raises:
            TargetNotSet: no target.
            SolverError: the target at the frame's origin.
        """
        x, r, d, s, c, sigma, phi = self._geometry(configuration)
        rho = sigma * sigma + c * c
        B0, B1, a = self._rows
        if c < 0.0 and sigma < BACK_TOL:  # only phi linearised
            u = (s[0] / sigma, s[1] / sigma) if sigma > 0.0 else (1.0, 0.0)
            w = [(c * (u[0] * B0[j] + u[1] * B1[j]) - sigma * a[j]) / rho for j in range(3)]
            G = [[u[0] * w[j] for j in range(3)], [u[1] * w[j] for j in range(3)]]
        else:
            if c > 0.0 and sigma < SERIES_TOL * c:
                t2 = (sigma / c) ** 2
                m = (-2.0 / 3.0 + t2 * (4.0 / 5.0 - t2 * 6.0 / 7.0)) / c**3
            else:
                m = (c * sigma / rho - phi) / sigma**3
            h = _h(sigma, c, phi)
            w = [m * (s[0] * B0[j] + s[1] * B1[j]) - a[j] / rho for j in range(3)]
            G = [
                [h * B0[j] + s[0] * w[j] for j in range(3)],  # de/dd (2, 3)
                [h * B1[j] + s[1] * w[j] for j in range(3)],
            ]
        A = []
        for g in G:
            gd = g[0] * d[0] + g[1] * d[1] + g[2] * d[2]
            k0, k1, k2 = ((g[j] - gd * d[j]) / r for j in range(3))  # row of de/dx
            A.append([-k0, -k1, -k2, k1 * x[2] - k2 * x[1], k2 * x[0] - k0 * x[2], k0 * x[1] - k1 * x[0]])
        J6 = configuration.get_frame_jacobian(self.frame)  # LOCAL, [v; w]
        return np.array(A) @ J6

    def __repr__(self) -> str:
        """Human-readable representation of the task."""
        target = None if self.target is None else self.target.tolist()
        return (
            f"LookAtTask(frame={self.frame}, axis={self.axis.tolist()}, target={target}, "
            f"cost={self.cost}, gain={self.gain}, lm_damping={self.lm_damping})"
        )


def _h(sigma: float, c: float, phi: float) -> float:
    """``phi / sigma`` (the limit 1 / c on the axis; series below :data:`SERIES_TOL`)."""
    if c > 0.0 and sigma < SERIES_TOL * c:
        t2 = (sigma / c) ** 2
        return (1.0 - t2 * (1.0 / 3.0 - t2 / 5.0)) / c
    return phi / sigma
