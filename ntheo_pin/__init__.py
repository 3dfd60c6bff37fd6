"""ntheo_pin: the non-orthogonal shafting laser theodolite for URDF and Pinocchio workflows.

Public API:

```python
from ntheo_pin import Theodolite
theo = Theodolite.paper()            # Table 1 instrument, mm
P, V = theo.forward([0.1, 1.2])      # eqs. 9-10
res = theo.aim([[1000., 2000., 500.]])  # eqs. 11-24
```

The package is layered (each layer imports only the ones above it in this
list, never the other way; docs/ARCHITECTURE.md): :mod:`.errors`, :mod:`.core`
(math on arrays), :mod:`.files` (tables and JSON in and out), :mod:`.solve`
(aiming), :mod:`.robot` (URDF, Pinocchio, pan-tilt chains),
:mod:`.theodolite` (the user-facing instrument), :mod:`.analysis` (accuracy,
calibration, intersection, the paper's tables), :mod:`.viz` (meshcat,
plots), :mod:`.cli` (the ``ntheo`` command).
"""

from importlib import import_module
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the real names for type checkers (``X as X``: re-exported); at run time
    # __getattr__ below imports each on first use
    __version__: str
    from .analysis.accuracy import angle_covariance as angle_covariance
    from .analysis.accuracy import pointing_covariance as pointing_covariance
    from .analysis.calibration import CalibrationResult as CalibrationResult
    from .analysis.calibration import calibrate as calibrate
    from .analysis.error_model import ErrorModel as ErrorModel
    from .analysis.intersection import GuideResult as GuideResult
    from .analysis.intersection import IntersectionResult as IntersectionResult
    from .analysis.intersection import guide as guide
    from .analysis.intersection import intersect as intersect
    from .analysis.paper import simulate_experiment as simulate_experiment
    from .core.instrument import Axis as Axis
    from .core.instrument import Instrument as Instrument
    from .core.kinematics import aim_jacobian as aim_jacobian
    from .core.kinematics import aim_residual as aim_residual
    from .core.kinematics import face_of as face_of
    from .core.kinematics import forward as forward
    from .core.kinematics import spatial_jacobian as spatial_jacobian
    from .errors import ErrorModelError as ErrorModelError
    from .errors import InputFileError as InputFileError
    from .errors import InstrumentError as InstrumentError
    from .errors import NTheoError as NTheoError
    from .errors import SolverError as SolverError
    from .robot.chain import ChainAimer as ChainAimer
    from .solve.dispatch import aim as aim
    from .solve.estimate import orthogonal_estimate as orthogonal_estimate
    from .solve.exact import aim_exact as aim_exact
    from .solve.linear import aim_linear as aim_linear
    from .solve.result import AimResult as AimResult
    from .theodolite import Theodolite as Theodolite

#: Where each public name lives; imported on first use (PEP 562), so that importing
#: ``ntheo_pin`` (and starting ``ntheo``) does not load what a run does not need.
_HOMES = {
    "Axis": "core.instrument",
    "Instrument": "core.instrument",
    "aim_jacobian": "core.kinematics",
    "aim_residual": "core.kinematics",
    "face_of": "core.kinematics",
    "forward": "core.kinematics",
    "spatial_jacobian": "core.kinematics",
    "ErrorModelError": "errors",
    "InputFileError": "errors",
    "InstrumentError": "errors",
    "NTheoError": "errors",
    "SolverError": "errors",
    "AimResult": "solve.result",
    "aim": "solve.dispatch",
    "aim_exact": "solve.exact",
    "aim_linear": "solve.linear",
    "orthogonal_estimate": "solve.estimate",
    "ChainAimer": "robot.chain",
    "Theodolite": "theodolite",
    "ErrorModel": "analysis.error_model",
    "angle_covariance": "analysis.accuracy",
    "pointing_covariance": "analysis.accuracy",
    "simulate_experiment": "analysis.paper",
    "CalibrationResult": "analysis.calibration",
    "calibrate": "analysis.calibration",
    "GuideResult": "analysis.intersection",
    "IntersectionResult": "analysis.intersection",
    "guide": "analysis.intersection",
    "intersect": "analysis.intersection",
}

__all__ = sorted(_HOMES)


def __getattr__(name: str):
    """The public name ``name``, imported from its home module on first use; ``__version__``.

    The installed distribution's version (declared once, in pyproject.toml; read on first use, as
    importlib.metadata costs a few tens of ms at start-up).
    """
    if name == "__version__":
        from importlib.metadata import version

        globals()[name] = value = version("ntheo_pin")
        return value
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module 'ntheo_pin' has no attribute {name!r}")
    value = getattr(import_module(f"{__name__}.{home}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_HOMES))
