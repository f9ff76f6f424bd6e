"""Rigid transforms (numpy): SE(3) poses, Horn's absolute orientation, pose comparison.

Poses are 4x4 homogeneous matrices named by both frames: ``T_a_b`` is frame b's
pose in frame a, so that ``x_a = T_a_b @ x_b`` (seed 000, Eq. 2.15:
``x_tibia = R x_femur + p``). Lengths are in metres, angles in radians.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from .rotations import FloatArray, matrix_from_quaternion

# --------------------------------------------------------------------------- SE(3)


def pose_from(R: npt.ArrayLike | None = None, p: npt.ArrayLike | None = None) -> FloatArray:
    """Homogeneous 4x4 matrix from a rotation ``R`` (3, 3) and a translation ``p`` (3,) [m]."""
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if p is not None:
        T[:3, 3] = p
    return T


def inverse_pose(T: npt.ArrayLike) -> FloatArray:
    """Inverse of a homogeneous transform (or a stack of them, shape (..., 4, 4))."""
    T = np.asarray(T, dtype=float)
    R = T[..., :3, :3]
    p = T[..., :3, 3]
    Ti = np.zeros_like(T)
    Rt = np.swapaxes(R, -1, -2)
    Ti[..., :3, :3] = Rt
    Ti[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, p)
    Ti[..., 3, 3] = 1.0
    return Ti


# --------------------------------------------------------------------------- Horn


class AbsoluteOrientation(NamedTuple):
    """Result of :func:`horn_absolute_orientation`.

    ``R`` (3, 3) and ``p`` (3,) [m] map the second point set onto the first:
    ``x_a ~= R @ x_b + p``. ``q`` is the unit quaternion (q0, qx, qy, qz) with
    q0 >= 0, ``N`` the 4x4 matrix of Eq. 2.13, and ``rms`` the root-mean-square
    distance [m] between the mapped and given points.
    """

    R: FloatArray
    p: FloatArray
    q: FloatArray
    N: FloatArray
    centroid_a: FloatArray
    centroid_b: FloatArray
    rms: float

    @property
    def T(self) -> FloatArray:
        return pose_from(self.R, self.p)


def horn_absolute_orientation(points_a: npt.ArrayLike, points_b: npt.ArrayLike) -> AbsoluteOrientation:
    """Closed-form absolute orientation with unit quaternions (Horn 1987; seed 000 Eq. 2.10-2.15).

    Parameters
    ----------
    points_a : (n, 3) array
        Points in frame a (the tibia frame in the seed), n >= 3, not collinear.
    points_b : (n, 3) array
        The same points in frame b (the femur frame).

    Returns
    -------
    AbsoluteOrientation
        ``T_a_b`` as ``R``, ``p``.
    """
    a = np.asarray(points_a, dtype=float)
    b = np.asarray(points_b, dtype=float)
    if a.shape != b.shape or a.ndim != 2 or a.shape[1] != 3 or a.shape[0] < 3:
        raise ValueError(f"need two (n, 3) point sets with n >= 3, got {a.shape} and {b.shape}")
    ca = a.mean(axis=0)  # Eq. 2.10
    cb = b.mean(axis=0)
    ac = a - ca  # Eq. 2.11
    bc = b - cb
    S = bc.T @ ac  # Eq. 2.12: S[i, j] = sum_k b^f_{k,i} b_{k,j}
    Sxx, Sxy, Sxz = S[0]
    Syx, Syy, Syz = S[1]
    Szx, Szy, Szz = S[2]
    N = np.array(  # Eq. 2.13
        [
            [Sxx + Syy + Szz, Syz - Szy, Szx - Sxz, Sxy - Syx],
            [Syz - Szy, Sxx - Syy - Szz, Sxy + Syx, Szx + Sxz],
            [Szx - Sxz, Sxy + Syx, -Sxx + Syy - Szz, Syz + Szy],
            [Sxy - Syx, Szx + Sxz, Syz + Szy, -Sxx - Syy + Szz],
        ]
    )
    w, V = np.linalg.eigh(N)
    q = V[:, np.argmax(w)]
    if q[0] < 0:
        q = -q
    R = matrix_from_quaternion(q)  # Eq. 2.14
    p = ca - R @ cb  # Eq. 2.15
    rms = float(np.sqrt(np.mean(np.sum((b @ R.T + p - a) ** 2, axis=1))))
    return AbsoluteOrientation(R, p, q, N, ca, cb, rms)


# --------------------------------------------------------------------------- pose comparison


def axis_angles_and_distances(poses_a: npt.ArrayLike, poses_b: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Per-pose comparison of two pose sets (n, 4, 4).

    Returns
    -------
    axis_angles : (n, 3) [rad]
        Angle between each axis (x, y, z) of ``poses_a`` and the same axis of ``poses_b``
        (atan2 of ``|a x b|`` and ``a . b``: exact near zero, where arccos is not).
    distances : (n,) [m]
        Distance between the origins.
    """
    A = np.asarray(poses_a, dtype=float).reshape(-1, 4, 4)
    B = np.asarray(poses_b, dtype=float).reshape(-1, 4, 4)
    cos = np.einsum("nik,nik->nk", A[:, :3, :3], B[:, :3, :3])
    sin = np.linalg.norm(np.cross(A[:, :3, :3], B[:, :3, :3], axis=1), axis=1)  # columns are the axes
    return np.arctan2(sin, cos), np.linalg.norm(A[:, :3, 3] - B[:, :3, 3], axis=1)


__all__ = ["AbsoluteOrientation", "axis_angles_and_distances", "horn_absolute_orientation", "inverse_pose", "pose_from"]
