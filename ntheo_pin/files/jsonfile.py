"""Helpers for JSON input files: reading them, and where in the text a field stands."""

from __future__ import annotations

import json
import os
import re
from importlib import resources
from typing import Any, Callable

__all__ = ["read_json", "read_data_json"]


def read_json(path: str | os.PathLike, error: Callable[..., Exception],
              what: str) -> tuple[Any, str]:
    """Read and parse a UTF-8 JSON file, returning ``(data, text)``.

    The text is returned too, so that validation errors can name a line
    (:func:`ntheo_pin.errors.line_of`).

    Args:
        path: The file.
        error: Exception class called as ``error(message, file=, line=)``, e.g.
            :class:`ntheo_pin.errors.InstrumentError`.
        what: What the file holds, for the message (``"error-model"``).

    Raises:
        error: ``"cannot read <what> file: ..."`` (no line) or
            ``"invalid JSON: ..."`` with the line of the syntax error.
    """
    path = os.fspath(path)
    try:
        with open(path, "rb") as fh:
            raw = fh.read()
    except OSError as exc:
        raise error(f"cannot read {what} file: {exc.strerror}", file=path) from exc
    try:
        text = raw.decode("utf-8-sig")  # a leading BOM (as some editors write) is fine
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        raise error(f"not UTF-8 text (byte {exc.start})", file=path, line=line) from None
    try:
        data = json.loads(text, object_pairs_hook=_no_duplicates)
    except json.JSONDecodeError as exc:
        raise error(f"invalid JSON: {exc.msg}", file=path, line=exc.lineno) from exc
    except _DuplicateKey as exc:
        key = exc.args[0]
        raise error(f"duplicate key {key!r} (JSON would silently keep the last one)",
                    file=path, line=_line_of_duplicate(text, key)) from None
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
    hits = [m.start() for m in re.finditer(r'"%s"\s*:' % re.escape(key), text)]
    return text.count("\n", 0, hits[1]) + 1 if len(hits) > 1 else None


def read_data_json(name: str) -> tuple[Any, str, str]:
    """Read and parse a JSON file shipped in ``ntheo_pin/data``: ``(data, text, file)``.

    ``file`` is the path of the resource, for error messages.
    """
    ref = resources.files("ntheo_pin") / "data" / name
    text = ref.read_text(encoding="utf-8")
    return json.loads(text), text, str(ref)
