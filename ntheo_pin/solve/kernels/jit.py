"""The numba decorators of the kernels, or none: the same source compiled or interpreted.

Compiled (the package :mod:`ntheo_pin.solve.kernels`): cached on disk, no GIL,
numpy's error model (``error_model="numpy"``: a division by zero gives inf or
NaN, as numpy, instead of raising; the kernels test for those).  The cache
folder is chosen by :func:`ntheo_pin.numba_setup.configure` before this module
imports numba.

Interpreted (the same files loaded a second time as the package
:data:`~ntheo_pin.solve.kernels.INTERPRETED_PACKAGE`, by
:func:`ntheo_pin.solve.kernels.load` inside :func:`~ntheo_pin.solve.kernels.interpreted`):
every decorator is the identity, ``prange`` is ``range`` and one thread runs,
so the kernels are plain Python and numba is never imported.  The arithmetic is
the same IEEE double arithmetic in the same order, so the results are the
compiled kernels' (tested bit for bit); it costs about 0.1 ms per target
instead of 0.3 us, and nothing to load: the way to aim a few targets from a
fresh process.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

__all__ = [
    "INTERPRETED",
    "njit",
    "njit_par",
    "njit_raising",
    "prange",
    "thread_limit",
    "get_num_threads",
    "set_num_threads",
]

#: True in the interpreted copy of the package (its name ends in ``_interpreted_kernels``).
INTERPRETED = (__package__ or "").rsplit(".", 1)[-1] == "_interpreted_kernels"

# one name, two kinds of value (numba's decorators and range, or plain functions)
njit: Any
njit_par: Any
njit_raising: Any
prange: Any

if INTERPRETED:

    def _plain(f: Callable[..., Any]) -> Callable[..., Any]:
        """The function itself: interpreted kernels are plain Python."""
        return f

    njit = njit_par = njit_raising = _plain
    prange = range

    def thread_limit() -> int:
        """Threads the kernels may use: one (interpreted)."""
        return 1

    def get_num_threads() -> int:
        """Threads of the next parallel call: one (interpreted)."""
        return 1

    def set_num_threads(n: int) -> None:
        """No effect: interpreted kernels run on the calling thread."""
else:
    import numba

    #: Serial kernels.
    njit = numba.njit(cache=True, nogil=True, error_model="numpy")
    #: Parallel loops (``prange`` over fixed chunks of targets).
    njit_par = numba.njit(cache=True, nogil=True, error_model="numpy", parallel=True)
    #: Kernels of :mod:`.lines` (python's error model: a division by zero raises).
    njit_raising = numba.njit(cache=True, nogil=True)
    prange = numba.prange
    get_num_threads = numba.get_num_threads
    set_num_threads = numba.set_num_threads

    def thread_limit() -> int:
        """Threads the kernels may use: numba's configured count (``NUMBA_NUM_THREADS``)."""
        return int(numba.config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]
