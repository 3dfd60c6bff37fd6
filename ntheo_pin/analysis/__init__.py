"""Analysis around aiming.

Error model, accuracy propagation and Monte Carlo, error maps, calibration of the axis lines, multi-
station intersection and guidance, the paper's tables.
"""
