"""The ``ntheo`` command line (one module per command; shared options in :mod:`.common`)."""

from .demo import DEMO_TARGETS_MM
from .main import main

__all__ = ["main", "DEMO_TARGETS_MM"]
