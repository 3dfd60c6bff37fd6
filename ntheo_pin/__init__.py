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

from importlib.metadata import version

from .analysis.accuracy import angle_covariance, pointing_covariance
from .analysis.calibration import CalibrationResult, calibrate
from .analysis.error_model import ErrorModel
from .analysis.intersection import GuideResult, IntersectionResult, guide, intersect
from .analysis.paper import simulate_experiment
from .core.instrument import Axis, Instrument
from .core.kinematics import aim_jacobian, aim_residual, face_of, forward, spatial_jacobian
from .errors import ErrorModelError, InputFileError, InstrumentError, NTheoError, SolverError
from .robot.chain import ChainAimer
from .solve.dispatch import aim
from .solve.estimate import orthogonal_estimate
from .solve.exact import aim_exact
from .solve.linear import aim_linear
from .solve.result import AimResult
from .theodolite import Theodolite

#: The installed distribution's version (declared once, in pyproject.toml).
__version__ = version("ntheo_pin")

__all__ = [
    "Axis",
    "Instrument",
    "Theodolite",
    "AimResult",
    "ChainAimer",
    "ErrorModel",
    "ErrorModelError",
    "angle_covariance",
    "pointing_covariance",
    "simulate_experiment",
    "CalibrationResult",
    "calibrate",
    "GuideResult",
    "IntersectionResult",
    "guide",
    "intersect",
    "aim",
    "aim_linear",
    "aim_exact",
    "face_of",
    "orthogonal_estimate",
    "forward",
    "spatial_jacobian",
    "aim_residual",
    "aim_jacobian",
    "NTheoError",
    "InstrumentError",
    "InputFileError",
    "SolverError",
]
