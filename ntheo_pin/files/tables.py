"""File input and output: tables in CSV or NPY, and atomic writes.

Conventions:

* CSV tables have a header line; columns are found by name, extra columns are
  ignored.  Numbers use ASCII syntax only.  Floats are written with round-trip
  precision, as ``repr`` writes them (:func:`format_floats`).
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

import ctypes
import os
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputFileError
from ._readers import csv_header, iter_csv, iter_npy, npy_header, parse_npy_header
from .atomic import Output, Outputs, is_npy

if TYPE_CHECKING:  # pyarrow is imported where a table is written (start-up time)
    import pyarrow as pa

__all__ = [
    "read_table",
    "iter_table",
    "table_layout",
    "read_npy_vector",
    "TableWriter",
    "format_floats",
    "parse_npy_header",
    "CHUNK_ROWS",
    "MAX_TABLE_ROWS",
]


#: Rows per chunk of :func:`iter_table` on ``.npy`` input (CSV comes in blocks of about 8 MiB).
CHUNK_ROWS = 262144
#: Most rows :func:`read_table` holds in memory; bigger inputs are for the streaming readers.
MAX_TABLE_ROWS = 50_000_000
#: CSV chunks of at most this many rows are formatted in plain Python (the same bytes as
#: pyarrow's path, :func:`format_floats`), which saves importing pyarrow (about 0.1 s) for a
#: small table; bigger chunks go through pyarrow (C speed, threads).
SMALL_CSV_ROWS = 2048


def iter_table(
    path: str | os.PathLike, columns: Sequence[str], *, chunk_rows: int = CHUNK_ROWS, finite: bool = True
) -> Iterator[tuple[int, dict[str, np.ndarray]]]:
    """Read named float columns from a CSV (with header) or ``.npy`` file in chunks, in bounded memory.

    Yields ``(first, cols)``: ``first`` the 0-based data row of the chunk's
    first row, ``cols`` a dict column name -> ``(n,)`` float64 array.  ``.npy``
    comes in slices of ``chunk_rows`` rows; CSV in blocks of about 8 MiB of
    text (pyarrow's parser where the text is plain, else the exact scan:
    the private module ``_readers`` of this package).

    Raises:
        InputFileError: unreadable or empty file, missing column, a field that
            is not a number (ASCII syntax only), a non-finite value, a short or
            long row, a CR that is not part of CRLF, a field over 131072
            characters, a malformed ``.npy`` header; the message names the
            file, the line and the column.  Raised when the bad chunk is reached.
    """
    path = os.fspath(path)
    if is_npy(path):
        yield from iter_npy(path, columns, chunk_rows, finite)
        return
    first = 0
    for _, a in iter_csv(path, columns, finite):
        yield first, {c: np.ascontiguousarray(a[:, i]) for i, c in enumerate(columns)}
        first += a.shape[0]


def table_layout(path: str | os.PathLike) -> tuple[list[str] | None, tuple[int, ...] | None]:
    """``(column names, shape)`` of a table file, read from its header alone.

    CSV: the header's names, shape None.  ``.npy``: the field names of a
    structured array (None for a plain one) and the array's shape.  The
    standard input (``-``) is not peeked at: ``(None, None)``.

    Raises:
        InputFileError: as :func:`iter_table` for the header (the same message).
    """
    path = os.fspath(path)
    if path == "-":
        return None, None
    if is_npy(path):
        shape, _, dtype, _ = npy_header(path)
        return (list(dtype.names) if dtype.names else None), shape
    return csv_header(path), None


def read_npy_vector(path: str | os.PathLike, what: str, *, limit: int | None = None) -> np.ndarray:
    """A small ``.npy`` file holding a 1-D real array (a configuration), as float64 ``(n,)``.

    Read with the size limit of small inputs
    (:func:`~ntheo_pin.files.inputs.read_input_bytes`), its header checked
    against its bytes before any array is made (``np.load`` of a file object
    allocates the shape its header claims before reading).

    Raises:
        InputFileError: unreadable or too large, a malformed header, not a
            1-D real array, fewer bytes than the header says, NaN or infinity;
            messages start with ``what`` (``"--q0"``) and name the file.
    """
    import io

    from .inputs import read_input_bytes

    path = os.fspath(path)
    data = read_input_bytes(path, InputFileError, what, limit)
    fh = io.BytesIO(data)
    try:
        shape, _, dtype = parse_npy_header(fh, 1 << 16)
    except ValueError as exc:
        raise InputFileError(f"{what}: cannot read the .npy file: {exc}", file=path) from None
    if len(shape) != 1 or dtype.kind not in "iuf" or dtype.hasobject or not shape[0] > 0:
        raise InputFileError(
            f"{what} .npy must hold a 1-D real array (a configuration), got shape {shape}, dtype {dtype}", file=path
        )
    if shape[0] * dtype.itemsize > len(data) - fh.tell():
        raise InputFileError(
            f"{what} .npy: the header says shape {shape}, the file holds {len(data) - fh.tell()} bytes of data",
            file=path,
        )
    out = np.frombuffer(data, dtype=dtype, count=shape[0], offset=fh.tell()).astype(float)
    if not np.isfinite(out).all():
        raise InputFileError(f"{what} .npy holds NaN or infinity", file=path)
    return out


def read_table(path: str | os.PathLike, columns: Sequence[str], *, finite: bool = True) -> dict[str, np.ndarray]:
    """Read named float columns from a CSV (with header) or ``.npy`` file, all at once.

    Args:
        path: File path; ``-`` reads CSV from stdin.
        columns: Names of the required columns (other columns are ignored).
        finite: Reject NaN and infinity.

    Returns:
        Dict column name -> ``(N,)`` float array (N >= 1).

    Raises:
        InputFileError: as :func:`iter_table`, and more than
            :data:`MAX_TABLE_ROWS` rows (use :func:`iter_table`).
    """
    path = os.fspath(path)
    if is_npy(path):
        shape = npy_header(path)[0]
        if shape and shape[0] > MAX_TABLE_ROWS:
            raise InputFileError(
                f"the file holds {shape[0]} rows; this command reads at most {MAX_TABLE_ROWS} rows at once", file=path
            )
    parts: dict[str, list[np.ndarray]] = {c: [] for c in columns}
    rows = 0
    for _, cols in iter_table(path, columns, finite=finite):
        rows += len(cols[columns[0]]) if columns else 0
        if rows > MAX_TABLE_ROWS:
            raise InputFileError(
                f"more than {MAX_TABLE_ROWS} rows; this command reads at most {MAX_TABLE_ROWS} rows at once", file=path
            )
        for c in columns:
            parts[c].append(cols[c])
    return {c: (v[0] if len(v) == 1 else np.concatenate(v)) for c, v in parts.items()}


def format_floats(a: np.ndarray) -> pa.StringArray:
    """Text of float64 values exactly as ``repr`` writes them (shortest round trip), as a pyarrow array.

    pyarrow's cast to string gives the same shortest digits as ``repr`` but
    another notation in places; those are fixed: a one-digit exponent gets
    its leading zero (``1e-7`` -> ``1e-07``), integral values below 1e10 get
    ``.0``, and the magnitude ranges where the two choose differently between
    positional and exponent notation (1e-7 <= |x| < 1e-4, 1e10 <= |x| < 1e16)
    are formatted by ``repr`` itself.  ``nan``, ``inf``, ``-inf`` as repr.

    Where ``ntheo warmup`` saved the compiled formatter (Ryu's digits in ``repr``'s layout,
    :mod:`ntheo_pin.solve.kernels.floatrepr`, checked against ``repr`` when saved) it writes
    the texts instead, about twice as fast, without numba (:mod:`.native`).
    """
    import pyarrow as pa
    import pyarrow.compute as pc

    a = np.ascontiguousarray(a, dtype=np.float64)
    fast = _saved_reprs(a)
    if fast is not None:
        return fast
    with np.errstate(invalid="ignore"):  # signalling NaNs
        zeros = a.size and not a.any() and not np.signbit(a).any()
    if zeros:  # all +0.0 (e.g. pointing_error)
        return pa.array(["0.0"], pa.string()).take(pa.array(np.zeros(a.size, np.int32)))
    s = pc.cast(pa.array(a), pa.string())
    with np.errstate(invalid="ignore"):
        m = np.abs(a)
        integral = (a == np.trunc(a)) & (m < 1e10)
        rare = ((m >= 1e-7) & (m < 1e-4)) | ((m >= 1e10) & (m < 1e16)) | np.isnan(a)
        # pyarrow writes an exponent only below about 1e-6 and from 1e10 on; a one-digit
        # exponent (the only text to fix) only between 1e-9 and 1e-3 or 1e9 and 1e10
        exponent = ((m >= 1e-10) & (m < 1e-3)) | ((m >= 1e9) & (m < 1e10))
    s = _fix_where(s, exponent, lambda t: pc.replace_substring_regex(t, r"e([+-])([0-9])$", r"e\10\2"))
    s = _fix_where(s, integral, lambda t: pc.binary_join_element_wise(t, ".0", ""))
    if rare.any():  # repr of those few, put in place without a round trip through Python strings
        s = pc.replace_with_mask(s, pa.array(rare), pa.array([repr(x) for x in a[rare].tolist()], pa.string()))
    return s


#: The saved formatter: ``int64 reprs(const uint64 *bits, int64 n, uint8 *out, int32 *offsets)``.
REPRS_ARGTYPES = (ctypes.c_void_p, ctypes.c_int64, ctypes.c_void_p, ctypes.c_void_p)
#: Longest text of one float64 (``-1.2345678901234567e-308``).
REPR_MAX_CHARS = 24


def _saved_reprs(a: np.ndarray) -> pa.StringArray | None:
    """The texts of C-contiguous float64 ``a`` by the saved formatter (None: none saved, or too many values)."""
    import pyarrow as pa

    from .native import load

    if not 0 < a.size < (1 << 31) // REPR_MAX_CHARS:
        return None
    fn = load("reprs", ctypes.c_int64, REPRS_ARGTYPES)
    if fn is None:
        return None
    out = np.empty(a.size * REPR_MAX_CHARS, np.uint8)
    offsets = np.empty(a.size + 1, np.int32)
    end = fn(a.ctypes.data, a.size, out.ctypes.data, offsets.ctypes.data)
    return pa.StringArray.from_buffers(a.size, pa.py_buffer(offsets), pa.py_buffer(out[:end]))


def pyarrow_csv_rows(arrays: list[np.ndarray]) -> list[memoryview]:
    """CSV rows of equal-length 1-D columns by pyarrow (floats by :func:`format_floats`), LF line ends.

    Floats as ``repr``, integers as ``str``, texts as they are, booleans as ``str``.
    """
    import pyarrow as pa
    import pyarrow.csv as pacsv

    def text(a):
        if np.issubdtype(a.dtype, np.floating):
            return format_floats(a)
        if np.issubdtype(a.dtype, np.integer):
            return pa.array(a.astype(np.int64))
        if a.dtype.kind == "U":
            return _text_column(a)
        return pa.array(np.asarray(a).astype(str).tolist(), pa.string())  # booleans as str()

    big = [i for i, a in enumerate(arrays) if np.issubdtype(a.dtype, np.floating)]
    if len(arrays[0]) > 65536 and len(big) > 1:  # pyarrow's cast releases the GIL
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(min(len(big), os.cpu_count() or 1)) as pool:
            done = dict(zip(big, pool.map(text, [arrays[i] for i in big])))
    else:
        done = {}
    columns = [done[i] if i in done else text(a) for i, a in enumerate(arrays)]
    if not (columns and len(columns[0])):
        return []
    opts = pacsv.WriteOptions(include_header=False, quoting_style="none")
    buf = pa.BufferOutputStream()
    pacsv.write_csv(pa.Table.from_arrays(columns, names=[f"c{i}" for i in range(len(columns))]), buf, opts)
    return [memoryview(buf.getvalue())]


#: The saved row writer (:func:`ntheo_pin.solve.kernels.floatrepr.write_rows`): int64 rows(kinds,
#: index, ncols, floats, nf, ints, ni, codes, nt, N, texts, n_text_bytes, starts, n_starts, out,
#: capacity, row_max, lo, hi), pointers to C-contiguous int64 / uint64 / uint8 arrays.
ROWS_ARGTYPES = (
    ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int64, ctypes.c_void_p, ctypes.c_int64, ctypes.c_void_p,
    ctypes.c_int64, ctypes.c_void_p, ctypes.c_int64, ctypes.c_int64, ctypes.c_void_p, ctypes.c_int64,
    ctypes.c_void_p, ctypes.c_int64, ctypes.c_void_p, ctypes.c_int64, ctypes.c_int64, ctypes.c_int64,
    ctypes.c_int64,
)  # fmt: skip
#: Most distinct texts of a column the row writer takes (statuses); more go through pyarrow.
ROWS_MAX_TEXTS = 16


def _few_texts(a: np.ndarray, most: int) -> tuple[np.ndarray, list[str]] | None:
    """``(codes (n,) int64, texts)`` of a 1-D unicode array of at most ``most`` distinct texts; None if more.

    Texts in the order they first appear (one comparison pass per text: for statuses).
    """
    codes = np.empty(a.size, np.int64)
    names: list[str] = []
    left = np.ones(a.size, bool)
    first = 0
    while a.size and left[first]:
        if len(names) == most:
            return None
        same = a == a[first]
        codes[same] = len(names)
        names.append(str(a[first]))
        left &= ~same
        first = int(left.argmax())
    return codes, names


def _text_codes(a: np.ndarray) -> tuple[np.ndarray, list[str]] | None:
    """:func:`_few_texts` of a text or boolean column (booleans as ``str``) for the row writer; None if quoted."""
    if a.dtype.kind == "b":
        a = np.where(a, "True", "False")
    if a.dtype.kind != "U":
        return None
    found = _few_texts(a, ROWS_MAX_TEXTS)
    if found is None or any(_NEEDS_QUOTES.intersection(t) for t in found[1]):
        return None
    return found


def saved_csv_rows(
    arrays: list[np.ndarray], fn: Callable[..., int] | None = None, threads: int | None = None
) -> list[memoryview] | None:
    """The bytes of :func:`pyarrow_csv_rows` by the saved compiled row writer, in parts; None without it.

    None too for a column it does not take (another dtype, more than :data:`ROWS_MAX_TEXTS`
    texts, a text needing quotes).  ``fn``: the loaded function (default: the saved one);
    ``threads``: pieces written at once (default: the usable cores, one piece per 65536 rows).
    """
    from ..numba_setup import usable_cores
    from .native import load

    fn = fn if fn is not None else load("rows", ctypes.c_int64, ROWS_ARGTYPES)
    if fn is None or not arrays:
        return None
    N = len(arrays[0])
    kinds: list[int] = []
    index: list[int] = []
    floats: list[np.ndarray] = []
    ints: list[np.ndarray] = []
    codes: list[np.ndarray] = []
    texts: list[str] = []
    row_max = 0
    for a in arrays:
        a = np.asarray(a)
        if np.issubdtype(a.dtype, np.floating):
            kinds.append(0)
            index.append(len(floats))
            floats.append(a.astype(np.float64))
            row_max += REPR_MAX_CHARS + 1
        elif np.issubdtype(a.dtype, np.integer) and a.dtype.kind in "iu" and a.dtype.itemsize <= 8:
            if a.dtype == np.uint64 and a.size and int(a.max()) >= 1 << 63:
                return None
            kinds.append(1)
            index.append(len(ints))
            ints.append(a.astype(np.int64))
            row_max += 21
        else:
            found = _text_codes(a)
            if found is None:
                return None
            kinds.append(2)
            index.append(len(codes))
            codes.append(found[0] + len(texts))
            texts += found[1]
            row_max += max(len(t.encode()) for t in found[1]) + 1 if found[1] else 1
    blobs = [t.encode() for t in texts]
    text = np.frombuffer(b"".join(blobs) or b"\0", np.uint8)
    starts = np.concatenate([[0], np.cumsum([len(b) for b in blobs], dtype=np.int64)]).astype(np.int64)
    table = [np.ascontiguousarray(np.array(kinds, np.int64)), np.ascontiguousarray(np.array(index, np.int64))]
    F = np.stack(floats).view(np.uint64) if floats else np.zeros((0, N), np.uint64)
    ints_a = np.stack(ints) if ints else np.zeros((0, N), np.int64)
    codes_a = np.stack(codes) if codes else np.zeros((0, N), np.int64)
    nt = max(1, min(threads or usable_cores(), N // 65536))
    bounds = [N * i // nt for i in range(nt + 1)]
    outs = [np.empty(max(1, (bounds[i + 1] - bounds[i]) * row_max), np.uint8) for i in range(nt)]
    ends = [0] * nt
    head = (table[0].ctypes.data, table[1].ctypes.data, len(kinds), F.ctypes.data, F.shape[0], ints_a.ctypes.data,
            ints_a.shape[0], codes_a.ctypes.data, codes_a.shape[0], N, text.ctypes.data, text.size,
            starts.ctypes.data, starts.size)  # fmt: skip

    def piece(i: int) -> None:
        ends[i] = fn(*head, outs[i].ctypes.data, outs[i].size, row_max, bounds[i], bounds[i + 1])

    if nt == 1:
        piece(0)
    else:
        import threading

        helpers = [threading.Thread(target=piece, args=(i,), daemon=True) for i in range(1, nt)]
        for t in helpers:
            t.start()
        piece(0)
        for t in helpers:
            t.join()
    if min(ends) < 0:  # a row that did not fit: cannot happen with row_max per row
        return None
    return [memoryview(out[:end].data) for out, end in zip(outs, ends)]


def _text_column(a: np.ndarray):
    """A 1-D unicode array as a pyarrow string array; a column of few texts (statuses) by codes."""
    import pyarrow as pa

    found = _few_texts(a, 16)
    if found is None:  # many texts: pyarrow converts them one by one
        return pa.array(a, pa.string())
    codes, names = found
    return pa.array(names, pa.string()).take(pa.array(codes.astype(np.int32)))


def _fix_where(s, mask: np.ndarray, fix):
    """String array ``s`` with ``fix`` (a pyarrow string function) applied where ``mask`` is true."""
    import pyarrow as pa
    import pyarrow.compute as pc

    where = np.flatnonzero(mask)
    if not where.size:
        return s
    if where.size * 4 > len(s):  # most of the column: on all of it
        return pc.if_else(pa.array(mask), fix(s), s)
    return pc.replace_with_mask(s, pa.array(mask), fix(s.take(pa.array(where))))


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
            self._group = Outputs()  # fail before any work, not after it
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
        """Format the chunk and append it to the spool.

        A chunk of at most :data:`SMALL_CSV_ROWS` rows is formatted in plain Python
        (:func:`_small_csv`), a bigger one by the saved compiled row writer where ``ntheo warmup``
        saved it (:func:`saved_csv_rows`), else by pyarrow (:func:`pyarrow_csv_rows`): the same bytes.
        """
        arrays = [cols[c] for c in self.columns]
        small = _small_csv(arrays) if len(arrays[0]) <= SMALL_CSV_ROWS else None
        if small is not None:
            if small:
                self._spool.write(small)
            return
        parts = saved_csv_rows(arrays)
        for part in pyarrow_csv_rows(arrays) if parts is None else parts:
            if len(part):
                self._spool.write(part)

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
                    width = max(16, _longest_text(a))
                    fields.append((c, f"<U{width}"))
            self._dtype = np.dtype(fields)
        arr = np.empty(n, dtype=self._dtype)
        for c in self.columns:
            a = cols[c]
            if self._dtype[c].kind == "U":
                if a.dtype.kind != "U":
                    a = a.astype(str)
                if a.itemsize > self._dtype[c].itemsize and _longest_text(a) > self._dtype[c].itemsize // 4:
                    raise ValueError(f"text in column {c!r} longer than its .npy field")
            arr[c] = a
        self._spool.write(arr.view(np.uint8).data)

    def _start(self) -> None:
        """Create the temporary on the first bytes: the CSV header, or room for the NPY header."""
        if self._out.started:
            return
        if self._npy:
            self._reserve = len(_npy_header(self._npy_dtype(), 10**19))
            self._out.write(b" " * self._reserve)
        else:
            self._out.write((",".join(self.columns) + "\n").encode())

    def _npy_dtype(self) -> np.dtype:
        return self._dtype if self._dtype is not None else np.dtype([(c, "<f8") for c in self.columns])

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

    def __enter__(self) -> TableWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.discard()


#: Characters that pyarrow's writer (``quoting_style="none"``) cannot write unquoted.
_NEEDS_QUOTES = frozenset(',"\n\r')


def _small_csv(arrays: list[np.ndarray]) -> bytes | None:
    """CSV rows of a small chunk in plain Python, byte for byte as the pyarrow path writes them.

    Floats as ``repr`` (shortest round trip: ``nan``, ``inf``, ``-0.0``, ``1e-07``),
    integers as ``str``, texts as they are, booleans as ``str``; LF line ends.
    None where a text needs quoting (the pyarrow path decides what happens).
    """
    columns = []
    for a in arrays:
        a = np.asarray(a)
        if np.issubdtype(a.dtype, np.floating):
            columns.append([repr(x) for x in a.astype(np.float64).tolist()])
        elif np.issubdtype(a.dtype, np.integer):
            columns.append([str(x) for x in a.astype(np.int64).tolist()])
        else:
            texts = [str(x) for x in a.tolist()]
            if any(_NEEDS_QUOTES.intersection(t) for t in texts):
                return None
            columns.append(texts)
    return "".join(",".join(row) + "\n" for row in zip(*columns)).encode()


def _longest_text(a: np.ndarray) -> int:
    """Characters of the longest ``str()`` of the values of a 1-D array (1 when empty)."""
    if not a.size:
        return 1
    if a.dtype.kind == "U":
        return int(np.char.str_len(a).max())
    return max(len(str(x)) for x in a.tolist())


class _Sink:
    """Where the formatting methods of :class:`TableWriter` write: its output's temporary."""

    def __init__(self, writer: TableWriter) -> None:
        self._writer = writer

    def write(self, data: bytes | memoryview) -> None:
        self._writer._start()
        self._writer._out.write(data)


def _npy_header(dtype: np.dtype, rows: int, size: int = 0) -> bytes:
    """NPY format 1.0 header of a 1-D array of ``rows`` records, padded to ``size`` bytes.

    Without ``size``: padded to a multiple of 64 (as numpy pads).  The padding is
    spaces before the final newline, which numpy's reader allows.
    """
    descr = np.lib.format.dtype_to_descr(dtype)
    # numpy's own header layout, written as numpy.lib.format writes it
    body = ("{'descr': %r, 'fortran_order': False, 'shape': (%d,), }" % (descr, rows)).encode(  # noqa: UP031
        "latin-1"
    )
    fixed = 10 + len(body) + 1
    pad = size - fixed if size else (-fixed) % 64
    if pad < 0 or fixed + pad - 10 > 0xFFFF:
        raise ValueError("npy header does not fit its reserved space")
    hlen = len(body) + pad + 1
    return b"\x93NUMPY\x01\x00" + hlen.to_bytes(2, "little") + body + b" " * pad + b"\n"
