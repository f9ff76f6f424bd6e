"""kneeopt: closed-loop kinematic models of the human knee, their fits, measurement and views."""

from .anatomy import Anatomy
from .api import load, solve
from .errors import (
    AnatomyWarning,
    DataError,
    DriverRangeError,
    InfeasiblePoseError,
    KneeoptError,
    ModelError,
    OutputError,
    SolverError,
    UnknownNameError,
)
from .motion import Motion

__version__ = "0.1.0"

__all__ = [
    "Anatomy",
    "AnatomyWarning",
    "DataError",
    "DriverRangeError",
    "InfeasiblePoseError",
    "KneeoptError",
    "ModelError",
    "Motion",
    "OutputError",
    "SolverError",
    "UnknownNameError",
    "__version__",
    "load",
    "solve",
]
