"""Files: tables (CSV/NPY) in and out, JSON inputs, atomic writes.

The only layer (with the CLI) that touches files; it knows nothing of aiming.
"""
