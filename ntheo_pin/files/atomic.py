"""Output files: checked before any work, written atomically (temporary file, then rename).

Every writer writes to a temporary file in the destination folder, renamed over
the destination only when complete, so a failed run leaves no half-written
file.  Symbolic links are followed.  A destination that exists but is not a
regular file (``/dev/null``, a FIFO, a terminal) is written directly: it cannot
be replaced, and must not be.
"""

from __future__ import annotations

import os
import tempfile

from ..errors import InputFileError

__all__ = [
    "STDOUT_NAMES",
    "is_npy",
    "check_output_path",
    "atomic_write",
    "atomic_write_text",
    "atomic_write_bytes",
    "format_float",
]


def is_npy(path: str | os.PathLike | None) -> bool:
    """True when ``path`` ends in ``.npy`` (case-insensitive)."""
    return path is not None and os.fspath(path).lower().endswith(".npy")


#: Names of the standard output: written through ``sys.stdout``, never reopened.
STDOUT_NAMES = ("-", "/dev/stdout", "/dev/fd/1", "/proc/self/fd/1")


def _is_special(path: str) -> bool:
    """A path that must be written in place: a device, a FIFO, or a /dev or /proc name.

    ``/dev/stdout`` may resolve to a regular file (the shell's redirection):
    replacing that file would lose everything written to it after us.
    """
    if path.startswith(("/dev/", "/proc/")):
        return True
    return os.path.exists(path) and not os.path.isdir(path) and not os.path.isfile(path)


def check_output_path(path: str | os.PathLike) -> str:
    """Check, before any work, that ``path`` can be written; return its real path.

    Symbolic links are followed (the link's target is written, the link stays).

    Raises:
        InputFileError: the path is a directory, its folder does not exist or
            is not writable.
    """
    shown = os.fspath(path)
    if _is_special(shown):
        return shown  # a device, pipe or descriptor (/dev/null, /dev/fd/3): written directly
    real = os.path.realpath(shown)
    if os.path.isdir(real):
        raise InputFileError("cannot write the output: the output path is a directory", file=shown)
    if os.path.exists(real):
        if not os.access(real, os.W_OK):
            raise InputFileError("cannot write the output: the output file is not writable", file=shown)
        return real
    folder = os.path.dirname(real)
    if not os.path.isdir(folder):
        raise InputFileError(f"cannot write the output: the output folder {folder!r} does not exist", file=shown)
    if not os.access(folder, os.W_OK):
        raise InputFileError(f"cannot write the output: the output folder {folder!r} is not writable", file=shown)
    return real


def atomic_write(path: str | os.PathLike, write) -> None:
    """Write through ``write(fh)`` to a temporary file, then rename it over ``path``.

    Symbolic links are followed.  A destination that exists but is not a
    regular file (``/dev/null``, a FIFO, a terminal) is written directly: it
    cannot be replaced, and must not be.
    """
    shown = os.fspath(path)
    real = check_output_path(shown)
    try:
        if _is_special(real):
            # append: /dev/stdout may be the shell's redirection to a regular file
            with open(real, "ab") as fh:
                write(fh)
            return
        folder = os.path.dirname(real)
        fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix="-" + os.path.basename(real), dir=folder)
        try:
            with os.fdopen(fd, "wb") as fh:
                write(fh)
            umask = os.umask(0)
            os.umask(umask)
            mode = (os.stat(real).st_mode & 0o7777) if os.path.exists(real) else 0o666 & ~umask
            os.chmod(tmp, mode)  # mkstemp makes 0600; keep the usual (or the old) permissions
            os.replace(tmp, real)
        except BaseException:
            try:
                os.unlink(tmp)
            except OSError:
                pass
            raise
    except OSError as exc:
        raise InputFileError(f"cannot write the output: {exc.strerror or exc}", file=shown) from exc


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write text (UTF-8) to ``path`` atomically."""
    atomic_write(path, lambda fh: fh.write(text.encode("utf-8")))


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write bytes to ``path`` atomically."""
    atomic_write(path, lambda fh: fh.write(data))


def format_float(x: float) -> str:
    """Shortest round-trip text of a float (``repr``)."""
    return repr(float(x))
