"""Bounded reading of small input files (JSON, URDF): what the path is, and a size limit.

Instrument, station, error-model and ``--q0`` files are a few kilobytes; a
path that is a directory, a device (``/dev/zero``), or a file of gigabytes is
refused up front with a message that says so, instead of being read until the
memory runs out.  The limit, :data:`DEFAULT_MAX_INPUT_BYTES` by default, is
a parameter of every reader here (``limit=``); where a caller gives none, the
limit of the enclosing :func:`input_limit` block (the command line's
``ntheo --max-input-size BYTES``), else the environment variable
:data:`MAX_INPUT_BYTES_ENV`, else the default.  This is the only module, with
the table readers, that opens input files (an architecture test keeps it so).
"""

from __future__ import annotations

import contextlib
import os
import re
import stat
from collections.abc import Callable, Iterator
from contextvars import ContextVar

from ..errors import NTheoError

__all__ = [
    "DEFAULT_MAX_INPUT_BYTES",
    "MAX_INPUT_BYTES_ENV",
    "max_input_bytes",
    "input_limit",
    "parse_size",
    "read_input_bytes",
    "read_package_text",
    "read_cache_bytes",
    "package_data",
]

#: Largest JSON or URDF input read by default [bytes] (16 MiB).
DEFAULT_MAX_INPUT_BYTES = 16 << 20

#: Environment variable that sets the limit (bytes, or with a suffix k, M, G).
MAX_INPUT_BYTES_ENV = "NTHEO_MAX_INPUT_BYTES"

_SUFFIX = {"": 1, "k": 1 << 10, "m": 1 << 20, "g": 1 << 30}

#: The limit of the enclosing :func:`input_limit` block (None: none is open).
_LIMIT: ContextVar[int | None] = ContextVar("ntheo_max_input_bytes", default=None)


def parse_size(text: str) -> int:
    """``"1000"``, ``"64k"``, ``"16M"``, ``"2G"`` as a number of bytes (> 0).

    Raises:
        ValueError: not such a size.
    """
    m = re.fullmatch(r"\s*([0-9]{1,15})\s*([kmg]?)(?:i?b)?\s*", text, re.I)
    if m is None:
        raise ValueError(f"{text!r} is not a size in bytes (e.g. 1000000, 64k, 16M, 2G)")
    digits, factor = m.group(1), _SUFFIX[m.group(2).lower()]
    n = int(digits) * factor
    if n <= 0:
        raise ValueError(f"{text!r}: the size must be > 0")
    return n


@contextlib.contextmanager
def input_limit(limit: int | None) -> Iterator[None]:
    """The default ``limit`` of the readers of this module inside the block (None: unchanged).

    The command line opens one around a command for ``--max-input-size``; the
    environment is not touched.
    """
    if limit is None:
        yield
        return
    if limit <= 0:
        raise ValueError(f"input limit must be > 0 bytes, got {limit}")
    token = _LIMIT.set(int(limit))
    try:
        yield
    finally:
        _LIMIT.reset(token)


def max_input_bytes() -> int:
    """The size limit of JSON and URDF inputs [bytes].

    That of the enclosing :func:`input_limit`, else :data:`MAX_INPUT_BYTES_ENV` (unset or empty: the
    default).

    Raises:
        NTheoError: the variable is set to something that is not a size > 0.
    """
    scoped = _LIMIT.get()
    if scoped is not None:
        return scoped
    text = os.environ.get(MAX_INPUT_BYTES_ENV)
    if not text:
        return DEFAULT_MAX_INPUT_BYTES
    try:
        return parse_size(text)
    except ValueError as exc:
        raise NTheoError(
            f"environment variable {MAX_INPUT_BYTES_ENV}: {exc}; unset it for the "
            f"default ({DEFAULT_MAX_INPUT_BYTES >> 20}M)"
        ) from None


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISCHR(mode):
        return "a character device"
    if stat.S_ISBLK(mode):
        return "a block device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def read_input_bytes(
    path: str | os.PathLike, error: Callable[..., Exception], what: str, limit: int | None = None
) -> bytes:
    """The bytes of a small input file, refusing what is not a file or is too large.

    A regular file (links followed) or a FIFO is read; a regular file larger
    than the limit is refused before reading, a FIFO after ``limit + 1`` bytes.

    Args:
        path: The file.
        error: Exception class called as ``error(message, file=path)``.
        what: What the file holds, for messages (``"instrument"``, ``"URDF"``).
        limit: Size limit [bytes] (default :func:`max_input_bytes`).

    Raises:
        error: ``"cannot read <what> file: ..."`` naming the reason (not found,
            a directory, a character device...) or the size and the limit.
    """
    shown = os.fspath(path)
    limit = max_input_bytes() if limit is None else limit

    def fail(reason: str) -> Exception:
        return error(f"cannot read {what} file: {reason}", file=shown)

    try:
        st = os.stat(shown)
    except FileNotFoundError:
        raise fail("file not found") from None
    except OSError as exc:
        raise fail(exc.strerror or str(exc)) from None
    if not (stat.S_ISREG(st.st_mode) or stat.S_ISFIFO(st.st_mode)):
        raise fail(_kind(st.st_mode))
    too_big = (
        f"larger than the limit of {limit} bytes for {what} files (raise it with "
        f"{MAX_INPUT_BYTES_ENV}=BYTES or ntheo --max-input-size BYTES)"
    )
    if stat.S_ISREG(st.st_mode) and st.st_size > limit:
        raise fail(f"too large: {st.st_size} bytes, {too_big}")
    try:
        with open(shown, "rb") as fh:
            mode = os.fstat(fh.fileno()).st_mode  # what was opened, not what was looked at
            if not (stat.S_ISREG(mode) or stat.S_ISFIFO(mode)):
                raise fail(_kind(mode))
            data = fh.read(limit + 1)
    except OSError as exc:
        raise fail(exc.strerror or str(exc)) from None
    if len(data) > limit:
        raise fail(f"too large: {too_big}")
    return data


def read_package_text(path: str | os.PathLike) -> str | None:
    """The UTF-8 text of one of the package's own files, or None when it cannot be read.

    Its source, for a help summary; on None the caller falls back to importing the module.
    """
    try:
        with open(path, encoding="utf-8") as fh:
            return fh.read()
    except (OSError, UnicodeDecodeError):
        return None


def read_cache_bytes(path: str | os.PathLike, limit: int = 64 << 20) -> bytes | None:
    """The bytes of one of the package's own cache files (at most ``limit``), or None when it cannot be read.

    On None the caller does without the cache (it is rebuilt, or the slower path runs).
    """
    try:
        with open(path, "rb") as fh:
            data = fh.read(limit + 1)
    except OSError:
        return None
    return data if len(data) <= limit else None


def package_data(folder: str = "", names: dict[str, str] | None = None) -> dict[str, bytes]:
    """Files shipped in ``ntheo_pin/data``: relative path (``/``-separated) -> bytes.

    Every file under ``data/<folder>`` (recursively, dot files left out) when
    ``folder`` is given, plus each ``names`` entry ``key -> file of data/``
    stored under ``key``.  Sorted by path.
    """
    from importlib.resources import files

    data = files("ntheo_pin").joinpath("data")
    out: dict[str, bytes] = {}

    def walk(node, prefix: str) -> None:
        for child in sorted(node.iterdir(), key=lambda c: c.name):
            rel = prefix + child.name
            if child.is_dir():
                walk(child, rel + "/")
            elif not child.name.startswith("."):
                out[rel] = child.read_bytes()

    if folder:
        walk(data.joinpath(folder), "")
    for rel, name in (names or {}).items():
        out[rel] = data.joinpath(name).read_bytes()
    return dict(sorted(out.items()))
