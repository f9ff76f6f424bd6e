"""Geometry at the bottom of kneeopt: rotations, rigid transforms, Grood-Suntay angles, anatomical frames.

numpy only, and nothing else of kneeopt but :mod:`kneeopt.errors`; every other layer calls down
into it. One naming grammar, ``<result>_from_<input>``: ``matrix_from_rpy`` / ``rpy_from_matrix``,
``matrix_from_axis_angle``, ``matrix_from_quaternion``, ``matrix_from_grood_suntay`` /
``grood_suntay_from_pose``, ``pose_from(R, p)`` and ``inverse_pose``; poses are named by both
frames, ``T_tibia_femur`` (the femur's pose in the tibia frame).

- :mod:`kneeopt.geometry.rotations`: rotation matrices.
- :mod:`kneeopt.geometry.transforms`: SE(3) poses, Horn's absolute orientation, pose comparison.
- :mod:`kneeopt.geometry.grood_suntay`: Grood-Suntay angles (seed 000 Eq. 2.16-2.19).
- :mod:`kneeopt.geometry.anatomy`: which link is the femur and which the tibia, the side, and
  the bones' anatomical (ISB-like) frames.
- :mod:`kneeopt.geometry.symbolic`: the CasADi forms of the same functions, same names, for the
  NLP (not imported here, so that their names do not shadow the numpy ones).
"""

from .anatomy import ROLES, SIDE_SIGNS, SIDES, Anatomy, assumed_anatomy, axis_text, bone_axes, parse_axis
from .grood_suntay import (
    GroodSuntay,
    flexion_from_matrix,
    grood_suntay_from_matrix,
    grood_suntay_from_pose,
    grood_suntay_from_poses,
    matrix_from_grood_suntay,
)
from .rotations import (
    axis_angle_from_matrix,
    matrix_from_axis_angle,
    matrix_from_quaternion,
    matrix_from_rpy,
    rotation_angle,
    rpy_from_matrix,
    skew,
)
from .transforms import (
    AbsoluteOrientation,
    axis_angles_and_distances,
    horn_absolute_orientation,
    inverse_pose,
    pose_from,
)

__all__ = [
    "ROLES", "SIDES", "SIDE_SIGNS", "AbsoluteOrientation", "Anatomy", "GroodSuntay", "assumed_anatomy", "axis_text",
    "axis_angle_from_matrix", "axis_angles_and_distances", "bone_axes", "flexion_from_matrix", "grood_suntay_from_matrix", "grood_suntay_from_pose",
    "grood_suntay_from_poses", "horn_absolute_orientation", "inverse_pose", "matrix_from_axis_angle",
    "matrix_from_grood_suntay", "matrix_from_quaternion", "matrix_from_rpy", "parse_axis", "pose_from",
    "rotation_angle", "rpy_from_matrix", "skew",
]
