"""Screw axes between successive poses and the point nearest to them, for the views.

For poses ``T[i]`` (``T_fixed_moving``) the displacement of the moving body from
pose i to pose i+1, in the fixed frame, is ``D = T[i+1] @ inv(T[i])``. By Chasles'
theorem ``D`` is a rotation by ``angle`` about a line (the screw axis, through
``point`` along unit ``direction``) and a slide ``translation`` along it. For small
steps the axes approximate the instantaneous screw axes of seed 000 (Eq. 2.20:
their common point is the spherical joint's centre A3). The joint centre is the
least-squares point nearest to all axes.

Plain numpy: the figures and the 3D views both use it.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..errors import DataError
from ..kinematics.spatial import inverse_pose


class ScrewAxesResult(NamedTuple):
    """Screw axes of successive displacements of a motion, in the fixed frame.

    points : (k, 3) [m] point of each axis nearest to the fixed frame's origin
    directions : (k, 3) unit vectors, oriented so that every angle is >= 0
    angles : (k,) [rad] rotation about each axis
    translations : (k,) [m] slide along each axis
    centre : (3,) [m] least-squares point nearest to all axes (NaN when the axes are all parallel)
    centre_rms : float [m] root-mean-square distance from the centre to the axes
    """

    points: np.ndarray
    directions: np.ndarray
    angles: np.ndarray
    translations: np.ndarray
    centre: np.ndarray
    centre_rms: float

    @property
    def count(self) -> int:
        return int(self.angles.shape[0])


def _axis_angle(R: np.ndarray) -> tuple[np.ndarray, float]:
    c = np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / 2.0
    s = np.linalg.norm(w)
    angle = float(np.arctan2(s, c))
    if angle > 0.5 * np.pi:  # near a half turn the skew part vanishes: use the eigenvector of eigenvalue 1
        vals, vecs = np.linalg.eig(R)
        u = np.real(vecs[:, np.argmin(np.abs(vals - 1.0))])
        u = u / np.linalg.norm(u)
        if np.dot(u, w) < 0:
            u = -u
        return u, angle
    return (w / s if s > 0 else np.array([0.0, 0.0, 1.0])), angle


def successive_screw_axes(poses, min_angle: float = 1e-6) -> ScrewAxesResult:
    """Screw axes of the displacements between successive poses (n, 4, 4); steps below ``min_angle`` [rad] skipped.

    Raises
    ------
    DataError
        Fewer than two rotating steps: no axis, or no joint centre, can be found.
    """
    T = np.asarray(getattr(poses, "poses", poses), dtype=float)
    if T.ndim != 3 or T.shape[1:] != (4, 4):
        raise DataError(f"screw axes need poses of shape (n, 4, 4), got {T.shape}")
    D = np.einsum("nij,njk->nik", T[1:], inverse_pose(T[:-1]))
    P, S, A, K = [], [], [], []
    for d in D:
        s, angle = _axis_angle(d[:3, :3])
        if angle < min_angle:
            continue
        t = d[:3, 3]
        k = float(t @ s)
        p = np.linalg.pinv(np.eye(3) - d[:3, :3], rcond=1e-10) @ (t - k * s)
        P.append(p)
        S.append(s)
        A.append(angle)
        K.append(k)
    if len(A) < 2:
        raise DataError(f"screw axes: {len(A)} of {len(D)} successive steps rotate by more than "
                        f"{np.degrees(min_angle):g} deg; at least two are needed")
    P, S = np.array(P), np.array(S)
    centre, rms = nearest_point_to_lines(P, S)
    return ScrewAxesResult(P, S, np.array(A), np.array(K), centre, rms)


def nearest_point_to_lines(points, directions) -> tuple[np.ndarray, float]:
    """Least-squares point (3,) [m] nearest to lines ``points + t * directions`` and its rms distance [m]."""
    P = np.asarray(points, dtype=float).reshape(-1, 3)
    S = np.asarray(directions, dtype=float).reshape(-1, 3)
    S = S / np.linalg.norm(S, axis=1, keepdims=True)
    M = np.eye(3)[None] - np.einsum("ni,nj->nij", S, S)  # projectors orthogonal to each line
    A, b = M.sum(axis=0), np.einsum("nij,nj->i", M, P)
    if np.linalg.cond(A) > 1e10:
        return np.full(3, np.nan), float("nan")
    x = np.linalg.solve(A, b)
    r = np.einsum("nij,nj->ni", M, x[None] - P)
    return x, float(np.sqrt(np.mean(np.sum(r * r, axis=1))))
