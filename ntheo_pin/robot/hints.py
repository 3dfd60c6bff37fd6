"""Chain refusals in robot words: which joint, which frame and axis, what is wrong, what to try.

:class:`~ntheo_pin.robot.chain.ChainAimer` refuses a pan-tilt choice that
cannot aim; this module writes those messages.  Each names the joints, the
frame and its axis, says what goes wrong in those words ("joint 'j7' turns
frame 'link_7' about its own z axis: the beam does not move") and suggests
a fix found on the model itself: two revolute joints that move the frame,
nearest the frame first, whose axes are at least :data:`GOOD_ANGLE` apart
and at least :data:`GOOD_ANGLE` from the beam at the given posture.

Optical frames (a name containing ``optical``) follow REP 103: z forward,
x right, y down; another ``--axis`` on them gets a hint (an error when the
pair cannot aim, a :class:`ChainWarning` when it can: it aims a side axis).
A beam within :data:`NEAR_TILT_DEG` of the tilt axis is a warning too.

Everything here reads the model (Pinocchio's forward kinematics at the given
``q``) and returns text; nothing raises except the caller.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from .model import is_revolute

if TYPE_CHECKING:
    from ..core.types import ArrayLike

__all__ = [
    "ChainWarning",
    "GOOD_ANGLE",
    "NEAR_TILT_DEG",
    "is_optical",
    "frame_joints",
    "suggest_pairs",
    "beam_along_tilt",
    "parallel_axes",
    "not_moved",
    "wrong_order",
    "not_revolute",
    "same_joint",
    "not_theodolite",
    "q_shape_hint",
    "warn_chain",
    "pair_text",
    "plural",
]

#: Smallest angle [rad] between the suggested joints' axes, and between the beam and the tilt axis.
GOOD_ANGLE = math.radians(10.0)
#: A beam this close [deg] to the tilt axis aims badly (the angles lose digits near it): a warning.
NEAR_TILT_DEG = 10.0
_REP103 = "REP 103: an optical frame looks along z, x right, y down"


class ChainWarning(UserWarning):
    """A pan-tilt choice that aims, but probably not as meant (an optical frame's side axis, ...)."""


def is_optical(frame: str) -> bool:
    """True for a frame name containing ``optical`` (a REP 103 camera frame)."""
    return "optical" in frame.lower()


# ----------------------------------------------------------------------------- model reading
def _revolute(model, j: int) -> bool:
    return is_revolute(model, j)


def _frame_joint(model, fid: int) -> int:
    fr = model.frames[fid]
    return int(fr.parentJoint if hasattr(fr, "parentJoint") else fr.parent)


def frame_joints(model: pin.Model, fid: int) -> list[str]:
    """Names of the revolute joints that move frame ``fid``, root first."""
    return [model.names[j] for j in model.supports[_frame_joint(model, fid)] if j > 0 and _revolute(model, j)]


def _axes(model, q) -> tuple[pin.Data, dict]:
    """Pinocchio data at ``q`` and each revolute joint's world axis direction (3,)."""
    data = model.createData()
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    axes = {}
    for j in range(1, model.njoints):
        if _revolute(model, j):
            a = np.array(pin.getJointJacobian(model, data, j, pin.WORLD)[3:, model.joints[j].idx_v])
            n = float(np.linalg.norm(a))
            if n > 0:
                axes[j] = a / n
    return data, axes


def _angle(a, b) -> float:
    """Angle [rad] between the lines along a and b (0 .. pi/2)."""
    return math.atan2(float(np.linalg.norm(np.cross(a, b))), abs(float(a @ b)))


def suggest_pairs(
    model: pin.Model, fid: int, beam: ArrayLike, q: np.ndarray | None = None, limit: int = 2
) -> list[tuple[str, str]]:
    """Up to ``limit`` (pan, tilt) pairs that aim the beam of frame ``fid`` well at ``q``.

    Pairs of revolute joints moving the frame, the tilt nearest the frame
    first, the pan the next joint up the tree first; kept when the axes are at
    least :data:`GOOD_ANGLE` apart and the beam at least :data:`GOOD_ANGLE`
    from the tilt axis (``beam (3,)`` in the frame; ``q`` default neutral).
    """
    q = pin.neutral(model) if q is None else q
    data, axes = _axes(model, q)
    V = np.array(data.oMf[fid].rotation) @ np.asarray(beam, dtype=float)
    chain = [j for j in model.supports[_frame_joint(model, fid)] if j in axes]
    out = []
    for ti in range(len(chain) - 1, 0, -1):
        t = chain[ti]
        if _angle(axes[t], V) < GOOD_ANGLE:
            continue
        for pi_ in range(ti - 1, -1, -1):
            p = chain[pi_]
            if _angle(axes[p], axes[t]) >= GOOD_ANGLE:
                out.append((model.names[p], model.names[t]))
                break
        if len(out) >= limit:
            break
    return out


def plural(n: int, word: str) -> str:
    """``"1 joint"``, ``"2 joints"``."""
    return f"{n} {word}" if n == 1 else f"{n} {word}s"


def pair_text(pairs: list[tuple[str, str]], lead: str = "e.g.") -> str:
    """``"e.g. --joints a b (or c d)"`` of suggested pairs, or "" without any."""
    if not pairs:
        return ""
    first = f"{lead} --joints {pairs[0][0]} {pairs[0][1]}"
    rest = "".join(f" (or {p} {t})" for p, t in pairs[1:])
    return first + rest


# ----------------------------------------------------------------------------- the refusals
def _optical_fix(frame: str, axis: str) -> str:
    if is_optical(frame) and axis != "z":
        return f"; '{frame}' is an optical frame ({_REP103}): use --axis z"
    return ""


def beam_along_tilt(
    model: pin.Model,
    joints: Sequence[str],
    fid: int,
    frame: str,
    axis: str,
    beam: ArrayLike,
    q: np.ndarray | None = None,
) -> str:
    """The beam lies along the tilt axis: turning the tilt joint does not move it."""
    tilt = joints[1]
    msg = (
        f"joint '{tilt}' turns frame '{frame}' about its own {axis.lstrip('-')} axis "
        f"(--axis {axis}, the beam): the beam does not move when '{tilt}' turns, so "
        f"joints '{joints[0]}', '{tilt}' cannot aim it"
    )
    fix = _optical_fix(frame, axis)
    if fix:
        return msg + fix
    names = frame_joints(model, fid)
    pairs = suggest_pairs(model, fid, beam, q)
    if names and names[-1] == tilt and pairs:
        return msg + f"; choose the two joints before it, {pair_text(pairs)}, or another --axis"
    hint = pair_text(pairs)
    return msg + (f"; choose other joints, {hint}, or another --axis" if hint else "; choose another --axis")


def parallel_axes(
    model: pin.Model,
    joints: Sequence[str],
    fid: int,
    frame: str,
    axis: str,
    beam: ArrayLike,
    gap: float | None = None,
    q: np.ndarray | None = None,
) -> str:
    """The pan and tilt axes are parallel: the beam sweeps one plane only."""
    at = f" ({gap:.3g} rad from parallel at this posture)" if gap is not None else ""
    msg = (
        f"joints '{joints[0]}' and '{joints[1]}' turn about parallel axes{at}: together "
        f"they swing the beam of frame '{frame}' (--axis {axis}) in one plane only and cannot "
        "aim it at points off that plane"
    )
    hint = pair_text(suggest_pairs(model, fid, beam, q))
    return msg + (f"; choose two joints whose axes cross, {hint}" if hint else "; choose two joints whose axes cross")


def not_moved(model: pin.Model, joints: Sequence[str], fid: int, frame: str, beam: ArrayLike) -> str:
    """The frame is not below the tilt joint."""
    names = frame_joints(model, fid)
    msg = (
        f"frame '{frame}' is not moved by joint '{joints[1]}': '{joints[1]}' is not between "
        f"the root and '{frame}' (the revolute joints that move it, root first: {names})"
    )
    hint = pair_text(suggest_pairs(model, fid, beam))
    return msg + (f"; {hint}" if hint else "; choose a frame below the tilt joint")


def wrong_order(
    model: pin.Model, joints: Sequence[str], jids: Sequence[int], fid: int, frame: str, beam: ArrayLike
) -> str:
    """The pan joint does not carry the tilt joint: swapped, or on different branches."""
    pan, tilt = joints
    if jids[1] in list(model.supports[jids[0]]):
        return (
            f"joint '{pan}' (pan) is further from the root than '{tilt}' (tilt): '{tilt}' "
            f"carries '{pan}'; give the joint nearer the root first: --joints {tilt} {pan}"
        )
    names = frame_joints(model, fid)
    msg = (
        f"joint '{pan}' (pan) does not carry joint '{tilt}' (tilt): they lie on different "
        f"branches of the tree; the revolute joints that move frame '{frame}', root first: "
        f"{names}"
    )
    hint = pair_text(suggest_pairs(model, fid, beam))
    return msg + (f"; {hint}" if hint else "")


def not_revolute(model: pin.Model, name: str, jid: int, fid: int, frame: str, beam: ArrayLike) -> str:
    """A head joint that does not turn (prismatic, planar, free-flyer, ...)."""
    short = model.joints[jid].shortname().replace("JointModel", "")
    kinds = {
        "FreeFlyer": "free-flyer",
        "Planar": "planar",
        "Spherical": "spherical",
        "Mimic": "mimic",
        "Composite": "composite",
    }
    kind = kinds.get(short, "prismatic" if short.startswith("P") else short)
    kind += f" ({short})" if kind != short else ""
    msg = (
        f"joint '{name}' is a {kind} joint, not a revolute (or continuous) one: it does not "
        f"turn the beam; the revolute joints that move frame '{frame}', root first: "
        f"{frame_joints(model, fid)}"
    )
    hint = pair_text(suggest_pairs(model, fid, beam))
    return msg + (f"; {hint}" if hint else "")


def same_joint(model: pin.Model, name: str, fid: int, frame: str, beam: ArrayLike) -> str:
    """Pan and tilt given as one joint."""
    hint = pair_text(suggest_pairs(model, fid, beam))
    return f"pan and tilt are the same joint '{name}': two different joints are needed" + (f", {hint}" if hint else "")


def not_theodolite(joints: Sequence[str], frame: str, dp: float, dv: float) -> str:
    """The POE of the three lines disagrees with Pinocchio: something else moves with the head."""
    return (
        f"turning joints '{joints[0]}', '{joints[1]}' does not move frame '{frame}' as two "
        f"fixed revolute axes would (the lines' POE differs from Pinocchio's forward "
        f"kinematics by {dp:.3g} (relative) and {dv:.3g}): another joint moves with the "
        "head (a mimic joint of a head joint?); this chain is not an N-theodolite"
    )


def q_shape_hint(model: pin.Model, n: int) -> str:
    """What to add to "q must have shape (nq,)" for a model with mimic joints ("" without)."""
    mimic = [model.names[j] for j in range(1, model.njoints) if "Mimic" in model.joints[j].shortname()]
    if not mimic:
        return ""
    return (
        f"; this model has {plural(len(mimic), 'mimic joint')} (e.g. '{mimic[0]}') that follow other "
        "joints and have no entry in q: a q of the model with independent mimic joints is "
        "longer (ChainAimer.from_urdf picks the model from the length of q0)"
    )


def warn_chain(joints: Sequence[str], frame: str, axis: str, tilt_axis: np.ndarray, V: np.ndarray) -> None:
    """:class:`ChainWarning` for a choice that aims but likely not as meant (once per message).

    An optical frame aimed along another axis than z; a beam ``V (3,)`` within
    :data:`NEAR_TILT_DEG` of the tilt axis ``tilt_axis (3,)`` (both in one frame; the
    angle between them does not change as the head turns).  Takes the chain's lines
    rather than the model, so that no full-model Pinocchio data is made (its size
    grows as nv**3).
    """
    ang = math.degrees(_angle(np.asarray(tilt_axis, dtype=float), np.asarray(V, dtype=float)))
    if ang < NEAR_TILT_DEG:
        warnings.warn(
            ChainWarning(
                f"the beam of frame '{frame}' (--axis {axis}) is {ang:.3g} deg from the axis of "
                f"joint '{joints[1]}' (tilt): the tilt hardly moves it and the angles lose "
                "digits near that axis" + (_optical_fix(frame, axis) or "; choose another --axis or other joints")
            ),
            stacklevel=3,
        )
        return
    if is_optical(frame) and axis != "z":
        warnings.warn(
            ChainWarning(
                f"frame '{frame}' is an optical frame ({_REP103}): --axis {axis} aims a side axis of "
                "the camera, not where it looks; use --axis z"
            ),
            stacklevel=3,
        )
