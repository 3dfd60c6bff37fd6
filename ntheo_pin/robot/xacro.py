"""xacro files expanded into URDF without ROS (xacrodoc, the optional extra ``ntheo_pin[xacro]``).

Most ROS robots ship ``.urdf.xacro``: macros, properties, includes and
``$(find NAME)``.  :func:`expand_xacro` expands one with xacrodoc (its
vendored xacro; no ``ament_index_python`` or ROS install needed):

* ``$(find NAME)`` and the packages of includes are the folders of
  :func:`ntheo_pin.robot.packages.package_map` (``NAME=DIR`` entries, plain
  folders holding packages with or without ``package.xml``,
  ``ROS_PACKAGE_PATH``), then the package holding the xacro file (found by
  walking up to a ``package.xml``);
* relative includes are taken relative to the including file;
* ``package://`` mesh names are kept as written (resolved later, as in any
  URDF, by :func:`ntheo_pin.robot.urdf_read.resolve_mesh_filename`).

The result is URDF bytes for the secure parser of
:mod:`ntheo_pin.robot.urdf_read`, which checks it like any URDF file (no
DTD, entities or network; size limit).  The xacro source itself is read by
that module first (size limit, no ``<!DOCTYPE>``).  A xacro file is a
program (``${...}`` expressions are evaluated by xacro's restricted
evaluator, ``$(env ...)`` reads the environment): expand only files you trust.

xacro keeps its state (file stack, package finder) in module globals: one
expansion at a time (a lock), the state reset after each.
"""

from __future__ import annotations

import contextlib
import io
import os
import threading
from collections.abc import Iterable

from ..errors import InputFileError
from .packages import package_map

__all__ = ["XACRO_EXTRA", "is_xacro", "expand_xacro", "xacro_available"]

#: The pip extra that brings xacrodoc.
XACRO_EXTRA = "pip install 'ntheo_pin[xacro]'"
_LOCK = threading.Lock()


def is_xacro(path: str | os.PathLike) -> bool:
    """True for a file name ending in ``.xacro`` (``X.xacro``, ``X.urdf.xacro``)."""
    return os.fspath(path).lower().endswith(".xacro")


def xacro_available() -> bool:
    """True when xacrodoc can be imported."""
    try:
        import xacrodoc  # noqa: F401
    except ImportError:
        return False
    return True


def _modules(path: str):
    try:
        import xacro
        import xacrodoc
        from xacrodoc import packages
    except ImportError as exc:
        raise InputFileError(
            f"reading a .xacro file needs xacrodoc, which is not installed "
            f"({exc.name or exc}): {XACRO_EXTRA}, or expand it first "
            "(xacrodoc X.urdf.xacro -o X.urdf)",
            file=path,
        ) from None
    return xacro, xacrodoc, packages


def expand_xacro(data: bytes, path: str | os.PathLike, package_dirs: Iterable[str] = ()) -> bytes:
    """The URDF (UTF-8 bytes) of the xacro document ``data`` read from ``path``.

    Args:
        data: The xacro file's bytes (already read and checked by the caller).
        path: Its file name: relative includes and the package walk start there.
        package_dirs: Package folder list (:mod:`ntheo_pin.robot.packages`).

    Raises:
        InputFileError: xacrodoc missing (the message names the extra), a
            package of ``$(find ...)`` not found (named, with the folders to
            give), or xacro failing (its message, and what it printed).
    """
    path = os.path.abspath(os.fspath(path))
    xacro, xacrodoc, packages = _modules(path)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputFileError(f"xacro file is not UTF-8: {exc}", file=path) from None
    found = package_map(package_dirs)
    log = io.StringIO()
    with _LOCK:
        packages.reset()
        try:
            packages.walk_up_from(path)
            packages.update_package_cache(found)
            xacro.init_stacks(path)
            with contextlib.redirect_stderr(log), contextlib.redirect_stdout(log):
                doc = xacrodoc.XacroDoc.from_string(text, resolve_packages=False, rootdir=os.path.dirname(path))
                out = doc.to_urdf_string(pretty=False)
        except packages.PackageNotFoundError as exc:
            raise _not_found(path, exc, package_dirs) from None
        except Exception as exc:  # xacro raises many kinds (XacroException, NameError, ...)
            inner = getattr(exc, "exc", None)
            if isinstance(inner, packages.PackageNotFoundError):
                raise _not_found(path, inner, package_dirs) from None
            said = log.getvalue().strip()
            more = f" (xacro said: {said[-500:]})" if said else ""
            raise InputFileError(f"cannot expand xacro: {exc}{more}", file=path) from None
        finally:
            xacro.init_stacks(None)
            packages.reset()
    return out.encode("utf-8")


def _not_found(path: str, exc, package_dirs) -> InputFileError:
    name = exc.args[0] if getattr(exc, "args", None) else str(exc)
    given = ", ".join(os.fspath(d) for d in package_dirs or ()) or "none"
    return InputFileError(
        f"xacro: package '{name}' ($(find {name})) not found; give its folder "
        f"with --package-dir {name}=DIR (package_dirs=['{name}=DIR']) or a "
        f"folder holding it (--package-dir DIR); package folders given: "
        f"{given}",
        file=path,
    )
