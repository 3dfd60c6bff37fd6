"""ROS package folders without ROS: ``$(find NAME)`` and ``package://NAME/...`` resolved.

A package folder list (``--package-dir``, ``package_dirs=``) holds entries of two kinds:

* ``NAME=DIR``: package ``NAME`` is the folder ``DIR`` (any folder, with or
  without a ``package.xml``);
* ``DIR``: a folder holding packages: ``DIR`` itself when its ``package.xml``
  names the package, each sub-folder ``DIR/S`` by the name in its
  ``package.xml`` and by its folder name ``S`` (so a folder without
  ``package.xml``, as pip packages ship them, is found too).

Then the folders of ``ROS_PACKAGE_PATH`` are searched the same way.  The
earlier entry wins.  ``package.xml`` files are read with lxml without DTDs,
entities or network access, at most :data:`MAX_PACKAGE_XML_BYTES` each.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterable

from lxml import etree

__all__ = [
    "MAX_PACKAGE_XML_BYTES",
    "split_package_dirs",
    "package_map",
    "find_package",
    "package_file",
    "package_roots",
    "ros_package_path",
    "missing_package_hint",
]

#: Largest ``package.xml`` read [bytes] (they are a few kB).
MAX_PACKAGE_XML_BYTES = 1024 * 1024
#: A ROS package name (REP 144, with the dashes pip-shipped folders use).
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_.-]*$")


def split_package_dirs(entries: Iterable[str]) -> tuple[dict[str, str], list[str]]:
    """``({NAME: DIR}, [DIR, ...])`` of a package folder list (module docstring).

    An entry ``A=B`` is ``NAME=DIR`` when ``A`` is a package name and the whole
    entry is not itself an existing folder.
    """
    named: dict[str, str] = {}
    plain: list[str] = []
    for entry in entries or ():
        e = os.fspath(entry)
        name, sep, folder = e.partition("=")
        if sep and _NAME.match(name) and folder and not os.path.isdir(e):
            named.setdefault(name, os.path.abspath(os.path.expanduser(folder)))
        else:
            plain.append(os.path.abspath(os.path.expanduser(e)))
    return named, plain


def ros_package_path() -> list[str]:
    """The folders of ``ROS_PACKAGE_PATH`` (empty entries dropped)."""
    return [p for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p]


def _package_xml_name(folder: str) -> str | None:
    """The ``<name>`` of ``folder/package.xml``, or None (missing, too large, unreadable)."""
    path = os.path.join(folder, "package.xml")
    try:
        if not os.path.isfile(path) or os.path.getsize(path) > MAX_PACKAGE_XML_BYTES:
            return None
        parser = etree.XMLParser(resolve_entities=False, no_network=True, load_dtd=False, huge_tree=False)
        root = etree.parse(path, parser).getroot()
    except (OSError, etree.XMLSyntaxError):
        return None
    el = root.find("name")
    name = (el.text or "").strip() if el is not None else ""
    return name or None


def package_map(entries: Iterable[str] = (), *, with_env: bool = True) -> dict[str, str]:
    """Every package the folder list (and ``ROS_PACKAGE_PATH``) names: ``{NAME: DIR}``."""
    named, plain = split_package_dirs(entries)
    out = dict(named)
    for d in [*plain, *(ros_package_path() if with_env else [])]:
        if not os.path.isdir(d):
            continue
        own = _package_xml_name(d)
        if own:
            out.setdefault(own, d)
        try:
            subs = sorted(e.name for e in os.scandir(d) if e.is_dir())
        except OSError:
            continue
        for s in subs:
            sub = os.path.join(d, s)
            xml_name = _package_xml_name(sub)
            if xml_name:
                out.setdefault(xml_name, sub)
            out.setdefault(s, sub)
    return out


def find_package(name: str, entries: Iterable[str] = ()) -> str | None:
    """The folder of package ``name`` (module docstring), or None."""
    return package_map(entries).get(name)


def package_roots(name: str, entries: Iterable[str] = ()) -> list[str]:
    """Every folder that :func:`package_file` may take as package ``name``'s (absolute, in its order).

    A ``NAME=DIR`` entry, ``D/NAME`` of each plain folder and of ``ROS_PACKAGE_PATH``, and the
    folder whose ``package.xml`` names it.
    """
    named, plain = split_package_dirs(entries)
    out = [named[name]] if name in named else []
    out += [os.path.join(d, name) for d in [*plain, *ros_package_path()]]
    folder = find_package(name, entries) if name else None
    if folder is not None:
        out.append(folder)
    return [os.path.abspath(d) for d in out]


def package_file(rest: str, entries: Iterable[str] = ()) -> str | None:
    """``package://rest`` (``rest`` = ``NAME/path``) as an existing file's absolute path, or None.

    Tried in order: ``NAME=DIR`` entries (``DIR/path``), then each plain
    folder ``D`` as ``D/NAME/path`` and through the package names of
    :func:`package_map`, then ``ROS_PACKAGE_PATH`` the same way.
    """
    name, _, sub = rest.lstrip("/").partition("/")
    named, plain = split_package_dirs(entries)
    cands = [os.path.join(named[name], sub)] if name in named else []
    cands += [os.path.join(d, name, sub) for d in [*plain, *ros_package_path()]]
    for c in cands:
        if os.path.isfile(c):
            return os.path.abspath(c)
    folder = find_package(name, entries) if name else None
    if folder is not None and os.path.isfile(os.path.join(folder, sub)):
        return os.path.abspath(os.path.join(folder, sub))
    return None


def missing_package_hint(path: str, erd_installed: bool) -> str:
    """What to add to "URDF not found" for ``package://PKG/...`` (leading ``"; "``), or ""."""
    if path.startswith("package://example-robot-data/") and not erd_installed:
        return "; example-robot-data is not installed: pip install example-robot-data"
    pkg = path[len("package://") :].lstrip("/").split("/", 1)[0]
    if pkg and pkg != "example-robot-data":
        return f"; give the package's folder: --package-dir {pkg}=DIR"
    return ""
