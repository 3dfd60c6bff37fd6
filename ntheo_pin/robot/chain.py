"""Aiming any URDF pan-tilt chain exactly, at any posture of the rest of the robot.

A pan joint, a tilt joint further down the tree and a frame carrying a ray (a
camera's optical axis, a laser) form an N-theodolite at every posture q of
the rest of the body: with the two head joints at theta and every other joint
at q, ``g(theta) = exp(xi1 theta1) exp(xi2 theta2) g0`` (eq. 9) holds with the
joints' lines at ``theta = 0``.  :class:`ChainAimer`, for each posture q given
to :meth:`ChainAimer.aim` (a full Pinocchio configuration, free-flyer or any
other joints included; kept until the next different q):

1. takes the three lines from Pinocchio at q with the head joints at 0: each
   joint's axis ``oMi[j].rotation @ a_j`` through ``oMi[j].translation``
   (``a_j`` the joint's local axis, from its LOCAL Jacobian column, any
   RevoluteUnaligned axis included) and the ray
   ``(oMf.rotation @ beam, oMf.translation)``; and checks them: the POE of those lines
   must give Pinocchio's ray at :data:`CHECK_ANGLES` (one compiled call,
   :func:`ntheo_pin.solve.lines.frame_lines`, after one forward kinematics per
   check angle);
2. aims them with the exact all-branch solver's face kernel and applies the
   URDF limits of both joints in one compiled pass
   (:func:`ntheo_pin.solve.lines.aim_limits_rows`; ``method="linear"`` keeps
   the paper's Gauss-Newton): an angle is moved by multiples of 2 pi when that
   brings it inside; when the requested face's solution is outside, the other
   face's is tried, then every front solution, the one nearest to the head's
   angles in q first;
3. targets on the pan axis (theta1 free): the pan angle of q (or
   ``theta1_hint``) and theta2 in closed form (:mod:`ntheo_pin.solve.axis`);
4. when no solution lies inside the limits: status ``out_of_limits`` with the
   in-limit angles of smallest pointing error
   (:func:`ntheo_pin.solve.limits.best_pointing`), as for unreachable targets;
5. reports residual and range from the POE of the lines (``verify="poe"``) or
   from Pinocchio's forward kinematics row by row (``verify="pinocchio"``).

Faces.  With ``w1`` the pan axis direction, ``w2(theta1)`` the tilt axis after
the pan turn and ``V`` the ray, face 1 is ``V . (w2(theta1) x w1) > 0``
(:func:`ntheo_pin.core.kinematics.face_of`); for a head with pan +z, tilt +y
and camera +x it is "looking forward", face 2 "looking over the top".

Units: metres and radians, targets in the model's world frame (the URDF root,
or the free-flyer's world) or in a named frame at q.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from ..core.geometry import direction_solution
from ..core.instrument import Instrument
from ..core.kinematics import wrap_angle
from ..core.types import ArrayLike, Face, FaceOrAll, FaceRule, Method
from ..errors import InputFileError, InstrumentError, SolverError
from ..solve.axis import axis_lines, held_best_pointing, theta1_hints
from ..solve.exact import solve_lines
from ..solve.kernels.layout import P_C12, P_FACE_A, P_FACE_B, P_N12_SQ, P_SIZE, accepted
from ..solve.limits import best_pointing, face_interval
from ..solve.linear import gauss_newton
from ..solve.lines import (
    aim_limits_rows,
    forward_lines,
    frame_lines,
    into_limits,
    limit_representatives,
    reachable_face,
)
from ..solve.options import VERIFY, check_aim_options
from ..solve.result import (
    MAX_TARGET_COORD,
    RESIDUAL_TOL,
    SINGULAR_TOL,
    STATUSES,
    AimResult,
    check_targets,
    pointing_angles,
)
from . import hints
from ._chain_kernels import finish_one, posture_configs
from .model import fixed_joint_names, frame_id, is_revolute, joint_id, mimic_supported, robot_models
from .urdf import BEAM_AXES
from .urdf_read import resolve_urdf_path

__all__ = ["ChainAimer", "Posture", "PARALLEL_AXES_TOL", "CHECK_ANGLES", "LINE_CHECK_TOL", "VERIFY"]

#: Smallest angle [rad] between the pan and tilt axis lines accepted: below it
#: both joints turn the ray about nearly the same line and the angles lose
#: their digits (~eps / angle).
PARALLEL_AXES_TOL = 1e-4
#: Head angles [rad] at which the lines' POE is compared with Pinocchio's ray for each new q.
CHECK_ANGLES = np.array([[0.7, -0.4], [-1.9, 1.1]])
#: Largest difference of point [m, relative to max(1, |P|)] and direction allowed in that check.
LINE_CHECK_TOL = 1e-9
#: Largest nv whose full-model Pinocchio data the set-up creates (about 34 nv**3
#: bytes: 9 MB at 64, 0.9 GB at 300); a larger model is always aimed on its path model.
FULL_DATA_NV = 64
_OK = STATUSES.index("ok")
_UNREACHABLE = STATUSES.index("unreachable")
_SINGULAR = STATUSES.index("singular")
_OUT = STATUSES.index("out_of_limits")
_NOT_CONVERGED = STATUSES.index("not_converged")
_STATUS_NAMES = np.array(STATUSES, dtype="<U13")
#: Unit-norm parts of configuration vectors, by joint short name: (offset, length).
_UNIT_PARTS = {
    "JointModelFreeFlyer": (3, 4),
    "JointModelSpherical": (0, 4),
    "JointModelPlanar": (2, 2),
    "JointModelRUBX": (0, 2),
    "JointModelRUBY": (0, 2),
    "JointModelRUBZ": (0, 2),
    "JointModelRevoluteUnboundedUnaligned": (0, 2),
}


class Posture:
    """The chain's three lines at one configuration q (head joints at 0).

    Attributes:
        q: ``(nq,)`` the configuration as given (normalised); ``q_base`` the
            same with the head joints at 0.
        L: ``(6, 3)`` ``w1, p1, w2, p2, vl, pl`` [m] in the world frame.
        prm, C: the exact kernel's constants of the centred lines and the centre.
        head: ``(2,)`` the head joint angles in q [rad].
    """

    def __init__(
        self,
        q: np.ndarray,
        q_base: np.ndarray,
        L: np.ndarray,
        prm: np.ndarray,
        C: np.ndarray,
        head: np.ndarray,
        key: bytes | None = None,
    ) -> None:
        self.q, self.q_base, self.L, self.prm, self.C, self.head = q, q_base, L, prm, C, head
        self.key = q.tobytes() if key is None else key
        self._lines: Instrument | None = None
        self.frames: dict = {}

    def params(self) -> dict:
        """The lines as :func:`ntheo_pin.core.kinematics.lines_params` gives them."""
        L = self.L
        return {"w1": L[0], "p1": L[1], "w2": L[2], "p2": L[3], "wl": L[4], "pl": L[5]}

    def instrument(self, name: str = "chain") -> Instrument:
        """The lines as a validated :class:`Instrument` [m] (built once per posture)."""
        if self._lines is None:
            L = self.L
            self._lines = Instrument.from_axes(L[0], L[1], L[2], L[3], L[4], L[5], unit="m", name=name)
        return self._lines


class ChainAimer:
    """Aim the ray of a URDF frame at points by turning two revolute joints (pan, tilt).

    Attributes:
        model, data: Pinocchio model (metres) and data; ``visual_model`` when
            loaded by :meth:`from_urdf` for a viewer (else None).
        joints: ``(pan, tilt)`` joint names; ``joint_ids`` their Pinocchio indices.
        frame: Frame carrying the ray; ``beam`` its direction in that frame (3,).
        q_home: ``(nq,)`` default posture (neutral, with ``q0``; head at 0).
        lines: :class:`Instrument` [m] of the lines at ``q_home``.
        limits: ``(2, 2)`` [[lo, hi] pan, [lo, hi] tilt] [rad]; +-inf for continuous joints.
        continuous: ``(2,)`` bool, joints without limits (nq = 2).
        file, package_dirs: the URDF and mesh folders (:meth:`from_urdf`).
    """

    def __init__(
        self,
        model: pin.Model,
        joints: Sequence[str],
        frame: str,
        axis: str = "x",
        q0: Mapping[str, float] | ArrayLike | None = None,
        *,
        file: str | None = None,
        q0_file: str | os.PathLike | None = None,
        name: str = "chain",
    ) -> None:
        self.file = file
        self.package_dirs: list[str] = []
        self.mimic = any("Mimic" in jm.shortname() for jm in getattr(model, "joints", ()))
        self.model_note: str | None = None
        if not isinstance(model, pin.Model):
            raise SolverError(f"model must be a pinocchio.Model, got {type(model).__name__}")
        if (
            isinstance(joints, str)
            or not hasattr(joints, "__len__")
            or len(joints) != 2
            or not all(isinstance(j, str) for j in joints)
        ):
            raise SolverError(f"joints must be the names (pan, tilt) of two joints, got {joints!r}")
        if not isinstance(frame, str):
            raise SolverError(f"frame must be a frame name, got {frame!r}")
        if not isinstance(axis, str) or axis not in BEAM_AXES:
            raise SolverError(f"unknown axis {axis!r}; use one of {list(BEAM_AXES)}")
        self.model, self._data = model, None  # full-model data: on first use (nv**3 bytes)
        self.name = name
        self.joints = (joints[0], joints[1])
        self.joint_ids = tuple(joint_id(model, n, file) for n in self.joints)
        self.frame, self.axis, self.beam = frame, axis, BEAM_AXES[axis].copy()
        self.beam_index = int(np.argmax(np.abs(self.beam)))
        self.beam_sign = float(self.beam[self.beam_index])
        self.frame_id = frame_id(model, frame, file)
        self._check_structure()
        self._path_model()
        self.idx_q = tuple(int(model.joints[j].idx_q) for j in self.joint_ids)
        self.idx_v = tuple(int(model.joints[j].idx_v) for j in self.joint_ids)
        self.continuous = np.array([model.joints[j].nq == 2 for j in self.joint_ids])
        self.limits = self._read_limits()
        self._lo, self._hi = self.limits[:, 0].copy(), self.limits[:, 1].copy()
        self._tilt_limits = (float(self.limits[1, 0]), float(self.limits[1, 1]))
        self.local_axes = self._local_axes()
        self.visual_model = None
        self.unit_parts = [
            (model.joints[j].idx_q + part[0], model.joints[j].idx_q + sum(part), model.names[j])
            for j in range(1, model.njoints)
            if (part := _UNIT_PARTS.get(model.joints[j].shortname())) is not None
        ]
        self._parts = np.array([(a, b) for a, b, _ in self.unit_parts], dtype=np.int64).reshape(-1, 2)
        self._head_q = np.array([(self.idx_q[i], int(self.continuous[i])) for i in range(2)], dtype=np.int64)
        self._axes = np.array(self.local_axes)  # (2, 3), read by every new posture
        self.local_axes = [self._axes[0], self._axes[1]]
        self._H = np.empty((3 + CHECK_ANGLES.shape[0], 4, 4))
        self.q_home = self._q0_config(q0, None if q0_file is None else os.fspath(q0_file))
        self._posture: Posture | None = None
        home = self.posture(self.q_home)
        try:
            self.lines = home.instrument(name)
        except InstrumentError as exc:
            raise InputFileError(self._refusal(exc.reason), file=file) from exc
        hints.warn_chain(self.joints, frame, axis, home.L[2], home.L[4])

    def _refusal(self, reason: str) -> str:
        """The message of lines the instrument refuses (``reason``), in robot words."""
        a = (self.model, self.joints, self.frame_id, self.frame, self.axis, self.beam)
        if "laser axis is parallel" in reason:
            return hints.beam_along_tilt(*a, q=self.q_home)
        if "vertical and horizontal axes are parallel" in reason:
            return hints.parallel_axes(*a, q=self.q_home)
        return f"joints {self.joints} and frame '{self.frame}' cannot aim: {reason}"

    # ------------------------------------------------------------------ set-up
    @property
    def data(self) -> pin.Data:
        """Pinocchio's data of the full model, created on first use.

        Its size grows as the cube of the model's nv (Pinocchio's second-order
        derivative tensors: 0.9 GB at nv = 300), so set-up and aiming use the
        path model's data (:meth:`_path_model`) and only the full-model
        operations (another ``target_frame``, ``verify="pinocchio"``,
        :meth:`forward`) create this one.
        """
        if self._data is None:
            self._data = self.model.createData()
        return self._data

    def _path_model(self) -> None:
        """Pinocchio's model of the joints between the root and the camera frame only.

        A new posture runs Pinocchio's forward kinematics three times (the head
        at zero and at :data:`CHECK_ANGLES`); only the joints that support the
        frame move it, so the others (arms, legs, fingers) are locked out by
        ``pinocchio.buildReducedModel`` once here.  ``_pq``: the indices of the
        full q that make the reduced model's q.  Checked at three random
        configurations q against the model reduced with its locked joints at q
        (the full model's placement there, without the full model's data); the
        full model is kept where they differ, and for models under 20
        configuration values or losing less than half their joints unless
        their data would be large (nv > :data:`FULL_DATA_NV`).
        """
        model = self.model
        fr = model.frames[self.frame_id]
        fjoint = fr.parentJoint if hasattr(fr, "parentJoint") else fr.parent
        keep = sorted(int(j) for j in model.supports[fjoint] if j > 0)
        lock = [j for j in range(1, model.njoints) if j not in keep]
        self._pm = model
        self._pd: Any = None  # the full model's data when left None (finally below)
        self._pjoints, self._pframe = self.joint_ids, self.frame_id
        self._pq: np.ndarray | None = None
        try:
            small = model.nv <= FULL_DATA_NV and (model.nq < 20 or len(lock) * 2 < model.njoints - 1)
            if small or not lock:
                return  # a small model: its forward kinematics costs less than the index copy
            pm = pin.buildReducedModel(model, lock, pin.neutral(model))
            pq = np.concatenate(
                [np.arange(model.joints[j].idx_q, model.joints[j].idx_q + model.joints[j].nq) for j in keep]
            ).astype(np.int64)
            pj = tuple(int(pm.getJointId(n)) for n in self.joints)
            pf = frame_id(pm, self.frame, self.file)
            if (
                pm.nq != pq.size
                or any(j >= pm.njoints for j in pj)
                or list(pm.names)[1:] != [model.names[j] for j in keep]
            ):
                return
            pd = pm.createData()
            rng = np.random.default_rng(0)
            for _ in range(3):
                q = pin.integrate(model, pin.neutral(model), rng.uniform(-1.5, 1.5, model.nv))
                ref = pin.buildReducedModel(model, lock, q)  # the full model at q
                rd = ref.createData()
                pin.forwardKinematics(ref, rd, q[pq])
                a = pin.updateFramePlacement(ref, rd, frame_id(ref, self.frame, self.file)).homogeneous
                pin.forwardKinematics(pm, pd, q[pq])
                b = pin.updateFramePlacement(pm, pd, pf).homogeneous
                if not np.allclose(a, b, rtol=0.0, atol=1e-12 * max(1.0, float(np.abs(a).max()))):
                    return
            self._pm, self._pd, self._pjoints, self._pframe, self._pq = pm, pd, pj, pf, pq
        finally:
            if self._pd is None:
                self._pd = self.data

    def _check_structure(self) -> None:
        model, file = self.model, self.file
        fid, frame, beam = self.frame_id, self.frame, self.beam
        if self.joint_ids[0] == self.joint_ids[1]:
            raise InputFileError(hints.same_joint(model, self.joints[0], fid, frame, beam), file=file)
        for n, jid in zip(self.joints, self.joint_ids):
            if not is_revolute(model, jid):
                raise InputFileError(hints.not_revolute(model, n, jid, fid, frame, beam), file=file)
        fr = model.frames[self.frame_id]
        fjoint = fr.parentJoint if hasattr(fr, "parentJoint") else fr.parent
        pan, tilt = self.joint_ids
        if tilt not in list(model.supports[fjoint]):
            raise InputFileError(hints.not_moved(model, self.joints, fid, frame, beam), file=file)
        if pan not in list(model.supports[tilt]):
            raise InputFileError(hints.wrong_order(model, self.joints, self.joint_ids, fid, frame, beam), file=file)

    def _read_limits(self) -> np.ndarray:
        lim = np.empty((2, 2))
        for i, j in enumerate(self.joint_ids):
            if self.continuous[i]:
                lim[i] = (-np.inf, np.inf)
                continue
            iq = self.model.joints[j].idx_q
            lim[i] = (self.model.lowerPositionLimit[iq], self.model.upperPositionLimit[iq])
            if not (np.all(np.isfinite(lim[i])) and lim[i, 0] <= lim[i, 1]):
                raise InputFileError(
                    f"joint '{self.joints[i]}' has invalid limits {lim[i]} "
                    "(its <limit lower upper> must be finite, lower <= upper)",
                    file=self.file,
                )
        return lim

    def _local_axes(self) -> list[np.ndarray]:
        """Each head joint's axis in its own frame (constant): the LOCAL Jacobian's angular column."""
        model, data = self._pm, self._pd  # the path model: the head joints are in it
        pin.computeJointJacobians(model, data, pin.neutral(model))
        out = []
        for j, iv in zip(self._pjoints, (model.joints[j].idx_v for j in self._pjoints)):
            a = np.array(pin.getJointJacobian(model, data, j, pin.LOCAL)[3:, iv])
            out.append(a / np.linalg.norm(a))
        return out

    def _q0_config(self, q0, q0_file: str | None) -> np.ndarray:
        """Default posture: neutral with ``q0`` (a map of 1-dof joints or an nq vector), head at 0."""
        if q0 is None or isinstance(q0, dict):
            q = pin.neutral(self.model)
            self._set_q0(q, q0, q0_file)
        else:
            try:
                q = self.config(q0)
            except SolverError as exc:
                raise InputFileError(f"q0: {exc}", file=q0_file) from None
        return self.with_head(q, (0.0, 0.0))

    def _set_q0(self, q: np.ndarray, q0: dict | None, q0_file: str | None) -> None:
        """Write a ``q0`` map (1-dof joint name -> value) into ``q``, in place, checking each."""
        model = self.model
        urdf = f" in {os.path.basename(self.file)}" if self.file else ""
        for key, value in (q0 or {}).items():
            key = str(key)
            if key in fixed_joint_names(model):
                raise InputFileError(
                    f"q0: joint '{key}'{urdf} exists but is fixed; only movable joints can be set", file=q0_file
                )
            if not model.existJointName(key) or key == "universe":
                raise InputFileError(
                    f"q0: no joint named '{key}'{urdf}; joints: {[n for n in model.names if n != 'universe']}",
                    file=q0_file,
                )
            if key in self.joints:
                raise InputFileError(f"q0: '{key}' is an aimed joint; q0 only sets the other joints", file=q0_file)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise InputFileError(f"q0: value of '{key}' must be a finite number, got {value!r}", file=q0_file)
            jm = model.joints[int(model.getJointId(key))]
            if jm.nv != 1:
                raise InputFileError(
                    f"q0: joint '{key}' has {jm.nv} degrees of freedom; a map "
                    "sets 1-dof joints (give a full q vector instead)",
                    file=q0_file,
                )
            if jm.nq == 1:
                lo, hi = float(model.lowerPositionLimit[jm.idx_q]), float(model.upperPositionLimit[jm.idx_q])
                if not lo <= float(value) <= hi:
                    raise InputFileError(
                        f"q0: value {float(value)!r} of joint '{key}' is outside its limits [{lo!r}, {hi!r}]{urdf}",
                        file=q0_file,
                    )
                q[jm.idx_q] = float(value)
            else:
                q[jm.idx_q : jm.idx_q + 2] = (math.cos(value), math.sin(value))

    # ------------------------------------------------------------------ creation
    @classmethod
    def from_urdf(
        cls,
        path: str | os.PathLike,
        joints: Sequence[str],
        frame: str,
        axis: str = "x",
        q0: Mapping[str, float] | ArrayLike | None = None,
        *,
        q0_file: str | os.PathLike | None = None,
        floating_base: bool = False,
        package_dirs: Iterable[str] | None = None,
        mimic: bool | None = None,
    ) -> ChainAimer:
        """Load a URDF (securely parsed) and set up the chain.

        Args:
            path: URDF file (lengths in metres), a xacro file (``X.xacro``,
                ``X.urdf.xacro``, expanded with xacrodoc: the extra
                ``ntheo_pin[xacro]``), or ``package://PKG/...``
                (:func:`~ntheo_pin.robot.urdf_read.resolve_urdf_path`; e.g.
                ``package://example-robot-data/robots/tiago_description/robots/tiago.urdf``).
            joints: ``(pan, tilt)`` names of two revolute/continuous joints, pan
                nearer the root.
            frame: Name of the frame (link, joint or fixed joint) carrying the ray.
            axis: Ray direction in that frame: ``x``, ``y``, ``z``, ``-x``, ``-y``, ``-z``.
            q0: Default posture of the other joints: a map joint name -> value
                (1-dof joints, within their limits) or a full ``(nq,)`` vector.
            q0_file: The file ``q0`` was read from, named by q0 errors.
            floating_base: Build the model with a free-flyer root joint (nq += 7).
            package_dirs: Package folders (:mod:`ntheo_pin.robot.packages`:
                ``NAME=DIR`` or a folder holding packages) for ``$(find NAME)``
                in xacro and ``package://`` names (kept for viewers).
            mimic: Build mimic joints as Pinocchio's mimic joints (True), as
                independent joints (False), or (None, default) mimic-aware where
                this Pinocchio supports it, unless ``q0`` is a vector of the
                other model's length.  ``chain.mimic`` says which was built and
                ``chain.model_note`` says why (None for a URDF without mimic joints).

        Raises:
            InputFileError: naming the URDF (unreadable, unsafe, unknown
                joints/frames, wrong joint order, parallel axes) or ``q0_file``.
            SolverError: arguments of the wrong kind.
        """
        if not isinstance(path, (str, os.PathLike)):
            raise SolverError(f"path must be a file name, got {path!r}")
        path = resolve_urdf_path(os.fspath(path), package_dirs or [])
        model, used, note = _pick_model(path, q0, bool(floating_base), package_dirs or [], mimic)
        chain = cls(model, joints, frame, axis, q0, file=path, q0_file=q0_file, name=model.name or "chain")
        chain.package_dirs = [os.fspath(d) for d in (package_dirs or [])]
        chain.mimic, chain.model_note = used, note
        return chain

    # ------------------------------------------------------------------ configurations
    def config(self, q: ArrayLike | None) -> np.ndarray:
        """A full configuration ``(nq,)`` checked: finite, unit quaternions / (cos, sin) pairs.

        Parts that must have unit norm (free-flyer and spherical quaternions,
        continuous joints' ``(cos, sin)``) are normalised when within 1e-6 of 1.

        Raises:
            SolverError: wrong shape or type, non-finite, a norm far from 1.
        """
        arr = np.asarray(q)
        if arr.dtype.kind not in "iuf":
            raise SolverError(f"q must be a real vector of {self.model.nq} numbers, got dtype {arr.dtype}")
        if arr.shape != (self.model.nq,):
            raise SolverError(
                f"q must have shape ({self.model.nq},) (model.nq), got "
                f"{arr.shape}" + hints.q_shape_hint(self.model, arr.size)
            )
        arr = np.array(arr, dtype=float)
        if not np.isfinite(arr).all():
            raise SolverError(f"q is not finite: {arr}")
        for a, b, name in self.unit_parts:
            n = math.sqrt(float(arr[a:b] @ arr[a:b]))
            if abs(n - 1.0) > 1e-6:
                raise SolverError(
                    f"q[{a}:{b}] of joint '{name}' must have unit norm (quaternion x, y, z, w or cos, sin), has {n!r}"
                )
            if abs(n - 1.0) > 1e-12:  # a unit vector to rounding is kept as given
                arr[a:b] /= n
        return arr

    def with_head(self, q: np.ndarray, theta: Sequence[float] | np.ndarray) -> np.ndarray:
        """Copy of ``q`` with the head joints at ``theta = (pan, tilt)`` [rad] (Pinocchio encoding)."""
        q = np.array(q, dtype=float)
        for i in range(2):
            a, t = self.idx_q[i], float(theta[i])
            if self.continuous[i]:
                q[a], q[a + 1] = math.cos(t), math.sin(t)
            else:
                q[a] = t
        return q

    def head_angles(self, q: np.ndarray) -> np.ndarray:
        """``(pan, tilt)`` [rad] in configuration(s) ``q (..., nq)``."""
        q = np.asarray(q, dtype=float)
        out = np.empty(q.shape[:-1] + (2,))
        for i in range(2):
            a = self.idx_q[i]
            out[..., i] = np.arctan2(q[..., a + 1], q[..., a]) if self.continuous[i] else q[..., a]
        return out

    def q(self, theta: ArrayLike, q: ArrayLike | None = None) -> np.ndarray:
        """Configuration ``(nq,)`` with the head at ``theta`` and the rest at ``q`` (default q_home)."""
        return self.with_head(self.q_home if q is None else self.config(q), np.asarray(theta, dtype=float))

    def posture(self, q: ArrayLike | None = None) -> Posture:
        """The lines at configuration ``q`` (default ``q_home``), computed once per distinct q.

        A new q costs one compiled pass over the configurations
        (``posture_configs`` of the private kernel module ``_chain_kernels``), Pinocchio's
        forward kinematics at the head's zero and at each of
        :data:`CHECK_ANGLES`, and one compiled call taking the lines from those
        placements and comparing their POE with them
        (:func:`ntheo_pin.solve.lines.frame_lines`).

        Raises:
            SolverError: bad q, or lines whose POE disagrees with Pinocchio (:data:`CHECK_ANGLES`).
        """
        if q is None:
            q = self.q_home
        nq = self.model.nq
        if isinstance(q, np.ndarray) and q.dtype == np.float64 and q.shape == (nq,):
            key = q.tobytes()
            if self._posture is not None and key == self._posture.key:
                return self._posture
            src = q
        else:
            src = self.config(q)  # raises the located messages
            key = None
        Q = np.empty((2 + CHECK_ANGLES.shape[0], nq))
        head = np.empty(2)
        if not posture_configs(src, self._parts, self._head_q, CHECK_ANGLES, Q, head):
            self.config(src)  # raises the located message
            raise SolverError(f"q is not a valid configuration: {src}")
        model, data, H, fid, jids = self._pm, self._pd, self._H, self._pframe, self._pjoints
        Qp = Q if self._pq is None else Q[:, self._pq]  # the joints that move the frame (_path_model)
        pin.forwardKinematics(model, data, Qp[1])
        H[2] = pin.updateFramePlacement(model, data, fid).homogeneous
        oMi = data.oMi
        H[0], H[1] = oMi[jids[0]].homogeneous, oMi[jids[1]].homogeneous
        for i in range(CHECK_ANGLES.shape[0]):
            pin.forwardKinematics(model, data, Qp[2 + i])
            H[3 + i] = pin.updateFramePlacement(model, data, fid).homogeneous
        L = np.empty((6, 3))
        prm, C, dp, dv = frame_lines(H, self._axes, self.beam_index, self.beam_sign, CHECK_ANGLES, L)
        self._check_lines(prm, dp, dv)
        post = Posture(Q[0], Q[1], L, prm, C, head, key)
        self._posture = post
        return post

    def _check_lines(self, prm: np.ndarray, dp: float, dv: float) -> None:
        """Parallel axes refused.

        The lines' POE must match Pinocchio's ray at :data:`CHECK_ANGLES` (largest differences
        ``dp`` of point, relative, and ``dv`` of direction).
        """
        gap = math.atan2(math.sqrt(float(prm[P_N12_SQ])), abs(float(prm[P_C12])))
        if not gap >= PARALLEL_AXES_TOL:
            raise InputFileError(
                hints.parallel_axes(self.model, self.joints, self.frame_id, self.frame, self.axis, self.beam, gap)
                + f" (at least {PARALLEL_AXES_TOL:g} rad needed)",
                file=self.file,
            )
        if not (dp <= LINE_CHECK_TOL and dv <= LINE_CHECK_TOL):
            raise SolverError(
                hints.not_theodolite(self.joints, self.frame, dp, dv) + f" (checked at theta {CHECK_ANGLES.tolist()})"
            )

    # ------------------------------------------------------------------ kinematics
    def forward(self, theta: ArrayLike, q: ArrayLike | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Ray ``(P, V)`` by Pinocchio's forward kinematics, ``theta (..., 2)`` -> ``(..., 3)`` each.

        The rest of the body at ``q`` (default ``q_home``).
        """
        th = np.asarray(theta, dtype=float)
        base = self.posture(q).q_base
        flat = th.reshape(-1, 2)
        P, V = np.empty((flat.shape[0], 3)), np.empty((flat.shape[0], 3))
        for i, t in enumerate(flat):
            pin.forwardKinematics(self.model, self.data, self.with_head(base, t))
            M = pin.updateFramePlacement(self.model, self.data, self.frame_id)
            P[i], V[i] = M.translation, M.rotation @ self.beam
        return P.reshape(th.shape[:-1] + (3,)), V.reshape(th.shape[:-1] + (3,))

    def face_of(self, theta: ArrayLike, q: ArrayLike | None = None) -> np.ndarray:
        """Face of angles ``theta (N, 2)``: 1, 2, or 0 on the plane (general definition)."""
        return self._faces(self.posture(q).prm, np.asarray(theta, dtype=float)[..., 1])

    @staticmethod
    def _faces(prm: np.ndarray, t2: np.ndarray) -> np.ndarray:
        s = prm[P_FACE_A] * np.cos(t2) + prm[P_FACE_B] * np.sin(t2)
        return np.where(s > 0, 1, np.where(s < 0, 2, 0)).astype(np.int64)

    def in_limits(self, theta: ArrayLike) -> np.ndarray:
        """``(...)`` True where both joint coordinates are within the URDF limits."""
        th = np.asarray(theta, dtype=float)
        return np.all((th >= self.limits[:, 0]) & (th <= self.limits[:, 1]), axis=-1)

    def to_limits(self, theta: ArrayLike, near: ArrayLike | None = None) -> np.ndarray:
        """Each angle moved by a multiple of 2 pi into the limits when one lands inside, else wrapped.

        Where several land inside (limits spanning more than 2 pi), the one nearest
        ``near (2,)`` [rad] (default 0).  Continuous joints are wrapped to (-pi, pi]
        (:func:`ntheo_pin.solve.lines.into_limits`).
        """
        th = np.asarray(theta, dtype=float)
        ref = None if near is None else np.asarray(near, dtype=float)
        return into_limits(th.reshape(-1, 2), self.limits, ref)[0].reshape(th.shape)

    # ------------------------------------------------------------------ aiming
    def _targets(self, targets, target_frame, post: Posture) -> np.ndarray:
        """Targets ``(N, 3)`` [m] in the world frame (from ``target_frame`` at q when given)."""
        arr = np.asarray(targets)
        if arr.dtype.kind not in "iuf":
            raise SolverError(f"targets must be real numbers, got dtype {arr.dtype}")
        T = check_targets(arr)
        if target_frame is None:
            return T.copy()  # the result's targets: not the caller's array
        if not isinstance(target_frame, str):
            raise SolverError(f"target_frame must be a frame name, got {target_frame!r}")
        if target_frame not in post.frames:
            fid = frame_id(self.model, target_frame, self.file)
            pin.forwardKinematics(self.model, self.data, post.q)
            M = pin.updateFramePlacement(self.model, self.data, fid)
            post.frames[target_frame] = (np.array(M.rotation), np.array(M.translation))
        R, p = post.frames[target_frame]
        return T @ R.T + p

    def _select(self, post: Posture, cand: np.ndarray, good: np.ndarray, face: int, strict: bool = False):
        """Per row, the good candidate inside the limits.

        On ``face``, else (not ``strict``) the other face; nearest to the head's angles in q among
        equals (and among a solution's 2 pi representatives).  ``cand (n, K, 2)``, ``good (n, K)``.

        Returns:
            ``(theta (n, 2), found (n,) bool, face (n,))``.
        """
        c = self.to_limits(cand, post.head)
        fc = self._faces(post.prm, c[..., 1])
        pref = np.where(fc == face, 0.0, 1.0) * 100.0
        dist = np.abs(wrap_angle(c - post.head)).sum(axis=-1)
        ok = good & self.in_limits(c) & ((fc == face) if strict else True)
        cost = np.where(ok, pref + dist, np.inf)
        k = np.argmin(cost, axis=1)
        r = np.arange(len(k))
        return c[r, k], np.isfinite(cost[r, k]), fc[r, k]

    def _lines_candidates(self, post: Posture, T: np.ndarray, residual_tol, singular_tol):
        """Every line through each target from the exact solver.

        ``(cand (n, 8, 2), front (n, 8), on_axis (n,))`` (``on_axis``: within ``singular_tol`` of
        the pan axis, no lines given).
        """
        out, _, sing = solve_lines(post.instrument(self.name), T, residual_tol=residual_tol, singular_tol=singular_tol)
        cand = np.stack([out["t1"], out["t2"]], axis=-1)
        return cand, out["valid"] & (out["k"] > 0), sing

    def _axis_candidates(self, post: Posture, T: np.ndarray, hold: np.ndarray, residual_tol):
        """The front lines through targets on the pan axis at theta1 = ``hold (n,)``.

        By :func:`ntheo_pin.solve.axis.axis_lines`: ``(cand (n, 3, 2), front (n, 3))``.
        """
        t2, _, _, valid = axis_lines(post.L, T, hold, residual_tol, float(post.prm[P_SIZE]))
        cand = np.stack([np.broadcast_to(hold[:, None], t2.shape), t2], axis=-1)
        return cand, valid

    def _hints(self, post: Posture, theta1_hint, n: int) -> np.ndarray:
        """theta1 of on-axis rows: the hint (default the pan angle in q), in the pan limits."""
        return theta1_hints(theta1_hint, n, default=float(post.head[0]), limits=self.limits[0])

    def _axis_face(self, post, T, rows, face, hints, residual_tol, theta, code, fcol, hold, free, strict=False):
        """Face 1/2 rows on the pan axis, in place.

        The hinted lines in the limits (the requested face first, nearest the head's tilt), else
        near the axis the general solver without the axis cut-off, else ``out_of_limits`` /
        ``unreachable`` with ``hold`` set (best pointing at the hinted theta1).
        """
        h = hints[rows]
        cand, good = self._axis_candidates(post, T[rows], h, residual_tol)
        th, found, fc = self._select(post, cand, good, face, strict)
        theta[rows[found]], fcol[rows[found]], code[rows[found]] = th[found], fc[found], _OK
        free[rows[found]] = True
        miss = rows[~found]
        near = miss[np.linalg.norm(np.cross(T[miss] - post.L[1], post.L[0]), axis=1) > 0]
        if near.size:
            c2, g2, _ = self._lines_candidates(post, T[near], residual_tol, 0.0)
            th2, f2, fc2 = self._select(post, c2, g2, face, strict)
            theta[near[f2]], fcol[near[f2]], code[near[f2]] = th2[f2], fc2[f2], _OK
        left = ~found & (code[rows] != _OK)
        front = self._front(post, cand[left], good[left], face, strict)
        code[rows[left]] = np.where(front, _OUT, _UNREACHABLE)
        fcol[rows[left]] = 0
        hold[rows[left]] = h[left]

    def _linear(self, post: Posture, T: np.ndarray, face: int, residual_tol: float):
        """The paper's linear model from both direction-problem branches: candidates (n, 2, 2)."""
        L = post.L
        u = T - post.C
        nu = np.linalg.norm(u, axis=1)
        u = u / np.where(nu > 0, nu, 1.0)[:, None]
        cand = np.empty((T.shape[0], 2, 2))
        good = np.zeros((T.shape[0], 2), dtype=bool)
        its = np.zeros((T.shape[0], 2), dtype=np.int64)
        for b, sign in enumerate((-1.0, 1.0)):
            t1, t2, _ = direction_solution(L[0], L[2], L[4], u, sign)
            th, it, cv, _ = gauss_newton(post.params(), T, np.stack([t1, t2], axis=-1))
            th = np.where(np.isfinite(th), th, np.stack([t1, t2], axis=-1))
            _, _, res, k, _ = forward_lines(L, th, T)
            cand[:, b], its[:, b] = th, it
            good[:, b] = cv & accepted(res, k, residual_tol, post.prm[P_SIZE]) & (k > 0)
        return cand, good, its

    def _reachable_face(self, post: Posture, face: int) -> int:
        """``face``, or the other one when the tilt limits lie wholly on the other face.

        Face 1 is ``cos(theta2 - phi) > 0`` (face coefficients ``prm[P_FACE_A], prm[P_FACE_B]``);
        e.g. TIAGo's tilt axis is -y, so its forward-looking face is 2: asked
        for face 1, every face-1 solution would be outside the limits.
        """
        if face in post.frames:
            return post.frames[face]
        post.frames[face] = f = self._other_face(post, face)
        return f

    def _other_face(self, post: Posture, face: int) -> int:
        lo, hi = self._tilt_limits
        return int(reachable_face(post.prm, lo, hi, face))

    def _solve_face(self, post, T, face, method, residual_tol, singular_tol, theta1_hint=None, strict=False):
        """(theta, code, face, iterations, kernel rows, redone rows, hold, theta1_free) per target.

        In-limit solutions, failures diagnosed; ``hold`` the hinted theta1 of on-axis rows without a
        solution (NaN elsewhere).
        """
        theta, code, fcol, its, kern, redo = self._solve_rows(post, T, face, method, residual_tol, singular_tol, strict)
        hold = np.full(T.shape[0], np.nan)
        free = np.zeros(T.shape[0], bool)
        axis = np.flatnonzero(code == _SINGULAR)
        if axis.size:
            hints = self._hints(post, theta1_hint, T.shape[0])
            self._axis_face(post, T, axis, face, hints, residual_tol, theta, code, fcol, hold, free, strict)
            its = np.asarray(its, np.int64).copy()
            its[axis] = 0  # closed form (or the best pointing)
            redo = axis if redo is None else np.union1d(redo, axis)
        return theta, code, fcol, its, kern, redo, hold, free

    def _solve_rows(self, post, T, face, method, residual_tol, singular_tol, strict=False):
        """(theta, code, face, iterations) per target: in-limit solutions, failures diagnosed."""
        if method == "exact":  # face, other face and every line with the limits: one compiled pass
            theta, res, k, its, code, ad, fcol = aim_limits_rows(
                post.prm,
                T,
                face if strict else self._reachable_face(post, face),
                post.C,
                self._lo,
                self._hi,
                post.head,
                residual_tol=residual_tol,
                singular_tol=singular_tol,
            )
            redo = np.zeros(0, np.int64)
            if strict:
                redo = self._strict_rows(post, T, face, code, fcol, residual_tol, singular_tol)
            return theta, code, fcol, its, (res, k, ad), redo
        cand, good, itb = self._linear(post, T, face, residual_tol)
        theta, found, fcol = self._select(post, cand, good, face, strict)
        its = itb.max(axis=1)
        code = np.where(found, _OK, _NOT_CONVERGED)
        fcol = np.where(found, fcol, 0)
        ad = np.linalg.norm(np.cross(T - post.L[1], post.L[0]), axis=1)
        sing = ad <= singular_tol * np.maximum(np.linalg.norm(T - post.L[1], axis=1), post.prm[P_SIZE])
        code[sing] = _SINGULAR
        redo = np.flatnonzero(~found & ~sing)
        if redo.size:  # the exact diagnosis of the rows the iteration did not solve
            cand, good, _ = self._lines_candidates(post, T[redo], residual_tol, singular_tol)
            _, found, _ = self._select(post, cand, good, face, strict)
            code[redo[found]] = _NOT_CONVERGED  # a solution the iteration missed
            front = self._front(post, cand, good, face, strict) & ~found
            code[redo[front]] = _OUT
            code[redo[~front & ~found]] = _UNREACHABLE
            fcol[redo] = 0
        kern = None
        return (theta, code.astype(np.int64), fcol.astype(np.int64), np.asarray(its, np.int64), kern, redo)

    def _front(self, post: Posture, cand: np.ndarray, good: np.ndarray, face: int, strict: bool) -> np.ndarray:
        """``(n,)`` rows with a front line (``good (n, K)``) at all, or (``strict``) on ``face``."""
        if strict:
            good = good & (self._faces(post.prm, cand[..., 1]) == face)
        return np.asarray(good.any(axis=1), dtype=bool)

    def _strict_rows(self, post, T, face, code, fcol, residual_tol, singular_tol) -> np.ndarray:
        """``face_rule="strict"``, in place.

        The kernel's rows on the other face and its ``out_of_limits`` rows become ``out_of_limits``
        when ``face`` has a front line through the target, else ``unreachable`` (as the instrument
        form says); returns those rows.
        """
        rows = np.flatnonzero(((code == _OK) & (fcol != face)) | (code == _OUT))
        if rows.size:
            cand, good, _ = self._lines_candidates(post, T[rows], residual_tol, singular_tol)
            code[rows] = np.where(self._front(post, cand, good, face, True), _OUT, _UNREACHABLE)
            fcol[rows] = 0
        return rows

    def _solve_all(self, post, T, residual_tol, singular_tol, theta1_hint=None):
        """face="all": every distinct in-limit front solution, each of its 2 pi representatives in the limits one row.

        One failure row per target without.

        Targets on the pan axis: the hinted lines (theta1_free), near it the general solver
        without the axis cut-off; ``hold`` (per row) the hinted theta1 of failure rows there.
        """
        cand, good, sing = self._lines_candidates(post, T, residual_tol, singular_tol)
        axis = np.flatnonzero(sing)
        hold_t = np.full(T.shape[0], np.nan)
        free_t = np.zeros(T.shape[0], bool)
        if axis.size:
            h = self._hints(post, theta1_hint, T.shape[0])[axis]
            ca, ga = self._axis_candidates(post, T[axis], h, residual_tol)
            cand[axis], good[axis] = 0.0, False
            cand[axis, :3], good[axis, :3] = ca, ga
            none = axis[~ga.any(axis=1)]
            near = none[np.linalg.norm(np.cross(T[none] - post.L[1], post.L[0]), axis=1) > 0]
            if near.size:
                cand[near], good[near], _ = self._lines_candidates(post, T[near], residual_tol, 0.0)
            free_t[axis] = ga.any(axis=1)
            hold_t[axis] = h
        c = self.to_limits(cand, post.head)
        keep = good & self.in_limits(c)
        for a in range(cand.shape[1]):  # duplicates (same line twice) merged
            for b in range(a):
                same = np.abs(wrap_angle(c[:, a] - c[:, b])).max(axis=-1) <= 1e-9
                keep[:, a] &= ~(same & keep[:, b])
        rows, cols = np.nonzero(keep)
        rep, ang = limit_representatives(c[rows, cols], self.limits)  # each 2 pi one in the limits
        c0 = c[rows[rep], cols[rep], 0]
        one = ~free_t[rows[rep]] | (np.abs(ang[:, 0] - c0) < 1e-9)  # on the axis: the hint only
        rep, ang = rep[one], ang[one]
        ang[:, 0] = np.where(free_t[rows[rep]], c0[one], ang[:, 0])
        rows = rows[rep]
        none = np.flatnonzero(~keep.any(axis=1))
        idx = np.concatenate([rows, none])
        theta = np.concatenate([ang, np.zeros((none.size, 2))])
        code = np.concatenate([np.full(rows.size, _OK), np.where(good[none].any(axis=1), _OUT, _UNREACHABLE)])
        fcol = np.where(code == _OK, self._faces(post.prm, theta[:, 1]), 0)
        order = np.lexsort((theta[:, 0], fcol, idx))
        idx = idx[order]
        hold = np.where(code[order] == _OK, np.nan, hold_t[idx])
        free = free_t[idx] & (code[order] == _OK)
        return (
            idx,
            theta[order],
            code[order].astype(np.int64),
            fcol[order].astype(np.int64),
            np.zeros(idx.size, np.int64),
            hold,
            free,
        )

    def aim(
        self,
        targets: ArrayLike,
        face: FaceOrAll = 1,
        *,
        q: ArrayLike | None = None,
        target_frame: str | None = None,
        method: Method = "exact",
        face_rule: FaceRule = "prefer",
        verify: str = "poe",
        residual_tol: float = RESIDUAL_TOL,
        singular_tol: float = SINGULAR_TOL,
        theta1_hint: float | np.ndarray | None = None,
    ) -> AimResult:
        # long: one pass from the posture to the result, statuses, best effort and verification
        """Head angles that put the ray through each target, within the URDF limits.

        Args:
            targets: ``(N, 3)`` points [m] in the model's world frame, or in
                ``target_frame`` at ``q``.
            face: 1, 2 (module docstring) or ``"all"`` (every in-limit front
                solution, one row each; ``index`` names the target).
            face_rule: ``"prefer"`` (default: when the face has no solution inside
                the limits, the other face's is taken; the row's ``face`` says
                which) or ``"strict"`` (rows on ``face`` only, else
                ``unreachable`` / ``out_of_limits``), as the instrument form's
                (:mod:`ntheo_pin.solve.options`).
            q: Full configuration ``(model.nq,)`` of the robot (free-flyer and
                every other joint; the head joints' values are only the
                tie-break between equal solutions).  Default ``q_home``.
            target_frame: Frame of the targets (at ``q``); default the world.
            method: ``"exact"`` (all-branch solver; also for None) or ``"linear"``
                (the paper's model).
            verify: ``"poe"`` (residual and range from the lines' POE, checked
                against Pinocchio when the lines are taken) or ``"pinocchio"``
                (Pinocchio's forward kinematics for every row; slower).
            residual_tol, singular_tol: as in :func:`ntheo_pin.solve.exact.aim_exact`.
            theta1_hint: The pan angle [rad] for targets on the pan axis (within
                ``singular_tol``), where every pan angle is a solution or none is
                (:mod:`ntheo_pin.solve.axis`): a number or ``(N,)``; default the pan
                angle in ``q``; projected into the pan limits.

        Returns:
            :class:`~ntheo_pin.solve.result.AimResult` [m, rad]: ``targets`` in
            the world frame; ``q (M, nq)`` the given configuration with the head
            joints set; rows ``out_of_limits`` and ``unreachable`` carry the
            in-limit angles of smallest pointing error; ``pointing_error`` of
            every row is ``atan2(residual, range)`` of its angles' forward
            kinematics (the lines' POE, or Pinocchio's with ``verify="pinocchio"``);
            ``extra["theta1_free"]`` marks the ok rows on the pan axis.

        Raises:
            SolverError: bad targets, q, or options (face, method, face_rule, verify:
                :func:`~ntheo_pin.solve.options.check_aim_options`, the instrument's messages).
        """
        method = check_aim_options(face, method, face_rule, verify)
        strict = face_rule == "strict"
        post = self.posture(q)
        if (
            target_frame is None
            and method == "exact"
            and verify == "poe"
            and face != "all"
            and isinstance(targets, np.ndarray)
            and targets.dtype == np.float64
            and targets.shape in ((1, 3), (3,))
        ):
            if theta1_hint is not None:
                self._hints(post, theta1_hint, 1)  # checked whether used or not
            one = self._aim_one(post, targets.reshape(1, 3), int(face), residual_tol, singular_tol, strict)
            if one is not None:
                return one
        T = self._targets(targets, target_frame, post)
        if theta1_hint is not None:
            self._hints(post, theta1_hint, T.shape[0])  # checked whether used or not
        if face == "all":
            idx, theta, code, fcol, its, hold, free = self._solve_all(post, T, residual_tol, singular_tol, theta1_hint)
            kern, redo = None, None
        else:
            theta, code, fcol, its, kern, redo, hold, free = self._solve_face(
                post, T, int(face), method, residual_tol, singular_tol, theta1_hint, strict
            )
            idx = np.arange(T.shape[0])
        Ti = T[idx] if face == "all" else T
        best = np.flatnonzero((code == _OUT) | (code == _UNREACHABLE))
        if best.size:
            held = np.isfinite(hold[best])
            b, a = best[~held], best[held]
            tilt = self.limits[1]
            if strict and face != "all":  # on the requested face where the limits allow, as the instrument
                tilt = face_interval(post.instrument(self.name), int(face), *tilt)
            if b.size:
                theta[b] = best_pointing(post.params(), Ti[b], [self.limits[0], tilt])[0]
            if a.size:  # on the pan axis: at the hinted pan angle
                theta[a] = held_best_pointing(post.params(), Ti[a], hold[a], tilt)[0]
        if kern is None:
            _, _, res, k, ad = forward_lines(post.L, theta, Ti)
        else:  # the kernel's own POE check of its rows (centred frame); redone rows here
            res, k, ad = kern
            assert redo is not None
            again = redo if best.size == 0 else np.union1d(redo, best)
            if again.size:
                _, _, res[again], k[again], ad[again] = forward_lines(post.L, theta[again], Ti[again])
        if verify == "pinocchio":
            res, k = self._pinocchio_rows(post, theta, Ti)
        size = post.prm[P_SIZE]
        bad = (code == _OK) & ~(accepted(res, k, residual_tol, size) & (k > 0))
        code = np.where(bad, _NOT_CONVERGED, code)
        fcol = np.where(code == _OK, fcol, 0)
        err = pointing_angles(res, k)  # the FK angle of the returned angles, every row
        Q = np.repeat(post.q_base[None], len(idx), axis=0)
        for i in range(2):
            a = self.idx_q[i]
            if self.continuous[i]:
                Q[:, a], Q[:, a + 1] = np.cos(theta[:, i]), np.sin(theta[:, i])
            else:
                Q[:, a] = theta[:, i]
        return AimResult(
            theta=theta,
            residual=res,
            range=k,
            iterations=its,
            status=_STATUS_NAMES[code],
            face=fcol,
            index=idx,
            axis_distance=ad,
            targets=Ti,
            method=method,
            pointing_error=err,
            q=Q,
            extra={"joints": self.joints, "frame": self.frame, "verify": verify, "theta1_free": free & (code == _OK)},
        )

    def _aim_one(
        self, post: Posture, T: np.ndarray, face: int, residual_tol: float, singular_tol: float, strict: bool = False
    ) -> AimResult | None:
        """:meth:`aim` of one target ``T (1, 3)`` (face 1 or 2, exact, ``verify="poe"``) with little numpy.

        The result when the face kernel's answer stands (``ok`` inside the limits), else None (the
        general path decides; bad targets and the pan axis too).
        """
        x, y, z = T[0].tolist()
        if not (abs(x) <= MAX_TARGET_COORD and abs(y) <= MAX_TARGET_COORD and abs(z) <= MAX_TARGET_COORD):
            return None
        th, res, k, its, code, ad, fc = aim_limits_rows(
            post.prm,
            T,
            face if strict else self._reachable_face(post, face),
            post.C,
            self._lo,
            self._hi,
            post.head,
            residual_tol=residual_tol,
            singular_tol=singular_tol,
        )
        theta, Q = np.empty((1, 2)), np.empty((1, self.model.nq))
        c = finish_one(
            th,
            res,
            k,
            code,
            self._lo,
            self._hi,
            post.prm[P_SIZE],
            residual_tol,
            post.q_base,
            self._head_q,
            theta,
            Q,
            post.head,
        )
        if c < 0 or (strict and fc[0] != face):
            return None
        return AimResult(
            theta=theta,
            residual=res,
            range=k,
            iterations=its,
            status=_STATUS_NAMES[c : c + 1].copy(),
            face=fc if c == _OK else np.zeros(1, dtype=np.int64),
            index=np.zeros(1, dtype=np.int64),
            axis_distance=ad,
            targets=T.copy(),
            method="exact",
            pointing_error=np.array([math.atan2(res[0], k[0])]),
            q=Q,
            extra={"joints": self.joints, "frame": self.frame, "verify": "poe", "theta1_free": np.zeros(1, bool)},
        )

    def _pinocchio_rows(self, post: Posture, theta: np.ndarray, T: np.ndarray):
        """Residual and range of every row by Pinocchio's forward kinematics."""
        res, k = np.empty(len(theta)), np.empty(len(theta))
        for i, th in enumerate(theta):
            pin.forwardKinematics(self.model, self.data, self.with_head(post.q_base, th))
            M = pin.updateFramePlacement(self.model, self.data, self.frame_id)
            D = T[i] - M.translation
            V = M.rotation @ self.beam
            res[i], k[i] = float(np.linalg.norm(np.cross(D, V))), float(D @ V)
        return res, k

    def look_at(
        self,
        target: ArrayLike,
        q: ArrayLike | None = None,
        *,
        face: Face = 1,
        face_rule: FaceRule = "prefer",
        target_frame: str | None = None,
        verify: str = "poe",
        theta1_hint: float | None = None,
    ) -> tuple[np.ndarray, AimResult]:
        """One target in a control loop: ``(q_new (nq,), the one-row AimResult)``.

        ``q_new`` is ``q`` with the head joints set to the answer (the best
        in-limit pointing when the target cannot be reached); ``face``,
        ``face_rule``, ``verify`` and ``theta1_hint`` as in :meth:`aim` (default: on
        the pan axis the pan angle stays that of ``q``).

        Raises:
            SolverError: as :meth:`aim`; more than one target.
        """
        res = self.aim(
            np.asarray(target).reshape(1, 3) if np.ndim(target) == 1 else target,
            face,
            q=q,
            face_rule=face_rule,
            target_frame=target_frame,
            verify=verify,
            theta1_hint=theta1_hint,
        )
        if len(res) != 1:
            raise SolverError(f"look_at takes one target (3,), got {np.shape(target)}")
        assert res.q is not None
        return res.q[0].copy(), res

    def seed(
        self, configuration_or_q: Any, target: ArrayLike, *, face: Face = 1, target_frame: str | None = None
    ) -> np.ndarray:
        """The exact in-limit pan-tilt answer at the current posture, as a configuration.

        For a whole-body solve (pink, :mod:`ntheo_pin.pink`): the start (or the
        posture target of the head joints) at which the head part of the problem is
        already solved, so that the iteration only moves the rest of the body for
        what the head cannot do alone.  The head joints are set by :meth:`aim` at
        the posture of every other joint in ``configuration_or_q``; where no
        solution lies inside the limits (status ``out_of_limits`` or
        ``unreachable``), by the in-limit angles of smallest pointing error.

        Args:
            configuration_or_q: A full configuration ``(model.nq,)``, or anything
                with one in its ``q`` attribute (a ``pink.Configuration`` of this
                chain's model).
            target: ``(3,)`` point [m] in the world frame (or in ``target_frame``).
            face: 1 or 2, as in :meth:`aim`.
            target_frame: Frame of ``target`` (default the world), as in :meth:`aim`.

        Returns:
            ``(nq,)`` the configuration with the head joints at the answer.

        Raises:
            SolverError: bad configuration, target or face; a singular or
                unconverged aim (no angle to seed with).
        """
        q = getattr(configuration_or_q, "q", configuration_or_q)
        res = self.aim(np.asarray(target, dtype=float).reshape(1, 3), face, q=np.asarray(q), target_frame=target_frame)
        status = str(res.status[0])
        if status not in ("ok", "out_of_limits", "unreachable"):
            raise SolverError(f"cannot seed joints {self.joints}: the aim at {res.targets[0].tolist()} is {status}")
        assert res.q is not None
        return res.q[0].copy()


def _pick_model(path: str, q0, floating_base: bool, package_dirs, mimic: bool | None):
    """``(model, mimic used, note)`` for :meth:`ChainAimer.from_urdf` (see its ``mimic``)."""
    want = mimic_supported() if mimic is None else bool(mimic)
    if mimic is True and not want:
        raise InputFileError(
            f"mimic=True needs a Pinocchio that builds mimic joints (3.2 or newer), this is {pin.__version__}",
            file=path,
        )
    build, n_mimic = robot_models(path, floating_base=floating_base, package_dirs=package_dirs)
    plain = build(False)
    if n_mimic == 0 or not want:
        note = (
            None
            if n_mimic == 0
            else (
                f"{hints.plural(n_mimic, 'mimic joint')} built as independent joints (nq {plain.nq})"
                + ("" if mimic is False else f": Pinocchio {pin.__version__} has no mimic joints")
            )
        )
        return plain, False, note
    try:
        aware = build(True)
    except InputFileError as exc:
        if mimic:
            raise
        return (
            plain,
            False,
            (
                f"{hints.plural(n_mimic, 'mimic joint')} built as independent "
                f"joints (nq {plain.nq}): Pinocchio cannot build them as mimic "
                f"joints ({exc.reason.split(': ', 1)[-1]})"
            ),
        )
    n = None if q0 is None or isinstance(q0, dict) else int(np.size(q0))
    if mimic is None and n == plain.nq and n != aware.nq:
        return (
            plain,
            False,
            (
                f"q0 has {n} values: the model with the "
                f"{hints.plural(n_mimic, 'mimic joint')} as independent joints (nq "
                f"{plain.nq}; the mimic-aware one has nq "
                f"{aware.nq})"
            ),
        )
    return (
        aware,
        True,
        (
            f"the mimic-aware model: {hints.plural(n_mimic, 'mimic joint')} "
            f"following their joints (nq {aware.nq}; a q0 of {plain.nq} values selects the model with "
            "independent mimic joints)"
        ),
    )
