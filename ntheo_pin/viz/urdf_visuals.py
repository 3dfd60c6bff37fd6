"""URDF visual geometry for the meshcat view: boxes, cylinders and spheres at Pinocchio's placements."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import TYPE_CHECKING

import meshcat.geometry as g
import numpy as np
import pinocchio as pin

from ..errors import InputFileError
from ..robot.urdf import parse_urdf_file
from .scene import COLOURS

if TYPE_CHECKING:
    import yourdfpy

    from ..robot.chain import ChainAimer

__all__ = ["UrdfVisual", "urdf_visuals", "visual_geometry", "visual_extent", "rgba_colour"]


@dataclass(frozen=True)
class UrdfVisual:
    """One visual primitive of a URDF at the chain's home configuration.

    Attributes:
        name: ``"<link>/<visual name or index>"``.
        kind: ``"box"``, ``"cylinder"`` or ``"sphere"``.
        size: box ``(x, y, z)`` edge lengths, cylinder ``(length, radius)``,
            sphere ``(radius,)`` [m].
        part: ``"base"`` (fixed), ``"alidade"`` (moved by the pan joint only) or
            ``"telescope"`` (moved by pan and tilt).
        home: (4, 4) placement of the visual (URDF convention: cylinder along
            its local z) in the URDF root frame at ``q_home`` [m].
        colour: 0xRRGGBB (the URDF material's rgba, else ``COLOURS["body"]``).
    """

    name: str
    kind: str
    size: tuple
    part: str
    home: np.ndarray
    colour: int


def rgba_colour(material: yourdfpy.Material | None, named: dict) -> int:
    """0xRRGGBB of a yourdfpy material (inline colour, else the robot's named one)."""
    for m in (material, named.get(getattr(material, "name", None))):
        rgba = getattr(getattr(m, "color", None), "rgba", None)
        if rgba is not None and len(rgba) >= 3 and np.all(np.isfinite(rgba[:3])):
            r, gr, b = (int(round(255 * min(max(float(c), 0.0), 1.0))) for c in rgba[:3])
            return (r << 16) | (gr << 8) | b
    return COLOURS["body"]


def urdf_visuals(chain: ChainAimer, path: str | os.PathLike) -> tuple[list[UrdfVisual], list[str]]:
    """The box, cylinder and sphere visuals of a URDF, placed at the chain's home configuration.

    The URDF is parsed by the secure parser (:func:`ntheo_pin.robot.urdf.parse_urdf_file`:
    no entities, no network, no DOCTYPE) for the ``<visual>`` elements; each
    visual's placement is Pinocchio's frame placement of its link at
    ``chain.q_home`` times the visual's ``<origin>``.  A link moved by the tilt
    joint is carried by ``g1 g2``, one moved by the pan joint only by ``g1``
    (eqs. 6-9, twists of ``chain.lines``), any other is fixed, so that at
    angles theta the world placement is ``g1(theta1) [g2(theta2)] home``.

    Args:
        chain: :class:`ntheo_pin.robot.chain.ChainAimer` built from ``path``.
        path: The URDF file.

    Returns:
        ``(visuals, notes)``; notes name the skipped mesh visuals.

    Raises:
        InputFileError: unreadable or unsafe URDF; a visual's link missing from
            the Pinocchio model.
    """
    path = os.fspath(path)
    robot = parse_urdf_file(path)
    model, data = chain.model, chain.model.createData()
    pin.framesForwardKinematics(model, data, chain.q_home)
    pan, tilt = chain.joint_ids
    named = {m.name: m for m in (robot.materials or [])}
    out: list[UrdfVisual] = []
    notes: list[str] = []
    for link in robot.links:
        for k, vis in enumerate(link.visuals or []):
            label = f"{link.name}/{vis.name or k}"
            geo = vis.geometry
            if geo is None:
                continue
            if geo.box is not None:
                kind, size = "box", tuple(float(x) for x in geo.box.size)
            elif geo.cylinder is not None:
                kind, size = "cylinder", (float(geo.cylinder.length), float(geo.cylinder.radius))
            elif geo.sphere is not None:
                kind, size = "sphere", (float(geo.sphere.radius),)
            else:
                notes.append(f"visual {label}: mesh not drawn (boxes, cylinders and spheres only)")
                continue
            if not (all(math.isfinite(x) and x > 0 for x in size)):
                raise InputFileError(f"visual {label}: {kind} size {size} must be positive", file=path)
            if not model.existFrame(link.name, pin.FrameType.BODY):
                raise InputFileError(f"visual {label}: link not in the Pinocchio model", file=path)
            fid = model.getFrameId(link.name, pin.FrameType.BODY)
            fr = model.frames[fid]
            joint = fr.parentJoint if hasattr(fr, "parentJoint") else fr.parent
            supports = list(model.supports[joint])
            part = "telescope" if tilt in supports else "alidade" if pan in supports else "base"
            origin = np.eye(4) if vis.origin is None else np.asarray(vis.origin, dtype=float)
            home = np.asarray(data.oMf[fid].homogeneous) @ origin
            out.append(UrdfVisual(label, kind, size, part, home, rgba_colour(vis.material, named)))
    return out, notes


def visual_geometry(v: UrdfVisual) -> g.Geometry:
    """Meshcat geometry of a URDF visual primitive (sizes in metres)."""
    if v.kind == "box":
        return g.Box(list(v.size))
    if v.kind == "cylinder":
        return g.Cylinder(v.size[0], radius=v.size[1])
    return g.Sphere(v.size[0])


def visual_extent(v: UrdfVisual) -> np.ndarray:
    """(6, 3) points bounding a visual at home: its centre +- its bounding radius along x, y, z."""
    if v.kind == "box":
        r = 0.5 * float(np.linalg.norm(v.size))
    elif v.kind == "cylinder":
        r = math.hypot(0.5 * v.size[0], v.size[1])
    else:
        r = v.size[0]
    return v.home[:3, 3] + r * np.concatenate([np.eye(3), -np.eye(3)])
