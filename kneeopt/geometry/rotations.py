"""Rotation matrices (numpy): roll-pitch-yaw, axis-angle, quaternions, the rotation angle.

Names read ``<result>_from_<input>`` (``matrix_from_rpy``, ``rpy_from_matrix``); the CasADi forms
of the same functions, for the NLP, have the same names in :mod:`kneeopt.geometry.symbolic`.
Angles are in radians.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import numpy.typing as npt

#: a float array
FloatArray = npt.NDArray[np.float64]


def skew(w: npt.ArrayLike) -> FloatArray:
    """Cross-product matrix of a 3-vector."""
    w = np.asarray(w, dtype=float)
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def matrix_from_rpy(rpy: Iterable[float]) -> FloatArray:
    """URDF fixed-axis roll-pitch-yaw: ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def rpy_from_matrix(R: npt.ArrayLike) -> FloatArray:
    """Inverse of :func:`matrix_from_rpy` (pitch in [-pi/2, pi/2])."""
    R = np.asarray(R, dtype=float)
    pitch = np.arctan2(-R[2, 0], np.hypot(R[0, 0], R[1, 0]))
    if abs(np.cos(pitch)) < 1e-12:  # gimbal lock: put everything in yaw
        return np.array([0.0, pitch, np.arctan2(-R[0, 1], R[1, 1])])
    return np.array([np.arctan2(R[2, 1], R[2, 2]), pitch, np.arctan2(R[1, 0], R[0, 0])])


def rotation_angle(R: npt.ArrayLike) -> float | FloatArray:
    """Angle [rad] in [0, pi] of a rotation matrix (3, 3), or of a stack (..., 3, 3).

    atan2 of the axial part and the trace: exact near zero, where arccos of the trace is not.
    """
    R = np.asarray(R, dtype=float)
    c = (np.trace(R, axis1=-2, axis2=-1) - 1.0) / 2.0
    axial = np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], -1)
    angle = np.arctan2(np.linalg.norm(axial, axis=-1) / 2.0, c)
    return float(angle) if angle.ndim == 0 else angle


def matrix_from_axis_angle(axis: npt.ArrayLike, angle: float) -> FloatArray:
    """Rodrigues' formula for a unit ``axis`` (3,) and ``angle`` [rad]."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    K = skew(a)
    R: FloatArray = np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)
    return R


def axis_angle_from_matrix(R: npt.ArrayLike) -> tuple[FloatArray, float]:
    """Unit axis (3,) and angle [rad] in [0, pi] of a rotation matrix (seed 001 Eq. 3.46-3.49); inverse of
    :func:`matrix_from_axis_angle`.

    Near pi, where Eq. 3.46 loses precision, the axis comes from the symmetric part.
    """
    R = np.asarray(R, float)
    w: FloatArray = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    s = 0.5 * np.linalg.norm(w)
    c = 0.5 * (np.trace(R) - 1.0)
    angle = float(np.arctan2(s, c))
    if s > 1e-6:
        return w / (2.0 * s), angle
    if c > 0:  # no rotation: any axis
        return np.array([0.0, 0.0, 1.0]), angle
    B = 0.5 * (R + np.eye(3))  # = s s^T at angle pi
    k = int(np.argmax(np.diag(B)))
    axis = B[:, k] / np.sqrt(B[k, k])
    if w @ axis < 0:
        axis = -axis
    return axis / np.linalg.norm(axis), angle


def matrix_from_quaternion(q: Iterable[float]) -> FloatArray:
    """Rotation matrix of a unit quaternion ``q = (q0, qx, qy, qz)`` (scalar first), seed 000 Eq. 2.14.

    Pinocchio's configurations order quaternions (x, y, z, w): see
    :func:`kneeopt.geometry.symbolic.matrix_from_quaternion_xyzw`.
    """
    q0, qx, qy, qz = (float(v) for v in q)
    return np.array(
        [
            [q0 * q0 + qx * qx - qy * qy - qz * qz, 2 * (qx * qy - q0 * qz), 2 * (qx * qz + q0 * qy)],
            [2 * (qy * qx + q0 * qz), q0 * q0 - qx * qx + qy * qy - qz * qz, 2 * (qy * qz - q0 * qx)],
            [2 * (qz * qx - q0 * qy), 2 * (qz * qy + q0 * qx), q0 * q0 - qx * qx - qy * qy + qz * qz],
        ]
    )


__all__ = ["axis_angle_from_matrix", "matrix_from_axis_angle", "matrix_from_quaternion", "matrix_from_rpy", "rotation_angle", "rpy_from_matrix",
           "skew"]
