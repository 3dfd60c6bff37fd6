"""File input and output: tables in CSV or NPY, and atomic writes.

Conventions:

* CSV tables have a header line; columns are found by name, extra columns are
  ignored.  Floats are written with round-trip precision (``repr``).
* ``.npy`` (chosen by file extension) holds either a plain float array
  ``(N, k)`` whose columns are the required columns in order, or a structured
  array with named fields.  Output ``.npy`` is a structured array (numeric
  fields as float64/int64, text fields as fixed-width unicode), loadable with
  ``np.load(path)`` (no pickle).
* Every writer is atomic (:mod:`.atomic`): a failed run leaves no half-written file.
* Bad input raises :class:`~ntheo_pin.errors.InputFileError` naming the file,
  the 1-based line (the header is line 1) and the column.
"""

from __future__ import annotations

import csv
import io
import math
import os
import re
import sys
from typing import Iterable, Mapping, Sequence

import numpy as np

from ..errors import InputFileError
from .atomic import Output, Outputs, is_npy

__all__ = ["read_table", "TableWriter"]


def _read_npy(path: str, columns: Sequence[str], finite: bool) -> dict[str, np.ndarray]:
    try:
        arr = np.load(path, mmap_mode="r", allow_pickle=False)
    except OSError as exc:
        raise InputFileError(f"cannot read .npy file: {exc.strerror or exc}", file=path) from exc
    except ValueError as exc:
        msg = str(exc)
        if "pickle" in msg:
            msg = "not a .npy file of numbers (object arrays and other formats are refused)"
        raise InputFileError(f"cannot read .npy file: {msg}", file=path) from exc
    out = {}
    if arr.dtype.names:
        if arr.ndim != 1:
            raise InputFileError(f"a structured array must be 1-D, got shape {arr.shape}", file=path)
        for c in columns:
            if c not in arr.dtype.names:
                raise InputFileError(f"missing field; the array has {list(arr.dtype.names)}",
                                     file=path, column=c)
            kind = arr.dtype.fields[c][0]
            if kind.kind not in "iuf":
                raise InputFileError(f"field has dtype {kind}, not a real number", file=path, column=c)
            out[c] = np.asarray(arr[c], dtype=float)
    else:
        if arr.dtype.kind not in "iuf":
            raise InputFileError(f"expected an array of real numbers, got dtype {arr.dtype}", file=path)
        if arr.ndim != 2 or arr.shape[1] != len(columns):
            raise InputFileError(
                f"expected a float array of shape (N, {len(columns)}) with columns "
                f"{list(columns)}, got shape {arr.shape} (use a structured array with named "
                "fields to carry extra columns)", file=path)
        for i, c in enumerate(columns):
            out[c] = np.asarray(arr[:, i], dtype=float)
    n = len(next(iter(out.values()))) if out else 0
    if n == 0:
        raise InputFileError("the file holds no rows", file=path)
    if finite:
        for c in columns:
            bad = ~np.isfinite(out[c])
            if bad.any():
                raise InputFileError(f"row {int(np.flatnonzero(bad)[0])} is not finite",
                                     file=path, column=c)
    return out


_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$|^[+-]?(nan|inf|infinity)$", re.I)


def read_table(path: str | os.PathLike, columns: Sequence[str], *,
               finite: bool = True) -> dict[str, np.ndarray]:
    """Read named float columns from a CSV (with header) or ``.npy`` file.

    Args:
        path: File path; ``-`` reads CSV from stdin.
        columns: Names of the required columns (other columns are ignored).
        finite: Reject NaN and infinity.

    Returns:
        Dict column name -> ``(N,)`` float array (N >= 1).

    Raises:
        InputFileError: unreadable or empty file, missing column, a field that
            is not a number, a non-finite value, a short row; the message names
            the file, the line and the column.
    """
    path = os.fspath(path)
    if is_npy(path):
        return _read_npy(path, columns, finite)
    try:
        if path == "-":
            raw = sys.stdin.buffer.read()
        else:
            with open(path, "rb") as fh:
                raw = fh.read()
    except OSError as exc:
        raise InputFileError(f"cannot read file: {exc.strerror or exc}", file=path) from exc
    try:
        text = raw.decode("utf-8-sig")  # Excel's "CSV UTF-8" starts with a BOM
    except UnicodeDecodeError as exc:
        raise InputFileError(f"not UTF-8 text (byte {exc.start})", file=path,
                             line=raw.count(b"\n", 0, exc.start) + 1) from None
    reader = csv.reader(io.StringIO(text))
    header = None
    for row in reader:
        if any(cell.strip() for cell in row):
            header = [cell.strip() for cell in row]
            break
    if header is None:
        raise InputFileError("the file is empty (a header line is needed)", file=path, line=1)
    hline = reader.line_num
    seen = set()
    for c in header:
        if c and c in seen:
            raise InputFileError(f"duplicate column name {c!r} in the header", file=path,
                                 line=hline, column=c)
        seen.add(c)
    index = {}
    for c in columns:
        if c not in header:
            raise InputFileError(f"missing column; the header has {header}", file=path,
                                 line=hline, column=c)
        index[c] = header.index(c)
    cols: dict[str, list[float]] = {c: [] for c in columns}
    for row in reader:
        if not any(cell.strip() for cell in row):
            continue
        line = reader.line_num
        if len(row) != len(header):
            short = [c for c, j in index.items() if j >= len(row)]
            raise InputFileError(f"row has {len(row)} fields, the header {len(header)}",
                                 file=path, line=line, column=short[0] if short else None)
        for c, j in index.items():
            cell = row[j].strip()
            if not _NUMBER.match(cell):
                raise InputFileError(f"{cell!r} is not a number", file=path, line=line,
                                     column=c)
            x = float(cell)
            if finite and not math.isfinite(x):
                raise InputFileError(f"{cell!r} is not a finite number", file=path, line=line,
                                     column=c)
            cols[c].append(x)
    out = {c: np.asarray(v, dtype=float) for c, v in cols.items()}
    if not out or len(out[columns[0]]) == 0:
        raise InputFileError("the file has a header but no data rows", file=path, line=hline + 1)
    return out


class TableWriter:
    """Streams table chunks into the output's temporary file; commits it on :meth:`close`.

    Memory stays bounded by one chunk: rows are formatted (CSV) or packed (NPY)
    as they come and written to the temporary of an
    :class:`~ntheo_pin.files.atomic.Output` (beside a regular destination, or
    a spool in ``TMPDIR`` for the standard output, a device or a pipe), so a
    failed run (an exception inside the ``with`` block, a signal) writes nothing.
    ``path=None`` or ``-`` is the standard output.  In ``.npy`` output, float
    columns are float64, integer and boolean columns int64, text columns
    fixed-width unicode (at least 16 characters, or the longest text of the
    first chunk); the header, written last, has room for any row count.

    Args:
        path: Output path (``.npy`` by extension, else CSV), None for stdout,
            or an :class:`~ntheo_pin.files.atomic.Output` of a command's
            :class:`~ntheo_pin.files.atomic.Outputs` group: :meth:`close` then
            completes the table and the group commits it with the other outputs.
        columns: Column names in order.

    Raises:
        InputFileError: (at construction) the output path cannot be written;
            (while writing) the disk or ``TMPDIR`` is full.
    """

    def __init__(self, path: str | os.PathLike | Output | None, columns: Sequence[str]) -> None:
        self._group: Outputs | None = None
        if isinstance(path, Output):
            out = path
        else:
            self._group = Outputs()   # fail before any work, not after it
            added = self._group.add("-" if path is None else path, "-o")
            assert added is not None
            out = added
        self._out = out
        self.path = None if out.kind == "stdout" else out.path
        self.columns = list(columns)
        self._npy = out.kind != "stdout" and is_npy(out.path)
        self._spool = _Sink(self)
        self._dtype: np.dtype | None = None
        self._rows = 0
        self._reserve = 0
        self._closed = False

    def write(self, data: Mapping[str, Iterable]) -> None:
        """Append rows: a dict column -> 1-D array (all the same length)."""
        missing = [c for c in self.columns if c not in data]
        if missing:
            raise KeyError(f"missing columns {missing}")
        cols = {c: np.asarray(data[c]) for c in self.columns}
        n = len(cols[self.columns[0]]) if self.columns else 0
        if self._npy:
            self._write_npy(cols, n)
        else:
            self._write_csv(cols)
        self._rows += n

    def _write_csv(self, cols: dict[str, np.ndarray]) -> None:
        text = []
        for c in self.columns:
            a = cols[c]
            if np.issubdtype(a.dtype, np.floating):
                text.append([repr(x) for x in a.astype(float).tolist()])
            else:
                text.append([str(x) for x in a.tolist()])
        if text and text[0]:
            self._spool.write(("\n".join(",".join(r) for r in zip(*text)) + "\n").encode())

    def _write_npy(self, cols: dict[str, np.ndarray], n: int) -> None:
        if self._dtype is None:
            fields = []
            for c in self.columns:
                a = cols[c]
                if np.issubdtype(a.dtype, np.floating):
                    fields.append((c, "<f8"))
                elif np.issubdtype(a.dtype, np.integer) or a.dtype == bool:
                    fields.append((c, "<i8"))
                else:
                    width = max(16, max((len(str(x)) for x in a.tolist()), default=1))
                    fields.append((c, f"<U{width}"))
            self._dtype = np.dtype(fields)
        arr = np.empty(n, dtype=self._dtype)
        for c in self.columns:
            a = cols[c]
            if self._dtype[c].kind == "U":
                a = a.astype(str)
                if a.size and int(np.char.str_len(a).max()) > self._dtype[c].itemsize // 4:
                    raise ValueError(f"text in column {c!r} longer than its .npy field")
            arr[c] = a
        self._spool.write(arr.tobytes())

    def _start(self) -> None:
        """Create the temporary on the first bytes: the CSV header, or room for the NPY header."""
        if self._out.started:
            return
        if self._npy:
            self._reserve = len(_npy_header(self._npy_dtype(), 10 ** 19))
            self._out.write(b" " * self._reserve)
        else:
            self._out.write((",".join(self.columns) + "\n").encode())

    def _npy_dtype(self) -> np.dtype:
        return self._dtype if self._dtype is not None else np.dtype(
            [(c, "<f8") for c in self.columns])

    def close(self) -> None:
        """Complete the table and commit it (atomically), unless it belongs to a group."""
        if self._closed:
            return
        try:
            self._start()
            if self._npy:
                self._out.file.seek(0)
                self._out.write(_npy_header(self._npy_dtype(), self._rows, self._reserve))
                self._out.file.seek(0, os.SEEK_END)
            if self._group is not None:
                self._group.commit()
        finally:
            self._closed = True
            if self._group is not None:
                self._group.discard()

    def discard(self) -> None:
        """Drop what was collected; nothing is written.

        For an output of a command's group, the group discards it (the
        exception that brought us here leaves the group's ``with`` block too).
        """
        self._closed = True
        if self._group is not None:
            self._group.discard()

    def __enter__(self) -> "TableWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.discard()


class _Sink:
    """Where the formatting methods of :class:`TableWriter` write: its output's temporary."""

    def __init__(self, writer: TableWriter) -> None:
        self._writer = writer

    def write(self, data: bytes) -> None:
        self._writer._start()
        self._writer._out.write(data)


def _npy_header(dtype: np.dtype, rows: int, size: int = 0) -> bytes:
    """NPY format 1.0 header of a 1-D array of ``rows`` records, padded to ``size`` bytes.

    Without ``size``: padded to a multiple of 64 (as numpy pads).  The padding is
    spaces before the final newline, which numpy's reader allows.
    """
    descr = np.lib.format.dtype_to_descr(dtype)
    body = ("{'descr': %r, 'fortran_order': False, 'shape': (%d,), }" % (descr, rows)).encode(
        "latin-1")
    fixed = 10 + len(body) + 1
    pad = size - fixed if size else (-fixed) % 64
    if pad < 0 or fixed + pad - 10 > 0xFFFF:
        raise ValueError("npy header does not fit its reserved space")
    hlen = len(body) + pad + 1
    return b"\x93NUMPY\x01\x00" + hlen.to_bytes(2, "little") + body + b" " * pad + b"\n"
