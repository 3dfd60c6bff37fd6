"""Reading URDF files securely into yourdfpy's public dataclasses.

What is read, and how:

* **Bytes first.**  The file is read as bytes by the files layer (the limit of
  small inputs, at most :data:`MAX_URDF_BYTES`; a directory, a device or a
  missing file each get their own message) and
  parsed by lxml, which honours the XML declaration's encoding (a correctly
  declared ISO-8859-1 file is read as such).  :func:`urdf_document` also
  returns the decoded text for Pinocchio, so both see the same characters.
* **Secure.**  lxml with ``resolve_entities=False``, ``no_network=True``,
  ``load_dtd=False``, ``huge_tree=False``; a document with a ``<!DOCTYPE>`` is refused.
* **Only the model.**  The direct ``<link>`` and ``<joint>`` children of
  ``<robot>`` make the model, plus its direct ``<material>`` children (the
  colour table visuals refer to by name).  ``<transmission>``, ``<gazebo>``,
  ``<ros2_control>`` and everything nested in them are ignored, so a
  ``<joint>`` inside a ``<transmission>`` is not a joint.  Mesh file names
  (``package://``, ``file://``, relative) are kept as written; mimic joints
  are read (a mimic of an unknown joint is kept as an independent joint, as
  Pinocchio does).
* **Located messages.**  Every problem is an
  :class:`~ntheo_pin.errors.InputFileError` naming the file, the line of the
  element (``sourceline``), the element path and the attribute: a link a joint
  refers to that does not exist, a cycle (with the link names, attached to the
  tree or detached from it), two parents, no single root, a zero-length axis,
  a malformed number list, duplicate names.

The result is built from yourdfpy's public classes (``Robot``, ``Link``,
``Joint``, ``Visual``, ``Collision``, ``Inertial``, ``Geometry``, ``Box``,
``Cylinder``, ``Sphere``, ``Mesh``, ``Material``, ``Color``, ``Texture``,
``Limit``, ``Mimic``, ``Dynamics``, ``Calibration``, ``SafetyController``);
yourdfpy's private parser is never called.  Origins are 4x4 matrices in the
URDF convention (rpy: roll about x, then pitch about y, then yaw about z, all
fixed axes); a joint without ``<origin>`` has the identity.
"""

from __future__ import annotations

import importlib.metadata
import math
import os
import re
from collections.abc import Iterable
from typing import TYPE_CHECKING, NoReturn, TypeAlias

import numpy as np
from lxml import etree

from ..errors import InputFileError
from ..files.inputs import max_input_bytes, read_input_bytes
from ..lazy import lazy_module
from .packages import missing_package_hint, package_file
from .xacro import expand_xacro, is_xacro

if TYPE_CHECKING:  # yourdfpy imports trimesh (about a second): loaded lazily below
    import yourdfpy

#: A parsed XML element (lxml's element class, spelled as an attribute: no private import).
Element: TypeAlias = etree._Element

__all__ = [
    "MAX_URDF_BYTES",
    "MAX_URDF_LINKS",
    "MAX_URDF_DEPTH",
    "JOINT_TYPES",
    "read_urdf_bytes",
    "parse_urdf_bytes",
    "urdf_document",
    "resolve_mesh_filename",
    "example_robot_data_share",
    "resolve_urdf_path",
    "read_robot_file",
]

#: Largest URDF file read [bytes]; the largest of example-robot-data is under 1 MB.
MAX_URDF_BYTES = 128 * 1024 * 1024
JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
#: Joint types whose ``<axis>`` must have a non-zero length.
AXIS_TYPES = ("revolute", "continuous", "prismatic", "planar")

#: yourdfpy (imports trimesh, about a second): loaded when a URDF is first read.
y = lazy_module("yourdfpy")


# ----------------------------------------------------------------------------- helpers
def describe(el: Element) -> str:
    """``<joint name='x'>`` style description of an element (for messages)."""
    name = el.get("name")
    return f"<{el.tag} name='{name}'>" if name is not None else f"<{el.tag}>"


class Reader:
    """Element readers that raise located :class:`InputFileError` exceptions for one file."""

    def __init__(self, file: str | None) -> None:
        self.file = file

    def fail(
        self, msg: str, el: Element | None = None, what: str | None = None, attribute: str | None = None
    ) -> NoReturn:
        where = what if what is not None else (describe(el) if el is not None else "")
        if attribute:
            where += f" attribute '{attribute}'"
        text = f"{where}: {msg}" if where else msg
        raise InputFileError(text, file=self.file, line=getattr(el, "sourceline", None))

    def floats(self, el: Element, attr: str, n: int | None, default: tuple[float, ...] | None, what: str) -> np.ndarray:
        raw = el.get(attr)
        if raw is None:
            if default is None:
                self.fail("missing", el, what, attr)
            return np.array(default, dtype=float)
        parts = raw.replace(",", " ").split()
        if n is not None and len(parts) != n:
            self.fail(f"needs {n} numbers, got {raw!r}", el, what, attr)
        try:
            vals = np.array([float(p) for p in parts], dtype=float)
        except ValueError:
            self.fail(f"not a number list: {raw!r}", el, what, attr)
        if not np.all(np.isfinite(vals)):
            self.fail(f"not finite: {raw!r}", el, what, attr)
        return vals

    def number(
        self, el: Element, attr: str, default: float | None = None, required: bool = False, what: str = ""
    ) -> float | None:
        raw = el.get(attr)
        if raw is None:
            if required:
                self.fail("missing", el, what, attr)
            return default
        try:
            v = float(raw)
        except ValueError:
            self.fail(f"not a number: {raw!r}", el, what, attr)
        if not math.isfinite(v):
            self.fail(f"not finite: {raw!r}", el, what, attr)
        return v

    def name(self, el: Element, what: str | None = None) -> str:
        n = el.get("name")
        if n is None or not n.strip():
            self.fail("missing name", el, what or f"<{el.tag}>", "name")
        return n


def rpy_matrix(rpy: Iterable[float]) -> np.ndarray:
    """Rotation (3, 3) of URDF ``rpy``: ``Rz(yaw) Ry(pitch) Rx(roll)``."""
    r, p, w = (float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(w), math.sin(w)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def read_origin(rd: Reader, parent: Element, pdesc: str) -> np.ndarray | None:
    """The ``<origin>`` child as a 4x4 matrix, or None without one."""
    o = parent.find("origin")
    if o is None:
        return None
    what = f"{pdesc} <origin>"
    T = np.eye(4)
    T[:3, :3] = rpy_matrix(rd.floats(o, "rpy", 3, (0.0, 0.0, 0.0), what))
    T[:3, 3] = rd.floats(o, "xyz", 3, (0.0, 0.0, 0.0), what)
    return T


def read_geometry(rd: Reader, parent: Element, pdesc: str) -> yourdfpy.Geometry:
    g = parent.find("geometry")
    if g is None:
        rd.fail("missing <geometry>", parent, pdesc)
    kids = [c for c in g if isinstance(c.tag, str)]
    if len(kids) != 1:
        rd.fail(f"needs exactly one of box, cylinder, sphere, mesh; has {len(kids)}", g, f"{pdesc} <geometry>")
    s = kids[0]
    what = f"{pdesc} <geometry> <{s.tag}>"
    if s.tag == "box":
        return y.Geometry(box=y.Box(size=rd.floats(s, "size", 3, None, what)))
    if s.tag == "cylinder":
        return y.Geometry(
            cylinder=y.Cylinder(
                radius=rd.number(s, "radius", required=True, what=what),
                length=rd.number(s, "length", required=True, what=what),
            )
        )
    if s.tag == "sphere":
        return y.Geometry(sphere=y.Sphere(radius=rd.number(s, "radius", required=True, what=what)))
    if s.tag == "mesh":
        fn = (s.get("filename") or "").strip()
        if not fn:
            rd.fail("missing", s, what, "filename")
        scale = None
        if s.get("scale") is not None:
            sc = rd.floats(s, "scale", None, None, what)
            if len(sc) not in (1, 3):
                rd.fail(f"needs 1 or 3 numbers, got {s.get('scale')!r}", s, what, "scale")
            scale = float(sc[0]) if len(sc) == 1 else sc
        return y.Geometry(mesh=y.Mesh(filename=fn, scale=scale))
    rd.fail(f"unknown geometry <{s.tag}>", s, what)


def read_material(rd: Reader, el: Element, pdesc: str | None) -> yourdfpy.Material:
    what = f"{pdesc} <material>" if pdesc else describe(el)
    m = y.Material(name=el.get("name"))
    c = el.find("color")
    if c is not None:
        m.color = y.Color(rgba=rd.floats(c, "rgba", 4, (1.0, 1.0, 1.0, 1.0), f"{what} <color>"))
    t = el.find("texture")
    if t is not None:
        m.texture = y.Texture(filename=t.get("filename"))
    return m


def read_link(rd: Reader, el: Element) -> yourdfpy.Link:
    link = y.Link(name=rd.name(el))
    d = describe(el)
    ine = el.find("inertial")
    if ine is not None:
        wi = f"{d} <inertial>"
        inertial = y.Inertial(origin=read_origin(rd, ine, wi))
        m = ine.find("mass")
        if m is not None:
            inertial.mass = rd.number(m, "value", required=True, what=f"{wi} <mass>")
        i = ine.find("inertia")
        if i is not None:
            g = {k: rd.number(i, k, 0.0, what=f"{wi} <inertia>") for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
            inertial.inertia = np.array(
                [[g["ixx"], g["ixy"], g["ixz"]], [g["ixy"], g["iyy"], g["iyz"]], [g["ixz"], g["iyz"], g["izz"]]]
            )
        link.inertial = inertial
    for v in el.findall("visual"):
        wv = f"{d} {describe(v)}"
        vis = y.Visual(name=v.get("name"), origin=read_origin(rd, v, wv), geometry=read_geometry(rd, v, wv))
        mat = v.find("material")
        if mat is not None:
            vis.material = read_material(rd, mat, wv)
        link.visuals.append(vis)
    for c in el.findall("collision"):
        wc = f"{d} {describe(c)}"
        link.collisions.append(
            y.Collision(name=c.get("name"), origin=read_origin(rd, c, wc), geometry=read_geometry(rd, c, wc))
        )
    return link


def read_joint_ends(rd: Reader, el: Element, name: str, d: str) -> dict[str, str]:
    ends = {}
    for tag in ("parent", "child"):
        sub = el.findall(tag)
        if len(sub) != 1:
            rd.fail(f"joint '{name}' needs exactly one <{tag} link=...>, has {len(sub)}", el, d)
        ln = sub[0].get("link")
        if ln is None or not ln.strip():
            rd.fail(f"joint '{name}' has no <{tag} link=...>", sub[0], f"{d} <{tag}>", "link")
        ends[tag] = ln
    return ends


def read_joint(rd: Reader, el: Element) -> yourdfpy.Joint:
    name = rd.name(el)
    d = describe(el)
    jtype = el.get("type")
    if jtype is None:
        rd.fail("missing", el, d, "type")
    if jtype not in JOINT_TYPES:
        rd.fail(f"unknown joint type {jtype!r} (one of {', '.join(JOINT_TYPES)})", el, d, "type")
    ends = read_joint_ends(rd, el, name, d)
    j = y.Joint(name=name, type=jtype, parent=ends["parent"], child=ends["child"])
    origin = read_origin(rd, el, d)
    j.origin = np.eye(4) if origin is None else origin
    ax = el.find("axis")
    j.axis = np.array([1.0, 0.0, 0.0])
    if ax is not None:
        v = rd.floats(ax, "xyz", 3, (1.0, 0.0, 0.0), f"{d} <axis>")
        if jtype in AXIS_TYPES and not float(np.linalg.norm(v)) > 0.0:
            rd.fail(
                f"zero length axis {ax.get('xyz')!r} for joint '{name}' (a {jtype} joint needs a direction)",
                ax,
                f"{d} <axis>",
                "xyz",
            )
        j.axis = v
    lim = el.find("limit")
    if lim is not None:
        wl = f"{d} <limit>"
        j.limit = y.Limit(
            effort=rd.number(lim, "effort", what=wl),
            velocity=rd.number(lim, "velocity", what=wl),
            lower=rd.number(lim, "lower", what=wl),
            upper=rd.number(lim, "upper", what=wl),
        )
    for tag, cls, keys in (
        ("dynamics", y.Dynamics, ("damping", "friction")),
        ("calibration", y.Calibration, ("rising", "falling")),
        ("safety_controller", y.SafetyController, ("soft_lower_limit", "soft_upper_limit", "k_position", "k_velocity")),
    ):
        sub = el.find(tag)
        if sub is not None:
            setattr(j, tag, cls(**{k: rd.number(sub, k, what=f"{d} <{tag}>") for k in keys}))
    mim = el.find("mimic")
    if mim is not None:
        if not mim.get("joint"):
            rd.fail("missing", mim, f"{d} <mimic>", "joint")
        j.mimic = y.Mimic(
            joint=mim.get("joint"),
            multiplier=rd.number(mim, "multiplier", 1.0, what=f"{d} <mimic>"),
            offset=rd.number(mim, "offset", 0.0, what=f"{d} <mimic>"),
        )
    return j


# ----------------------------------------------------------------------------- tree
def check_names(
    rd: Reader, robot: yourdfpy.Robot, link_els: list[Element], joint_els: list[Element]
) -> tuple[dict, dict]:
    """Duplicate link and joint names; returns (link name -> element, joint name -> element)."""
    link_el: dict = {}
    for ln, el in zip(robot.links, link_els):
        if ln.name in link_el:
            rd.fail(f"duplicate link name '{ln.name}' (first at line {link_el[ln.name].sourceline})", el)
        link_el[ln.name] = el
    joint_el: dict = {}
    for j, el in zip(robot.joints, joint_els):
        if j.name in joint_el:
            rd.fail(f"duplicate joint name '{j.name}' (first at line {joint_el[j.name].sourceline})", el)
        joint_el[j.name] = el
    return link_el, joint_el


def check_tree(
    rd: Reader, robot: yourdfpy.Robot, link_els: list[Element], joint_els: list[Element], robot_el: Element
) -> str:
    """Links exist, one parent each, no cycle, one root; mimics of unknown joints dropped.

    Returns:
        The root link's name.
    """
    link_el, joint_el = check_names(rd, robot, link_els, joint_els)
    parent_of: dict = {}  # child link -> joint
    for j in robot.joints:
        el = joint_el[j.name]
        for tag, ln in (("parent", j.parent), ("child", j.child)):
            if ln not in link_el:
                rd.fail(
                    f"joint '{j.name}' refers to unknown link '{ln}'", el.find(tag), f"{describe(el)} <{tag}>", "link"
                )
        if j.parent == j.child:
            rd.fail(f"joint '{j.name}' connects link '{j.child}' to itself (a cycle)", el)
        if j.child in parent_of:
            o = parent_of[j.child]
            rd.fail(
                f"link '{j.child}' has two parents: '{o.parent}' (joint '{o.name}', line "
                f"{joint_el[o.name].sourceline}) and '{j.parent}' (joint '{j.name}')",
                el,
            )
        parent_of[j.child] = j
        if j.mimic is not None and j.mimic.joint not in joint_el:
            j.mimic = None  # Pinocchio and urdfdom keep such a joint as an independent one
    state: dict = {}
    for start in link_el:
        path, cur = [], start
        while cur is not None and cur not in state:
            state[cur] = "open"
            path.append(cur)
            cur = parent_of[cur].parent if cur in parent_of else None
        if cur is not None and state.get(cur) == "open":
            cyc = path[path.index(cur) :]
            names = " -> ".join(f"'{n}'" for n in reversed(cyc + [cyc[0]]))
            rd.fail(
                f"the joints form a cycle through links {names} (joint "
                f"'{parent_of[cyc[0]].name}'); a URDF must be a tree",
                joint_el[parent_of[cyc[0]].name],
            )
        for n in path:
            state[n] = "done"
    roots = [n for n in link_el if n not in parent_of]
    if len(roots) != 1:
        shown = ", ".join(f"'{r}' (line {link_el[r].sourceline})" for r in roots[:10])
        more = f" and {len(roots) - 10} more" if len(roots) > 10 else ""
        rd.fail(f"no single root link: {len(roots)} links have no parent joint: {shown}{more}", robot_el, "<robot>")
    return roots[0]


# ----------------------------------------------------------------------------- entry points
def secure_parser() -> etree.XMLParser:
    """Lxml parser without DTDs, entity expansion, network access or huge text nodes."""
    return etree.XMLParser(
        resolve_entities=False,
        no_network=True,
        load_dtd=False,
        dtd_validation=False,
        huge_tree=False,
        remove_comments=True,
        remove_pis=True,
        collect_ids=False,
    )


def read_urdf_bytes(path: str | os.PathLike, limit: int | None = None) -> bytes:
    """The bytes of a URDF file, refusing what cannot be one before reading it.

    Read by :func:`ntheo_pin.files.inputs.read_input_bytes`.

    Args:
        path: The file (a regular file or a FIFO).
        limit: Size limit [bytes] (default: that of every small input,
            :func:`~ntheo_pin.files.inputs.max_input_bytes`, at most :data:`MAX_URDF_BYTES`).

    Raises:
        InputFileError: not found, a directory, a device or socket, larger than
            the limit, unreadable.
    """
    if not os.path.lexists(path):
        raise InputFileError("URDF file not found", file=os.fspath(path))
    if limit is None:
        limit = min(max_input_bytes(), MAX_URDF_BYTES)
    return read_input_bytes(path, InputFileError, "URDF", limit)


def parse_root(data: bytes, file: str | None) -> tuple[Element, str]:
    """The ``<robot>`` element of URDF bytes (secure parse), and the document's encoding."""
    if len(data) > MAX_URDF_BYTES:
        raise InputFileError(f"URDF is too large: {len(data)} bytes, the limit is {MAX_URDF_BYTES} bytes", file=file)
    try:
        root = etree.fromstring(data, parser=secure_parser())
    except etree.XMLSyntaxError as exc:
        line = exc.position[0] if getattr(exc, "position", None) else None
        raise InputFileError(f"invalid XML: {exc.msg}", file=file, line=line) from None
    except (LookupError, ValueError) as exc:  # unknown encoding, ...
        raise InputFileError(f"invalid XML: {exc}", file=file) from None
    tree = root.getroottree()
    if tree.docinfo.doctype or tree.docinfo.internalDTD is not None:
        raise InputFileError("a <!DOCTYPE> (DTD, entities) is not allowed in a URDF", file=file)
    if root.tag != "robot":
        raise InputFileError(f"the root element is <{root.tag}>, not <robot>", file=file, line=root.sourceline)
    return root, tree.docinfo.encoding or "UTF-8"


def parse_urdf_bytes(data: bytes, file: str | None = None) -> yourdfpy.Robot:
    """Parse URDF bytes (the declared encoding is honoured) into a ``yourdfpy.Robot``.

    Raises:
        InputFileError: located (file, line, element, attribute); see the module docstring.
    """
    return build_robot(parse_root(data, file)[0], file)


#: Most ``<link>`` (and most ``<joint>``) elements of a URDF.  The largest robots
#: of example-robot-data have 83 links; Pinocchio's data grows with the cube of
#: the joint count, and its parser recurses once per link of a chain.
MAX_URDF_LINKS = 1000
#: Most joints between the root and any link (example-robot-data: at most 15;
#: Pinocchio's parser crashed on a chain of 5000 fixed links).
MAX_URDF_DEPTH = 100


def check_limits(rd: Reader, root: Element, robot: yourdfpy.Robot | None = None) -> None:
    """Refuse a URDF with too many links or joints (``robot`` None) or too deep a tree.

    Raises:
        InputFileError: naming the count or the deepest link and the limit.
    """
    if robot is None:
        for tag in ("link", "joint"):
            n = sum(1 for el in root if el.tag == tag)
            if n > MAX_URDF_LINKS:
                rd.fail(
                    f"{n} <{tag}> elements: more than the limit of {MAX_URDF_LINKS} (real robots have fewer than 100)",
                    root,
                    "<robot>",
                )
        return
    parent = {j.child: j.parent for j in robot.joints}
    depth: dict = {}
    for link in parent:
        path = []
        while link in parent and link not in depth:
            path.append(link)
            link = parent[link]
        d = depth.get(link, 0)
        for n in reversed(path):
            d += 1
            depth[n] = d
    deepest = max(depth, key=depth.__getitem__, default=None)
    if deepest is not None and depth[deepest] > MAX_URDF_DEPTH:
        rd.fail(
            f"link '{deepest}' is {depth[deepest]} joints from the root: more than the limit "
            f"of {MAX_URDF_DEPTH} (real robots have fewer than 30)",
            root,
            "<robot>",
        )


def build_robot(root: Element, file: str | None) -> yourdfpy.Robot:
    """The ``yourdfpy.Robot`` of a parsed ``<robot>`` element (direct children only), checked."""
    rd = Reader(file)
    rname = rd.name(root, "<robot>")
    check_limits(rd, root)
    links, joints, mats, link_els, joint_els = [], [], [], [], []
    for el in root:  # direct children only
        if el.tag == "link":
            links.append(read_link(rd, el))
            link_els.append(el)
        elif el.tag == "joint":
            joints.append(read_joint(rd, el))
            joint_els.append(el)
        elif el.tag == "material":
            mats.append(read_material(rd, el, None))
    if not links:
        rd.fail("no <link>", root, "<robot>")
    robot = y.Robot(name=rname, links=links, joints=joints, materials=mats)
    check_tree(rd, robot, link_els, joint_els, root)
    check_limits(rd, root, robot)
    return robot


_DECLARATION = re.compile(rb"^\s*<\?xml[^>]*\?>")


def urdf_document(data: bytes, file: str | None = None) -> tuple[yourdfpy.Robot, str]:
    """``(robot, text)``: the checked model and the document decoded for Pinocchio.

    The text is the file decoded with its declared encoding, declaration
    removed (Pinocchio receives Python text as UTF-8).
    """
    root, encoding = parse_root(data, file)
    robot = build_robot(root, file)
    try:
        text = _DECLARATION.sub(b"", data, count=1).decode(encoding)
    except (LookupError, UnicodeDecodeError) as exc:
        raise InputFileError(f"cannot decode URDF as {encoding}: {exc}", file=file) from None
    return robot, text


def resolve_mesh_filename(filename: str, urdf_path: str | None = None, package_dirs: Iterable[str] = ()) -> str | None:
    """Local path of a mesh file name, or None when it is not found.

    ``package://PKG/rest`` (also ``package:///PKG/rest``) is ``DIR/rest`` for
    an entry ``PKG=DIR`` of ``package_dirs``, else ``DIR/PKG/rest`` (or the
    folder whose ``package.xml`` names ``PKG``) for the first folder ``DIR`` of
    ``package_dirs`` that has it, then of ``ROS_PACKAGE_PATH``
    (:func:`ntheo_pin.robot.packages.package_file`); ``file:///abs`` and absolute names are themselves; a
    relative name is taken relative to the URDF's folder.
    """
    if filename.startswith("package://"):
        return package_file(filename[len("package://") :], package_dirs)
    cand = filename[len("file://") :] if filename.startswith("file://") else filename
    if not os.path.isabs(cand):
        base = os.path.dirname(os.path.abspath(urdf_path)) if urdf_path else os.getcwd()
        cand = os.path.join(base, cand)
    return os.path.abspath(cand) if os.path.isfile(cand) else None


def example_robot_data_share() -> str | None:
    """The ``share`` folder of an installed example-robot-data (``package://example-robot-data/...``)."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        return None
    for f in dist.files or ():
        if str(f).endswith("share/example-robot-data/package.xml"):
            return os.path.dirname(os.path.dirname(str(dist.locate_file(f))))
    return None


def resolve_urdf_path(path: str, package_dirs: Iterable[str] = ()) -> str:
    """A URDF given as ``package://PKG/rest`` made a local path (any other path unchanged).

    Searched: ``package_dirs``, ``ROS_PACKAGE_PATH``, then the share folder of an
    installed example-robot-data (so ``package://example-robot-data/robots/...``
    names one of its robots wherever pip put it).

    Raises:
        InputFileError: a ``package://`` name found in none of these folders.
    """
    if not path.startswith("package://"):
        return path
    share = example_robot_data_share()
    dirs = [*map(os.fspath, package_dirs), *([share] if share else [])]
    found = resolve_mesh_filename(path, None, dirs)
    if found is None:
        raise InputFileError(
            "URDF not found in the package folders (--package-dir, "
            "ROS_PACKAGE_PATH, example-robot-data)" + missing_package_hint(path, share is not None),
            file=path,
        )
    return found


def read_robot_file(path: str | os.PathLike, package_dirs: Iterable[str] = ()) -> tuple[bytes, str]:
    """``(URDF bytes, name for messages)`` of a ``.urdf``, or of a ``.xacro`` expanded.

    A xacro file (:func:`ntheo_pin.robot.xacro.is_xacro`) is read as a URDF is
    (:func:`read_urdf_bytes`), securely parsed once (no ``<!DOCTYPE>``, root
    ``<robot>``), then expanded (:func:`ntheo_pin.robot.xacro.expand_xacro`,
    ``$(find NAME)`` from ``package_dirs``); its messages name
    ``"FILE (expanded by xacro)"`` with lines of the expanded document.

    Raises:
        InputFileError: as :func:`read_urdf_bytes`, :func:`parse_root`, and
            the xacro expansion.
    """
    path = os.fspath(path)
    data = read_urdf_bytes(path)
    if not is_xacro(path):
        return data, path
    parse_root(data, path)
    return expand_xacro(data, path, package_dirs), f"{path} (expanded by xacro)"
