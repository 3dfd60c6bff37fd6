"""ntheo_pin: the non-orthogonal shafting laser theodolite for URDF and Pinocchio workflows.

Public API::

    from ntheo_pin import Theodolite
    theo = Theodolite.paper()            # Table 1 instrument, mm
    P, V = theo.forward([0.1, 1.2])      # eqs. 9-10
    res = theo.aim([[1000., 2000., 500.]])  # eqs. 11-24
"""

from .errors import InputFileError, InstrumentError, NTheoError, SolverError
from .instrument import Axis, Theodolite
from .aiming import AimResult, aim, aim_linear, face_of, orthogonal_estimate
from .kinematics import aim_jacobian, aim_residual, forward, spatial_jacobian
from .chain import ChainAimer
from .exact import aim_exact
from .accuracy import ErrorModel, ErrorModelError, angle_covariance, pointing_covariance, simulate_experiment
from .calibration import CalibrationResult, calibrate
from .intersection import GuideResult, IntersectionResult, guide, intersect

__all__ = [
    "Axis",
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

__version__ = "0.1.0"
