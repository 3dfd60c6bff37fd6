"""The ``ntheo`` command line (one module per command; shared options in :mod:`.common`)."""

from .main import main

__all__ = ["main"]
