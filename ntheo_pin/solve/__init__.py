"""Aiming (inverse kinematics): results and statuses, the paper's linear model, the exact solver.

:func:`~ntheo_pin.solve.dispatch.aim` is the entry point; the exact all-branch
solver (:mod:`.exact`, compiled kernels in :mod:`.kernels`, a numpy reference
backend in :mod:`._reference`) is the default method, the paper's linear model
(:mod:`.linear`) the other.
"""

from ..numba_setup import configure

configure()  # the kernels' cache folder, before numba is imported (ntheo_pin.numba_setup)
