"""Spatial tools: SE(3) helpers, Horn's absolute orientation, Grood-Suntay angles.

Poses are 4x4 homogeneous matrices named by both frames: ``T_a_b`` is frame b's
pose in frame a, so that ``x_a = T_a_b @ x_b`` (seed 000, Eq. 2.15:
``x_tibia = R x_femur + p``). Lengths are in metres, angles in radians.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

# --------------------------------------------------------------------------- SE(3)


def make_pose(R=None, p=None) -> np.ndarray:
    """Homogeneous 4x4 matrix from a rotation ``R`` (3, 3) and a translation ``p`` (3,) [m]."""
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if p is not None:
        T[:3, 3] = p
    return T


def inverse_pose(T: np.ndarray) -> np.ndarray:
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


def transform_points(T: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Apply pose ``T`` (4, 4) to points ``x`` (..., 3)."""
    x = np.asarray(x, dtype=float)
    return x @ T[:3, :3].T + T[:3, 3]


def skew(w) -> np.ndarray:
    """Cross-product matrix of a 3-vector."""
    w = np.asarray(w, dtype=float)
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def rpy_to_matrix(rpy) -> np.ndarray:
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


def matrix_to_rpy(R: np.ndarray) -> np.ndarray:
    """Inverse of :func:`rpy_to_matrix` (pitch in [-pi/2, pi/2])."""
    R = np.asarray(R, dtype=float)
    pitch = np.arctan2(-R[2, 0], np.hypot(R[0, 0], R[1, 0]))
    if abs(np.cos(pitch)) < 1e-12:  # gimbal lock: put everything in yaw
        return np.array([0.0, pitch, np.arctan2(-R[0, 1], R[1, 1])])
    return np.array([np.arctan2(R[2, 1], R[2, 2]), pitch, np.arctan2(R[1, 0], R[0, 0])])


def rotation_angle(R: np.ndarray):
    """Angle [rad] in [0, pi] of a rotation matrix (3, 3), or of a stack (..., 3, 3).

    atan2 of the axial part and the trace: exact near zero, where arccos of the trace is not.
    """
    R = np.asarray(R, dtype=float)
    c = (np.trace(R, axis1=-2, axis2=-1) - 1.0) / 2.0
    axial = np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], -1)
    angle = np.arctan2(np.linalg.norm(axial, axis=-1) / 2.0, c)
    return float(angle) if angle.ndim == 0 else angle


def axis_angle_to_matrix(axis, angle: float) -> np.ndarray:
    """Rodrigues' formula for a unit ``axis`` (3,) and ``angle`` [rad]."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    K = skew(a)
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)


# --------------------------------------------------------------------------- quaternions


def quaternion_to_matrix(q) -> np.ndarray:
    """Rotation matrix of a unit quaternion ``q = (q0, qx, qy, qz)``, seed 000 Eq. 2.14."""
    q0, qx, qy, qz = (float(v) for v in q)
    return np.array(
        [
            [q0 * q0 + qx * qx - qy * qy - qz * qz, 2 * (qx * qy - q0 * qz), 2 * (qx * qz + q0 * qy)],
            [2 * (qy * qx + q0 * qz), q0 * q0 - qx * qx + qy * qy - qz * qz, 2 * (qy * qz - q0 * qx)],
            [2 * (qz * qx - q0 * qy), 2 * (qz * qy + q0 * qx), q0 * q0 - qx * qx - qy * qy + qz * qz],
        ]
    )


# --------------------------------------------------------------------------- Horn


class AbsoluteOrientation(NamedTuple):
    """Result of :func:`horn_absolute_orientation`.

    ``R`` (3, 3) and ``p`` (3,) [m] map the second point set onto the first:
    ``x_a ~= R @ x_b + p``. ``q`` is the unit quaternion (q0, qx, qy, qz) with
    q0 >= 0, ``N`` the 4x4 matrix of Eq. 2.13, and ``rms`` the root-mean-square
    distance [m] between the mapped and given points.
    """

    R: np.ndarray
    p: np.ndarray
    q: np.ndarray
    N: np.ndarray
    centroid_a: np.ndarray
    centroid_b: np.ndarray
    rms: float

    @property
    def T(self) -> np.ndarray:
        return make_pose(self.R, self.p)


def horn_absolute_orientation(points_a, points_b) -> AbsoluteOrientation:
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
    R = quaternion_to_matrix(q)  # Eq. 2.14
    p = ca - R @ cb  # Eq. 2.15
    rms = float(np.sqrt(np.mean(np.sum((b @ R.T + p - a) ** 2, axis=1))))
    return AbsoluteOrientation(R, p, q, N, ca, cb, rms)


# --------------------------------------------------------------------------- Grood-Suntay


class GroodSuntay(NamedTuple):
    """Grood-Suntay angles [rad] and translation [m] of seed 000 Eq. 2.16-2.19.

    alpha: flexion(+)/extension(-); beta: adduction(+)/abduction(-);
    gamma: internal(+)/external(-) rotation; p: translation (3,) of the moving
    frame's origin in the fixed frame.
    """

    alpha: float
    beta: float
    gamma: float
    p: np.ndarray


def grood_suntay_matrix(alpha: float, beta: float, gamma: float) -> np.ndarray:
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


def grood_suntay_angles(R: np.ndarray) -> tuple[float, float, float]:
    """Angles (alpha, beta, gamma) [rad] of a rotation matrix, Eq. 2.17-2.19 (cos beta > 0 branch)."""
    R = np.asarray(R, dtype=float)
    r23 = float(np.clip(R[1, 2], -1.0, 1.0))
    beta = np.arctan2(r23, np.sqrt(max(0.0, 1.0 - r23 * r23)))
    cb = np.cos(beta)
    alpha = np.arctan2(R[1, 0] / cb, R[1, 1] / cb)
    gamma = np.arctan2(-R[0, 2] / cb, R[2, 2] / cb)
    return float(alpha), float(beta), float(gamma)


def grood_suntay(T: np.ndarray) -> GroodSuntay:
    """Grood-Suntay decomposition of a pose ``T_fixed_moving`` (4, 4)."""
    a, b, g = grood_suntay_angles(T[:3, :3])
    return GroodSuntay(a, b, g, np.array(T[:3, 3], dtype=float))


def grood_suntay_pose(alpha: float, beta: float, gamma: float, p) -> np.ndarray:
    """Pose (4, 4) from Grood-Suntay angles [rad] and translation [m]."""
    return make_pose(grood_suntay_matrix(alpha, beta, gamma), p)


def grood_suntay_array(T: np.ndarray) -> np.ndarray:
    """Vectorised decomposition of poses (n, 4, 4) into (n, 6): alpha, beta, gamma [rad], px, py, pz [m]."""
    T = np.asarray(T, dtype=float)
    r23 = np.clip(T[:, 1, 2], -1.0, 1.0)
    beta = np.arctan2(r23, np.sqrt(np.maximum(0.0, 1.0 - r23 * r23)))
    alpha = np.arctan2(T[:, 1, 0], T[:, 1, 1])
    gamma = np.arctan2(-T[:, 0, 2], T[:, 2, 2])
    return np.column_stack([alpha, beta, gamma, T[:, :3, 3]])


def axis_angles_and_distances(poses_a, poses_b) -> tuple[np.ndarray, np.ndarray]:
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
