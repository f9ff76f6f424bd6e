"""Synthetic motions with known parameters, to check the motion-task analyses against ground truth.

All lengths in metres, angles in radians; each returns a :class:`~kneeopt.motion.Motion`
of a "shank" frame in a "thigh" frame.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..geometry import matrix_from_axis_angle
from ..geometry.rotations import FloatArray
from ..motion import Motion
from ..units import DEG


def _u(a: float) -> FloatArray:
    return np.array([np.cos(a), np.sin(a)])


def mt1_motion(
    radius: float = 0.040,
    sliding: float = 0.0025,
    phases: tuple[float, float] = (20 * DEG, 50 * DEG),
    total: float = 90 * DEG,
    n: int = 91,
    R_plane: npt.ArrayLike | None = None,
    origin: npt.ArrayLike | None = None,
    a0: float = -1.2,
) -> Motion:
    """Flexion from ``total`` to 0 (extension last) in a plane; the origin rolls on a circle of
    ``radius`` about centre c1 in phase 1 and about c2 in phase 2, with ``|c1 - c2| = sliding``."""
    a, b = phases
    R_p: FloatArray = np.eye(3) if R_plane is None else np.asarray(R_plane, float)
    o: FloatArray = np.zeros(3) if origin is None else np.asarray(origin, float)
    delta = 2.0 * np.arcsin(sliding / (2.0 * radius))
    c1 = np.zeros(2)
    pb = c1 + radius * _u(a0 + a)
    c2 = pb - radius * _u(a0 + a + delta)
    phi = np.linspace(total, 0.0, n)
    poses = np.tile(np.eye(4), (n, 1, 1))
    for i, f in enumerate(phi):
        P = c1 + radius * _u(a0 + f) if f <= a else c2 + radius * _u(a0 + delta + f)
        poses[i, :3, :3] = R_p @ matrix_from_axis_angle([0, 0, 1], f)
        poses[i, :3, 3] = o + R_p @ np.array([P[0], P[1], 0.0])
    return Motion(poses, fixed_frame="thigh", moving_frame="shank", meta={"c1": c1, "c2": c2})


def mt2_motion(
    external: float = 15 * DEG,
    internal: float = 13 * DEG,
    n: int = 61,
    axis_shank: npt.ArrayLike = (0.0, 1.0, 0.0),
    centre: npt.ArrayLike = (0.01, -0.02, 0.03),
    x0: npt.ArrayLike = (0.02, -0.15, 0.04),
    R_base: npt.ArrayLike | None = None,
) -> Motion:
    """Rotation about the shank axis ``axis_shank`` (shank frame) through ``centre``: neutral -> external
    -> neutral -> internal -> neutral (first pose neutral). Positive rotation about the axis is internal."""
    ax = np.asarray(axis_shank, float) / np.linalg.norm(axis_shank)
    R_b: FloatArray = matrix_from_axis_angle([0, 0, 1], 90 * DEG) if R_base is None else np.asarray(R_base, float)
    t = np.linspace(0.0, 1.0, n)
    psi = np.where(t < 0.5, -external * np.sin(2 * np.pi * t), -internal * np.sin(2 * np.pi * t))
    poses = np.tile(np.eye(4), (n, 1, 1))
    c = np.asarray(centre, float)
    for i, p in enumerate(psi):
        R = R_b @ matrix_from_axis_angle(ax, p)
        poses[i, :3, :3] = R
        poses[i, :3, 3] = c + R @ np.asarray(x0, float)
    return Motion(poses, fixed_frame="thigh", moving_frame="shank")


def mt3_motion(
    centre: npt.ArrayLike = (0.11, 0.036, -0.028),
    x0: npt.ArrayLike = (0.03, -0.10, 0.02),
    coupling: float = 0.2,
    flexion: float = 90 * DEG,
    n: int = 61,
) -> Motion:
    """Spherical motion about ``centre``: ``R(alpha) = Rz(alpha) Ry(coupling * alpha)``, alpha from 0 to
    ``flexion``; the origin is ``centre + R x0`` (sphere radius ``|x0|``)."""
    alpha = np.linspace(0.0, flexion, n)
    poses = np.tile(np.eye(4), (n, 1, 1))
    for i, al in enumerate(alpha):
        R = matrix_from_axis_angle([0, 0, 1], al) @ matrix_from_axis_angle([0, 1, 0], coupling * al)
        poses[i, :3, :3] = R
        poses[i, :3, 3] = np.asarray(centre, float) + R @ np.asarray(x0, float)
    return Motion(poses, fixed_frame="thigh", moving_frame="shank")
