"""Compiled (numba) kernels of the solvers, split by concern; this package file imports no numba.

Modules, bottom first (each imports only those above it):

- :mod:`.layout` (numba-free): the packed instrument constants ``prm`` as named
  indices, the tolerances with their reasons, the status / case / hint / side codes;
- :mod:`.jit`: the decorators; :mod:`.atan2`: the kernels' atan2;
- :mod:`.roots`: polynomial roots (the quartic in z, the counted real quartic);
- :mod:`.geometry`: per-target geometry (the forward check, the orthogonal estimate,
  faces, the reduction of a target to its scalar equation, Newton's step, a root's line);
- :mod:`.certificates`: intervals holding one root per arc, certified Newton roots;
- :mod:`.fast`: the certified quartic-free fast paths (the fused two-arc case once);
- :mod:`.general`: the quartic path and face selection over its candidate slots;
- :mod:`.drivers`: loops over targets (serial, parallel chunks) and the Python entry points;
- :mod:`.linear` (the paper's linear model and its exact diagnosis), :mod:`.limits` (best
  in-limit pointing), :mod:`.lines` (raw lines of URDF chains).

Call map: one target of ``theo.aim(T, face=1)`` (numba backend), from the entry point
to the roots:

```text
    exact.aim_exact -> exact._aim_numba -> drivers.aim_face_numba -> drivers.run_kernel
      -> drivers.face_serial | face_parallel -> drivers.face_range -> drivers.face_row:
         fast.fast_one                         the usual case, in scalars
           geometry.reduce_target, on_axis     alpha, rho, Q0, qc, qs, ... (Reduced)
           fast.two_arc_lines
             certificates.front_cert           one sigma = +1 root per arc, proved
             certificates.front_root x 2       -> branch_root -> branch_newton -> geometry.newton_step
             geometry.line_at x 2              back-substitution: range, theta1, theta2
           geometry.face_of, estimate_cs, pick_key   face selection
           geometry.check_pose, accepted       the forward-kinematics check
         else general.face_general (with fast_one's hint):
           fast.fast_face -> fast.fast_lines   two_arc_lines again (unless the hint says count),
                                               the two-branch case, or the counted lines
                                               (fast.count_lines -> roots.line_count,
                                               roots.quartic_real, certificates.branch_newton)
           else general.quartic_lines          roots.quartic_complex (or roots.degree1_starts),
                                               Newton on each branch, check, dedup
```

Every kernel module is hashed into the cache key of :mod:`ntheo_pin.numba_setup`
(moving code never runs a stale kernel).  Import the modules where a compiled kernel
is called, not at the top of a numpy module: importing numba costs about 0.3 s.
"""

from __future__ import annotations

import contextlib
import contextvars
import importlib
import importlib.util
import sys
from collections.abc import Callable, Iterator
from types import ModuleType
from typing import TypeVar

import numpy as np

__all__ = ["INTERPRETED_PACKAGE", "interpreted", "is_interpreted", "is_loaded", "load", "run_interpreted"]

#: Name of the second copy of this package whose kernels run as plain Python (:mod:`.jit`).
INTERPRETED_PACKAGE = __name__.rsplit(".", 1)[0] + "._interpreted_kernels"

#: The compiled kernel modules loaded so far, by name (:func:`load`).
_COMPILED: dict[str, ModuleType] = {}

_INTERPRETED = contextvars.ContextVar("ntheo_pin_interpreted_kernels", default=False)


@contextlib.contextmanager
def interpreted() -> Iterator[None]:
    """Inside this context :func:`load` gives the interpreted kernels; per thread and task.

    The same source as plain Python: the compiled kernels' results, numba never imported.
    """
    token = _INTERPRETED.set(True)
    try:
        yield
    finally:
        _INTERPRETED.reset(token)


def is_interpreted() -> bool:
    """True inside :func:`interpreted`."""
    return _INTERPRETED.get()


def is_loaded(name: str) -> bool:
    """True once the compiled kernel module ``name`` was loaded by :func:`load` in this process."""
    return name in _COMPILED


def load(name: str, *, allow_interpreted: bool = True) -> ModuleType:
    """The kernel module ``name`` (``"drivers"``, ``"lines"``, ``"limits"``, ``"linear"``).

    Compiled, or inside :func:`interpreted` (and ``allow_interpreted``) its interpreted copy.

    The copy is this package's files imported a second time under
    :data:`INTERPRETED_PACKAGE` (its :mod:`.jit` then decorates nothing).
    """
    if not (allow_interpreted and _INTERPRETED.get()):
        mod = _COMPILED.get(name)  # a dict look-up per call (one-target loops)
        if mod is None:
            mod = _COMPILED[name] = importlib.import_module(f"{__name__}.{name}")
        return mod
    if INTERPRETED_PACKAGE not in sys.modules:
        spec = importlib.util.spec_from_file_location(
            INTERPRETED_PACKAGE, __file__, submodule_search_locations=list(__path__)
        )
        assert spec is not None
        assert spec.loader is not None
        package = importlib.util.module_from_spec(spec)
        sys.modules[INTERPRETED_PACKAGE] = package
        spec.loader.exec_module(package)
    return importlib.import_module(f"{INTERPRETED_PACKAGE}.{name}")


_R = TypeVar("_R")


def run_interpreted(call: Callable[[], _R]) -> _R:
    """``call()`` inside :func:`interpreted`, numpy's float warnings off.

    The compiled kernels' error model gives inf or NaN there silently.

    Where plain Python raises instead (a float division by zero or a math domain error: numba
    gives inf or NaN, which the kernels test for), ``call()`` runs again with the compiled
    kernels, so the result is always theirs.
    """
    from ...errors import NTheoError

    try:
        with interpreted(), np.errstate(all="ignore"):
            return call()
    except NTheoError:
        raise  # a refused input: the compiled kernels would refuse it too
    except (ArithmeticError, ValueError):
        return call()
