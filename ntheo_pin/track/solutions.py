"""The exact solutions a tracker chooses from: every front solution, their 2 pi wraps, the free theta1.

One adapter over the two kinds of aimer (frames and units as the aimer's own):

* an instrument (:class:`~ntheo_pin.Theodolite`): its lines, instrument unit, base frame;
* a :class:`~ntheo_pin.robot.chain.ChainAimer` at a posture q: the lines of
  ``aimer.posture(q)`` (metres, the model's world frame; the head joints'
  angles are the line angles, :mod:`ntheo_pin.robot.chain`).

Per target: the exact all-branch solver's front solutions, each checked by the
lines' POE (:meth:`Lines.solve`: ``face="all"`` of
:func:`ntheo_pin.solve.exact.aim_exact_centred`, one compiled pass over a
batch; :meth:`Lines.solve_one`: one target by the two face kernels when they
hold every front solution).  A target on the pan axis
(status ``singular``: theta1 free) gets the solutions at the given theta1
(the tracker's current one): from ``aim(..., theta1_hint=...)`` where the
aimer's ``aim`` takes that keyword, else by :func:`fixed_theta1_solutions`.

:func:`wraps` adds the representatives ``theta + 2 pi k`` of each joint that
lie within its limits (a continuous joint: the three nearest the current
angle), the candidates of :class:`ntheo_pin.track.tracker.Tracker`.
"""

from __future__ import annotations

import functools
import inspect
import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, cast

import numpy as np

from ..core.geometry import angle_about
from ..errors import SolverError
from ..solve.dispatch import aim
from ..solve.exact import aim_exact_centred, centred_cached
from ..solve.limits import best_pointing
from ..solve.lines import aim_face_lines, forward_lines, line_params
from ..solve.result import RESIDUAL_TOL, STATUSES, AimResult
from .limits import MotionLimits, is_chain

if TYPE_CHECKING:
    from ..core.instrument import Instrument
    from ..core.types import ArrayLike
    from ..robot.chain import ChainAimer
    from .limits import Aimer

__all__ = [
    "Lines",
    "fixed_theta1_solutions",
    "wraps",
    "pointing_errors",
    "accepts_theta1_hint",
    "TWO_PI",
    "POSITION_TOL",
]

TWO_PI = 2.0 * math.pi
_OK, _SINGULAR = STATUSES.index("ok"), STATUSES.index("singular")
#: An angle this close [rad] outside a position limit counts as at the limit (then clipped to it).
POSITION_TOL = 1e-12


def accepts_theta1_hint(aim: Callable[..., object]) -> bool:
    """True when the callable ``aim`` takes the keyword ``theta1_hint``."""
    try:
        return "theta1_hint" in inspect.signature(aim).parameters
    except (TypeError, ValueError):
        return False


def _lines_array(inst) -> np.ndarray:
    return np.stack(
        [
            inst.vertical.direction,
            inst.vertical.point,
            inst.horizontal.direction,
            inst.horizontal.point,
            inst.laser.direction,
            inst.laser.point,
        ]
    ).astype(float)


def pointing_errors(L: np.ndarray, theta: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Angle [rad] between the ray at ``theta (N, 2)`` and the direction to ``T (N, 3)``: ``atan2(|D x V|, D . V)``."""
    _, _, res, k, _ = forward_lines(L, theta, T)
    return np.arctan2(res, k)


def fixed_theta1_solutions(
    L: np.ndarray, size: float, T: np.ndarray, theta1: float, residual_tol: float = RESIDUAL_TOL
) -> np.ndarray:
    """Front solutions ``(M, 2)`` with theta1 fixed: the tilt angles that put the ray through ``T (3,)``.

    With the target moved into the alidade frame, ``T' = R1(-theta1)(T - P1) + P1``,
    the laser point at range s, ``X(s) = PL + s VL``, must reach T' by a turn
    about the tilt axis (w2, P2): the same height ``w2.(X(s) - P2) = w2.(T' - P2)``
    (``s = (H - h0) / c`` with ``c = w2.VL``) and the same distance from P2
    (``s = -b +- sqrt(b^2 - |y0|^2 + |T' - P2|^2)``, ``y0 = PL - P2``,
    ``b = y0.VL``); then ``theta2`` is the angle about w2 from ``X(s) - P2`` to
    ``T' - P2`` (Paden-Kahan 1).  Each candidate is kept when the lines' POE
    puts the target within ``residual_tol * max(range, size)`` of the ray, in
    front (range > 0).  Empty ``(0, 2)`` when none.
    """
    w1, p1, w2, p2, vl, pl = L
    c1, s1 = math.cos(-theta1), math.sin(-theta1)
    d = T - p1
    Tp = p1 + d * c1 + np.cross(w1, d) * s1 + w1 * (w1 @ d) * (1.0 - c1)  # Rodrigues
    y0 = pl - p2
    c, h0, b = float(w2 @ vl), float(w2 @ y0), float(y0 @ vl)
    H = float(w2 @ (Tp - p2))
    ss = []
    if abs(c) > 1e-12:
        ss.append((H - h0) / c)
    Q = b * b - float(y0 @ y0) + float((Tp - p2) @ (Tp - p2))
    if Q >= 0.0:
        ss += [-b + math.sqrt(Q), -b - math.sqrt(Q)]
    if not ss:
        return np.zeros((0, 2))
    X = y0[None] + np.array(ss)[:, None] * vl[None]
    t2 = angle_about(w2, X, np.broadcast_to(Tp - p2, X.shape))
    theta = np.stack([np.full(len(ss), theta1), t2], axis=1)
    _, _, res, k, _ = forward_lines(L, theta, np.repeat(T[None], len(ss), axis=0))
    good = (res <= residual_tol * np.maximum(np.abs(k), size)) & (k > 0)
    out = theta[good]
    if len(out) > 1:  # the same line found twice
        keep = [0] + [i for i in range(1, len(out)) if np.abs(out[:i, 1] - out[i, 1]).min() > 1e-9]
        out = out[keep]
    return out


class Lines:
    """The aimer's three lines at one posture, with the exact solutions of targets.

    Attributes:
        L: ``(6, 3)`` ``w1, p1, w2, p2, vl, pl`` (aimer unit and frame).
        size: the instrument size (residual scale) [aimer unit].
        params: the lines as :func:`ntheo_pin.core.kinematics.lines_params` gives them.
    """

    def __init__(self, aimer: Aimer, q: ArrayLike | None = None) -> None:
        self.aimer = aimer
        self.chain = is_chain(aimer)
        if is_chain(aimer):
            post = aimer.posture(q)
            self.q_base: np.ndarray | None = post.q_base
            inst = post.instrument(aimer.name)
            self.L = np.ascontiguousarray(post.L, dtype=float)
            self.key: bytes | None = post.key
        else:
            inst = cast("Instrument", aimer)
            self.q_base = None
            self.L = _lines_array(inst)
            self.key = None
        self.q = q
        self.inst = inst
        self.size = float(inst.size)
        self.theo_c, self.C = centred_cached(inst)
        self.params = {k: self.L[i] for i, k in enumerate(("w1", "p1", "w2", "p2", "wl", "pl"))}
        self._prm, self._shift = line_params(self.L)
        # the aimer's own aim (a chain's at posture q; a Theodolite's), else the solver's (any Instrument)
        own = getattr(aimer, "aim", None)
        self._aim: Callable[..., AimResult] = (
            own if callable(own) else functools.partial(aim, cast("Instrument", aimer))
        )
        self._hint = accepts_theta1_hint(self._aim)

    def head_config(self, theta: Sequence[float] | np.ndarray) -> np.ndarray:
        """The chain's configuration ``(nq,)``: its base posture with the head at ``theta (2,)`` [rad].

        Raises:
            SolverError: the aimer is an instrument (it has no configuration).
        """
        if self.q_base is None:
            raise SolverError("an instrument has no configuration q")
        return cast("ChainAimer", self.aimer).with_head(self.q_base, theta)

    def solve(self, T: np.ndarray) -> AimResult:
        """Every front solution of targets ``T (N, 3)``.

        The solver's face-"all" result (one row per solution, ``index`` naming the target; a target
        without one: one row, its status).
        """
        return aim_exact_centred(self.theo_c, T, "all", shift=self.C, threads=1)

    def solve_one(self, T: np.ndarray) -> tuple[list, list, str, bool]:
        """Every front solution of one target ``T (1, 3)``, as ``(thetas, faces, status, found)``.

        The ``[t1, t2]`` of each solution [rad], their faces, the status of the first row and
        whether there is any solution.

        The face kernel of each face (:func:`ntheo_pin.solve.lines.aim_face_lines`, one
        compiled call each) gives each face's solution and the number of front solutions of
        the target; when these are all (two faces, one each) they are the answer, else (a
        face holding two, the pan axis) the face-"all" pass (:meth:`solve`) gives them.
        """
        r1 = aim_face_lines(self._prm, T, 1, self._shift)
        r2 = aim_face_lines(self._prm, T, 2, self._shift)
        c1, c2 = int(r1[4][0]), int(r2[4][0])
        found = (c1 == _OK) + (c2 == _OK)
        if c1 != _SINGULAR and c2 != _SINGULAR and int(r1[7][0]) == found:
            th, fc = [], []
            if c1 == _OK:
                th.append(r1[0][0].tolist())
                fc.append(1)
            if c2 == _OK:
                th.append(r2[0][0].tolist())
                fc.append(2)
            return th, fc, STATUSES[c1 if c1 == _OK else c2], bool(found)
        res = self.solve(T)
        fcs = res.face.tolist()
        rows = res.theta.tolist()
        keep = [i for i, f in enumerate(fcs) if f]
        return [rows[i] for i in keep], [fcs[i] for i in keep], str(res.status[0]), bool(keep)

    def on_axis(self, T: np.ndarray, theta1: float) -> tuple[np.ndarray, np.ndarray]:
        """Solutions ``(theta (M, 2), face (M,))`` of a target ``T (3,)`` on the pan axis at theta1."""
        if self._hint:
            kw = {"q": self.q} if self.chain else {}
            res = self._aim(T[None], face="all", theta1_hint=theta1, **kw)
            ok = res.status == "ok"
            return res.theta[ok], res.face[ok]
        th = fixed_theta1_solutions(self.L, self.size, T, theta1)
        return th, self.faces(th)

    def faces(self, theta: np.ndarray) -> np.ndarray:
        """Face (1 or 2) of solutions ``theta (M, 2)``: ``V . (w2(theta1) x w1) > 0`` is face 1."""
        if len(theta) == 0:
            return np.zeros(0, dtype=np.int64)
        w1, w2, vl = self.L[0], self.L[2], self.L[4]
        out = np.empty(len(theta), dtype=np.int64)
        for i, (t1, t2) in enumerate(theta):
            R1 = _rot(w1, t1)
            V = R1 @ (_rot(w2, t2) @ vl)
            out[i] = 1 if V @ np.cross(R1 @ w2, w1) > 0 else 2
        return out

    def best(self, T: np.ndarray, box: np.ndarray) -> tuple[np.ndarray, float]:
        """In-limit angles ``(2,)`` of smallest pointing error at ``T (3,)``, and that error [rad].

        Searched within ``box (2, 2)`` (:func:`ntheo_pin.solve.limits.best_pointing`).
        """
        th, err = best_pointing(self.params, T.reshape(1, 3), box)
        return th[0], float(err[0])

    def errors(self, theta: np.ndarray, T: np.ndarray) -> np.ndarray:
        """Pointing errors [rad] of ``theta (N, 2)`` at ``T (N, 3)``."""
        return pointing_errors(self.L, theta, T)


def _rot(w: np.ndarray, t: float) -> np.ndarray:
    K = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    return np.eye(3) + math.sin(t) * K + (1.0 - math.cos(t)) * (K @ K)


def wraps(
    theta: Sequence[Sequence[float]] | np.ndarray,
    current: Sequence[float] | np.ndarray,
    limits: MotionLimits,
    nearest: bool = False,
) -> list:
    """Candidates ``[[theta1, theta2], ...]``.

    Each solution of ``theta (M, 2)`` (array or list) at every ``+ 2 pi k`` within the limits.

    A continuous joint takes the three representatives nearest ``current`` (2,)
    (with ``nearest``: the nearest one only);
    a bounded one every representative inside ``[lower, upper]`` (an angle
    within :data:`POSITION_TOL` outside is clipped onto the limit).
    """
    out = []
    cont = limits.continuous.tolist()
    lo, hi = limits.lower.tolist(), limits.upper.tolist()
    for x0, x1 in theta.tolist() if isinstance(theta, np.ndarray) else theta:
        opts = []
        for j, x in enumerate((x0, x1)):
            if cont[j]:
                k0 = round((current[j] - x) / TWO_PI)
                opts.append(
                    [x + TWO_PI * k0] if nearest else [x + TWO_PI * (k0 - 1), x + TWO_PI * k0, x + TWO_PI * (k0 + 1)]
                )
            else:
                ks = range(
                    math.ceil((lo[j] - POSITION_TOL - x) / TWO_PI), math.floor((hi[j] + POSITION_TOL - x) / TWO_PI) + 1
                )
                opts.append([min(max(x + TWO_PI * k, lo[j]), hi[j]) for k in ks])
        out += [[a, b] for a in opts[0] for b in opts[1]]
    return out
