"""Third-party modules loaded on first use, so that ``ntheo aim`` starts fast.

``lazy_module("yourdfpy")`` returns the module object at once and runs its
import (about a second: it imports trimesh and scipy) only when an attribute
is first used (:class:`importlib.util.LazyLoader`).  Only for heavy optional
parts of a run (URDF writing, meshes, plots); our own modules are imported
normally.
"""

from __future__ import annotations

import importlib.util
import sys
from types import ModuleType

__all__ = ["lazy_module"]


def lazy_module(name: str) -> ModuleType:
    """The module ``name``, imported on the first attribute access (already imported: as is).

    Raises:
        ModuleNotFoundError: ``name`` is not installed.
    """
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.find_spec(name)
    if spec is None or spec.loader is None:
        raise ModuleNotFoundError(f"No module named {name!r}", name=name)
    loader = importlib.util.LazyLoader(spec.loader)
    spec.loader = loader
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    loader.exec_module(module)
    return module
