"""Grood-Suntay angles (numpy): seed 000 Eq. 2.16-2.19.

The anatomical meaning (which bone, which side) is added by :class:`kneeopt.geometry.anatomy.Anatomy`;
the CasADi form is :func:`kneeopt.geometry.symbolic.grood_suntay_from_pose`. Angles in radians,
lengths in metres.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from .rotations import FloatArray


class GroodSuntay(NamedTuple):
    """Grood-Suntay angles [rad] and translation [m] of seed 000 Eq. 2.16-2.19.

    alpha: flexion(+)/extension(-); beta: adduction(+)/abduction(-);
    gamma: internal(+)/external(-) rotation; p: translation (3,) of the moving
    frame's origin in the fixed frame.
    """

    alpha: float
    beta: float
    gamma: float
    p: FloatArray


def matrix_from_grood_suntay(alpha: float, beta: float, gamma: float) -> FloatArray:
    """Rotation matrix of seed 000 Eq. 2.16."""
    ca, sa = np.cos(alpha), np.sin(alpha)
    cb, sb = np.cos(beta), np.sin(beta)
    cg, sg = np.cos(gamma), np.sin(gamma)
    return np.array(
        [
            [ca * cg + sa * sb * sg, -sa * cg + ca * sb * sg, -cb * sg],
            [sa * cb, ca * cb, sb],
            [ca * sg - sa * sb * cg, -sa * sg - ca * sb * cg, cb * cg],
        ]
    )


def grood_suntay_from_matrix(R: npt.ArrayLike) -> tuple[float, float, float]:
    """Angles (alpha, beta, gamma) [rad] of a rotation matrix, Eq. 2.17-2.19 (cos beta > 0 branch)."""
    R = np.asarray(R, dtype=float)
    r23 = float(np.clip(R[1, 2], -1.0, 1.0))
    beta = np.arctan2(r23, np.sqrt(max(0.0, 1.0 - r23 * r23)))
    cb = np.cos(beta)
    alpha = np.arctan2(R[1, 0] / cb, R[1, 1] / cb)
    gamma = np.arctan2(-R[0, 2] / cb, R[2, 2] / cb)
    return float(alpha), float(beta), float(gamma)


def grood_suntay_from_pose(T: FloatArray) -> GroodSuntay:
    """Grood-Suntay decomposition of a pose ``T_fixed_moving`` (4, 4)."""
    a, b, g = grood_suntay_from_matrix(T[:3, :3])
    return GroodSuntay(a, b, g, np.array(T[:3, 3], dtype=float))


def flexion_from_matrix(R: npt.ArrayLike) -> FloatArray:
    """Grood-Suntay flexion ``alpha = atan2(r21, r22)`` (seed 000 Eq. 2.18) of rotations (..., 3, 3) [rad].

    The one numpy form of alpha: the decompositions here and the flexion driver use it; its CasADi
    twin is :func:`kneeopt.geometry.symbolic.flexion_from_matrix`.
    """
    R = np.asarray(R, dtype=float)
    alpha: FloatArray = np.arctan2(R[..., 1, 0], R[..., 1, 1])
    return alpha


def grood_suntay_from_poses(T: npt.ArrayLike) -> FloatArray:
    """Vectorised decomposition of poses (n, 4, 4) into (n, 6): alpha, beta, gamma [rad], px, py, pz [m]."""
    T = np.asarray(T, dtype=float)
    r23 = np.clip(T[:, 1, 2], -1.0, 1.0)
    beta = np.arctan2(r23, np.sqrt(np.maximum(0.0, 1.0 - r23 * r23)))
    alpha = flexion_from_matrix(T[:, :3, :3])
    gamma = np.arctan2(-T[:, 0, 2], T[:, 2, 2])
    return np.column_stack([alpha, beta, gamma, T[:, :3, 3]])


__all__ = ["GroodSuntay", "flexion_from_matrix", "grood_suntay_from_matrix", "grood_suntay_from_pose", "grood_suntay_from_poses",
           "matrix_from_grood_suntay"]
