"""Pinocchio backend: a ``pin.Model`` from a URDF, frame placements and frame Jacobians.

Conventions (Pinocchio's, at its call sites):

* ``q`` has size ``model.nq`` and ``v`` size ``model.nv``; a ``continuous``
  joint (RevoluteUnbounded[Unaligned]) has nq = 2, ``(cos theta, sin theta)``,
  and nv = 1.  :func:`set_joint_angle` / :func:`joint_angle` convert between an
  angle theta [rad] and ``q``; never add an angle to ``q`` by hand.
* A skewed URDF axis becomes a ``RevoluteUnaligned`` / ``RevoluteUnboundedUnaligned``
  joint; an axis along x, y or z becomes RX/RY/RZ (or the Unbounded versions).
* ``oMf`` is frame f in the world (the URDF root link, fixed base); lengths in
  metres as in the URDF.
* Spatial velocities are ``[v; omega]`` (Pinocchio) while the paper writes
  twists ``[omega; v]`` (eq. 2); :func:`~ntheo_pin.core.lie.swap_twist_order` swaps the halves.
  In the ``WORLD`` reference a frame Jacobian column is the spatial twist of
  the joint (Plücker coordinates of its axis line, ``v = p x omega``), i.e. the
  column of eq. 17; ``LOCAL_WORLD_ALIGNED`` has the same ``omega`` but its
  linear part is the velocity of the frame origin, ``dP = v + omega x P``
  (eq. 20 with the paper's signs), in world axes.

:class:`InstrumentModel` wraps the model of a theodolite URDF (joints
``vertical``, ``horizontal``, frame ``laser``) with our theta and the
instrument's unit, for cross-checks against the POE code.
"""

from __future__ import annotations

import difflib
import functools
import math
import os
import re
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..core.lie import swap_twist_order
from ..core.units import UNITS
from ..errors import InputFileError
from .urdf import instrument_to_urdf
from .urdf_read import read_robot_file, urdf_document

if TYPE_CHECKING:
    from ..core.instrument import Instrument
    from ..core.types import ArrayLike

__all__ = [
    "InstrumentModel",
    "build_model",
    "fixed_joint_names",
    "frame_id",
    "frame_jacobian",
    "frame_placement",
    "is_revolute",
    "joint_angle",
    "joint_id",
    "mimic_supported",
    "model_from_urdf_file",
    "robot_models",
    "model_from_urdf_text",
    "set_joint_angle",
]

_REVOLUTE_SHORTNAMES = {
    "JointModelRX",
    "JointModelRY",
    "JointModelRZ",
    "JointModelRevoluteUnaligned",
    "JointModelRUBX",
    "JointModelRUBY",
    "JointModelRUBZ",
    "JointModelRevoluteUnboundedUnaligned",
}


@functools.lru_cache(maxsize=1)
def mimic_supported() -> bool:
    """True when the Pinocchio in use builds mimic joints (``buildModelFromXML(..., mimic=True)``, pin 3.2+)."""
    try:
        pin.buildModelFromXML('<robot name="r"><link name="a"/></robot>', mimic=True)
    except (TypeError, ValueError, RuntimeError):  # Boost.Python.ArgumentError is a TypeError
        return False
    return True


def build_model(text: str, file: str | None = None, *, floating_base: bool = False, mimic: bool = False) -> pin.Model:
    """``pin.buildModelFromXML`` (with a free-flyer root joint when asked), errors as ours.

    ``mimic=True`` builds mimic joints as Pinocchio's ``JointModelMimic`` (no
    entry of their own in q); else each is an independent joint.
    """
    kw = {"mimic": True} if mimic else {}
    try:
        if floating_base:
            return pin.buildModelFromXML(text, pin.JointModelFreeFlyer(), **kw)
        return pin.buildModelFromXML(text, **kw)
    except (ValueError, RuntimeError) as exc:
        raise InputFileError(f"Pinocchio cannot build the model: {exc}", file=file) from exc


def model_from_urdf_text(text: str | bytes, file: str | None = None, *, floating_base: bool = False) -> pin.Model:
    """Build a ``pin.Model`` from URDF text or bytes (checked first by the secure parser).

    Args:
        text: The document; bytes are decoded with their declared encoding.
        file: Named in messages.
        floating_base: Add a free-flyer root joint (nq += 7: position, then the
            unit quaternion x, y, z, w).

    Raises:
        InputFileError: invalid or unsafe XML (see :mod:`ntheo_pin.robot.urdf_read`),
            or Pinocchio rejecting the model.
    """
    data = text.encode("utf-8") if isinstance(text, str) else text
    if isinstance(text, str):
        data = re.sub(rb"^\s*<\?xml[^>]*\?>", b"", data, count=1)
    _, decoded = urdf_document(data, file)
    return build_model(decoded, file, floating_base=floating_base)


def model_from_urdf_file(
    path: str | os.PathLike, *, floating_base: bool = False, package_dirs: Sequence[str] = (), mimic: bool = False
) -> pin.Model:
    """Build a ``pin.Model`` from a URDF file (read as bytes, secure parse, then Pinocchio).

    A ``.xacro`` file is expanded first
    (:func:`~ntheo_pin.robot.urdf_read.read_robot_file`, ``$(find NAME)`` from
    ``package_dirs``).  ``mimic``: as :func:`build_model`.

    Raises:
        InputFileError: missing, a directory or device, too large, invalid or
            unsafe file (located messages), or Pinocchio rejecting it.
    """
    build, _ = robot_models(path, floating_base=floating_base, package_dirs=package_dirs)
    return build(mimic)


def robot_models(
    path: str | os.PathLike, *, floating_base: bool = False, package_dirs: Sequence[str] = ()
) -> tuple[Callable[[bool], pin.Model], int]:
    """``(build, n_mimic)`` of a URDF or xacro file read and checked once.

    ``build(mimic)`` gives the ``pin.Model`` (:func:`build_model`), ``n_mimic`` counts the mimic
    joints.
    """
    path = os.fspath(path)
    data, label = read_robot_file(path, package_dirs)
    robot, decoded = urdf_document(data, label)
    n_mimic = sum(1 for j in robot.joints if j.mimic is not None)

    def build(mimic: bool = False):
        return build_model(decoded, label, floating_base=floating_base, mimic=mimic)

    return build, n_mimic


def fixed_joint_names(model: pin.Model) -> list[str]:
    """Names of the URDF's fixed joints: Pinocchio keeps them as ``FIXED_JOINT`` frames, not joints."""
    return [f.name for f in model.frames if f.type == pin.FrameType.FIXED_JOINT and f.name != "universe"]


def _did_you_mean(name: str, names: list[str]) -> str:
    """``" (did you mean 'x'?)"`` for the closest names, or ""."""
    close = difflib.get_close_matches(str(name), names, n=2, cutoff=0.6)
    return f" (did you mean {' or '.join(repr(c) for c in close)}?)" if close else ""


def joint_id(model: pin.Model, name: str, file: str | None = None) -> int:
    """Index of a movable joint by name.

    Raises:
        InputFileError: no such joint (the message lists the movable joints),
            or a fixed joint of that name (said to exist but be fixed).
    """
    if not model.existJointName(name) or name == "universe":
        names = [n for n in model.names if n != "universe"]
        if name in fixed_joint_names(model):
            raise InputFileError(
                f"joint '{name}' exists but is fixed, not revolute or continuous; movable joints: {names}", file=file
            )
        raise InputFileError(f"no joint named '{name}'{_did_you_mean(name, names)}; joints: {names}", file=file)
    return int(model.getJointId(name))


def frame_id(model: pin.Model, name: str, file: str | None = None) -> int:
    """Index of a frame (link, joint or fixed-joint frame) by name.

    Raises:
        InputFileError: no such frame; the message lists the frames.
    """
    if not model.existFrame(name):
        names = sorted({f.name for f in model.frames if f.name != "universe"})
        raise InputFileError(f"no frame named '{name}'{_did_you_mean(name, names)}; frames: {names}", file=file)
    return int(model.getFrameId(name))


def is_revolute(model: pin.Model, jid: int) -> bool:
    """True for a one-degree-of-freedom revolute joint (bounded or continuous, any axis)."""
    return model.joints[jid].shortname() in _REVOLUTE_SHORTNAMES


def set_joint_angle(model: pin.Model, q: np.ndarray, jid: int, value: float) -> None:
    """Write joint ``jid``'s coordinate into ``q`` in place.

    Revolute (nq = 1) and prismatic joints take ``value`` directly; a
    continuous joint (nq = 2) gets ``(cos value, sin value)``.

    Raises:
        ValueError: a joint with nv != 1.
    """
    j = model.joints[jid]
    if j.nv != 1:
        raise ValueError(f"joint '{model.names[jid]}' has {j.nv} degrees of freedom, not 1")
    if j.nq == 1:
        q[j.idx_q] = value
    elif j.nq == 2:
        q[j.idx_q] = math.cos(value)
        q[j.idx_q + 1] = math.sin(value)
    else:  # pragma: no cover - no such 1-dof joint in Pinocchio
        raise ValueError(f"joint '{model.names[jid]}' has nq = {j.nq}")


def joint_angle(model: pin.Model, q: np.ndarray, jid: int) -> float:
    """Joint coordinate of ``jid`` in ``q``: the angle ``atan2(sin, cos)`` of a continuous joint."""
    j = model.joints[jid]
    if j.nq == 2 and j.nv == 1:
        return math.atan2(q[j.idx_q + 1], q[j.idx_q])
    return float(q[j.idx_q])


def frame_placement(model: pin.Model, data: pin.Data, q: np.ndarray, fid: int) -> pin.SE3:
    """``oMf``: placement of frame ``fid`` in the world at ``q`` (``pin.SE3``, metres)."""
    pin.forwardKinematics(model, data, q)
    return pin.updateFramePlacement(model, data, fid).copy()


def frame_jacobian(
    model: pin.Model, data: pin.Data, q: np.ndarray, fid: int, reference: pin.ReferenceFrame | None = None
) -> np.ndarray:
    """Frame Jacobian ``(6, nv)`` in ``[v; omega]`` order (Pinocchio's ``computeFrameJacobian``).

    Args:
        model: Pinocchio model.
        data: Its data.
        q: ``(nq,)`` configuration.
        fid: Frame id.
        reference: ``pin.WORLD`` (default; spatial twists, eq. 17 up to the
            order of halves), ``pin.LOCAL_WORLD_ALIGNED`` (velocity of the frame
            origin, world axes) or ``pin.LOCAL``.
    """
    ref = pin.WORLD if reference is None else reference
    return np.array(pin.computeFrameJacobian(model, data, q, fid, ref))


class InstrumentModel:
    """Pinocchio model of a theodolite URDF, spoken in our theta and the instrument's unit.

    Attributes:
        model, data: Pinocchio model (metres) and its data.
        vertical, horizontal: joint indices; laser: frame index.
        unit_per_metre: factor from metres to the instrument unit.
    """

    def __init__(
        self,
        model: pin.Model,
        *,
        vertical_joint: str = "vertical",
        horizontal_joint: str = "horizontal",
        laser_frame: str = "laser",
        unit_per_metre: float = 1.0,
        file: str | None = None,
    ) -> None:
        self.model = model
        self.data = model.createData()
        self.vertical = joint_id(model, vertical_joint, file)
        self.horizontal = joint_id(model, horizontal_joint, file)
        self.laser = frame_id(model, laser_frame, file)
        for jid in (self.vertical, self.horizontal):
            if not is_revolute(model, jid):
                raise InputFileError(
                    f"joint '{model.names[jid]}' is {model.joints[jid].shortname()}, not revolute", file=file
                )
        self.unit_per_metre = float(unit_per_metre)

    @classmethod
    def from_theodolite(cls, theo: Instrument) -> InstrumentModel:
        """Generate the instrument's URDF (:func:`ntheo_pin.robot.urdf.instrument_to_urdf`) and load it."""
        return cls(model_from_urdf_text(instrument_to_urdf(theo)), unit_per_metre=1.0 / theo.metres_per_unit)

    @classmethod
    def from_urdf(cls, path: str | os.PathLike, unit: str = "mm", **names: str) -> InstrumentModel:
        """Load a theodolite URDF file; lengths reported in ``unit``."""
        return cls(model_from_urdf_file(path), unit_per_metre=1.0 / UNITS[unit], file=os.fspath(path), **names)

    def q(self, theta: np.ndarray) -> np.ndarray:
        """Pinocchio configuration ``(nq,)`` for ``theta = (theta1, theta2)`` [rad], others neutral."""
        q = pin.neutral(self.model)
        set_joint_angle(self.model, q, self.vertical, float(theta[0]))
        set_joint_angle(self.model, q, self.horizontal, float(theta[1]))
        return q

    def theta(self, q: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`q`: ``(theta1, theta2)`` [rad]."""
        return np.array([joint_angle(self.model, q, self.vertical), joint_angle(self.model, q, self.horizontal)])

    def placement(self, theta: np.ndarray) -> np.ndarray:
        """``T_base_laser`` (4, 4) at theta, translation in the instrument unit."""
        M = frame_placement(self.model, self.data, self.q(theta), self.laser)
        T = np.array(M.homogeneous)
        T[:3, 3] *= self.unit_per_metre
        return T

    def forward(self, theta: np.ndarray, beam: ArrayLike = (1.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
        """Moved laser line from Pinocchio, ``(P, V)`` for ``theta (..., 2)``; ``P`` in the instrument unit.

        ``P = oMf.translation``, ``V = oMf.rotation @ beam`` (eq. 10 computed by Pinocchio).
        """
        th = np.asarray(theta, dtype=float)
        flat = th.reshape(-1, 2)
        P = np.empty((flat.shape[0], 3))
        V = np.empty((flat.shape[0], 3))
        b = np.asarray(beam, dtype=float)
        for i, t in enumerate(flat):
            M = frame_placement(self.model, self.data, self.q(t), self.laser)
            P[i] = M.translation * self.unit_per_metre
            V[i] = M.rotation @ b
        return P.reshape(th.shape[:-1] + (3,)), V.reshape(th.shape[:-1] + (3,))

    def spatial_jacobian(self, theta: np.ndarray) -> np.ndarray:
        """Pinocchio's WORLD frame Jacobian of the laser frame, paper order ``[omega; v]``.

        Columns ordered (vertical, horizontal), v in the instrument unit per rad;
        shape ``(..., 6, 2)``, comparable with eq. 17.
        """
        th = np.asarray(theta, dtype=float)
        flat = th.reshape(-1, 2)
        out = np.empty((flat.shape[0], 6, 2))
        cols = [self.model.joints[j].idx_v for j in (self.vertical, self.horizontal)]
        for i, t in enumerate(flat):
            J = frame_jacobian(self.model, self.data, self.q(t), self.laser)[:, cols]
            J[:3] *= self.unit_per_metre
            out[i] = swap_twist_order(J)
        return out.reshape(th.shape[:-1] + (6, 2))
