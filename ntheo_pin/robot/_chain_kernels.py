"""Compiled helpers of :mod:`ntheo_pin.robot.chain`: the configurations of one new posture.

A posture q costs one pass here (checks, normalisation, the head set to 0 and
to the check angles, in Pinocchio's encoding) instead of a dozen numpy calls,
and one aimed target one pass from the face kernel's output to the answer.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ..solve.kernels.geometry import accepted
from ..solve.kernels.lines import limit_rows
from ..solve.result import STATUSES

__all__ = ["posture_configs", "finish_one"]

_OK = STATUSES.index("ok")
_NOT_CONVERGED = STATUSES.index("not_converged")


@numba.njit(cache=True, nogil=True)
def _set_head(row, a, continuous, t):
    if continuous:
        row[a], row[a + 1] = math.cos(t), math.sin(t)
    else:
        row[a] = t


@numba.njit(cache=True, nogil=True)
def posture_configs(q, parts, head, theta, Q, angles):
    """The configurations of posture ``q (nq,)``; False when ``q`` is not a valid configuration.

    Args:
        q: ``(nq,)`` float configuration as given.
        parts: ``(k, 2)`` int ``[a, b)`` slices that must have unit norm
            (normalised when within 1e-6 of 1; kept as given within 1e-12).
        head: ``(2, 2)`` int ``(idx_q, continuous)`` of the pan and tilt joints.
        theta: ``(n, 2)`` head angles of the check configurations [rad].
        Q: ``(2 + n, nq)`` output: ``q`` normalised, then with the head at 0,
            then with the head at each ``theta[i]``.
        angles: ``(2,)`` output: the head angles in ``q`` [rad].
    """
    nq = q.shape[0]
    for j in range(nq):
        if not math.isfinite(q[j]):
            return False
        Q[0, j] = q[j]
    for p in range(parts.shape[0]):
        s = 0.0
        for j in range(parts[p, 0], parts[p, 1]):
            s += Q[0, j] * Q[0, j]
        n = math.sqrt(s)
        if abs(n - 1.0) > 1e-6:
            return False
        if abs(n - 1.0) > 1e-12:
            for j in range(parts[p, 0], parts[p, 1]):
                Q[0, j] /= n
    for r in range(1, Q.shape[0]):
        for j in range(nq):
            Q[r, j] = Q[0, j]
    for i in range(2):
        a, cont = head[i, 0], head[i, 1] != 0
        angles[i] = math.atan2(Q[0, a + 1], Q[0, a]) if cont else Q[0, a]
        _set_head(Q[1], a, cont, 0.0)
        for r in range(theta.shape[0]):
            _set_head(Q[2 + r], a, cont, theta[r, i])
    return True


@numba.njit(cache=True, nogil=True)
def finish_one(th, res, k, code, lo, hi, size, residual_tol, q_base, head, theta, Q, ref):
    """One target's face-kernel answer made final, or -1 when the general path must decide.

    ``th (1, 2)``, ``res, k, code (1,)``: :func:`ntheo_pin.solve.lines.aim_face_lines`
    output; ``lo, hi (2,)`` the joint limits; ``size`` the lines' size
    (``prm[P_SIZE]``); ``head`` as in :func:`posture_configs`.  Writes ``theta (1, 2)``
    (moved into the limits, :func:`ntheo_pin.solve.kernels.lines.limit_rows`) and
    ``Q (1, nq)`` (``q_base`` with the head at ``theta``); ``ref (2,)`` the head's angles
    in q [rad] (of several in-limit representatives the nearest is taken).

    Returns:
        The status code (``ok``, or ``not_converged`` when the residual check of
        :meth:`ntheo_pin.robot.chain.ChainAimer.aim` fails), or -1 for an ``ok``
        answer outside the limits, for ``unreachable`` and on the pan axis (``singular``).
    """
    inside = np.empty(1, np.bool_)
    limit_rows(th, lo, hi, theta, inside, ref)
    c = code[0]
    if c == _OK:
        if not inside[0]:
            return -1
        if not (accepted(res[0], k[0], residual_tol, size) and k[0] > 0):
            c = _NOT_CONVERGED
    else:  # unreachable, or on the pan axis (theta1 free): the general path decides
        return -1
    for j in range(q_base.shape[0]):
        Q[0, j] = q_base[j]
    for i in range(2):
        _set_head(Q[0], head[i, 0], head[i, 1] != 0, theta[0, i])
    return c
