"""Compiled functions saved as machine code, loaded without numba (numba-free module).

Importing numba and loading its cached kernels costs 0.7-1 s per process (numba's import, the
refresh of its typing registries at the first cached call, the kernels' libraries).
``ntheo warmup`` therefore also saves a few hot functions, compiled by numba as C functions
(``numba.cfunc``, :mod:`ntheo_pin.solve.kernels.native`), as object code in ``native/`` of the
kernels' cache folder (:mod:`ntheo_pin.numba_setup`): ``NAME.o`` and its description
``NAME.json``.  :func:`load` maps such a file with llvmlite alone (about 0.05 s) and returns a
ctypes function, which releases the GIL while it runs.

The object code's external symbols are resolved as numba resolves them: numba's runtime helpers
are taken from its own extension modules (``numba._helperlib``, ``numba._dynfunc``,
``numba.core.runtime._nrt_python``, loaded without importing the ``numba`` package and
registered under their names, so that numba, imported later, shares them), Python's C API and
the C library from the process, ``PyExc_*`` as the exception objects.  A file is used only when
its format, CPU, CPU features and the LLVM, llvmlite and numba versions are this process's, its
SHA-256 matches and every symbol resolves; otherwise :func:`load` gives None and the caller
takes its other path.  The folder is named after the hash of the kernels' sources, so an edit never loads
an old file.
"""

from __future__ import annotations

import builtins
import contextlib
import contextvars
import ctypes
import hashlib
import importlib.machinery
import importlib.util
import json
import os
import sys
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from .inputs import read_cache_bytes

__all__ = ["FORMAT", "bypassed", "describe", "folders", "jit_disabled", "load", "load_file"]

#: Version of the description files (the writer, :mod:`ntheo_pin.solve.kernels.native`, uses it too).
FORMAT = 1

_BYPASS = contextvars.ContextVar("ntheo_pin_native_bypass", default=False)
_LOCK = threading.Lock()
#: Loaded functions by name (None: looked for, not usable), and the engines holding their code.
_LOADED: dict[str, Any] = {}
_ENGINES: list[Any] = []


@contextlib.contextmanager
def bypassed() -> Iterator[None]:
    """Inside this context :func:`load` gives None: the numba kernels run (``ntheo warmup``, tests)."""
    token = _BYPASS.set(True)
    try:
        yield
    finally:
        _BYPASS.reset(token)


def folders() -> list[Path]:
    """Where saved functions may be: ``native/`` of the cache folder in use, then of read-only ones.

    Of the folders :func:`ntheo_pin.numba_setup.configure` tried for the current sources, the
    one numba's cache uses, then those this process cannot write (the files of an image build in a
    read-only install); a writable folder that numba's cache does not use is not read, so an empty
    cache (``NUMBA_CACHE_DIR`` elsewhere, ``make clean-cache``) starts cold.
    """
    from ..numba_setup import configure

    choice = configure()  # its candidates are those of the current sources' key (hashed once)
    out = [choice.path] if choice.path is not None else []
    out += [p for p in choice.tried if p not in out and p.is_dir() and not os.access(p, os.W_OK)]
    return [p / "native" for p in out]


def describe() -> dict[str, str]:
    """What a saved file must have been built for: this process's CPU, features, LLVM, llvmlite, numba."""
    import llvmlite
    import llvmlite.binding as llvm

    return {
        "cpu": llvm.get_host_cpu_name(),
        "features": llvm.get_host_cpu_features().flatten(),
        "llvm": ".".join(map(str, llvm.llvm_version_info)),
        "llvmlite": llvmlite.__version__,
        "numba": _numba_version(),
    }


def _numba_folder() -> Path | None:
    """The installed numba package's folder, found without importing numba (None: not installed)."""
    spec = importlib.util.find_spec("numba")
    if spec is None or not spec.submodule_search_locations:
        return None
    return Path(list(spec.submodule_search_locations)[0])


def _numba_version() -> str:
    """The installed numba's version, from its ``numba-VERSION.dist-info`` folder (numba not imported)."""
    folder = _numba_folder()
    if folder is None:
        return ""
    site = folder.parent
    with contextlib.suppress(OSError):
        for entry in os.scandir(site):
            if entry.name.startswith("numba-") and entry.name.endswith(".dist-info"):
                return entry.name[len("numba-") : -len(".dist-info")]
    return ""


def jit_disabled() -> bool:
    """True when ``NUMBA_DISABLE_JIT`` is set (to anything but 0): numba's kernels run as Python."""
    return os.environ.get("NUMBA_DISABLE_JIT", "0").strip() not in ("", "0")


def load(name: str, restype: Any, argtypes: tuple) -> Any | None:
    """The saved function ``name`` as a ctypes function ``restype(*argtypes)``; None if none is usable.

    Looked for once per process (the first usable file of :func:`folders`); None inside
    :func:`bypassed`, and when ``NUMBA_DISABLE_JIT`` is set (numba's kernels then run as Python:
    no compiled code is wanted).
    """
    if _BYPASS.get() or jit_disabled():
        return None
    if name not in _LOADED:
        with _LOCK:
            if name not in _LOADED:
                found = None
                for folder in folders():
                    found = load_file(folder / f"{name}.json", restype, argtypes)
                    if found is not None:
                        break
                _LOADED[name] = found
    return _LOADED[name]


def load_file(path: Path, restype: Any, argtypes: tuple) -> Any | None:
    """The function described by ``path`` (``NAME.json``, beside it ``NAME.o``); None if unusable."""
    raw = read_cache_bytes(path)
    if raw is None:
        return None
    try:
        meta = json.loads(raw)
    except ValueError:
        return None
    obj = read_cache_bytes(path.with_suffix(".o"))
    if obj is None or not isinstance(meta, dict) or meta.get("sha256") != hashlib.sha256(obj).hexdigest():
        return None
    if meta.get("format") != FORMAT or any(meta.get(k) != v for k, v in describe().items()):
        return None
    symbol, externals = meta.get("symbol"), meta.get("externals")
    if not (isinstance(symbol, str) and isinstance(externals, list) and all(isinstance(n, str) for n in externals)):
        return None
    addr = _map(obj, symbol, externals)
    if not addr:
        return None
    return ctypes.CFUNCTYPE(restype, *argtypes)(addr)


def _map(obj: bytes, symbol: str, externals: list[str]) -> int:
    """Map the object code ``obj`` into memory (kept for the process); the address of ``symbol`` or 0."""
    import llvmlite.binding as llvm

    table = _symbols()
    for name in externals:
        addr = table.get(name) or _process_symbol(name)
        if not addr:
            return 0  # a symbol we cannot give: the caller's other path
        llvm.add_symbol(name, addr)
    llvm.initialize_native_target()
    llvm.initialize_native_asmprinter()
    machine = llvm.Target.from_default_triple().create_target_machine()
    engine = llvm.create_mcjit_compiler(llvm.parse_assembly(""), machine)
    engine.add_object_file(llvm.ObjectFileRef.from_data(obj))
    engine.finalize_object()
    _ENGINES.append(engine)  # the machine code lives as long as its engine
    return int(engine.get_function_address(symbol))


def _process_symbol(name: str) -> int:
    """The address of a C function of the process (Python's C API, the C library); 0 if none."""
    try:
        return ctypes.cast(getattr(ctypes.CDLL(None), name), ctypes.c_void_p).value or 0
    except (AttributeError, OSError, TypeError):  # TypeError: no process handle (Windows)
        return 0


def _extension(name: str) -> Any:
    """The numba extension module ``name`` (``numba._helperlib``), loaded without importing numba.

    Raises:
        ImportError: numba or the module is not installed.
    """
    if name in sys.modules:
        return sys.modules[name]
    folder, stem = _numba_folder(), name.split(".")[1:]
    if folder is None:
        raise ImportError("numba is not installed")
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        path = folder.joinpath(*stem[:-1], stem[-1] + suffix)
        if path.is_file():
            loader = importlib.machinery.ExtensionFileLoader(name, str(path))
            mod_spec = importlib.util.spec_from_file_location(name, path, loader=loader)
            if mod_spec is None:
                break
            module = importlib.util.module_from_spec(mod_spec)
            loader.exec_module(module)
            sys.modules[name] = module
            return module
    raise ImportError(f"no extension module {name}")


def _symbols() -> dict[str, int]:
    """The symbols numba gives its compiled code: its C helpers, NRT, the exception objects ({} without numba)."""
    out: dict[str, int] = {"_Py_NoneStruct": id(None)}
    for obj in vars(builtins).values():
        if isinstance(obj, type) and issubclass(obj, BaseException):
            out[f"PyExc_{obj.__name__}"] = id(obj)
    try:
        helper = _extension("numba._helperlib")
        dyn = _extension("numba._dynfunc")
        nrt = _extension("numba.core.runtime._nrt_python")
    except ImportError:
        return {}
    for mod in (helper, dyn):
        for name, addr in mod.c_helpers.items():
            out[f"numba_{name}"] = addr
    for name, addr in helper.c_helpers.items():  # the C maths numba binds by name (acos, atan2, ...)
        out.setdefault(name, addr)
    for name, addr in nrt.c_helpers.items():
        out[name if name.startswith("_") else f"NRT_{name}"] = addr
    return out
