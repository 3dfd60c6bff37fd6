"""Robots: URDF generation and secure parsing, the Pinocchio backend, and aiming any pan-tilt chain."""

from ..numba_setup import configure

configure()  # the kernels' cache folder, before numba is imported (ntheo_pin.numba_setup)
