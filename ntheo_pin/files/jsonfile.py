"""Helpers for JSON input files: reading them, and where in the text a field stands."""

from __future__ import annotations

import json
import os
import re
from collections.abc import Callable
from typing import Any

from .inputs import read_input_bytes

__all__ = ["MAX_JSON_DEPTH", "read_json", "read_data_json"]


#: Deepest nesting of arrays and objects accepted in a JSON input (an instrument needs 2).
MAX_JSON_DEPTH = 64

#: Integers with more digits than this are read as floats (inf beyond 1.8e308), so
#: that validation sees a number that is too large, not an exception.
_MAX_INT_DIGITS = 18

_TOKEN = re.compile(r'"(?:[^"\\\n]|\\.)*"|[\[\]{}]')


def _parse_int(s: str) -> int | float:
    return int(s) if len(s.lstrip("-")) <= _MAX_INT_DIGITS else float(s)


def _too_deep(text: str) -> int | None:
    """Offset where ``[``/``{`` nesting first exceeds :data:`MAX_JSON_DEPTH` (strings skipped)."""
    depth = 0
    for m in _TOKEN.finditer(text):
        c = m.group()
        if c in "[{":
            depth += 1
            if depth > MAX_JSON_DEPTH:
                return m.start()
        elif c in "]}":
            depth = max(depth - 1, 0)
    return None


def read_json(
    path: str | os.PathLike, error: Callable[..., Exception], what: str, *, limit: int | None = None
) -> tuple[Any, str]:
    """Read and parse a UTF-8 JSON file, returning ``(data, text)``, in bounded memory.

    The text is returned too, so that validation errors can name a line
    (:func:`ntheo_pin.errors.line_of`).  The file must be a regular file (or a
    FIFO) within :func:`~ntheo_pin.files.inputs.max_input_bytes`; nesting is
    limited to :data:`MAX_JSON_DEPTH`; integers of more than 18 digits become
    floats (so a 400-digit number is infinite, and refused as such by the
    validation that names its field).

    Args:
        path: The file.
        error: Exception class called as ``error(message, file=, line=)``, e.g.
            :class:`ntheo_pin.errors.InstrumentError`.
        what: What the file holds, for the message (``"error-model"``).
        limit: Size limit [bytes] (default
            :func:`~ntheo_pin.files.inputs.max_input_bytes`).

    Raises:
        error: ``"cannot read <what> file: ..."`` (no line: not found, a
            directory, a device, too large) or ``"invalid JSON: ..."`` with the
            line of the syntax error or of the nesting too deep.
    """
    path = os.fspath(path)
    raw = read_input_bytes(path, error, what, limit)
    try:
        text = raw.decode("utf-8-sig")  # a leading BOM (as some editors write) is fine
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        raise error(f"not UTF-8 text (byte {exc.start})", file=path, line=line) from None
    deep = _too_deep(text)
    if deep is not None:
        raise error(
            f"invalid JSON: nested deeper than {MAX_JSON_DEPTH} levels", file=path, line=text.count("\n", 0, deep) + 1
        )
    try:
        data = json.loads(text, object_pairs_hook=_no_duplicates, parse_int=_parse_int)
    except json.JSONDecodeError as exc:
        raise error(f"invalid JSON: {exc.msg}", file=path, line=exc.lineno) from None
    except _DuplicateKey as exc:
        key = exc.args[0]
        raise error(
            f"duplicate key {key!r} (JSON would silently keep the last one)",
            file=path,
            line=_line_of_duplicate(text, key),
        ) from None
    except (ValueError, RecursionError, OverflowError) as exc:  # a net: never a traceback
        raise error(f"invalid JSON: {type(exc).__name__}", file=path, line=1) from None
    return data, text


class _DuplicateKey(Exception):
    pass


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict:
    out: dict = {}
    for k, v in pairs:
        if k in out:
            raise _DuplicateKey(k)
        out[k] = v
    return out


def _line_of_duplicate(text: str, key: str) -> int | None:
    """Line of the second occurrence of ``"key":`` in text (best effort)."""
    hits = [m.start() for m in re.finditer(rf'"{re.escape(key)}"\s*:', text)]
    return text.count("\n", 0, hits[1]) + 1 if len(hits) > 1 else None


def read_data_json(name: str) -> tuple[Any, str, str]:
    """Read and parse a JSON file shipped in ``ntheo_pin/data``: ``(data, text, file)``.

    ``file`` is the path of the resource, for error messages.
    """
    beside = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "data", name)
    if os.path.isfile(beside):  # an installed package: a plain file (no importlib.resources to load)
        with open(beside, encoding="utf-8") as fh:
            text = fh.read()
        return json.loads(text), text, beside
    from importlib import resources

    ref = resources.files("ntheo_pin") / "data" / name
    text = ref.read_text(encoding="utf-8")
    return json.loads(text), text, str(ref)
