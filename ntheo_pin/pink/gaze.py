"""Whole-body gaze: chosen joints of a robot iterated with pink until a frame axis points at a target.

:class:`GazeSolver` keeps the joints it is given free (any number: a 3-joint
neck, torso and head, the free-flyer ``root_joint`` and the legs) and every
other joint at ``q0``, by Pinocchio's reduced model
(``pinocchio.buildReducedModel``); frames named in ``hold`` (feet) keep their
placement at the start by pink ``FrameTask``s.  Each target is solved from the
start posture by the Gauss-Newton iteration of ``pink.solve_ik`` (``dt = 1``,
gain 1) on a :class:`~ntheo_pin.pink.look_at.LookAtTask` and the hold tasks,
within the joint limits (pink's ``ConfigurationLimit``: each step stays inside),
until the pointing angle is at most ``tol`` and every held frame within
:data:`HOLD_TOL`.  With ``seed_joints = (pan, tilt)`` the start is first
replaced by :meth:`ntheo_pin.robot.chain.ChainAimer.seed` (the exact in-limit
answer of those two joints at the start posture).

Each step is halved until it lowers the error (:meth:`GazeSolver._line_search`), so
every iterate is better than the one before, the seed included.  Statuses: ``ok``;
``out_of_limits`` (stopped because no step lowers the error, at a verified
constrained minimum: a free joint within :data:`AT_LIMIT` of a limit and the
projected gradient at most :data:`GRADIENT_TOL`; the target needs more than the
limits allow); ``not_converged`` (otherwise, e.g. :data:`MAX_ITERATIONS` reached).
Units: metres, radians.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
import qpsolvers
from pink import solve_ik  # the pink library (absolute import)
from pink.configuration import Configuration
from pink.limits import ConfigurationLimit
from pink.tasks import FrameTask

from ..errors import InputFileError, SolverError
from ..robot.chain import ChainAimer
from ..robot.model import frame_id, joint_id, model_from_urdf_file
from ..robot.urdf_read import resolve_urdf_path
from .look_at import LookAtTask

if TYPE_CHECKING:
    from ..core.types import ArrayLike

__all__ = [
    "GazeSolver",
    "GazeResult",
    "POINTING_TOL",
    "HOLD_TOL",
    "AT_LIMIT",
    "MAX_ITERATIONS",
    "DAMPING",
    "QP_SOLVERS",
    "STALL_STEP",
    "LINE_SEARCH",
    "GRADIENT_TOL",
]

#: Default pointing tolerance [rad].
POINTING_TOL = 1e-6
#: Largest displacement of a held frame accepted at convergence [m, rad].
HOLD_TOL = 1e-9
#: A free joint this close to a limit [rad or m] makes a stopped iteration ``out_of_limits``.
AT_LIMIT = 1e-4
#: Default largest number of pink steps per target.
MAX_ITERATIONS = 200
#: Tikhonov damping of every step [cost^2 / rad^2]: regularises redundant directions; it
#: weighs the step, not the posture, so it does not bias the converged answer.
DAMPING = 1e-8
#: QP solvers tried, in order, among those qpsolvers has (daqp: dense dual active set, fast
#: on these small problems; proxqp: proxsuite).
QP_SOLVERS = ("daqp", "proxqp", "quadprog")
#: A step of tangent norm below this [rad] ends the iteration (it has stopped moving).
STALL_STEP = 1e-13
#: Fraction of the distance to a limit one step may cover (pink's ``config_limit_gain``; its
#: default 0.5 halves the distance each step, so a joint reaches its limit only slowly).
LIMIT_GAIN = 1.0
#: Halvings of a step tried before the iteration is taken to have stopped.
LINE_SEARCH = 30
#: Largest norm of the projected cost gradient at a verified constrained minimum [rad].
GRADIENT_TOL = 1e-6
#: Pinocchio's free-flyer joint name (``--floating-base``).
ROOT_JOINT = "root_joint"


@dataclass
class GazeResult:
    """One row per target.

    Attributes:
        q: ``(M, nq)`` configurations of the full model (fixed joints at ``q0``).
        targets: ``(M, 3)`` [m] world frame.
        pointing_error: ``(M,)`` angle [rad] between the axis and the direction to the target.
        hold_error: ``(M,)`` largest displacement of a held frame [m or rad] (0 without).
        iterations: ``(M,)`` pink steps taken (0: the start, or the seed, was the answer).
        status: ``(M,)`` ``ok``, ``out_of_limits`` or ``not_converged``.
        seeded: whether the start was the exact head answer (:meth:`ChainAimer.seed`).
    """

    q: np.ndarray
    targets: np.ndarray
    pointing_error: np.ndarray
    hold_error: np.ndarray
    iterations: np.ndarray
    status: np.ndarray
    seeded: bool = False
    extra: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.targets.shape[0])


def _qp_solver(name: str | None) -> str:
    have = list(qpsolvers.available_solvers)
    if name is not None:
        if name not in have:
            raise SolverError(f"QP solver {name!r} is not installed; qpsolvers has {have}")
        return name
    for s in QP_SOLVERS:
        if s in have:
            return s
    if not have:
        raise SolverError("no QP solver for pink: pip install daqp")
    return have[0]


class GazeSolver:
    """Point ``axis`` of ``frame`` at targets by moving ``joints`` only (module docstring).

    Attributes:
        full_model: the Pinocchio model of the robot; ``model`` the reduced one (free joints).
        joints: the free joints' names; ``frame``, ``axis``.
        q0: ``(full nq,)`` start posture; ``q0_reduced`` the same in the reduced model.
        index_q: ``(model.nq,)`` indices of the full q that make the reduced one.
        hold: frames kept in place; ``aimer`` the :class:`ChainAimer` of ``seed_joints`` or None.
        frame_id: the frame's id in ``full_model``; ``beam`` the axis (3,) (for the viewer).
    """

    def __init__(
        self,
        model: pin.Model,
        frame: str,
        axis: str | Sequence[float] | np.ndarray,
        joints: Sequence[str],
        q0: Mapping[str, float] | ArrayLike | None = None,
        *,
        hold: Sequence[str] = (),
        seed_joints: Sequence[str] | None = None,
        tol: float = POINTING_TOL,
        max_iterations: int = MAX_ITERATIONS,
        damping: float = DAMPING,
        solver: str | None = None,
        file: str | None = None,
    ) -> None:
        """Args: model: Pinocchio model of the whole robot (metres; a free-flyer ``root_joint`` or not).

        frame: Frame carrying the axis (a camera's optical frame). axis: ``x``, ``y``, ``z``,
        ``-x``, ``-y``, ``-z`` or a 3-vector in ``frame``. joints: Names of the joints that may
        move, any number. q0: Start posture of the whole robot: ``(nq,)``, or a map of 1-dof joints
        (others neutral); within the limits.  Default neutral. hold: Frames kept at their placement
        at the start of each solve (feet). seed_joints: ``(pan, tilt)`` among ``joints``: each solve
        starts at :meth:`ChainAimer.seed` (``axis`` must be a frame axis then). tol: Pointing
        tolerance [rad]. max_iterations: Pink steps per target at most. damping: Tikhonov damping of
        each step (:data:`DAMPING`). solver: QP solver name (default: the first of
        :data:`QP_SOLVERS` installed). file: The URDF, named by error messages.

        Raises:
            SolverError: arguments of the wrong kind, q0 outside the limits, an unknown
                QP solver.
            InputFileError: unknown joints or frames (naming ``file``), seed joints that
                cannot aim.
        """
        if not isinstance(model, pin.Model):
            raise SolverError(f"model must be a pinocchio.Model, got {type(model).__name__}")
        if isinstance(joints, str) or not joints or not all(isinstance(j, str) for j in joints):
            raise SolverError(f"joints must be a list of joint names, got {joints!r}")
        if len(set(joints)) != len(joints):
            raise SolverError(f"joints named twice in {list(joints)}")
        if not (isinstance(tol, (int, float)) and 0.0 < tol < 1.0):
            raise SolverError(f"tol must be a number in (0, 1) [rad], got {tol!r}")
        if isinstance(max_iterations, bool) or not isinstance(max_iterations, int) or max_iterations < 1:
            raise SolverError(f"max_iterations must be a positive integer, got {max_iterations!r}")
        self.file, self.full_model, self.frame = file, model, frame
        self.joints = tuple(joints)
        self.frame_id = frame_id(model, frame, file)
        self.task = LookAtTask(frame, axis)
        self.axis, self.beam = self.task.axis, self.task.axis
        self.tol, self.max_iterations, self.damping = float(tol), max_iterations, float(damping)
        self.solver = _qp_solver(solver)
        keep = sorted(joint_id(model, n, file) for n in self.joints)
        self.q0 = self._start(q0)
        lock = [j for j in range(1, model.njoints) if j not in keep]
        self.model = pin.buildReducedModel(model, lock, self.q0) if lock else model.copy()
        self.data = self.model.createData()
        self.index_q = np.concatenate(
            [np.arange(model.joints[j].idx_q, model.joints[j].idx_q + model.joints[j].nq) for j in keep]
        ).astype(np.int64)
        self.q0_reduced = self.q0[self.index_q].copy()
        self._check_reduction()
        self.hold = tuple(hold)
        for name in self.hold:
            frame_id(self.model, name, file)
        self.limit = ConfigurationLimit(self.model, config_limit_gain=LIMIT_GAIN)
        m = self.model
        bounded = (m.upperPositionLimit < 1e20) & (m.lowerPositionLimit > -1e20)
        for j in range(1, m.njoints):  # only 1-coordinate joints are clipped
            if m.joints[j].nq != 1:
                bounded[m.joints[j].idx_q : m.joints[j].idx_q + m.joints[j].nq] = False
        self._lo = np.where(bounded, m.lowerPositionLimit, -np.inf)
        self._hi = np.where(bounded, m.upperPositionLimit, np.inf)
        self.package_dirs: list[str] = []
        self.aimer = (
            None
            if seed_joints is None
            else ChainAimer(self.model, tuple(seed_joints), frame, _axis_name(self.axis), file=file)
        )

    @classmethod
    def from_urdf(
        cls,
        path: str | os.PathLike,
        frame: str,
        axis: str | Sequence[float] | np.ndarray,
        joints: Sequence[str],
        q0: Mapping[str, float] | ArrayLike | None = None,
        *,
        floating_base: bool = False,
        package_dirs: Iterable[str] | None = None,
        **kwargs: Any,
    ) -> GazeSolver:
        """Load a URDF (securely parsed; ``package://`` resolved) and set up the solver.

        Raises:
            InputFileError: naming the URDF (unreadable, unknown joints or frames).
        """
        if not isinstance(path, (str, os.PathLike)):
            raise SolverError(f"path must be a file name, got {path!r}")
        path = resolve_urdf_path(os.fspath(path), package_dirs or [])
        model = model_from_urdf_file(path, floating_base=bool(floating_base))
        solver = cls(model, frame, axis, joints, q0, file=path, **kwargs)
        solver.package_dirs = [os.fspath(d) for d in (package_dirs or [])]
        return solver

    # ------------------------------------------------------------------ set-up
    def _start(self, q0) -> np.ndarray:
        """The start posture ``(nq,)``: neutral, or a full vector, or a map of 1-dof joints."""
        model = self.full_model
        q = pin.neutral(model)
        if q0 is None:
            return q
        if isinstance(q0, dict):
            for name, value in q0.items():
                jm = model.joints[joint_id(model, str(name), self.file)]
                if jm.nq != 1 or isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise InputFileError(f"q0: joint '{name}' needs a 1-dof joint and a number", file=self.file)
                q[jm.idx_q] = float(value)
        else:
            arr = np.asarray(q0, dtype=float)
            if arr.shape != (model.nq,) or not np.isfinite(arr).all():
                raise SolverError(f"q0 must be {model.nq} finite numbers (model.nq), got shape {arr.shape}")
            q = pin.normalize(model, arr.copy())
        lo, hi = model.lowerPositionLimit, model.upperPositionLimit
        bad = np.flatnonzero(((q < lo - 1e-9) | (q > hi + 1e-9)) & (hi < 1e20) & (lo > -1e20))
        if bad.size:
            i = int(bad[0])
            name = next(
                model.names[j]
                for j in range(1, model.njoints)
                if model.joints[j].idx_q <= i < model.joints[j].idx_q + model.joints[j].nq
            )
            raise SolverError(
                f"q0: joint '{name}' at {float(q[i])!r} is outside its limits [{float(lo[i])!r}, {float(hi[i])!r}]"
            )
        return q

    def _check_reduction(self) -> None:
        """The reduced model must place the frame as the full one at the start."""
        if self.model.nq != self.index_q.size:
            raise SolverError("the reduced model's configuration does not match the free joints")
        a = _placement(self.full_model, self.q0, self.frame)
        b = _placement(self.model, self.q0_reduced, self.frame)
        if not np.allclose(a, b, rtol=0.0, atol=1e-12 * max(1.0, float(np.abs(a).max()))):
            raise SolverError(f"the reduced model places frame '{self.frame}' differently")

    # ------------------------------------------------------------------ configurations
    def full_q(self, q_reduced: np.ndarray) -> np.ndarray:
        """``(full nq,)``: ``q0`` with the free joints at ``q_reduced``."""
        q = self.q0.copy()
        q[self.index_q] = q_reduced
        return q

    def reduced_q(self, q_full: np.ndarray) -> np.ndarray:
        """The free joints' part ``(model.nq,)`` of a full configuration."""
        return np.asarray(q_full, dtype=float)[self.index_q].copy()

    # ------------------------------------------------------------------ solving
    def solve(
        self, target: ArrayLike, q: np.ndarray | None = None, *, seed: bool | None = None
    ) -> tuple[np.ndarray, float, float, int, str]:
        """One target: ``(q_full (nq,), pointing error [rad], hold error, iterations, status)``.

        Args:
            target: ``(3,)`` world point [m].
            q: Start, a full configuration (default ``q0``); the held frames keep
                their placement at this start.
            seed: Start at :meth:`ChainAimer.seed` (default: when ``seed_joints`` was given).

        Raises:
            SolverError: a bad target; ``seed=True`` without ``seed_joints``.
        """
        p = np.asarray(target, dtype=float)
        if p.shape != (3,) or not np.isfinite(p).all():
            raise SolverError(f"target must be three finite numbers [m], got {target!r}")
        if q is not None and np.shape(q) != (self.full_model.nq,):
            raise SolverError(f"q must have shape ({self.full_model.nq},) (the full model's nq), got {np.shape(q)}")
        qr = self.q0_reduced.copy() if q is None else self.reduced_q(q)
        conf = Configuration(self.model, self.data, qr, copy_data=False)
        holds = []
        for name in self.hold:
            ft = FrameTask(name, position_cost=1.0, orientation_cost=1.0)
            ft.set_target_from_configuration(conf)
            holds.append(ft)
        if seed or (seed is None and self.aimer is not None):
            if self.aimer is None:
                raise SolverError("seed=True needs seed_joints (pan, tilt)")
            conf.update(self.aimer.seed(conf.q, p))
        self.task.set_target(p)
        tasks = [self.task, *holds]
        its, stuck = 0, False
        err, herr = self._errors(conf, holds)
        while not (err <= self.tol and herr <= HOLD_TOL) and its < self.max_iterations:
            v = solve_ik(conf, tasks, 1.0, self.solver, damping=self.damping, limits=[self.limit])
            its += 1
            step = self._line_search(conf, holds, v, err, herr)
            if step is None:  # no step along v lowers the error: stopped
                stuck = True
                break
            conf.update(step[0])
            err, herr = step[1], step[2]
        status = "ok" if err <= self.tol and herr <= HOLD_TOL else self._failure(conf, tasks, stuck)
        return self.full_q(np.array(conf.q)), err, herr, its, status

    def _line_search(self, conf: Configuration, holds: list, v: np.ndarray, err: float, herr: float):
        """``(q, err, herr)`` of the longest halved step that lowers the merit, or None.

        The step is ``2^-k v`` (k < :data:`LINE_SEARCH`), the merit ``err + herr``
        (pointing [rad] + hold).

        A full Gauss-Newton step overshoots where the error is far from linear (a target
        out of reach: the constrained minimum has a large residual); the halving keeps every
        accepted iterate better than the one before, so the answer is never worse than the
        start or the seed.  The bounded coordinates are clipped to the limits exactly (the QP
        keeps them to its own tolerance, daqp ~1e-7).
        """
        q_start = np.array(conf.q)
        if float(np.linalg.norm(v)) < STALL_STEP:
            return None

        def trial(alpha: float):
            q = np.clip(pin.integrate(self.model, q_start, alpha * v), self._lo, self._hi)
            conf.update(q)
            return (q, *self._errors(conf, holds))

        f0, alpha, f2 = err + herr, 1.0, None
        for _ in range(LINE_SEARCH):
            best = trial(alpha)
            f1 = best[1] + best[2]
            if f1 < f0:
                if f2 is not None and f0 - 2.0 * f1 + f2 > 0.0:  # the parabola's vertex
                    x = alpha * (3.0 * f0 - 4.0 * f1 + f2) / (2.0 * (f0 - 2.0 * f1 + f2))
                    other = trial(x)
                    if other[1] + other[2] < f1:
                        best = other
                conf.update(best[0])
                return best
            alpha, f2 = 0.5 * alpha, f1
        conf.update(q_start)
        return None

    def _errors(self, conf: Configuration, holds: list) -> tuple[float, float]:
        herr = 0.0
        for ft in holds:
            herr = max(herr, float(np.abs(ft.compute_error(conf)).max()))
        return self.task.pointing_error(conf), herr

    def _failure(self, conf: Configuration, tasks: list, stuck: bool) -> str:
        """``out_of_limits`` at a verified constrained minimum with a free joint within :data:`AT_LIMIT` of a limit.

        ``not_converged`` otherwise.

        Verified: the iteration stopped because no step lowers the error (not by the
        iteration limit), and the gradient ``J^T W e`` of the cost, with the components
        pushing a joint at a limit further out dropped, is at most :data:`GRADIENT_TOL`.
        """
        m, qr = self.model, np.asarray(conf.q)
        lo, hi = m.lowerPositionLimit, m.upperPositionLimit
        bounded = (hi < 1e20) & (lo > -1e20)
        at_lo = bounded & (qr - lo <= AT_LIMIT)
        at_hi = bounded & (hi - qr <= AT_LIMIT)
        if not (stuck and bool((at_lo | at_hi).any())):
            return "not_converged"
        g = np.zeros(m.nv)
        for task in tasks:
            e, J = task.compute_error(conf), task.compute_jacobian(conf)
            g += J.T @ (np.broadcast_to(task.cost, e.shape) ** 2 * e)
        for j in range(1, m.njoints):  # 1-coordinate joints: q index = v index
            jm = m.joints[j]
            if jm.nq == 1 and jm.nv == 1:
                i, k = jm.idx_q, jm.idx_v
                if (at_lo[i] and g[k] > 0.0) or (at_hi[i] and g[k] < 0.0):
                    g[k] = 0.0
        return "out_of_limits" if float(np.linalg.norm(g)) <= GRADIENT_TOL else "not_converged"

    def solve_targets(self, targets: ArrayLike, q: np.ndarray | None = None, *, seed: bool | None = None) -> GazeResult:
        """Every target ``(M, 3)`` [m], each from the same start (:meth:`solve`)."""
        T = np.asarray(targets, dtype=float)
        if T.ndim != 2 or T.shape[1] != 3:
            raise SolverError(f"targets must have shape (M, 3), got {T.shape}")
        M = T.shape[0]
        Q = np.empty((M, self.full_model.nq))
        err, herr = np.empty(M), np.empty(M)
        its = np.empty(M, dtype=np.int64)
        status = np.empty(M, dtype="<U13")
        for i in range(M):
            Q[i], err[i], herr[i], its[i], status[i] = self.solve(T[i], q, seed=seed)
        seeded = bool(seed or (seed is None and self.aimer is not None))
        return GazeResult(
            q=Q,
            targets=T.copy(),
            pointing_error=err,
            hold_error=herr,
            iterations=its,
            status=status,
            seeded=seeded,
            extra={"joints": self.joints, "frame": self.frame},
        )


def _axis_name(axis: np.ndarray) -> str:
    """The ``BEAM_AXES`` name of a frame axis (ChainAimer takes names)."""
    k = int(np.argmax(np.abs(axis)))
    if abs(abs(float(axis[k])) - 1.0) > 1e-12:
        raise SolverError(f"seeding needs a frame axis (x, y, z, -x, -y, -z), got {axis.tolist()}")
    return ("-" if axis[k] < 0 else "") + "xyz"[k]


def _placement(model, q: np.ndarray, frame: str) -> np.ndarray:
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    return data.oMf[model.getFrameId(frame)].homogeneous.copy()
