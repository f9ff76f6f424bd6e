"""kneeopt: closed-loop kinematic models of the human knee, their fits, measurement and views."""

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
from .geometry import Anatomy
from .motion import Motion
from .version import __version__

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
