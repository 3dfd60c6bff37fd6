"""Output files: every path checked before any work, all outputs committed together or none.

One mechanism for every command and every writer of the package
(:class:`Outputs`; :class:`~ntheo_pin.files.tables.TableWriter`,
:func:`atomic_write_text` and :func:`atomic_write_bytes` are thin users of it):

1. **Declared and checked first.**  :meth:`Outputs.add` classifies each path by
   ``os.stat`` (following links), never by its spelling:

   * ``-`` (and exactly ``/dev/stdout``, ``/dev/fd/1``, ``/proc/self/fd/1``) is
     the standard output, written through ``sys.stdout``, never reopened;
   * a missing path is a new regular file: its folder must exist and be writable;
   * a regular file (also under ``/dev/shm`` or reached through ``/proc/self/cwd``)
     is *replaced*: written to a temporary file beside it, then renamed over it
     (the old permissions kept; a symbolic link stays a link to the new file);
   * a character device, FIFO or socket (``/dev/null``, a pipe, a terminal) is a
     *stream*: it cannot be replaced, so it is opened for writing (never for
     appending) when the outputs are committed;
   * a directory, a block device or anything else is refused.

   Two outputs naming the same file, or two on the standard output, are refused;
   so is binary output (a PNG) on a terminal.
2. **Written to temporaries.**  A regular destination gets a temporary
   ``.tmp-<pid>-<start>-<random>-<name>`` in its own folder (same file system:
   the rename is atomic), created when the first byte is written.  ``<pid>`` and
   ``<start>`` (the writer's process id and start time) tell a later run whether
   the writer still runs: the temporaries of the same destination whose writer
   is gone (killed by SIGKILL, a power cut) are removed when a new one is
   created.  Each temporary is registered before it is created, so a signal at
   any moment finds it; streams and the standard
   output are spooled in an anonymous file in ``TMPDIR`` (no name, so nothing
   can be left behind), so a failed run prints nothing.  A write error (a full
   disk, a full ``TMPDIR``) is an :class:`~ntheo_pin.errors.InputFileError`
   naming the file or the temporary folder.
3. **Committed together, or none.**  :meth:`Outputs.commit` flushes and syncs every
   temporary, then writes the streams (they cannot be rolled back: if one fails,
   ``/dev/full`` say, no regular file has been touched yet), then renames every
   temporary over its destination with SIGINT, SIGTERM and SIGHUP held back
   (blocked in this thread, and deferred by the command line's handler, which
   asks :func:`defer_signal`, whichever thread the kernel chose).  A replaced
   file keeps its mode and, when the writer may set it (root), its owner.  On
   an error (or :meth:`Outputs.discard`, or leaving the ``with`` block by an
   exception) every temporary is removed and nothing is written.

The named temporaries alive at any moment are listed in a registry that
:func:`remove_temporaries` empties; the command line calls it from its signal
handlers, and it runs at interpreter exit too.

Every write to a stream (the standard output, a device, a pipe) goes through
:func:`write_all`: it loops until every byte is written (a pipe takes a
short write), waits for a non-blocking descriptor to become writable instead
of dropping the rest, and lets ``BrokenPipeError`` through (the reader went
away).  :class:`FdWriter` is that loop as a raw stream, for the command
line's standard output.
"""

from __future__ import annotations

import atexit
import contextlib
import errno
import io
import os
import re
import secrets
import select
import signal
import stat
import sys
import tempfile
from collections.abc import Callable
from typing import IO, TYPE_CHECKING

from ..errors import InputFileError

if TYPE_CHECKING:  # bytes, bytearray, memoryview, arrays: anything with the buffer protocol
    from typing_extensions import Buffer

__all__ = [
    "STDOUT_NAMES",
    "is_npy",
    "Output",
    "Outputs",
    "check_output_path",
    "remove_temporaries",
    "atomic_write",
    "atomic_write_text",
    "atomic_write_bytes",
    "format_float",
    "write_all",
    "FdWriter",
    "defer_signal",
    "same_file",
]


def is_npy(path: str | os.PathLike | None) -> bool:
    """True when ``path`` ends in ``.npy`` (case-insensitive)."""
    return path is not None and os.fspath(path).lower().endswith(".npy")


#: Names of the standard output: written through ``sys.stdout``, never reopened.
#: Compared with the whole path (``/dev/stdout.csv`` is an ordinary file).
STDOUT_NAMES = ("-", "/dev/stdout", "/dev/fd/1", "/proc/self/fd/1")

#: Temporary files beside their destinations that are being written right now.
_LIVE: set[str] = set()

#: Signals held back while temporaries are renamed over their destinations.
_COMMIT_SIGNALS = {signal.SIGINT, signal.SIGTERM, signal.SIGHUP}


def remove_temporaries() -> None:
    """Unlink every temporary output file still being written (signal handlers, exit).

    Only ``os.unlink`` calls: safe from a signal handler.
    """
    for path in list(_LIVE):
        with contextlib.suppress(OSError):
            os.unlink(path)
        _LIVE.discard(path)


atexit.register(remove_temporaries)


#: Signals received while temporaries are renamed (held back by :func:`defer_signal`).
_HELD: list[int] = []
#: True while :meth:`Outputs._rename_all` runs.
_COMMITTING = [False]


def defer_signal(signum: int) -> bool:
    """Called by a signal handler: True (the signal is held back) while outputs are renamed.

    The signal is raised again when the renames are done.  Python runs its
    handlers in the main thread, but the kernel may deliver a process signal to
    any thread (numba's, a writer's), where blocking it in the main thread does
    not help; this is the hold that works in every case.
    """
    if _COMMITTING[0]:
        _HELD.append(signum)
        return True
    return False


def _release_held() -> None:
    _COMMITTING[0] = False
    held = list(_HELD)
    _HELD.clear()
    for signum in held[:1]:
        signal.raise_signal(signum)


def _process_start(pid: int) -> int | None:
    """Start time of process ``pid`` (clock ticks since boot, ``/proc``), or None when unknown."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            fields = fh.read().rsplit(b")", 1)[1].split()
        return int(fields[19])
    except (OSError, IndexError, ValueError):
        return None


#: This process's start time, in the names of its temporaries (0: unknown).
_START = _process_start(os.getpid()) or 0

_TMP_NAME = re.compile(r"\.tmp-([0-9]+)-([0-9]+)-[0-9a-f]+-(.+)\Z", re.S)


def _writer_gone(pid: int, start: int) -> bool:
    """True when the process that named a temporary ``pid``/``start`` no longer runs."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except OSError:
        pass  # it exists (another user's): compare the start times
    now = _process_start(pid)
    return now is not None and start != 0 and now != start


def _remove_abandoned(folder: str, base: str) -> None:
    """Unlink the temporaries of destination ``base`` in ``folder`` whose writer is gone."""
    try:
        names = os.listdir(folder)
    except OSError:
        return
    for name in names:
        m = _TMP_NAME.match(name)
        if m is None or m.group(3) != base:
            continue
        if _writer_gone(int(m.group(1)), int(m.group(2))):
            with contextlib.suppress(OSError):
                os.unlink(os.path.join(folder, name))


def _create_temporary(folder: str, base: str) -> tuple[int, str]:
    """``(fd, path)`` of a new temporary for ``base``, registered before it exists."""
    _remove_abandoned(folder, base)
    for _ in range(100):
        tmp = os.path.join(folder, f".tmp-{os.getpid()}-{_START}-{secrets.token_hex(4)}-{base}")
        _LIVE.add(tmp)  # first: a signal right after the creation finds it
        try:
            fd = os.open(tmp, os.O_RDWR | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0), 0o600)
        except FileExistsError:
            _LIVE.discard(tmp)
            continue
        except OSError:
            _LIVE.discard(tmp)
            raise
        return fd, tmp
    raise FileExistsError(errno.EEXIST, "no free temporary file name", folder)


def _wait_writable(fd: int) -> None:
    """Block until a non-blocking descriptor takes more bytes (or has an error to report)."""
    if hasattr(select, "poll"):
        p = select.poll()
        p.register(fd, select.POLLOUT)
        p.poll()
    else:  # pragma: no cover - systems without poll
        select.select([], [fd], [fd])


def write_all(fd: int, data: Buffer) -> None:
    """Write every byte of ``data`` to descriptor ``fd``.

    A short write (a pipe, a signal) is continued where it stopped; on a
    non-blocking descriptor (``EAGAIN``) the rest is written when ``poll`` says
    the descriptor is writable again.

    Raises:
        BrokenPipeError: the reader went away.
        OSError: any other write error (``ENOSPC`` of ``/dev/full``...).
    """
    view = memoryview(data).cast("B")
    while len(view):
        try:
            n = os.write(fd, view)
        except BlockingIOError:
            _wait_writable(fd)
            continue
        if n <= 0:
            raise OSError(errno.EIO, "the write made no progress")
        view = view[n:]


class FdWriter(io.RawIOBase):
    """A raw, write-only stream on a descriptor whose every write is :func:`write_all`.

    It never closes the descriptor.  After a failed write it keeps the error
    (:attr:`error`) and drops what it is given afterwards (the caller has been
    told; a second failure at interpreter exit would only print "Exception
    ignored").
    """

    def __init__(self, fd: int) -> None:
        super().__init__()
        self.fd = fd
        self.error: OSError | None = None

    def writable(self) -> bool:
        """True: a writer."""
        return True

    def fileno(self) -> int:
        """The file descriptor written to."""
        return self.fd

    def isatty(self) -> bool:
        """True when the descriptor is a terminal (False once it is unusable)."""
        try:
            return os.isatty(self.fd)
        except OSError:
            return False

    def write(self, b: Buffer) -> int:
        """Write all of ``b`` (retrying short writes); after a failure, swallow it (kept in :attr:`error`)."""
        n = len(memoryview(b).cast("B"))
        if self.error is not None:
            return n
        try:
            write_all(self.fd, b)
        except OSError as exc:
            self.error = exc
            raise
        return n

    def close(self) -> None:
        """Mark the writer closed; the descriptor stays open (it is the process's)."""
        super().close()  # the descriptor stays open


def same_file(a: os.stat_result, b: os.stat_result) -> bool:
    """True when two ``os.stat`` results are the same file (``st_dev`` and ``st_ino``)."""
    return (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)


def _refuse(message: str, shown: str) -> InputFileError:
    return InputFileError(f"cannot write the output: {message}", file=shown)


class Output:
    """One output of an :class:`Outputs` group: where it goes, and its temporary file.

    Attributes:
        path: The path as given (for messages); ``"-"`` for the standard output.
        kind: ``"stdout"``, ``"stream"`` (device, FIFO, socket) or ``"file"``.
        real: The file to replace (links resolved), for ``"file"``; else the path.
        what: The option that named it (``"-o"``, ``"--report"``), for messages.
    """

    def __init__(self, path: str, kind: str, real: str, what: str) -> None:
        self.path, self.kind, self.real, self.what = path, kind, real, what
        self._fh: IO[bytes] | None = None
        self._tmp: str | None = None
        self.committed = False
        self._unsynced = 0
        self._syncer: _Syncer | None = None

    # ------------------------------------------------------------------ writing
    @property
    def file(self) -> IO[bytes]:
        """The binary, seekable temporary file (created on first use)."""
        if self._fh is None:
            self._fh = self._open()
        return self._fh

    @property
    def started(self) -> bool:
        """True once the temporary file exists."""
        return self._fh is not None

    def _open(self) -> IO[bytes]:
        if self.kind == "file":
            folder = os.path.dirname(self.real)
            try:
                fd, tmp = _create_temporary(folder, os.path.basename(self.real))
            except OSError as exc:
                raise _refuse(
                    f"cannot create a temporary file in {folder!r}: {exc.strerror or exc}", self.path
                ) from exc
            self._tmp = tmp
            return os.fdopen(fd, "w+b")
        folder = tempfile.gettempdir()
        try:
            return tempfile.TemporaryFile(dir=folder)  # anonymous: nothing to clean up
        except OSError as exc:
            raise self.spool_error(exc) from exc

    def spool_error(self, exc: OSError) -> InputFileError:
        """The error for a failed write of this output's temporary (names the folder)."""
        if self.kind == "file":
            return _refuse(exc.strerror or str(exc), self.path)
        return _refuse(
            f"cannot spool the output in the temporary folder "
            f"{tempfile.gettempdir()!r} (TMPDIR): {exc.strerror or exc}",
            self.path,
        )

    def write(self, data: bytes | memoryview) -> None:
        """Append bytes to the temporary file (write errors are our own error)."""
        try:
            self.file.write(data)
        except OSError as exc:
            raise self.spool_error(exc) from exc
        if self.kind == "file":
            self._unsynced += len(data)
            if self._unsynced >= SYNC_BYTES:  # the disk writes while we work on
                self._unsynced = 0
                if self._syncer is None:
                    self._syncer = _Syncer()
                self._syncer.sync(self.file)

    def write_text(self, text: str) -> None:
        """Append text as UTF-8."""
        self.write(text.encode("utf-8"))

    # ------------------------------------------------------------------ committing
    def _flush(self) -> None:
        fh = self.file  # an output never written is committed empty
        try:
            self._stop_syncer()
            fh.flush()
            if self.kind == "file":
                os.fsync(fh.fileno())
        except OSError as exc:
            raise self.spool_error(exc) from exc

    def _stop_syncer(self) -> None:
        """Wait for the background syncs (an error of theirs is raised here: the final fsync's)."""
        syncer, self._syncer = self._syncer, None
        if syncer is not None:
            syncer.stop()

    def _copy_to_stream(self) -> None:
        fh = self.file
        fh.seek(0)
        try:
            if self.kind == "stdout":
                sys.stdout.flush()
                binary = getattr(sys.stdout, "buffer", None)
                if binary is None:  # a text-only stand-in (a test's StringIO)
                    sys.stdout.write(fh.read().decode("utf-8", "surrogateescape"))
                else:
                    binary.flush()
                    _copy(fh, binary)
                    binary.flush()
            else:
                with open(self.real, "wb", buffering=0) as dest:
                    _copy(fh, dest)
        except BrokenPipeError:
            raise
        except OSError as exc:
            raise _refuse(exc.strerror or str(exc), self.path) from exc
        self.committed = True

    def _rename(self) -> None:
        assert self._fh is not None
        assert self._tmp is not None
        self._fh.close()
        umask = os.umask(0)
        os.umask(umask)
        try:
            st: os.stat_result | None = os.stat(self.real)
        except OSError:
            st = None
        mode = 0o666 & ~umask if st is None else st.st_mode & 0o7777
        if st is not None and (st.st_uid, st.st_gid) != (os.geteuid(), os.getegid()):
            try:  # root keeps the owner; anyone may keep a group of theirs
                os.chown(self._tmp, st.st_uid, st.st_gid)
            except OSError:
                pass
        os.chmod(self._tmp, mode)  # created 0600; keep the usual (or the old) mode
        os.replace(self._tmp, self.real)
        _LIVE.discard(self._tmp)
        self._tmp = None
        self.committed = True

    def discard(self) -> None:
        """Close and remove the temporary file; the destination is not touched."""
        try:
            self._stop_syncer()  # before the file is closed
        except OSError:
            pass
        if self._fh is not None and not self._fh.closed:
            with contextlib.suppress(OSError):
                self._fh.close()
        if self._tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(self._tmp)
            _LIVE.discard(self._tmp)
            self._tmp = None


#: Bytes written to a regular output's temporary between two background syncs.
SYNC_BYTES = 32 << 20


class _Syncer:
    """``fdatasync`` of a temporary in a background thread, as it grows.

    The final ``fsync`` before the rename (:meth:`Output._flush`) then finds
    little left to write, and the disk works while the command computes.
    At most one sync runs; a request while one runs is dropped (the next one,
    or the final ``fsync``, covers its bytes).
    """

    def __init__(self) -> None:
        import threading

        self._pending: threading.Thread | None = None
        self._error: OSError | None = None

    def sync(self, fh: IO[bytes]) -> None:
        import threading

        if self._pending is not None and self._pending.is_alive():
            return
        try:
            fh.flush()
        except OSError:
            return  # the caller's next write or the final flush reports it
        self._pending = threading.Thread(target=self._run, args=(fh.fileno(),), daemon=True)
        self._pending.start()

    def _run(self, fd: int) -> None:
        try:
            getattr(os, "fdatasync", os.fsync)(fd)
        except OSError as exc:
            self._error = exc

    def stop(self) -> None:
        if self._pending is not None:
            self._pending.join()
            self._pending = None
        if self._error is not None:
            raise self._error


def _copy(src: IO[bytes], dest) -> None:
    """Copy ``src`` to ``dest``: every byte (:func:`write_all` where ``dest`` has a descriptor)."""
    try:
        fd: int | None = dest.fileno()
    except (AttributeError, OSError, ValueError):
        fd = None  # a test's in-memory stand-in
    while True:
        block = src.read(1 << 22)
        if not block:
            return
        if fd is None:
            dest.write(block)
        else:
            write_all(fd, block)


def _classify(shown: str, what: str) -> tuple[str, str, tuple[int, int] | None]:
    """``(kind, real path, (st_dev, st_ino) or None)`` of an output path, or refuse it."""
    if shown in STDOUT_NAMES:
        return "stdout", shown, None
    if not shown:
        raise _refuse("empty path", shown)
    try:
        st = os.stat(shown)
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise _refuse(exc.strerror or str(exc), shown) from exc
    if st is None:
        real = os.path.realpath(shown)
        folder = os.path.dirname(real)
        if not os.path.isdir(folder):
            raise _refuse(f"the output folder {folder!r} does not exist", shown)
        if not os.access(folder, os.W_OK):
            raise _refuse(f"the output folder {folder!r} is not writable", shown)
        return "file", real, None
    ident = (st.st_dev, st.st_ino)
    mode = st.st_mode
    if stat.S_ISDIR(mode):
        raise _refuse("the output path is a directory", shown)
    if stat.S_ISREG(mode):
        real = os.path.realpath(shown)
        if not os.access(real, os.W_OK):
            raise _refuse("the output file is not writable", shown)
        if not os.access(os.path.dirname(real), os.W_OK):
            raise _refuse(
                f"the output folder {os.path.dirname(real)!r} is not writable "
                "(the file is replaced, not rewritten in place)",
                shown,
            )
        return "file", real, ident
    if stat.S_ISCHR(mode) or stat.S_ISFIFO(mode) or stat.S_ISSOCK(mode):
        if not os.access(shown, os.W_OK):
            raise _refuse("the output is not writable", shown)
        return "stream", shown, ident
    raise _refuse("not a regular file, a character device or a pipe", shown)


class Outputs:
    """The outputs of one command: checked when declared, committed together or not at all.

    Example:
    ```python
    with Outputs() as outs:                      # before any work
        inst = outs.add(args.output, "-o")       # '-' is the standard output
        rep = outs.add(args.report, "--report")  # None: not wanted -> None
        ...                                      # the work
        inst.write_text(text)
    # leaving the block: every output committed; by an exception: none
    ```

    Raises:
        InputFileError: (from :meth:`add`) a path that cannot be written, two
            outputs on one file; (from :meth:`commit`) a write that failed (full
            disk, full ``TMPDIR``, ``/dev/full``), after which nothing was replaced.
    """

    def __init__(self) -> None:
        self.items: list[Output] = []
        self._idents: dict[object, str] = {}
        self.done = False

    @property
    def uses_stdout(self) -> bool:
        """True when some output goes to the standard output (summaries go to stderr then)."""
        return any(o.kind == "stdout" for o in self.items)

    def add(
        self, path: str | os.PathLike | None, what: str = "-o", *, suffix: str | None = None, binary: bool = False
    ) -> Output | None:
        """Declare and check one output; ``None`` (output not wanted) returns None.

        Args:
            path: The destination; ``-`` is the standard output.
            what: The option naming it, for messages.
            suffix: Required file extension (``".png"``) of a regular file;
                standard output, devices and pipes need none.
            binary: Refuse the standard output when it is a terminal.
        """
        if path is None:
            return None
        shown = os.fspath(path)
        kind, real, ident = _classify(shown, what)
        if kind == "file" and suffix and not real.lower().endswith(suffix) and not shown.lower().endswith(suffix):
            raise InputFileError(
                f"{what} {shown!r} must end in {suffix} (or be '-' for the standard output)", file=shown
            )
        if kind == "stdout" and binary and _stdout_is_a_tty():
            raise InputFileError(f"{what}: binary output on a terminal; redirect it or name a file", file=shown)
        keys: list[object] = [("real", real)] if kind != "stdout" else ["stdout"]
        if ident is not None:
            keys.append(ident)
        for key in keys:
            if key in self._idents:
                raise InputFileError(
                    f"{what} and {self._idents[key]} name the same {'standard output' if key == 'stdout' else 'file'}",
                    file=shown,
                )
        for key in keys:
            self._idents[key] = what
        out = Output(shown, kind, real, what)
        self.items.append(out)
        return out

    def commit(self) -> None:
        """Write every output: sync the temporaries, write the streams, rename the files."""
        if self.done:
            return
        try:
            for o in self.items:
                o._flush()
            for o in self.items:
                if o.kind != "file":
                    o._copy_to_stream()
            self._rename_all()
        finally:
            self.done = True
            self.discard()

    def _rename_all(self) -> None:
        files = [o for o in self.items if o.kind == "file"]
        if not files:
            return
        blocked = _block_signals()
        _COMMITTING[0] = True
        try:
            for o in files:
                try:
                    o._rename()
                except OSError as exc:
                    done = [p.path for p in files if p.committed]
                    raise _refuse(f"{exc.strerror or exc} (already replaced: {done or 'none'})", o.path) from exc
        finally:
            _unblock_signals(blocked)
            _release_held()

    def discard(self) -> None:
        """Remove every temporary; destinations not yet committed are left untouched."""
        for o in self.items:
            o.discard()
        self.done = True

    def __enter__(self) -> Outputs:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.commit()
        else:
            self.discard()


def _stdout_is_a_tty() -> bool:
    try:
        return sys.stdout.isatty()
    except (AttributeError, ValueError):
        return False


def _block_signals() -> set | None:
    try:
        return signal.pthread_sigmask(signal.SIG_BLOCK, _COMMIT_SIGNALS)
    except (AttributeError, OSError, ValueError):
        return None


def _unblock_signals(old: set | None) -> None:
    if old is not None:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def check_output_path(path: str | os.PathLike) -> str:
    """Check, before any work, that ``path`` can be written; return the file to write.

    The classification of :class:`Outputs` (by ``os.stat``): the real path of a
    regular file (links resolved), the path itself for the standard output, a
    device or a pipe.

    Raises:
        InputFileError: the path is a directory, its folder does not exist or
            is not writable.
    """
    return _classify(os.fspath(path), "-o")[1]


def atomic_write(path: str | os.PathLike, write: Callable[[IO[bytes]], object]) -> None:
    """Write through ``write(fh)`` to a temporary, then commit it to ``path`` (an :class:`Outputs`).

    A regular file is replaced by rename (links followed); a device, FIFO or the
    standard output (``-``) is written in place, only after ``write`` succeeded.
    """
    with Outputs() as outs:
        out = outs.add(path)
        assert out is not None
        try:
            write(out.file)
        except OSError as exc:
            raise out.spool_error(exc) from exc


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write text (UTF-8) to ``path`` atomically (``-``: the standard output)."""
    atomic_write(path, lambda fh: fh.write(text.encode("utf-8")))


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write bytes to ``path`` atomically (``-``: the standard output)."""
    atomic_write(path, lambda fh: fh.write(data))


def format_float(x: float) -> str:
    """Shortest round-trip text of a float (``repr``)."""
    return repr(float(x))
