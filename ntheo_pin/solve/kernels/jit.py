"""The numba decorators of the kernels: cached on disk, no GIL, numpy's error model.

``error_model="numpy"`` makes a division by zero give inf or NaN (as numpy) instead
of raising; the kernels test for those.  The cache folder is chosen by
:func:`ntheo_pin.numba_setup.configure` before this module imports numba.
"""

from __future__ import annotations

import numba

__all__ = ["njit", "njit_par", "njit_raising"]

#: Serial kernels.
njit = numba.njit(cache=True, nogil=True, error_model="numpy")
#: Parallel loops (``numba.prange`` over fixed chunks of targets).
njit_par = numba.njit(cache=True, nogil=True, error_model="numpy", parallel=True)
#: Kernels of :mod:`.lines` (python's error model: a division by zero raises).
njit_raising = numba.njit(cache=True, nogil=True)
