"""Finite screw axes of rigid displacements (Rodrigues / Pluecker) and the point closest to lines.

Seed 000 section 2.3 finds the spherical pair's centre A3 as the point closest to the screw
axes of successive displacements, Eq. 2.20 ``g = sqrt(sum_j l_j^2)`` with ``l_j`` the point's
distance from axis j, which the seed minimised with an evolutionary algorithm. The minimiser
of ``g`` is the solution of a 3x3 linear system, :func:`point_closest_to_lines`.

Poses are ``T_fixed_moving`` (4, 4), lengths in metres, angles in radians.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..errors import DataError
from .spatial import inverse_pose


class ScrewAxis(NamedTuple):
    """The screw of a displacement ``x' = R x + t``.

    Attributes
    ----------
    direction : (3,) unit vector of the axis (rotation by ``angle`` >= 0 about it, right hand)
    point : (3,) the axis point closest to the origin [m]
    moment : (3,) Pluecker moment ``point x direction`` [m]
    angle : float [rad], in [0, pi]
    slide : float
        Translation along the axis [m].
    rodrigues : (3,) Rodrigues vector ``tan(angle/2) direction``
    """

    direction: np.ndarray
    point: np.ndarray
    moment: np.ndarray
    angle: float
    slide: float
    rodrigues: np.ndarray


def screw_axis(T_a: np.ndarray, T_b: np.ndarray) -> ScrewAxis:
    """Finite screw axis of the displacement from pose ``T_a`` to pose ``T_b`` (both ``T_fixed_moving``).

    The displacement ``D = T_b T_a^-1`` moves the moving body's points, in fixed-frame
    coordinates, from where they are at ``a`` to where they are at ``b``. The axis is found with
    the Rodrigues vector ``b = tan(phi/2) u`` (Fenton and Shi 1990): for ``phi < pi``,
    ``b = vee(R - R^T) / (1 + tr R)`` and the axis point nearest the origin is
    ``(b x (t - b x t)) / (2 b.b)``.

    Raises
    ------
    DataError
        When the displacement is (numerically) a pure translation: its axis is not defined.
    """
    D = np.asarray(T_b, dtype=float) @ inverse_pose(T_a)
    R, t = D[:3, :3], D[:3, 3]
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    tr = np.trace(R)
    angle = float(np.arctan2(np.linalg.norm(w) / 2.0, (tr - 1.0) / 2.0))
    if angle < 1e-9:
        raise DataError(f"displacement rotates by {np.degrees(angle):.3g} deg: no finite screw axis")
    if 1.0 + tr > 1e-6:
        b = w / (1.0 + tr)
        u = b / np.linalg.norm(b)
    else:  # near half a turn: the axis is the eigenvector of R for eigenvalue 1
        vals, vecs = np.linalg.eigh((R + R.T) / 2.0)
        u = vecs[:, int(np.argmax(vals))]
        if u @ w < 0:
            u = -u
        b = np.tan(angle / 2.0) * u
    bb = b @ b
    point = np.cross(b, t - np.cross(b, t)) / (2.0 * bb)
    return ScrewAxis(u, point, np.cross(point, u), angle, float(t @ u), b)


class ScrewAxes(NamedTuple):
    """Screw axes of successive displacements: arrays (m, 3) and (m,); ``pairs`` (m, 2) the pose indices."""

    directions: np.ndarray
    points: np.ndarray
    moments: np.ndarray
    angles: np.ndarray
    slides: np.ndarray
    pairs: np.ndarray
    frame: str


def successive_screw_axes(motion, frame: str = "fixed", min_angle: float = 1e-6) -> ScrewAxes:
    """Finite screw axes of the displacements between successive poses of a motion.

    Parameters
    ----------
    motion : Motion
        Poses ``T_fixed_moving``.
    frame : {'fixed', 'moving'}
        'fixed': axes of the moving body in the fixed frame; 'moving': axes of the fixed body's
        motion seen from the moving body (the same lines, expressed in the moving frame, for a
        spherical motion).
    min_angle : float
        Displacements rotating less than this [rad] are skipped (their axes are not defined).
    """
    if frame not in ("fixed", "moving"):
        raise DataError(f"frame '{frame}' is not valid; valid: fixed, moving")
    poses = motion.poses if frame == "fixed" else inverse_pose(motion.poses)
    rows, pairs = [], []
    for i in range(len(poses) - 1):
        try:
            s = screw_axis(poses[i], poses[i + 1])
        except DataError:
            continue
        if s.angle < min_angle:
            continue
        rows.append(s)
        pairs.append((i, i + 1))
    if not rows:
        raise DataError("the motion has no displacement with a rotation: no screw axes")
    return ScrewAxes(np.array([r.direction for r in rows]), np.array([r.point for r in rows]),
                     np.array([r.moment for r in rows]), np.array([r.angle for r in rows]),
                     np.array([r.slide for r in rows]), np.array(pairs), frame)


class ClosestPoint(NamedTuple):
    """Point closest to a set of lines: ``point`` (3,) [m], ``g`` (seed Eq. 2.20) [m],
    ``distances`` (m,) [m] from each line, ``condition`` of the 3x3 system."""

    point: np.ndarray
    g: float
    distances: np.ndarray
    condition: float


def point_closest_to_lines(points, directions) -> ClosestPoint:
    """The point minimising ``g = sqrt(sum_j l_j^2)`` over lines ``(points[j], directions[j])``, in closed form.

    With ``P_j = I - d_j d_j^T`` the projector normal to line j, ``l_j = |P_j (x - p_j)|`` and
    the minimiser solves ``(sum_j P_j) x = sum_j P_j p_j``.

    Raises
    ------
    DataError
        Fewer than two lines, or all lines parallel (the point is not determined).
    """
    p = np.atleast_2d(np.asarray(points, dtype=float))
    d = np.atleast_2d(np.asarray(directions, dtype=float))
    if p.shape != d.shape or p.shape[1] != 3:
        raise DataError(f"need (m, 3) points and directions, got {p.shape} and {d.shape}")
    if len(p) < 2:
        raise DataError(f"need at least two lines, got {len(p)}")
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    P = np.eye(3)[None] - d[:, :, None] * d[:, None, :]
    A = P.sum(axis=0)
    b = np.einsum("nij,nj->i", P, p)
    cond = float(np.linalg.cond(A))
    if not np.isfinite(cond) or cond > 1e12:
        raise DataError(f"the lines are (nearly) parallel: the closest point is not determined (condition {cond:.3g})")
    x = np.linalg.solve(A, b)
    r = np.einsum("nij,nj->ni", P, x[None] - p)
    dist = np.linalg.norm(r, axis=1)
    return ClosestPoint(x, float(np.sqrt(np.sum(dist * dist))), dist, cond)
