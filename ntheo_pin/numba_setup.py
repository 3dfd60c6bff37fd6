"""Where numba caches the compiled kernels, what a first run says, and the thread setting.

Numba compiles the kernels (``@numba.njit(cache=True)`` in :mod:`ntheo_pin.solve`
and :mod:`ntheo_pin.robot`) on their first call, about 20 s for all of them, and
caches the machine code on disk.  :func:`configure`, run by those two packages'
``__init__`` before numba is imported, points the cache (the environment
variable ``NUMBA_CACHE_DIR``) to a folder named after the package version and
a hash of the source of every kernel module and of every package module they
import (:func:`cache_key`).  Editing any of them gives a new folder, so a kernel
never runs stale code of another file (numba alone checks only the function's
own file).  The first writable of:

1. ``$NUMBA_CACHE_DIR/ntheo_pin/KEY`` when the user set ``NUMBA_CACHE_DIR``;
2. ``<package>/__pycache__/kernels-KEY`` (a writable install, a clone);
3. ``$XDG_CACHE_HOME/ntheo_pin/KEY``, by default ``~/.cache/ntheo_pin/KEY``
   (a read-only install: system site-packages, a container image).

Where none is writable the kernels are compiled in memory for the run (a
one-line note on stderr), never an error.  Folders of other keys not used for
a day are removed when a new one is made.  Setting ``NUMBA_CACHE_DIR`` for the
process also moves the cache of any other numba code in it.

:func:`compile_notice` says on stderr when a kernel must be compiled (a cache
miss), with a progress line on a terminal; :func:`announce` says it at once,
before numba is imported, where :func:`cache_is_empty` tells that a command
will compile.  :func:`check_numba_threads`
refuses a ``NUMBA_NUM_THREADS`` that numba cannot use.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import re
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import TextIO

from .errors import NTheoError

__all__ = [
    "CACHE_ENV",
    "THREADS_ENV",
    "CacheChoice",
    "announce",
    "cache_is_empty",
    "cache_key",
    "cache_candidates",
    "configure",
    "check_numba_threads",
    "compile_notice",
    "kernel_files",
    "kernel_modules",
    "usable_cores",
    "user_cache_root",
    "NOTICE",
]

#: numba's cache folder variable: set by :func:`configure`; the user's value is a root.
CACHE_ENV = "NUMBA_CACHE_DIR"
#: numba's thread-pool size variable.
THREADS_ENV = "NUMBA_NUM_THREADS"
#: The value :func:`configure` gave :data:`CACHE_ENV`, and the user's value it replaced
#: (empty: none), so that a child process that inherits them does not take ours for the user's.
_OURS_ENV = "_NTHEO_PIN_NUMBA_CACHE_DIR"
_ROOT_ENV = "_NTHEO_PIN_USER_NUMBA_CACHE_DIR"
#: Folders of other keys unused this long are removed when a new one is made [s].
STALE_AFTER_S = 86400.0

#: How long a first command compiles (an aim's kernels; ``ntheo warmup``, all of them: about a minute).
ESTIMATE = "about 20 s"
#: The first line on stderr when a kernel must be compiled (``{when}``: once / for this run only).
_NOTICE = "ntheo: compiling the aiming kernels for this machine, {when} ({estimate})..."
NOTICE = _NOTICE.format(when="once", estimate=ESTIMATE)
_NOTICE_MEMORY = _NOTICE.format(when="for this run only", estimate=ESTIMATE)

_PKG = Path(__file__).resolve().parent
_SELF = "numba_setup.py"  # imports numba for the notice; defines no kernel
_NUMBA_IMPORT = re.compile(rb"(?:import|from)[ \t]+numba\b")
_RELATIVE_IMPORT = re.compile(rb"from[ \t]+(\.+)([\w.]*)[ \t]+import[ \t]+\(?([\w, \t]*)")


class CacheChoice:
    """The outcome of :func:`configure` (a plain class: dataclasses would slow ``ntheo --help``)."""

    __slots__ = ("path", "tried")

    def __init__(self, path: Path | None, tried: list[Path]) -> None:
        #: The cache folder in use (None: compiled in memory).
        self.path = path
        #: The folders tried, in order (:func:`cache_candidates`).
        self.tried = tried

    def __repr__(self) -> str:
        return f"CacheChoice(path={self.path!r}, tried={self.tried!r})"


_choice: CacheChoice | None = None
_announced = False


def _sources(pkg: Path) -> dict[str, bytes]:
    """Every ``.py`` file of the package, by its path relative to ``pkg`` (``solve/kernels/drivers.py``)."""
    out = {}
    for root, dirs, files in os.walk(pkg):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__")
        for name in sorted(files):
            if name.endswith(".py"):
                path = os.path.join(root, name)
                with open(path, "rb") as fh:
                    out[os.path.relpath(path, pkg).replace(os.sep, "/")] = fh.read()
    return out


def _imported(rel: str, text: bytes, known: dict[str, bytes]) -> set[str]:
    """The package files that ``rel`` imports with ``from .x import y`` (modules or their names)."""
    out = set()
    here = rel.split("/")[:-1]
    lines = (ln.lstrip() for ln in text.splitlines() if b"from ." in ln)
    for m in filter(None, map(_RELATIVE_IMPORT.match, lines)):
        dots, mod, names = m.group(1).decode(), m.group(2).decode(), m.group(3).decode()
        base = here[: len(here) - len(dots) + 1]  # '.': this package, '..': its parent
        parts = base + [p for p in mod.split(".") if p]
        for name in [n.strip() for n in names.split(",") if n.strip()] + [""]:
            stem = "/".join(parts + ([name] if name else []))
            for cand in (f"{stem}.py", f"{stem}/__init__.py"):
                if cand in known:
                    out.add(cand)
    return out


def kernel_modules(pkg: Path = _PKG) -> dict[str, bytes]:
    """The files the compiled kernels depend on.

    Those that import numba, and every package file they import, transitively (their constants are
    compiled into the kernels).

    Returns:
        ``{path relative to pkg: bytes}``.
    """
    known = _sources(pkg)
    todo = [
        rel
        for rel, text in known.items()
        if rel != _SELF
        and b"numba" in text
        and any(_NUMBA_IMPORT.match(ln.lstrip()) for ln in text.splitlines() if b"numba" in ln)
    ]
    seen: set[str] = set()
    while todo:
        rel = todo.pop()
        if rel in seen:
            continue
        seen.add(rel)
        todo.extend(_imported(rel, known[rel], known) - seen)
    return {rel: known[rel] for rel in sorted(seen)}


def kernel_files(pkg: Path = _PKG) -> list[str]:
    """The paths (relative to ``pkg``) that :func:`cache_key` hashes."""
    return list(kernel_modules(pkg))


def _version() -> str:
    """The installed version, from the name of the first ``ntheo_pin-VERSION.dist-info`` on sys.path.

    As importlib.metadata finds it, without its 10-20 ms of parsing; "unknown" if none.
    """
    for entry in sys.path:
        try:
            names = os.listdir(entry or ".")
        except OSError:
            continue
        for name in names:
            if name.startswith("ntheo_pin-") and name.endswith(".dist-info"):
                return name[len("ntheo_pin-") : -len(".dist-info")]
    return "unknown"


def cache_key(pkg: Path = _PKG) -> str:
    """``VERSION-HASH``.

    The package version and 16 hex digits of the SHA-256 of :func:`kernel_modules` (names and
    bytes), the name of the cache folder.
    """
    h = hashlib.sha256()
    for rel, text in kernel_modules(pkg).items():
        h.update(rel.encode() + b"\0" + str(len(text)).encode() + b"\0" + text)
    return f"{_version()}-{h.hexdigest()[:16]}"


def user_cache_root(environ: os._Environ | dict = os.environ) -> Path:
    """``$XDG_CACHE_HOME/ntheo_pin`` (an absolute value), else ``~/.cache/ntheo_pin``."""
    xdg = environ.get("XDG_CACHE_HOME", "")
    if xdg and os.path.isabs(xdg):
        return Path(xdg) / "ntheo_pin"
    home = environ.get("HOME") or os.path.expanduser("~")
    return Path(home) / ".cache" / "ntheo_pin"


def _user_root(environ: os._Environ | dict) -> str:
    """The user's :data:`CACHE_ENV` ("" when unset), also in a child of a configured process."""
    value = environ.get(CACHE_ENV, "")
    if value and value == environ.get(_OURS_ENV):  # set by configure() in a parent process
        return environ.get(_ROOT_ENV, "")
    return value


def cache_candidates(key: str, pkg: Path = _PKG, environ: os._Environ | dict = os.environ) -> list[Path]:
    """The cache folders :func:`configure` tries, in order (module docstring)."""
    out = []
    user = _user_root(environ)
    if user:
        out.append(Path(user) / "ntheo_pin" / key)
    out.append(pkg / "__pycache__" / f"kernels-{key}")
    out.append(user_cache_root(environ) / key)
    return out


def _writable(path: Path) -> bool:
    """Make ``path`` (and its parents) and check that a file can be created in it."""
    import tempfile

    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError:
        return False
    return True


def _prune(path: Path) -> None:
    """Remove the sibling folders of ``path`` of other keys, unused for :data:`STALE_AFTER_S`."""
    import shutil

    prefix = "kernels-" if path.name.startswith("kernels-") else ""
    now = time.time()
    try:
        entries = list(os.scandir(path.parent))
    except OSError:
        return
    for e in entries:
        if e.name == path.name or not e.name.startswith(prefix) or not e.is_dir(follow_symlinks=False):
            continue
        if prefix == "" and not re.fullmatch(r"[\w.+]+-[0-9a-f]{16}", e.name):
            continue  # only folders this module names
        with contextlib.suppress(OSError):
            if now - e.stat(follow_symlinks=False).st_mtime > STALE_AFTER_S:
                shutil.rmtree(e.path, ignore_errors=True)


def _use(path: Path) -> None:
    """Point numba's cache to ``path`` (the environment, and numba's config if already imported)."""
    os.environ[_ROOT_ENV] = _user_root(os.environ)
    os.environ[CACHE_ENV] = os.environ[_OURS_ENV] = str(path)
    config = sys.modules.get("numba.core.config")
    if config is not None:
        config.CACHE_DIR = str(path)  # type: ignore[attr-defined]


def _compile_in_memory(pkg: Path) -> None:
    """Kernels of ``pkg`` keep numba's no-op cache: ``cache=True`` does nothing for them."""
    from numba.core.dispatcher import Dispatcher

    original = Dispatcher.enable_caching
    if getattr(original, "ntheo_pin_in_memory", False):
        return
    root = str(pkg) + os.sep

    def enable_caching(self) -> None:
        path = getattr(getattr(self.py_func, "__code__", None), "co_filename", "")
        if os.path.abspath(path).startswith(root):
            return
        original(self)

    enable_caching.ntheo_pin_in_memory = True  # type: ignore[attr-defined]
    Dispatcher.enable_caching = enable_caching  # type: ignore[method-assign]


def configure(pkg: Path = _PKG) -> CacheChoice:
    """Choose the kernels' cache folder before numba is imported (module docstring); once per process.

    Returns:
        The choice (``path`` None: compiled in memory, after a one-line note on stderr).

    Raises:
        NTheoError: :data:`THREADS_ENV` is set to something numba cannot use
            (:func:`check_numba_threads` without the core limit).
    """
    global _choice
    if _choice is not None:
        return _choice
    check_numba_threads(limit_to_cores=False)
    key = cache_key(pkg)
    tried = cache_candidates(key, pkg)
    for path in tried:
        existed = path.is_dir()
        if _writable(path):
            if not existed:
                _prune(path)
            else:
                with contextlib.suppress(OSError):
                    os.utime(path)
            _use(path)
            _choice = CacheChoice(path, tried)
            return _choice
    print(
        "ntheo: note: no writable folder for the compiled kernels ("
        + ", ".join(str(p) for p in tried)
        + "): they are compiled in memory for this run",
        file=sys.stderr,
    )
    _compile_in_memory(pkg)
    _choice = CacheChoice(None, tried)
    return _choice


def cache_is_empty(pkg: Path = _PKG) -> bool:
    """True when no kernel of these sources is cached yet: the next kernel call compiles.

    No index file in the folder of :func:`configure`, or the kernels are compiled in memory.
    """
    path = configure(pkg).path
    if path is None:
        return True
    try:
        for sub in os.scandir(path):
            if sub.is_dir(follow_symlinks=False):
                with os.scandir(sub.path) as entries:
                    if any(e.name.endswith(".nbi") for e in entries):
                        return False
    except OSError:
        pass
    return True


def announce(stream: TextIO | None = None, estimate: str = ESTIMATE) -> None:
    """Print the compile notice (:data:`NOTICE`) on ``stream`` (default stderr), once per process."""
    global _announced
    if _announced:
        return
    _announced = True
    when = "for this run only" if _choice is not None and _choice.path is None else "once"
    print(_NOTICE.format(when=when, estimate=estimate), file=sys.stderr if stream is None else stream, flush=True)


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity), as numba counts them."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def check_numba_threads(limit_to_cores: bool = True, environ: os._Environ | dict = os.environ) -> None:
    """Refuse a :data:`THREADS_ENV` that is not a whole number from 1 to the usable cores.

    Args:
        limit_to_cores: Also refuse more threads than :func:`usable_cores` (numba
            accepts them; the command line refuses them).
        environ: The environment to read (default the process's).

    Raises:
        NTheoError: naming the variable, its value and the accepted range.
    """
    text = environ.get(THREADS_ENV)
    if text is None:
        return
    cores = usable_cores()
    head = f"environment variable {THREADS_ENV}: {text!r}"
    fix = f"unset it or give a whole number from 1 to {cores} (the cores this process may use)"
    try:
        n = int(text.strip())
    except ValueError:
        raise NTheoError(f"{head} is not a whole number of threads; {fix}") from None
    if n < 1:
        raise NTheoError(f"{head}: the number of threads must be at least 1; {fix}")
    if limit_to_cores and n > cores:
        raise NTheoError(f"{head} is more threads than the {cores} cores this process may use; {fix}")


class _Progress:
    """Counts our kernels' compiles.

    The first prints :data:`NOTICE`, a terminal gets a progress line (redrawn each second while a
    compile runs: LLVM releases the GIL).
    """

    def __init__(self, stream: TextIO, pkg: Path, tick_s: float = 1.0, estimate: str = ESTIMATE) -> None:
        self.stream = stream
        self.estimate = estimate
        self.root = str(pkg) + os.sep
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self.started = self.done = 0
        self.t0 = 0.0
        self.name = ""
        self.lock = threading.Lock()
        self.stop = threading.Event()
        self.tick_s = tick_s
        self.ticker: threading.Thread | None = None

    def ours(self, event) -> bool:
        disp = (event.data or {}).get("dispatcher")
        code = getattr(getattr(disp, "py_func", None), "__code__", None)
        return code is not None and os.path.abspath(code.co_filename).startswith(self.root)

    def start(self, event) -> None:
        if not self.ours(event):
            return
        with self.lock:
            if self.started == 0:
                self.t0 = time.perf_counter()
                announce(self.stream, self.estimate)
                if self.tty:
                    self.ticker = threading.Thread(target=self.tick, daemon=True)
                    self.ticker.start()
            self.started += 1
            self.name = event.data["dispatcher"].py_func.__name__
            self.show()

    def end(self, event) -> None:
        if self.ours(event):
            with self.lock:
                self.done += 1

    def tick(self) -> None:
        while not self.stop.wait(self.tick_s):
            with self.lock:
                if self.started > self.done:
                    self.show()

    def show(self) -> None:
        """Redraw the progress line (terminal only; the caller holds the lock)."""
        if self.tty:
            line = f"  {self.done}/{self.started} compiled, {time.perf_counter() - self.t0:.0f} s: {self.name}"
            self.stream.write("\r" + line[:79].ljust(79))
            self.stream.flush()

    def finish(self) -> None:
        self.stop.set()
        if self.ticker is not None:
            self.ticker.join()
        if self.tty and self.started:
            self.stream.write("\r" + " " * 79 + "\r")
            print(
                f"  compiled {self.done} kernels in {time.perf_counter() - self.t0:.0f} s", file=self.stream, flush=True
            )


@contextlib.contextmanager
def compile_notice(stream: TextIO | None = None, pkg: Path = _PKG, estimate: str = ESTIMATE) -> Iterator[None]:
    """While the block runs, say on ``stream`` (default stderr) when one of our kernels is compiled.

    The first compile (a cache miss) prints :data:`NOTICE` at once; on a terminal a
    progress line follows and a summary replaces it at the end.  Loading a cached
    kernel prints nothing.  Numba's event API (``numba:compile``) is used, so numba
    is imported here.
    """
    from numba.core import event

    progress = _Progress(sys.stderr if stream is None else stream, pkg, estimate=estimate)

    class Listener(event.Listener):
        def on_start(self, ev) -> None:
            progress.start(ev)

        def on_end(self, ev) -> None:
            progress.end(ev)

    listener = Listener()
    event.register("numba:compile", listener)
    try:
        yield
    finally:
        event.unregister("numba:compile", listener)
        progress.finish()
