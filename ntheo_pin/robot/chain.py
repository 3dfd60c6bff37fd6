"""Aiming any URDF pan-tilt chain: the paper's linear model on two revolute joints of a robot.

A URDF chain with a "pan" joint, a "tilt" joint further down the tree and a
frame carrying a ray (a laser, a camera's optical axis, ...) is an N-theodolite:
with every other joint held at ``q0``, the product of exponentials
``g(theta) = exp(xi1 theta1) exp(xi2 theta2) g0`` (eq. 9) holds with xi1, xi2
the joints' spatial twists at ``theta = 0``.  :class:`ChainAimer`

1. builds the Pinocchio model and reads, once, at the configuration
   ``q_home`` (pan = tilt = 0, other joints at ``q0``): the two joint axis
   lines from Pinocchio's WORLD joint Jacobians (Plücker coordinates
   ``[v; omega]``, point ``omega x v``) and the ray ``(VL, PL)`` from ``oMf``;
2. solves the zero-offset direction problem (Paden-Kahan subproblem 2 with the
   joints' current world axes; no assumption on the chain's orientation) for
   both branches as initial estimates (eq. 14);
3. iterates the linear model, Gauss-Newton on ``r = (T - P) x V`` (eqs. 22-24),
   vectorised with numpy on those lines (``jacobian="numpy"``, default) or per
   target with Pinocchio's frame Jacobians (``jacobian="pinocchio"``);
4. maps each solution into the URDF joint limits (a revolute joint's angle is
   moved by multiples of 2 pi when that brings it inside), and verifies the
   chosen rows with Pinocchio's forward kinematics: residual and range in the
   result are Pinocchio's.

Faces.  For a chain, with ``w1`` the pan axis direction,
``w2(theta1) = R1(theta1) w2`` the tilt axis direction after the pan turn and ``V`` the ray
direction (all in the root frame), face 1 is the solution with

    V . (w2(theta1) x w1) > 0,

i.e. the ray on the positive side of the plane through the pan axis and the
current tilt axis; face 2 has ``< 0`` and 0 (on the plane) is neither
(:func:`ntheo_pin.core.kinematics.face_of`).  For the paper's instrument (V ~ w1 at home, w2 ~ x) it
is theta2 in (0, pi) except within about 0.03 deg of the zenith/nadir; for a
head with pan +z, tilt +y and camera +x it is "looking forward", face 2
"looking over the top".  When the limits exclude the requested face's
solution, the other face is tried.

Units: targets, residual and range in metres, in the URDF root frame; angles
in radians (joint coordinates of the URDF).
"""

from __future__ import annotations

import math
import os

import numpy as np
import pinocchio as pin

from ..core.geometry import CENTRE_MAX_SIZES, axes_centre, direction_solution
from ..core.instrument import Instrument
from ..core.kinematics import face_of, lines_params, wrap_angle
from ..core.lie import dot
from ..errors import InputFileError, InstrumentError, SolverError
from ..solve.exact import solve_lines
from ..solve.linear import gauss_newton
from ..solve.result import MAX_ITER, RESIDUAL_TOL, SINGULAR_TOL, STEP_TOL, AimResult, check_targets
from .model import fixed_joint_names, frame_id, is_revolute, joint_id, model_from_urdf_file, set_joint_angle
from .urdf import BEAM_AXES

__all__ = ["ChainAimer"]

#: Two branch solutions closer than this [rad] are the same solution (face="all").
SAME_SOLUTION_TOL = 1e-9
#: Smallest angle [rad] between the pan and tilt axis lines that ChainAimer accepts.
#: Below it the two joints turn the ray about nearly the same line: the
#: difference theta1 - theta2 is determined only to ~eps / angle, the iteration
#: stalls more often (measured on the QA instrument, 2000 reachable targets,
#: face "all": without an ok solution 0 at 3e-3 rad, 3 at 1e-3, 13 at 1.5e-4,
#: all reported not_converged) and below ~1e-6 rad the all-branch diagnosis
#: loses its digits (it calls reachable targets unreachable).  The instrument
#: validation accepts axes down to 1e-9 rad apart; the chain refuses them with a
#: clear error instead of a wrong status.
PARALLEL_AXES_TOL = 1e-4
class ChainAimer:
    """Aim the ray of a URDF frame at points by turning two revolute joints (pan, tilt).

    Attributes:
        model, data: Pinocchio model (metres) and data.
        joints: ``(pan, tilt)`` joint names; ``joint_ids`` their Pinocchio indices.
        frame: Frame carrying the ray; ``beam`` its direction in that frame (3,).
        q_home: ``(nq,)`` configuration at theta = 0 with the other joints at q0.
        lines: Equivalent :class:`Theodolite` in metres (pan axis, tilt axis, ray at q_home).
        limits: ``(2, 2)`` [[lo, hi] pan, [lo, hi] tilt] [rad]; +-inf for continuous joints.
        continuous: ``(2,)`` bool, joints without limits (nq = 2).
    """

    def __init__(self, model, joints: tuple[str, str], frame: str, axis: str = "x",
                 q0: dict | None = None, *, file: str | None = None,
                 q0_file: str | os.PathLike | None = None, name: str = "chain") -> None:
        self.file = file
        if len(joints) != 2:
            raise SolverError(f"joints must be (pan, tilt), got {joints!r}")
        if axis not in BEAM_AXES:
            raise SolverError(f"unknown axis {axis!r}; use one of {list(BEAM_AXES)}")
        self.model = model
        self.data = model.createData()
        self.joints = (str(joints[0]), str(joints[1]))
        self.joint_ids = tuple(joint_id(model, n, file) for n in self.joints)
        if self.joint_ids[0] == self.joint_ids[1]:
            raise InputFileError(f"pan and tilt are the same joint '{self.joints[0]}'", file=file)
        for n, jid in zip(self.joints, self.joint_ids):
            if not is_revolute(model, jid):
                raise InputFileError(f"joint '{n}' is {model.joints[jid].shortname()}, "
                                     "not a revolute (or continuous) joint", file=file)
        self.frame = str(frame)
        self.frame_id = frame_id(model, self.frame, file)
        self.axis = axis
        self.beam = BEAM_AXES[axis].copy()
        pan, tilt = self.joint_ids
        fr = model.frames[self.frame_id]
        fjoint = fr.parentJoint if hasattr(fr, "parentJoint") else fr.parent  # pin >= 3 / 2.x
        if tilt not in list(model.supports[fjoint]):
            raise InputFileError(f"frame '{self.frame}' is not moved by joint '{self.joints[1]}'",
                                 file=file)
        if pan not in list(model.supports[tilt]):
            raise InputFileError(f"joint '{self.joints[0]}' (pan) does not carry joint "
                                 f"'{self.joints[1]}' (tilt); give the joint nearer the root first",
                                 file=file)
        self.idx_v = tuple(int(model.joints[j].idx_v) for j in self.joint_ids)
        self.continuous = np.array([model.joints[j].nq == 2 for j in self.joint_ids])
        lim = np.empty((2, 2))
        for i, j in enumerate(self.joint_ids):
            if self.continuous[i]:
                lim[i] = (-np.inf, np.inf)
            else:
                iq = model.joints[j].idx_q
                lim[i] = (model.lowerPositionLimit[iq], model.upperPositionLimit[iq])
                if not (np.all(np.isfinite(lim[i])) and lim[i, 0] <= lim[i, 1]):
                    raise InputFileError(f"joint '{self.joints[i]}' has invalid limits {lim[i]}",
                                         file=file)
        self.limits = lim

        q = pin.neutral(model)
        self._set_q0(q, q0, None if q0_file is None else os.fspath(q0_file))
        for j in self.joint_ids:
            set_joint_angle(model, q, j, 0.0)
        self.q_home = q

        # axis lines and ray at q_home, from Pinocchio (metres, root frame)
        pin.computeJointJacobians(model, self.data, q)
        pin.updateFramePlacements(model, self.data)
        lines = []
        for j in self.joint_ids:
            Jj = np.array(pin.getJointJacobian(model, self.data, j, pin.WORLD))
            col = Jj[:, model.joints[j].idx_v]
            v, w = col[:3], col[3:]
            norm = float(np.linalg.norm(w))
            w, v = w / norm, v / norm
            lines.append((w, np.cross(w, v)))  # direction, foot point of the axis line
        M = self.data.oMf[self.frame_id]
        vl = np.array(M.rotation) @ self.beam
        pl = np.array(M.translation)
        try:
            self.lines = Instrument.from_axes(lines[0][0], lines[0][1], lines[1][0], lines[1][1],
                                              vl, pl, unit="m", name=name)
        except InstrumentError as exc:
            raise InputFileError(f"joints {self.joints} and frame '{self.frame}' cannot aim: "
                                 f"{exc.reason}", file=file) from exc
        w1, w2 = self.lines.vertical.direction, self.lines.horizontal.direction
        gap = math.atan2(float(np.linalg.norm(np.cross(w1, w2))), abs(float(w1 @ w2)))
        if gap < PARALLEL_AXES_TOL:
            raise InputFileError(f"joints {self.joints} cannot aim: their axes are {gap:.3g} rad "
                                 f"from parallel (at least {PARALLEL_AXES_TOL:g} rad needed; both "
                                 "joints turn the ray about nearly the same line)", file=file)

    def _set_q0(self, q: np.ndarray, q0: dict | None, q0_file: str | None) -> None:
        """Write the ``q0`` values of the other joints into ``q`` (in place), checking each.

        Errors name ``q0_file`` when given (the JSON map the values came from),
        else no file; the URDF is named in the message where it matters.

        Raises:
            InputFileError: unknown joint (the joints are listed; a fixed joint
                is said to be fixed), an aimed joint, a non-finite or
                non-number value, a joint with more than one degree of freedom,
                a value outside the joint's URDF limits.
        """
        model = self.model
        urdf = f" in {os.path.basename(self.file)}" if self.file else ""
        if q0 is not None and not isinstance(q0, dict):
            raise InputFileError(f"q0 must map joint names to numbers, got {type(q0).__name__}",
                                 file=q0_file)
        for key, value in (q0 or {}).items():
            key = str(key)
            if key in fixed_joint_names(model):
                raise InputFileError(f"q0: joint '{key}'{urdf} exists but is fixed; only "
                                     "movable joints can be set", file=q0_file)
            if not model.existJointName(key) or key == "universe":
                raise InputFileError(f"q0: no joint named '{key}'{urdf}; joints: "
                                     f"{[n for n in model.names if n != 'universe']}",
                                     file=q0_file)
            if key in self.joints:
                raise InputFileError(f"q0: '{key}' is an aimed joint; q0 only sets the other "
                                     "joints", file=q0_file)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                    not math.isfinite(value):
                raise InputFileError(f"q0: value of '{key}' must be a finite number, got "
                                     f"{value!r}", file=q0_file)
            jid = int(model.getJointId(key))
            jm = model.joints[jid]
            if jm.nv != 1:
                raise InputFileError(f"q0: joint '{key}' has {jm.nv} degrees of "
                                     "freedom; only 1-dof joints can be set", file=q0_file)
            if jm.nq == 1:  # bounded joint: the URDF <limit> applies (continuous: none)
                lo = float(model.lowerPositionLimit[jm.idx_q])
                hi = float(model.upperPositionLimit[jm.idx_q])
                if not lo <= float(value) <= hi:
                    raise InputFileError(f"q0: value {float(value)!r} of joint '{key}' is outside "
                                         f"its limits [{lo!r}, {hi!r}]{urdf}", file=q0_file)
            set_joint_angle(model, q, jid, float(value))

    # ------------------------------------------------------------------ creation
    @classmethod
    def from_urdf(cls, path: str | os.PathLike, joints: tuple[str, str], frame: str,
                  axis: str = "x", q0: dict | None = None,
                  q0_file: str | os.PathLike | None = None) -> ChainAimer:
        """Load a URDF (securely parsed) and set up the chain.

        Args:
            path: URDF file (lengths in metres).
            joints: ``(pan, tilt)`` names of two revolute/continuous joints, pan
                nearer the root.
            frame: Name of the frame (link, joint or fixed joint) carrying the ray.
            axis: Ray direction in that frame: ``x``, ``y``, ``z``, ``-x``, ``-y``, ``-z``.
            q0: Optional map joint name -> value [rad or m] for the other joints
                (default: Pinocchio's neutral configuration); each value must lie
                within its joint's URDF limits.
            q0_file: The file ``q0`` was read from, named by q0 errors instead
                of the URDF.

        Raises:
            InputFileError: naming the URDF for unreadable or unsafe URDF,
                unknown joints/frames (the existing ones are listed; a fixed
                joint is said to be fixed), non-revolute joints, wrong joint
                order, pan and tilt axes within :data:`PARALLEL_AXES_TOL` of
                parallel; naming ``q0_file`` for bad q0 keys, values or values
                outside the limits.
        """
        path = os.fspath(path)
        model = model_from_urdf_file(path)
        return cls(model, joints, frame, axis, q0, file=path, q0_file=q0_file,
                   name=model.name or "chain")

    # ------------------------------------------------------------------ kinematics
    def q(self, theta: np.ndarray) -> np.ndarray:
        """Pinocchio configuration ``(nq,)`` at ``theta = (pan, tilt)`` [rad], others at q0."""
        q = self.q_home.copy()
        for j, t in zip(self.joint_ids, theta):
            set_joint_angle(self.model, q, j, float(t))
        return q

    def forward(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ray ``(P, V)`` by Pinocchio's forward kinematics, ``theta (..., 2)`` -> ``(..., 3)`` each [m].

        ``P = oMf.translation``, ``V = oMf.rotation @ beam``.
        """
        th = np.asarray(theta, dtype=float)
        flat = th.reshape(-1, 2)
        P = np.empty((flat.shape[0], 3))
        V = np.empty((flat.shape[0], 3))
        for i, t in enumerate(flat):
            pin.forwardKinematics(self.model, self.data, self.q(t))
            M = pin.updateFramePlacement(self.model, self.data, self.frame_id)
            P[i] = M.translation
            V[i] = M.rotation @ self.beam
        return P.reshape(th.shape[:-1] + (3,)), V.reshape(th.shape[:-1] + (3,))

    def face_of(self, theta: np.ndarray) -> np.ndarray:
        """Face of angles ``theta (N, 2)`` [rad]: 1, 2, or 0 on the plane.

        The general face definition (:func:`ntheo_pin.core.kinematics.face_of`)
        on the axis lines read at ``q_home``.
        """
        return face_of(self.lines, theta)

    def in_limits(self, theta: np.ndarray) -> np.ndarray:
        """``(N,)`` True where both joint coordinates are within the URDF limits."""
        th = np.asarray(theta, dtype=float).reshape(-1, 2)
        return np.all((th >= self.limits[:, 0]) & (th <= self.limits[:, 1]), axis=1)

    def to_limits(self, theta: np.ndarray) -> np.ndarray:
        """Representative of each angle modulo 2 pi: inside the limits when one is, else wrapped.

        Continuous joints are wrapped to (-pi, pi]; a revolute joint's wrapped
        angle is shifted by the multiple of 2 pi nearest to the limits' middle
        that lands inside ``[lo, hi]``, if any.
        """
        th = np.stack([wrap_angle(theta[..., 0]), wrap_angle(theta[..., 1])], axis=-1)
        for i in range(2):
            if self.continuous[i]:
                continue
            lo, hi = self.limits[i]
            mid = 0.5 * (lo + hi)
            k = np.round((mid - th[..., i]) / (2 * np.pi))
            best = th[..., i].copy()
            found = (best >= lo) & (best <= hi)
            for dk in (0.0, -1.0, 1.0, -2.0, 2.0):
                cand = th[..., i] + 2 * np.pi * (k + dk)
                take = ~found & (cand >= lo) & (cand <= hi)
                best = np.where(take, cand, best)
                found |= take
            th[..., i] = best
        return th

    # ------------------------------------------------------------------ solving
    def _gauss_newton_pinocchio(self, T: np.ndarray, theta: np.ndarray, step_tol: float,
                                max_iter: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Eq. 24 per target with Pinocchio's frame Jacobian (LOCAL_WORLD_ALIGNED).

        Its columns give ``dP`` (velocity of the frame origin) and ``omega``;
        ``dV = omega x V`` and ``J[:, i] = dP x V - (T - P) x dV`` (eq. 22).
        """
        theta = theta.copy()
        N = T.shape[0]
        iters = np.zeros(N, dtype=np.int64)
        conv = np.zeros(N, dtype=bool)
        cols = list(self.idx_v)
        for n in range(N):
            th = theta[n].copy()
            for _ in range(max_iter):
                q = self.q(th)
                pin.computeJointJacobians(self.model, self.data, q)
                M = pin.updateFramePlacement(self.model, self.data, self.frame_id)
                J6 = pin.getFrameJacobian(self.model, self.data, self.frame_id,
                                          pin.LOCAL_WORLD_ALIGNED)[:, cols]
                P = np.array(M.translation)
                V = np.array(M.rotation) @ self.beam
                D = T[n] - P
                r = np.cross(D, V)
                J = np.empty((3, 2))
                for i in range(2):
                    J[:, i] = np.cross(J6[:3, i], V) - np.cross(D, np.cross(J6[3:, i], V))
                JtJ = J.T @ J
                if not (np.all(np.isfinite(JtJ)) and np.linalg.det(JtJ) > 0):
                    break
                step = np.linalg.solve(JtJ, J.T @ r)
                th = th + step
                iters[n] += 1
                if np.max(np.abs(step)) <= step_tol:
                    conv[n] = True
                    break
            theta[n] = th
        return theta, iters, conv

    def _failure_status(self, T: np.ndarray, conv: np.ndarray, fits: np.ndarray, *,
                        residual_tol: float, singular_tol: float) -> np.ndarray:
        """``unreachable`` or ``not_converged`` for targets where no branch gave a solution.

        As in :mod:`ntheo_pin.solve.result`: ``unreachable`` when no ray through the
        target has it in front (range k > 0) on either face, ``not_converged``
        when one exists but the iteration missed it.  The verdict comes from
        the exact all-branch solver (:func:`ntheo_pin.solve.exact.solve_lines`) on the
        chain's axis lines ``self.lines`` (exact for the chain: the other
        joints are fixed at q0); where it is unavailable or gives an accepted
        line a non-finite range, the iteration's own evidence is used: ``unreachable`` when some branch
        settled (converged step) on a residual above tolerance and none fitted.

        Args:
            T: ``(F, 3)`` targets [m]; conv, fits: ``(F, 2)`` per-branch flags.

        Returns:
            ``(F,)`` status strings.
        """
        settled = np.any(conv & ~fits, axis=1) & ~np.any(conv & fits, axis=1)
        status = np.where(settled, "unreachable", "not_converged").astype("<U13")
        try:
            out, _, _ = solve_lines(self.lines, T, residual_tol=residual_tol,
                                    singular_tol=singular_tol)
        except (SolverError, FloatingPointError, ZeroDivisionError):
            return status
        finite = np.all(np.isfinite(out["k"]) | ~out["valid"], axis=1)
        front = np.any(out["valid"] & (out["k"] > 0), axis=1)
        return np.where(finite, np.where(front, "not_converged", "unreachable"), status)

    def aim(self, targets: np.ndarray, face: int | str = 1, *, jacobian: str = "numpy",
            step_tol: float = STEP_TOL, residual_tol: float = RESIDUAL_TOL,
            singular_tol: float = SINGULAR_TOL, max_iter: int = MAX_ITER) -> AimResult:
        # long: per-target choice among branches, faces and limits, in one place
        """Joint angles that put the ray through each target, within the URDF limits.

        Linear model (eqs. 22-24) from both direction-problem branches; per
        target, the solution on the requested ``face`` inside the limits, else
        the other face's inside the limits, else ``out_of_limits`` (angles of the
        out-of-limit solution), else the failure status: ``singular``, or
        ``unreachable`` / ``not_converged`` as decided by the exact all-branch
        diagnosis (no front ray on either face / one the iteration missed;
        :meth:`_failure_status`, definitions of :mod:`ntheo_pin.solve.result`).

        Args:
            targets: ``(N, 3)`` points [m] in the URDF root frame.
            face: 1, 2 (see the module docstring), or ``"all"`` (every distinct
                solution found, ok or out_of_limits, several rows per target).
            jacobian: ``"numpy"`` (vectorised, lines from Pinocchio) or
                ``"pinocchio"`` (Pinocchio frame Jacobian at every step).
            step_tol, residual_tol, singular_tol, max_iter: as in
                :func:`ntheo_pin.solve.linear.aim_linear`; lengths relative to
                ``max(range, size)``.

        Returns:
            :class:`~ntheo_pin.solve.result.AimResult` [m, rad]; residual and range
            from Pinocchio's forward kinematics; ``extra["in_limits"]`` (M,) bool.

        Raises:
            SolverError: bad targets, face, or jacobian option.
        """
        if face not in (1, 2, "all"):
            raise SolverError(f"face must be 1, 2 or 'all', got {face!r}")
        if jacobian not in ("numpy", "pinocchio"):
            raise SolverError(f"unknown jacobian {jacobian!r}; use 'numpy' or 'pinocchio'")
        T = check_targets(targets)
        N = T.shape[0]
        L = self.lines
        w1, p1 = L.vertical.direction, L.vertical.point
        w2, p2 = L.horizontal.direction, L.horizontal.point
        size = L.size
        u = T - axes_centre(w1, p1, w2, p2, max_offset=CENTRE_MAX_SIZES * size)
        nu = np.linalg.norm(u, axis=1)
        u = u / np.where(nu > 0, nu, 1.0)[:, None]
        starts = np.stack([np.stack(direction_solution(w1, w2, L.laser.direction, u, sign)[:2],
                                    axis=-1) for sign in (1.0, -1.0)], axis=1)

        sol = np.empty((N, 2, 2))
        its = np.zeros((N, 2), dtype=np.int64)
        conv = np.zeros((N, 2), dtype=bool)
        for b in range(2):
            if jacobian == "numpy":
                th, it, cv, _ = gauss_newton(lines_params(L), T, starts[:, b], step_tol=step_tol,
                                             max_iter=max_iter)
            else:
                th, it, cv = self._gauss_newton_pinocchio(T, starts[:, b], step_tol, max_iter)
            bad = ~np.isfinite(th).all(axis=1)
            th[bad] = starts[bad, b]
            cv &= ~bad
            sol[:, b] = self.to_limits(th)
            its[:, b], conv[:, b] = it, cv
        flat = sol.reshape(-1, 2)
        P, V = L.forward(flat)
        Tb = np.repeat(T, 2, axis=0)
        D = Tb - P
        k = dot(D, V).reshape(N, 2)
        res = np.linalg.norm(np.cross(D, V), axis=1).reshape(N, 2)
        fits = res <= residual_tol * np.maximum(np.abs(k), size)
        good = conv & fits & (k > 0)
        fc = self.face_of(flat).reshape(N, 2)
        inlim = self.in_limits(flat).reshape(N, 2)
        ad = np.linalg.norm(np.cross(T - p1, w1), axis=1)
        dist = np.linalg.norm(T - p1, axis=1)
        singular = ad <= singular_tol * np.maximum(dist, size)

        rows: list[tuple[int, int, str]] = []  # (target, branch, status)
        for n in range(N):
            if singular[n]:
                want = face if face in (1, 2) else 1
                b = int(np.argmax(fc[n] == want)) if np.any(fc[n] == want) else 0
                rows.append((n, b, "singular"))
                continue
            if face == "all":
                picked: list[int] = []
                for b in np.argsort(~inlim[n], kind="stable"):
                    if good[n, b] and not any(
                            np.max(np.abs(wrap_angle(sol[n, b] - sol[n, p]))) <= SAME_SOLUTION_TOL
                            for p in picked):
                        picked.append(int(b))
                for b in sorted(picked, key=lambda b: fc[n, b]):
                    rows.append((n, b, "ok" if inlim[n, b] else "out_of_limits"))
                if picked:
                    continue
            else:
                other = 3 - int(face)
                choice = None
                for f, lim_ok in ((face, True), (other, True), (face, False), (other, False)):
                    m = good[n] & (fc[n] == f) & (inlim[n] == lim_ok)
                    if np.any(m):
                        choice = (int(np.argmax(m)), "ok" if lim_ok else "out_of_limits")
                        break
                if choice is not None:
                    rows.append((n, choice[0], choice[1]))
                    continue
            # failure: report the branch on the requested face if any
            want = face if face in (1, 2) else 1
            b = int(np.argmax(fc[n] == want)) if np.any(fc[n] == want) else 0
            rows.append((n, b, "failed"))

        idx = np.array([r[0] for r in rows], dtype=np.int64)
        br = np.array([r[1] for r in rows], dtype=np.int64)
        status = np.array([r[2] for r in rows], dtype="<U13")
        failed = np.flatnonzero(status == "failed")
        if failed.size:
            tf = idx[failed]
            status[failed] = self._failure_status(T[tf], conv[tf], fits[tf],
                                                  residual_tol=residual_tol,
                                                  singular_tol=singular_tol)
        theta = sol[idx, br]
        # verification with Pinocchio's forward kinematics
        Pp, Vp = self.forward(theta)
        Dp = T[idx] - Pp
        kp = dot(Dp, Vp)
        rp = np.linalg.norm(np.cross(Dp, Vp), axis=1)
        verified = (rp <= residual_tol * np.maximum(np.abs(kp), size)) & (kp > 0)
        status = np.where(np.isin(status, ("ok", "out_of_limits")) & ~verified,
                          "not_converged", status)
        solved = np.isin(status, ("ok", "out_of_limits"))
        return AimResult(theta=theta, residual=rp, range=kp, iterations=its[idx, br],
                         status=status, face=np.where(solved, fc[idx, br], 0), index=idx,
                         axis_distance=ad[idx], targets=T[idx], method="linear",
                         extra={"in_limits": inlim[idx, br], "jacobian": jacobian,
                                "joints": self.joints, "frame": self.frame})
