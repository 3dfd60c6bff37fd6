"""URDF description of an N-theodolite (skewed revolute joints) and loading it back.

Structure written by :func:`instrument_to_urdf` (lengths in metres whatever
the instrument unit, REP 103)::

    base --vertical (continuous, origin P1, axis V1)--> alidade
         --horizontal (revolute, origin P2, axis V2, limits horizontal_limits)--> telescope
         --laser_joint (fixed, origin PL, rotation with +x = VL)--> laser

Frames: every joint origin has an identity rotation, so each joint frame is
parallel to the base frame at the home pose, sits at the axis point, and the
joint ``<axis>`` is the axis direction itself.  The home pose of the URDF
(all joints 0) is the instrument's theta = 0, so with ``T_base_laser(q)`` the
URDF forward kinematics, ``P = T_base_laser.translation`` and
``V = T_base_laser.rotation[:, 0]`` are the moved laser line of eq. 10.
The ``laser`` frame's y axis is the part of the horizontal axis perpendicular
to the beam, z = x cross y.

The model is built with yourdfpy's dataclasses (``Robot``, ``Link``, ``Joint``,
``Visual``...) and serialised by yourdfpy's writer.  Reading goes through
:func:`parse_urdf_file` (:mod:`ntheo_pin.robot.urdf_read`): lxml without DTDs,
entity expansion or network access (a ``<!DOCTYPE>`` is rejected); only the
direct ``<link>``, ``<joint>`` and ``<material>`` children of ``<robot>`` make
the model (``<transmission>``, ``<gazebo>``, ``<ros2_control>`` are ignored),
built into yourdfpy's public dataclasses with located error messages.
"""

from __future__ import annotations

import math
import os
import re
from typing import TYPE_CHECKING

import numpy as np
from lxml import etree

from ..core.geometry import CENTRE_MAX_SIZES, axes_centre
from ..core.instrument import Instrument
from ..core.units import UNITS
from ..errors import InputFileError, InstrumentError
from ..files.atomic import atomic_write_text
from ..lazy import lazy_module
from .urdf_read import parse_urdf_bytes, read_urdf_bytes

if TYPE_CHECKING:
    import yourdfpy

#: yourdfpy (imports trimesh, about a second), loaded when a URDF is first built or read.
yourdfpy = lazy_module("yourdfpy")

__all__ = [
    "BEAM_AXES",
    "instrument_dict_from_urdf",
    "instrument_from_urdf",
    "instrument_robot",
    "instrument_to_urdf",
    "laser_rotation",
    "link_poses",
    "parse_urdf_file",
    "parse_urdf_text",
]

#: Unit vectors of the ``beam_axis`` / ``--axis`` names, in the frame that carries the ray.
BEAM_AXES = {
    "x": np.array([1.0, 0.0, 0.0]),
    "y": np.array([0.0, 1.0, 0.0]),
    "z": np.array([0.0, 0.0, 1.0]),
    "-x": np.array([-1.0, 0.0, 0.0]),
    "-y": np.array([0.0, -1.0, 0.0]),
    "-z": np.array([0.0, 0.0, -1.0]),
}

#: Joint limits written for the revolute joint besides position: effort [N m], velocity [rad/s].
EFFORT = 10.0
VELOCITY = 1.0

_REVOLUTE = ("revolute", "continuous")


# ----------------------------------------------------------------------------- writing
def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _frame_z(z: np.ndarray, hint: np.ndarray) -> np.ndarray:
    """Rotation (3, 3) whose z column is unit ``z`` and whose x column is ``hint`` made perpendicular."""
    z = _unit(z)
    x = hint - z * float(z @ hint)
    if np.linalg.norm(x) < 1e-6:
        x = np.eye(3)[int(np.argmin(np.abs(z)))]
        x = x - z * float(z @ x)
    x = _unit(x)
    return np.column_stack([x, np.cross(z, x), z])


def _pose(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return T


def laser_rotation(theo: Instrument) -> np.ndarray:
    """Rotation ``R_base_laser`` (3, 3) of the laser frame: x = VL, y = V2 made perpendicular to VL."""
    x = theo.laser.direction
    w2 = theo.horizontal.direction
    y = w2 - x * float(x @ w2)
    y = _unit(y)  # non-zero: the instrument rejects a laser parallel to the horizontal axis
    return np.column_stack([x, y, np.cross(x, y)])


def instrument_robot(theo: Instrument) -> yourdfpy.Robot:
    # long: the four links, their joints and visuals, in the order of the URDF
    """The URDF model of an instrument as a ``yourdfpy.Robot`` (structure in the module docstring).

    Lengths are converted to metres (``theo.metres_per_unit``).  Visuals, named
    ``base_cylinder``, ``alidade_yoke``, ``telescope_tube`` and ``laser_aperture``,
    are sized from ``L = max(2 theo.size, 50 mm)`` and placed about the
    instrument centre of :func:`ntheo_pin.core.geometry.axes_centre` (finite for any
    valid instrument, including nearly parallel vertical/horizontal axes).

    Returns:
        ``yourdfpy.Robot`` named after the instrument.
    """
    m = theo.metres_per_unit
    w1, p1 = theo.vertical.direction, theo.vertical.point * m
    w2, p2 = theo.horizontal.direction, theo.horizontal.point * m
    vl, pl = theo.laser.direction, theo.laser.point * m
    L = max(2.0 * theo.size * m, 0.05)  # visual scale [m]
    # point of the horizontal axis nearest to the vertical axis (instrument centre) [m];
    # cancellation-free, and kept near the instrument for nearly parallel axes
    centre = axes_centre(w1, p1, w2, p2, max_offset=CENTRE_MAX_SIZES * theo.size * m)

    def material(name: str, rgba):
        return yourdfpy.Material(name=name, color=yourdfpy.Color(rgba=np.array(rgba, dtype=float)))

    R_up = _frame_z(w1, w2)  # z = vertical axis, x ~ horizontal axis
    base = yourdfpy.Link(
        name="base",
        visuals=[
            yourdfpy.Visual(
                name="base_cylinder",
                origin=_pose(R_up, centre - w1 * (0.75 * L)),
                geometry=yourdfpy.Geometry(cylinder=yourdfpy.Cylinder(radius=0.5 * L, length=0.2 * L)),
                material=material("base_grey", [0.35, 0.35, 0.38, 1.0]),
            )
        ],
    )
    alidade = yourdfpy.Link(
        name="alidade",
        visuals=[
            yourdfpy.Visual(
                name="alidade_yoke",
                origin=_pose(R_up, centre - w1 * (0.45 * L) - p1),
                geometry=yourdfpy.Geometry(box=yourdfpy.Box(size=np.array([1.2 * L, 0.35 * L, 0.4 * L]))),
                material=material("alidade_blue", [0.2, 0.35, 0.7, 1.0]),
            )
        ],
    )
    telescope = yourdfpy.Link(
        name="telescope",
        visuals=[
            yourdfpy.Visual(
                name="telescope_tube",
                origin=_pose(_frame_z(vl, w2), pl + vl * (0.2 * L) - p2),
                geometry=yourdfpy.Geometry(cylinder=yourdfpy.Cylinder(radius=0.15 * L, length=0.7 * L)),
                material=material("telescope_white", [0.9, 0.9, 0.9, 1.0]),
            )
        ],
    )
    laser = yourdfpy.Link(
        name="laser",
        visuals=[
            yourdfpy.Visual(
                name="laser_aperture",
                origin=np.eye(4),
                geometry=yourdfpy.Geometry(sphere=yourdfpy.Sphere(radius=0.04 * L)),
                material=material("laser_red", [0.9, 0.05, 0.05, 1.0]),
            )
        ],
    )

    lo, hi = theo.horizontal_limits
    joints = [
        yourdfpy.Joint(
            name="vertical",
            type="continuous",
            parent="base",
            child="alidade",
            origin=_pose(np.eye(3), p1),
            axis=w1.copy(),
        ),
        yourdfpy.Joint(
            name="horizontal",
            type="revolute",
            parent="alidade",
            child="telescope",
            origin=_pose(np.eye(3), p2 - p1),
            axis=w2.copy(),
            limit=yourdfpy.Limit(effort=EFFORT, velocity=VELOCITY, lower=float(lo), upper=float(hi)),
        ),
        yourdfpy.Joint(
            name="laser_joint",
            type="fixed",
            parent="telescope",
            child="laser",
            origin=_pose(laser_rotation(theo), pl - p2),
        ),
    ]
    return yourdfpy.Robot(name=theo.name, links=[base, alidade, telescope, laser], joints=joints)


def instrument_to_urdf(theo: Instrument, path: str | os.PathLike | None = None) -> str:
    """URDF text of an instrument, written by yourdfpy; saved atomically to ``path`` if given.

    The text is deterministic (floats as shortest round-trip text), so a
    regenerated file can be compared byte for byte with a checked-in one.

    Args:
        theo: Instrument (any unit; the URDF is in metres).
        path: Optional output file.

    Returns:
        The URDF document (UTF-8 text with XML declaration).
    """
    model = yourdfpy.URDF(robot=instrument_robot(theo), build_scene_graph=False, load_meshes=False)
    tree = model.write_xml()
    root = tree.getroot()
    safe_name = theo.name.replace("--", "- -").rstrip("-")  # "--" may not appear in a comment
    root.insert(
        0,
        etree.Comment(
            f" N-theodolite '{safe_name}' generated by ntheo_pin (ntheo urdf); lengths in metres. "
            "Home pose (all joints 0) = theta 0; laser frame +x = beam. "
        ),
    )
    text = etree.tostring(tree, pretty_print=True, xml_declaration=True, encoding="UTF-8").decode("utf-8")
    if path is not None:
        atomic_write_text(path, text)
    return text


# ----------------------------------------------------------------------------- reading
def parse_urdf_file(path: str | os.PathLike) -> yourdfpy.Robot:
    """Parse a URDF file securely into a ``yourdfpy.Robot`` (:mod:`ntheo_pin.robot.urdf_read`).

    Raises:
        InputFileError: not found, a directory or device, too large, invalid
            XML (with line), DOCTYPE, or a located model problem (unknown link,
            cycle, zero axis, ...).
    """
    path = os.fspath(path)
    return parse_urdf_bytes(read_urdf_bytes(path), path)


def parse_urdf_text(text: str | bytes, file: str | None = None) -> yourdfpy.Robot:
    """Parse URDF text securely into a ``yourdfpy.Robot`` (as :func:`parse_urdf_file`).

    Bytes are parsed with their declared encoding; text has its XML declaration
    removed (it is already decoded) and is parsed as UTF-8.
    """
    if isinstance(text, str):
        text = re.sub(r"^\s*<\?xml[^>]*\?>", "", text, count=1).encode("utf-8")
    return parse_urdf_bytes(text, file)


def link_poses(robot: yourdfpy.Robot, file: str | None = None) -> tuple[dict, dict, str]:
    """Poses of all links and joint frames at the zero configuration, in the root link's frame.

    ``T_root_link = prod(origin_j)`` along the tree (every joint at q = 0, so
    its motion is the identity).  Lengths as in the URDF (metres).

    Returns:
        ``(links: name -> (4, 4), joints: name -> (4, 4) joint frame, root link name)``.

    Raises:
        InputFileError: unknown parent/child link, a link with two parents, no
            single root, or a cycle.
    """
    names = [ln.name for ln in robot.links]
    known = set(names)
    parent_joint: dict = {}
    for j in robot.joints:
        for end in (j.parent, j.child):
            if end not in known:
                raise InputFileError(f"joint '{j.name}' refers to unknown link '{end}'", file=file)
        if j.child in parent_joint:
            raise InputFileError(
                f"link '{j.child}' is the child of two joints ('{parent_joint[j.child].name}', '{j.name}')", file=file
            )
        parent_joint[j.child] = j
    roots = [n for n in names if n not in parent_joint]
    if len(roots) != 1:
        raise InputFileError(f"the URDF must have exactly one root link, found {roots}", file=file)
    links: dict = {roots[0]: np.eye(4)}
    joints: dict = {}

    def pose(link: str, depth: int = 0) -> np.ndarray:
        if link in links:
            return links[link]
        if depth > len(names):
            raise InputFileError(f"kinematic loop through link '{link}'", file=file)
        j = parent_joint[link]
        T = pose(j.parent, depth + 1) @ (np.eye(4) if j.origin is None else j.origin)
        joints[j.name] = T
        links[link] = T
        return T

    for n in names:
        pose(n)
    return links, joints, roots[0]


def _ancestor_joints(robot, link: str) -> list[str]:
    """Names of the joints from the root down to ``link`` (root first)."""
    by_child = {j.child: j for j in robot.joints}
    out = []
    while link in by_child:
        j = by_child[link]
        out.append(j.name)
        link = j.parent
    return out[::-1]


def instrument_from_urdf(
    path: str | os.PathLike,
    vertical_joint: str = "vertical",
    horizontal_joint: str = "horizontal",
    laser_frame: str = "laser",
    beam_axis: str = "x",
    unit: str = "mm",
) -> Instrument:
    """Recover the three axis lines of an instrument from a URDF (:func:`instrument_dict_from_urdf`).

    Returns:
        :class:`~ntheo_pin.core.instrument.Instrument` named after the robot.

    Raises:
        InputFileError, InstrumentError: as :func:`instrument_dict_from_urdf`, or
            the recovered lines are not a valid instrument (e.g. parallel axes).
    """
    path = os.fspath(path)
    return Instrument.from_dict(
        instrument_dict_from_urdf(path, vertical_joint, horizontal_joint, laser_frame, beam_axis, unit), file=path
    )


def instrument_dict_from_urdf(
    path: str | os.PathLike,
    vertical_joint: str = "vertical",
    horizontal_joint: str = "horizontal",
    laser_frame: str = "laser",
    beam_axis: str = "x",
    unit: str = "mm",
) -> dict:
    """Recover the three axis lines of an instrument from a URDF, as instrument JSON data.

    At the zero configuration, in the root link's frame: joint frame ``T_j``
    gives the rotation axis line ``(R_j axis_j / |axis_j|, t_j)``; the laser
    frame (a link or a joint name) gives ``(R_L e_beam, t_L)``.  Points are
    converted from metres to ``unit``; ``horizontal_limits`` come from the
    horizontal joint's ``<limit>`` when it is ``revolute``.

    Args:
        path: URDF file.
        vertical_joint, horizontal_joint: Joint names (revolute or continuous).
        laser_frame: Link (or joint) whose frame carries the beam.
        beam_axis: ``x``, ``y``, ``z``, ``-x``, ``-y`` or ``-z`` of that frame.
        unit: Unit of the returned instrument (``"mm"`` or ``"m"``).

    Returns:
        The instrument as a dict in the JSON format of
        :class:`~ntheo_pin.core.instrument.Instrument` (to be validated by ``from_dict``).

    Raises:
        InputFileError: unreadable or malformed URDF, unknown joint or frame
            (the existing ones are listed), a joint that is not revolute, a
            joint order that does not carry the beam.
        InstrumentError: bad ``unit`` / ``beam_axis``.
    """
    path = os.fspath(path)
    if unit not in UNITS:
        raise InstrumentError(f"unknown unit {unit!r}; use one of {sorted(UNITS)}", field="unit")
    if beam_axis not in BEAM_AXES:
        raise InstrumentError(f"unknown beam axis {beam_axis!r}; use one of {sorted(BEAM_AXES)}", field="beam_axis")
    robot = parse_urdf_file(path)
    links, jposes, _root = link_poses(robot, file=path)
    jmap = {j.name: j for j in robot.joints}
    lines = []
    for name in (vertical_joint, horizontal_joint):
        if name not in jmap:
            raise InputFileError(f"no joint named '{name}'; joints: {sorted(jmap)}", file=path)
        j = jmap[name]
        if j.type not in _REVOLUTE:
            raise InputFileError(f"joint '{name}' is of type '{j.type}', not revolute or continuous", file=path)
        axis = np.array([1.0, 0.0, 0.0]) if j.axis is None else np.asarray(j.axis, dtype=float)
        n = float(np.linalg.norm(axis))
        if not (n > 0 and math.isfinite(n)):
            raise InputFileError(f"joint '{name}' has a zero or invalid <axis>", file=path)
        T = jposes[name]
        lines.append((T[:3, :3] @ (axis / n), T[:3, 3]))
    if laser_frame in links:
        TL, laser_link = links[laser_frame], laser_frame
    elif laser_frame in jposes:
        TL, laser_link = jposes[laser_frame], jmap[laser_frame].child
    else:
        raise InputFileError(f"no link or joint named '{laser_frame}'; links: {sorted(links)}", file=path)
    chain = _ancestor_joints(robot, laser_link)
    if (
        vertical_joint not in chain
        or horizontal_joint not in chain
        or chain.index(vertical_joint) > chain.index(horizontal_joint)
    ):
        raise InputFileError(
            f"the chain root -> '{laser_frame}' is {chain}: it must pass through "
            f"'{vertical_joint}' and then '{horizontal_joint}'",
            file=path,
        )
    limits = [-math.pi, math.pi]
    hj = jmap[horizontal_joint]
    if hj.type == "revolute" and hj.limit is not None and hj.limit.lower is not None and hj.limit.upper is not None:
        limits = [float(hj.limit.lower), float(hj.limit.upper)]
    f = 1.0 / UNITS[unit]
    data = {
        "name": robot.name,
        "unit": unit,
        "vertical_axis": {"direction": [float(x) for x in lines[0][0]], "point": [float(x) * f for x in lines[0][1]]},
        "horizontal_axis": {"direction": [float(x) for x in lines[1][0]], "point": [float(x) * f for x in lines[1][1]]},
        "laser_axis": {
            "direction": [float(x) for x in TL[:3, :3] @ BEAM_AXES[beam_axis]],
            "point": [float(x) * f for x in TL[:3, 3]],
        },
    }
    if limits != [-math.pi, math.pi]:
        data["horizontal_limits"] = limits
    return data
