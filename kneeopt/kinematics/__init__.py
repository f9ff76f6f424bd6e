"""Closed-loop kinematics with Pinocchio: configurations that close the loops, sweeps, centres, fits, screws.

The 4-DoF knee's DH description and its placement in a workspace are in
:mod:`kneeopt.kinds.knee4dof.dh` and :mod:`kneeopt.kinds.knee4dof.placement`; closures and drivers in
:mod:`kneeopt.kinematics.closures` and :mod:`kneeopt.kinematics.drivers`.
"""

from .centre import CentreResult, joint_centre
from .fits import (
    CircleFit,
    CommonRadiusFit,
    PlaneFit,
    PlaneProjection,
    SphereFit,
    fit_circle,
    fit_common_radius,
    fit_plane,
    fit_sphere,
    plane_frame,
    project_onto_plane,
)
from .mobility import Mobility, mobility
from .results import BranchEnd, BranchInterval
from .screw import (
    LinesPoint,
    ScrewAxes,
    ScrewAxis,
    closest_point_to_lines,
    displacement,
    screw_axis,
    successive_screw_axes,
)
from .solver import ClosedLoopSolver, Fold, PathResult, PoseSolution
from .state import BatchKinematics, Kinematics
from .sweep import SweepResult, sweep
from .vector_method import SphericalKneeGeometry, VectorMethodResult, vector_method

__all__ = [
    "BatchKinematics", "BranchEnd", "BranchInterval", "CentreResult", "CircleFit", "ClosedLoopSolver",
    "CommonRadiusFit", "Fold", "Kinematics", "LinesPoint", "Mobility", "PathResult", "PlaneFit", "PlaneProjection", "PoseSolution", "ScrewAxes", "ScrewAxis",
    "SphereFit", "SphericalKneeGeometry", "SweepResult", "VectorMethodResult", "closest_point_to_lines",
    "displacement", "fit_circle", "fit_common_radius", "fit_plane", "fit_sphere", "joint_centre", "mobility",
    "plane_frame", "project_onto_plane", "screw_axis", "successive_screw_axes", "sweep", "vector_method",
]
