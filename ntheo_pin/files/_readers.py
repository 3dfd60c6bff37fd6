"""Streamed table readers behind :func:`ntheo_pin.files.tables.iter_table`: CSV and NPY in chunks.

CSV.  The header (first non-blank line) is parsed by the ``csv`` module.  The
body is read in blocks of :data:`BLOCK` bytes that end at a line end.  A block
takes the fast path (pyarrow's C++ CSV parser) only when it is ASCII, holds no
quote, no CR other than in CRLF and no line longer than :data:`FIELD_LIMIT`;
pyarrow's float syntax is a subset of Python's ASCII float syntax, and every
value must come out finite.  Anything doubtful, and any pyarrow error, sends
the block to the exact scan (``csv`` module, the ASCII number syntax of
:data:`NUMBER`), which returns the block's values or raises the
:class:`~ntheo_pin.errors.InputFileError` naming file, line and column.  Once
a quote is seen, the rest of the file goes through the exact scan, streamed
(a quoted field may span lines).  Memory is bounded by one block: no line may
be longer than :data:`MAX_LINE` bytes (so ``/dev/zero`` is refused at once).

NPY.  The header is read by numpy's header functions inside a ``try`` (so
a truncated or malformed header is our error, not a ``tokenize`` or
``EOFError``), the array size is checked against the file size, and the data
are read in slices of ``chunk_rows`` rows with ``numpy.fromfile`` (no memory
map: bounded memory and address space whatever the row count).
"""

from __future__ import annotations

import csv
import io
import os
import re
import sys
from collections.abc import Iterator, Sequence

import numpy as np

from ..errors import InputFileError

__all__ = [
    "iter_csv",
    "iter_npy",
    "npy_header",
    "csv_header",
    "parse_npy_header",
    "NUMBER",
    "BLOCK",
    "FIELD_LIMIT",
    "MAX_LINE",
]

#: Bytes per CSV block (one block is parsed at a time).
BLOCK = 8 << 20
#: Longest field [characters] (the csv module's default limit).
FIELD_LIMIT = 131072
#: Longest line [bytes]; a longer one is refused (bounded memory).
MAX_LINE = 4 << 20
#: A block of at most this many bytes goes to the exact scan directly: for a few hundred
#: rows it is quicker than importing pyarrow (the same values either way).
SMALL_BLOCK = 16 << 10
#: A number field: ASCII digits only (``re.ASCII``: no Arabic-Indic, fullwidth or Devanagari digits).
NUMBER = re.compile(
    r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?|[+-]?(?:nan|inf|infinity)", re.IGNORECASE | re.ASCII
)
_BLANK = " \t"


def _decode(raw: bytes, path: str, line0: int) -> str:
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        col = exc.start - raw.rfind(b"\n", 0, exc.start)
        raise InputFileError(
            f"not UTF-8 text (byte {col} of the line)", file=path, line=line0 + raw.count(b"\n", 0, exc.start)
        ) from None


def _lines(text: str, path: str, line0: int) -> list[str]:
    """Lines split at LF (CRLF accepted); a CR anywhere else is refused (old-Mac line ends, stray CR)."""
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    for i, ln in enumerate(lines):
        if "\r" in ln:
            if ln.endswith("\r") and "\r" not in ln[:-1]:
                lines[i] = ln[:-1]
            else:
                raise InputFileError(
                    "carriage return (CR) inside a line: CR-only line ends (old Mac) "
                    "or a stray CR; use LF or CRLF line ends",
                    file=path,
                    line=line0 + i,
                )
    return lines


class _Layout:
    """The header of a CSV file and where the wanted columns are in it."""

    def __init__(self, header: list[str], line: int, columns: Sequence[str], path: str) -> None:
        seen: set[str] = set()
        for c in header:
            if c and c in seen:
                raise InputFileError(f"duplicate column name {c!r} in the header", file=path, line=line, column=c)
            seen.add(c)
        for c in columns:
            if c not in header:
                raise InputFileError(f"missing column; the header has {header}", file=path, line=line, column=c)
        self.header, self.line, self.columns, self.path = header, line, list(columns), path
        self.index = [header.index(c) for c in columns]

    def column_of(self, j: int) -> str:
        return self.header[j] if j < len(self.header) and self.header[j] else f"#{j + 1}"


def _row_values(row: list[str], lay: _Layout, line: int, finite: bool) -> list[float] | None:
    """The wanted values of one parsed row (None for a blank row), or the error of its first bad field."""
    if not any(cell.strip(_BLANK) for cell in row):
        return None
    nh = len(lay.header)
    if len(row) > nh:
        trailing = " (a trailing comma?)" if row[-1].strip(_BLANK) == "" else ""
        raise InputFileError(
            f"row has {len(row)} fields, the header {nh}{trailing}: extra field "
            f"(column {nh + 1}) after the last column",
            file=lay.path,
            line=line,
            column=lay.header[-1],
        )
    if len(row) < nh:
        short = [c for c, j in zip(lay.columns, lay.index) if j >= len(row)]
        raise InputFileError(
            f"row has {len(row)} fields, the header {nh}",
            file=lay.path,
            line=line,
            column=short[0] if short else lay.column_of(len(row)),
        )
    out = []
    for c, j in zip(lay.columns, lay.index):
        cell = row[j].strip(_BLANK)
        if not NUMBER.fullmatch(cell):
            shown = repr(cell) if len(cell) <= 40 else repr(cell[:40]) + f"... ({len(cell)} characters)"
            raise InputFileError(f"{shown} is not a number", file=lay.path, line=line, column=c)
        x = float(cell)
        if finite and not np.isfinite(x):
            raise InputFileError(f"{cell!r} is not a finite number", file=lay.path, line=line, column=c)
        out.append(x)
    return out


def _csv_error(exc: csv.Error, lines: list[str], i: int, lay: _Layout | None, path: str, line: int):
    """Our error for a csv module error on ``lines[i]`` (a field too long: which column)."""
    msg = str(exc)
    if "field larger" in msg:
        fields = lines[i].split(",") if i < len(lines) else []
        j = next((j for j, f in enumerate(fields) if len(f) > FIELD_LIMIT), None)
        col = lay.column_of(j) if (lay is not None and j is not None) else None
        return InputFileError(f"a field is longer than {FIELD_LIMIT} characters", file=path, line=line, column=col)
    return InputFileError(f"cannot parse the line: {msg}", file=path, line=line)


def _exact_rows(lines: list[str], lay: _Layout, line0: int, finite: bool) -> np.ndarray:
    """The exact scan of complete lines (the first is line ``line0``): ``(n, k)`` floats, or raises."""
    out = []
    reader = csv.reader(lines)
    while True:
        try:
            row = next(reader)
        except StopIteration:
            break
        except csv.Error as exc:
            raise _csv_error(exc, lines, reader.line_num - 1, lay, lay.path, line0 + reader.line_num - 1) from None
        vals = _row_values(row, lay, line0 + reader.line_num - 1, finite)
        if vals is not None:
            out.append(vals)
    return np.array(out, dtype=float).reshape(-1, len(lay.columns))


def _fast_block(block: bytes, lay: _Layout) -> np.ndarray | None:
    """Pyarrow's parse of a block, or None when anything is doubtful or the block is small.

    None makes the exact scan decide; small is below :data:`SMALL_BLOCK`.
    """
    if len(block) <= SMALL_BLOCK or not block.isascii() or b'"' in block:
        return None
    if b"\r" in block and block.count(b"\r") != block.count(b"\r\n"):  # (a search, not a count, without CR)
        return None
    ends = np.flatnonzero(np.frombuffer(block, np.uint8) == 10)
    if ends.size == 0 or int(ends[0]) > FIELD_LIMIT or (ends.size > 1 and int(np.diff(ends).max()) > FIELD_LIMIT):
        return None
    import pyarrow as pa
    import pyarrow.csv as pacsv

    names = [f"c{i}" for i in range(len(lay.header))]
    want = [names[j] for j in lay.index]
    try:
        table = pacsv.read_csv(
            io.BytesIO(block),
            read_options=pacsv.ReadOptions(column_names=names, use_threads=False, block_size=len(block) + 1),
            parse_options=pacsv.ParseOptions(newlines_in_values=False, quote_char=False),
            convert_options=pacsv.ConvertOptions(
                include_columns=want,
                column_types={w: pa.float64() for w in want},
                null_values=[],
                strings_can_be_null=False,
            ),
        )
    except (pa.ArrowInvalid, pa.ArrowTypeError, pa.ArrowNotImplementedError):
        return None
    a = np.empty((table.num_rows, len(want)))
    for i, w in enumerate(want):
        col = table.column(w)
        if col.null_count:
            return None
        a[:, i] = col.to_numpy()
    return a if np.isfinite(a).all() else None


def _open(path: str):
    if path == "-":
        if sys.stdin is None:  # started with the standard input closed (<&-)
            raise InputFileError("the standard input is closed: nothing to read", file=path)
        return sys.stdin.buffer
    try:
        return open(path, "rb")
    except OSError as exc:
        raise InputFileError(f"cannot read file: {exc.strerror or exc}", file=path) from None


def _read(fh, n: int, path: str) -> bytes:
    try:
        return fh.read(n)
    except OSError as exc:
        raise InputFileError(f"cannot read file: {exc.strerror or exc}", file=path) from None


def _header(fh, path: str, columns: Sequence[str]) -> tuple[_Layout, bytes, int]:
    """Read up to the header line: ``(layout, bytes after it, line number of the next line)``."""
    buf = _read(fh, BLOCK, path)
    if buf.startswith(b"\xef\xbb\xbf"):
        buf = buf[3:]  # Excel's "CSV UTF-8" starts with a BOM
    line, pos = 1, 0
    while True:
        end = buf.find(b"\n", pos)
        while end < 0 and len(buf) - pos <= MAX_LINE:
            more = _read(fh, BLOCK, path)
            if not more:
                break
            buf += more
            end = buf.find(b"\n", pos)
        if end < 0:
            if len(buf) - pos > MAX_LINE:
                raise InputFileError(f"line longer than {MAX_LINE} bytes (no line end)", file=path, line=line)
            end = len(buf)
        if pos >= len(buf):
            raise InputFileError("the file is empty (a header line is needed)", file=path, line=1)
        text = _lines(_decode(buf[pos:end], path, line), path, line)
        try:
            row = next(csv.reader(text), [])
        except csv.Error as exc:
            raise _csv_error(exc, text, 0, None, path, line) from None
        pos = end + 1
        if any(c.strip(_BLANK) for c in row):
            return _Layout([c.strip(_BLANK) for c in row], line, columns, path), buf[pos:], line + 1
        line += 1


def csv_header(path: str) -> list[str]:
    """The column names of a CSV file's header (its first non-blank line), read alone.

    Raises:
        InputFileError: as :func:`iter_csv` for the header (not found, empty,
            not UTF-8, a stray CR, a line or field too long, duplicate names).
    """
    fh = _open(path)
    try:
        return _header(fh, path, ())[0].header
    finally:
        if sys.stdin is None or fh is not sys.stdin.buffer:
            fh.close()


def iter_csv(path: str, columns: Sequence[str], finite: bool = True) -> Iterator[tuple[int, np.ndarray]]:
    """Yield ``(line of the block's first line, (n, k) values)`` of a CSV file, block by block.

    Raises:
        InputFileError: naming file, line and column (module docstring).
    """
    fh = _open(path)
    try:
        lay, buf, line = _header(fh, path, columns)
        nrows = 0
        eof = False
        while True:
            while not eof and (len(buf) < BLOCK or buf.rfind(b"\n") < 0):
                if len(buf) > MAX_LINE and buf.rfind(b"\n") < 0:
                    raise InputFileError(f"line longer than {MAX_LINE} bytes (no line end)", file=path, line=line)
                more = _read(fh, BLOCK, path)
                eof = not more
                buf += more
            if not buf:
                break
            cut = len(buf) if eof else buf.rfind(b"\n") + 1
            block, buf = buf[:cut], buf[cut:]
            if b'"' in block:  # quoted fields may span lines: the exact scan, streamed, for the rest
                for first, a in _iter_quoted(block + buf, fh, lay, line, finite):
                    nrows += a.shape[0]
                    yield first, a
                break
            fast = _fast_block(block, lay)
            a = (
                fast
                if fast is not None
                else _exact_rows(_lines(_decode(block, path, line), path, line), lay, line, finite)
            )
            if a.shape[0]:
                nrows += a.shape[0]
                yield line, a
            line += block.count(b"\n")
        if nrows == 0:
            raise InputFileError("the file has a header but no data rows", file=path, line=lay.line + 1)
    finally:
        if sys.stdin is None or fh is not sys.stdin.buffer:
            fh.close()


def _iter_quoted(
    head: bytes, fh, lay: _Layout, line: int, finite: bool, rows: int = 65536
) -> Iterator[tuple[int, np.ndarray]]:
    """The exact scan of ``head`` then the rest of ``fh``, streamed; lines bounded by :data:`MAX_LINE`."""
    text = io.TextIOWrapper(io.BufferedReader(_Joined(head, fh)), encoding="utf-8", newline="")
    state = {"line": line}

    def lines():
        while True:
            try:
                s = text.readline(MAX_LINE + 1)
            except UnicodeDecodeError:
                raise InputFileError("not UTF-8 text", file=lay.path, line=state["line"]) from None
            if not s:
                return
            if len(s) > MAX_LINE:
                raise InputFileError(f"line longer than {MAX_LINE} bytes", file=lay.path, line=state["line"])
            body = s[:-1] if s.endswith("\n") else s
            _lines(body + "\n", lay.path, state["line"])  # refuses a stray CR
            state["line"] += 1
            yield body[:-1] if body.endswith("\r") else body

    reader = csv.reader(lines())
    out: list[list[float]] = []
    first = line
    while True:
        try:
            row = next(reader)
        except StopIteration:
            break
        except csv.Error as exc:
            raise InputFileError(f"cannot parse the line: {exc}"[:200], file=lay.path, line=state["line"] - 1) from None
        vals = _row_values(row, lay, line + reader.line_num - 1, finite)
        if vals is not None:
            out.append(vals)
        if len(out) >= rows:
            yield first, np.array(out, dtype=float)
            out, first = [], state["line"]
    if out:
        yield first, np.array(out, dtype=float)


class _Joined(io.RawIOBase):
    """Bytes already read, then the rest of a file, as one raw stream."""

    def __init__(self, head: bytes, fh) -> None:
        self.head, self.fh = head, fh

    def readable(self) -> bool:
        return True

    def readinto(self, b) -> int:
        if self.head:
            n = min(len(b), len(self.head))
            b[:n] = self.head[:n]
            self.head = self.head[n:]
            return n
        return self.fh.readinto(b)


# --------------------------------------------------------------------------- NPY
def parse_npy_header(fh, max_header_size: int) -> tuple[tuple, bool, np.dtype]:
    """``(shape, fortran_order, dtype)`` of the ``.npy`` header at ``fh``'s position.

    Versions 1.0 and 2.0, read without making the array.

    Raises:
        ValueError: ``"Kind: message"`` of whatever numpy's header parser raised (ValueError,
            EOFError, SyntaxError, TokenError...), for the caller's located message.
    """
    try:
        version = np.lib.format.read_magic(fh)
        reader = {(1, 0): np.lib.format.read_array_header_1_0, (2, 0): np.lib.format.read_array_header_2_0}.get(version)
        if reader is None:
            raise ValueError(f"unsupported .npy version {version}")
        return reader(fh, max_header_size=max_header_size)
    except Exception as exc:  # noqa: BLE001 - numpy raises ValueError, EOFError, SyntaxError, TokenError...
        raise ValueError(f"{type(exc).__name__}: {str(exc)[:100]}") from None


def npy_header(path: str):
    """``(shape, fortran_order, dtype, data offset)`` of a ``.npy`` file, checked against its size.

    Raises:
        InputFileError: empty file, not a .npy file, malformed header, object
            dtype, a shape the file is too short for.
    """
    try:
        size = os.path.getsize(path)
        fh = open(path, "rb")  # noqa: SIM115 (closed by the with below; open errors named here)
    except OSError as exc:
        raise InputFileError(f"cannot read .npy file: {exc.strerror or exc}", file=path) from None
    with fh:
        if size == 0:
            raise InputFileError("cannot read .npy file: the file is empty (0 bytes)", file=path)
        try:
            shape, fortran, dtype = parse_npy_header(fh, 1 << 20)
        except ValueError as exc:
            raise InputFileError(f"cannot read .npy file: not a valid .npy header ({exc})", file=path) from None
        offset = fh.tell()
    if dtype.hasobject:
        raise InputFileError("not a .npy file of numbers (object arrays and other formats are refused)", file=path)
    count = 1
    for d in shape:
        if int(d) < 0:
            raise InputFileError(
                f"cannot read .npy file: the header's shape {shape} has a negative dimension", file=path
            )
        count *= int(d)
    if count * dtype.itemsize > size - offset:
        raise InputFileError(
            f"the header says shape {shape} ({count * dtype.itemsize} bytes of data), the file holds {size - offset}",
            file=path,
        )
    return tuple(int(d) for d in shape), bool(fortran), dtype, offset


# complex by design: one check per header field and failure, each with its located message
def iter_npy(  # noqa: C901
    path: str,
    columns: Sequence[str],
    chunk_rows: int,
    finite: bool = True,
) -> Iterator[tuple[int, dict[str, np.ndarray]]]:
    # long: plain and structured arrays, C and Fortran order, each checked and read slice by slice
    """Yield ``(first row, {column: (n,) float})`` slices of a ``.npy`` file (layouts in :mod:`.tables`).

    Raises:
        InputFileError: naming the file (and the column, and the row for non-finite values).
    """
    shape, fortran, dtype, offset = npy_header(path)
    if dtype.names:
        if len(shape) != 1:
            raise InputFileError(f"a structured array must be 1-D, got shape {shape}", file=path)
        for c in columns:
            if c not in dtype.names:
                raise InputFileError(f"missing field; the array has {list(dtype.names)}", file=path, column=c)
            kind = dtype.fields[c][0]
            if kind.kind not in "iuf":
                raise InputFileError(f"field has dtype {kind}, not a real number", file=path, column=c)
    else:
        if dtype.kind not in "iuf":
            raise InputFileError(f"expected an array of real numbers, got dtype {dtype}", file=path)
        if len(shape) != 2 or shape[1] != len(columns):
            raise InputFileError(
                f"expected a float array of shape (N, {len(columns)}) with columns {list(columns)}, got shape "
                f"{shape} (use a structured array with named fields to carry extra columns)",
                file=path,
            )
    n = shape[0] if shape else 0
    if n == 0:
        raise InputFileError("the file holds no rows", file=path)
    width = 1 if dtype.names else len(columns)
    with open(path, "rb") as fh:
        for start in range(0, n, chunk_rows):
            m = min(chunk_rows, n - start)
            out: dict[str, np.ndarray] = {}
            if dtype.names or not fortran:
                fh.seek(offset + start * width * dtype.itemsize)
                a = np.fromfile(fh, dtype=dtype, count=m * width)
                if a.size != m * width:
                    raise InputFileError("the file is shorter than its header says", file=path)
                out = (
                    {c: a[c].astype(float) for c in columns}
                    if dtype.names
                    else {c: a[i::width].astype(float) for i, c in enumerate(columns)}
                )
            else:
                for i, c in enumerate(columns):
                    fh.seek(offset + (i * n + start) * dtype.itemsize)
                    out[c] = np.fromfile(fh, dtype=dtype, count=m).astype(float)
            if finite:
                for c in columns:
                    if not np.isfinite(out[c]).all():
                        bad = start + int(np.flatnonzero(~np.isfinite(out[c]))[0])
                        raise InputFileError(f"row {bad} is not finite", file=path, column=c)
            yield start, out
