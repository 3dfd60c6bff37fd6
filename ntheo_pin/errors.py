"""Exceptions raised by ntheo_pin.

One base class, :class:`NTheoError`, with specific subclasses.  Every error
raised for bad user input names what is wrong: the field (``laser_axis.direction``),
and where known the file and the line.  The command line turns these into a
message on stderr and exit code 2.
"""

from __future__ import annotations

import json
import re
from collections.abc import Sequence

__all__ = [
    "NTheoError",
    "InstrumentError",
    "InputFileError",
    "SolverError",
    "ViewerError",
    "ErrorModelError",
    "line_of",
    "short_repr",
]


class NTheoError(Exception):
    """Base class of every error raised on purpose by ntheo_pin."""


def _where(file: str | None, line: int | None) -> str:
    if file is None:
        return ""
    if line is None:
        return f"{file}: "
    return f"{file}:{line}: "


def line_of(text: str | None, path: Sequence[str]) -> int | None:
    """Best-effort 1-based line of a dotted key path in JSON text, for error messages.

    Each key of ``path`` (``["tracker", "a_um"]`` for ``tracker.a_um``) is
    searched as ``"key":`` from the position of the key before it.  Falls back
    to the line of the deepest key of the path that is present (the enclosing
    object for a missing key), and to line 1 for the top level (empty path).

    Args:
        text: The JSON text, or None / empty for in-memory data.
        path: Keys from the top level down.

    Returns:
        The line number (>= 1), or None when there is no text.
    """
    if not text:
        return None
    pos = 0
    for key in path:
        spellings = {re.escape(f'"{key}"'), re.escape(json.dumps(key))}  # as is, or escaped
        m = re.compile(r"(?:{})\s*:".format("|".join(sorted(spellings)))).search(text, pos)
        if m is None:
            break
        pos = m.start()
    return text.count("\n", 0, pos) + 1


def short_repr(x: object, limit: int = 40) -> str:
    """``repr(x)`` cut to ``limit`` characters, for messages (a field of a file may be huge).

    An integer of 40 digits or more is described by its size (its text may be
    too long to convert).
    """
    if isinstance(x, int) and abs(x) >= 10**40:
        return f"<an integer of about {int(x.bit_length() * 0.30103) + 1} digits>"
    r = repr(x)
    return r if len(r) <= limit else r[: limit - 3] + "..."


class InstrumentError(NTheoError, ValueError):
    """An instrument description is invalid.

    Attributes:
        field: Dotted name of the offending field, e.g. ``"laser_axis.direction"``.
        file: Path of the file being read, or None for in-memory data.
        line: 1-based line number in that file where the field is, or None.
    """

    def __init__(
        self, message: str, field: str | None = None, file: str | None = None, line: int | None = None
    ) -> None:
        self.field = field
        self.file = file
        self.line = line
        self.reason = message
        prefix = _where(file, line)
        fld = f"field '{field}': " if field else ""
        super().__init__(f"{prefix}{fld}{message}")


class InputFileError(NTheoError, ValueError):
    """A data file (CSV, NPY, JSON map) is unusable.

    Attributes:
        file: Path of the file.
        line: 1-based line number of the first bad line, or None.
        column: Name of the offending column, or None.
    """

    def __init__(
        self, message: str, file: str | None = None, line: int | None = None, column: str | None = None
    ) -> None:
        self.file = file
        self.line = line
        self.column = column
        self.reason = message
        col = f"column '{column}': " if column else ""
        super().__init__(f"{_where(file, line)}{col}{message}")


class SolverError(NTheoError, ValueError):
    """A solver was called with arguments it cannot use (bad shapes, bad face...).

    The one error class of the solve layer and of the URDF chain's aiming
    (``ChainAimer.aim``): both check their options in :mod:`ntheo_pin.solve.options`.
    """


class ViewerError(SolverError):
    """The viewer (:mod:`ntheo_pin.viz`) cannot draw what it was given.

    A bad face, an empty or too large result, a trajectory out of order, a page it cannot write.

    A :class:`SolverError`, so that a bad face or result is caught by the same
    ``except`` whether it reached a solver or the viewer.
    """


class ErrorModelError(NTheoError, ValueError):
    """An error-model description (accuracy simulation) is invalid.

    Attributes:
        field: Dotted name of the offending field (``"tracker.a_um"``) or None.
        file: Path of the file, or None for in-memory data.
        line: 1-based line of the field in the file, or None.
    """

    def __init__(
        self, message: str, field: str | None = None, file: str | None = None, line: int | None = None
    ) -> None:
        self.field, self.file, self.line, self.reason = field, file, line, message
        fld = f"field '{field}': " if field else ""
        super().__init__(f"{_where(file, line)}{fld}{message}")
