"""Core: arrays in, arrays out (no files, no printing, no plotting).

Lie-group helpers (:mod:`.lie`), lines in space (:mod:`.geometry`), forward
kinematics and Jacobians (:mod:`.kinematics`), and the instrument description
with its validation (:mod:`.instrument`).  Nothing here imports another layer
of the package except :mod:`ntheo_pin.errors`.
"""
