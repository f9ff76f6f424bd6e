"""Finite screw axes of displacements and the point closest to a set of lines.

A displacement ``D`` (4, 4) moves a point ``x`` to ``D @ x``. Its screw axis
(seed 001 section 3.2.1-3.2.3, Chasles) is the line ``point + lambda * direction``
about which ``D`` rotates by ``angle`` [rad] while sliding ``translation`` [m]
along ``direction``. The Pluecker coordinates of the axis are
``(direction, moment)`` with ``moment = point x direction``.

For a motion with poses ``T_fixed_moving[i]`` the displacement of the moving body
from pose i to pose j, seen in the fixed frame, is ``T[j] @ inv(T[i])``; seen in
the moving body's frame at pose i it is ``inv(T[i]) @ T[j]``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import numpy.typing as npt

from ..errors import DataError
from ..geometry import axis_angle_from_matrix, inverse_pose

if TYPE_CHECKING:
    from ..motion import Motion

#: below this rotation [rad] a displacement is treated as a pure translation (axis undefined)
MIN_ANGLE = 1e-9


class ScrewAxis(NamedTuple):
    """Finite screw axis of one displacement.

    direction : (3,) unit vector s (the rotation axis, Eq. 3.46, oriented so that angle >= 0)
    point : (3,) [m] point of the axis closest to the origin (NaN for a pure translation)
    angle : float [rad] rotation about the axis, in [0, pi]
    translation : float [m] slide along the axis, k = t . s (Eq. 3.40)
    defined : bool, False when angle < MIN_ANGLE (then direction is the translation's direction)
    """

    direction: np.ndarray
    point: np.ndarray
    angle: float
    translation: float
    defined: bool

    @property
    def moment(self) -> np.ndarray:
        """(3,) Pluecker moment ``point x direction`` [m] (Eq. 3.51)."""
        m: np.ndarray = np.cross(self.point, self.direction)
        return m

    @property
    def rodrigues(self) -> np.ndarray:
        """(3,) Rodrigues vector ``tan(angle / 2) * direction``."""
        b: np.ndarray = np.tan(self.angle / 2.0) * self.direction
        return b

    @property
    def pitch(self) -> float:
        """Translation per radian [m/rad] (inf for a pure translation)."""
        return self.translation / self.angle if self.angle > 0 else np.inf


def screw_axis(D: np.ndarray, min_angle: float = MIN_ANGLE) -> ScrewAxis:
    """Screw axis of a displacement ``D`` (4, 4).

    The point closest to the origin solves ``(I - R) c = t - k s`` with ``c . s = 0``; in closed
    form, with the Rodrigues vector ``b = tan(angle/2) s`` of ``R`` (Eq. 3.41 with this ``b``),
    ``c = b x (t* - b x t*) / (2 b . b)`` where ``t* = t - k s``.
    """
    D = np.asarray(D, float)
    if D.shape != (4, 4):
        raise DataError(f"a displacement must be a 4x4 matrix, got {D.shape}")
    R, t = D[:3, :3], D[:3, 3]
    s, angle = axis_angle_from_matrix(R)
    if angle < min_angle:
        n = np.linalg.norm(t)
        d = t / n if n > 0 else np.array([0.0, 0.0, 1.0])
        return ScrewAxis(d, np.full(3, np.nan), angle, float(n), False)
    k = float(t @ s)
    t_perp = t - k * s
    if angle > np.pi - 1e-6:  # b is infinite at pi: c is the half-way point of the perpendicular part
        c = 0.5 * t_perp
    else:
        b = np.tan(angle / 2.0) * s
        c = np.cross(b, t_perp - np.cross(b, t_perp)) / (2.0 * (b @ b))
    c = c - (c @ s) * s
    return ScrewAxis(s, c, angle, k, True)


def displacement(T_i: np.ndarray, T_j: np.ndarray, frame: str = "fixed") -> np.ndarray:
    """Displacement (4, 4) of the moving body from pose ``T_i`` to ``T_j`` (both ``T_fixed_moving``).

    ``frame='fixed'``: ``T_j @ inv(T_i)`` (points in fixed coordinates); ``'moving'``:
    ``inv(T_i) @ T_j`` (in the moving frame at pose i).
    """
    D: np.ndarray
    if frame == "fixed":
        D = np.asarray(T_j @ inverse_pose(T_i), float)
        return D
    if frame == "moving":
        D = np.asarray(inverse_pose(T_i) @ T_j, float)
        return D
    raise DataError(f"unknown frame '{frame}'; valid: fixed, moving")


class ScrewAxes(NamedTuple):
    """Screw axes of successive displacements, stacked (m = number of displacements).

    directions : (m, 3); points : (m, 3) [m]; angles : (m,) [rad]; translations : (m,) [m];
    defined : (m,) bool; pairs : (m, 2) int, the pose indices (i, j) of each displacement.
    """

    directions: np.ndarray
    points: np.ndarray
    angles: np.ndarray
    translations: np.ndarray
    defined: np.ndarray
    pairs: np.ndarray

    @property
    def moments(self) -> np.ndarray:
        return np.cross(self.points, self.directions)


def successive_screw_axes(motion: Motion | npt.ArrayLike, step: int = 1, frame: str = "fixed", min_angle: float = MIN_ANGLE) -> ScrewAxes:
    """Screw axes of the displacements from pose i to pose i + step of a :class:`~kneeopt.motion.Motion`
    (or an (n, 4, 4) array of poses), in the fixed frame (default) or the moving frame."""
    poses = np.asarray(getattr(motion, "poses", motion), float)
    if poses.ndim != 3 or poses.shape[1:] != (4, 4):
        raise DataError(f"poses must have shape (n, 4, 4), got {poses.shape}")
    if step < 1:
        raise DataError("step must be at least 1")
    n = len(poses) - step
    if n < 1:
        raise DataError(f"need more than {step} poses for screw axes, got {len(poses)}")
    axes = [screw_axis(displacement(poses[i], poses[i + step], frame), min_angle) for i in range(n)]
    return ScrewAxes(
        np.array([a.direction for a in axes]),
        np.array([a.point for a in axes]),
        np.array([a.angle for a in axes]),
        np.array([a.translation for a in axes]),
        np.array([a.defined for a in axes]),
        np.column_stack([np.arange(n), np.arange(n) + step]),
    )


class LinesPoint(NamedTuple):
    """Point closest to a set of lines.

    point : (3,) [m]; distances : (m,) distance of the point to each line [m];
    g : sqrt(sum of squared distances) [m] (seed 000 Eq. 2.20);
    condition : condition number of the normal matrix sum(I - s s^T);
    ill_conditioned : True when the lines are (nearly) parallel and the point is not determined
    """

    point: np.ndarray
    distances: np.ndarray
    g: float
    condition: float
    ill_conditioned: bool


def closest_point_to_lines(points: npt.ArrayLike, directions: npt.ArrayLike,
                           weights: npt.ArrayLike | None = None) -> LinesPoint:
    """Least-squares point closest to lines ``points[j] + lambda * directions[j]`` in closed form.

    Minimises ``sum_j w_j |(I - s_j s_j^T)(x - p_j)|^2`` by solving the 3x3 normal equations.

    Parameters
    ----------
    points : (m, 3) a point of each line [m]
    directions : (m, 3) direction of each line (normalised here)
    weights : (m,) optional non-negative weights
    """
    p = np.asarray(points, float)
    s = np.asarray(directions, float)
    if p.ndim != 2 or p.shape[1] != 3 or s.shape != p.shape:
        raise DataError(f"lines need (m, 3) points and directions, got {p.shape} and {s.shape}")
    ok = np.isfinite(p).all(axis=1) & np.isfinite(s).all(axis=1)
    if ok.sum() < 2:
        raise DataError(f"need at least 2 finite lines, got {int(ok.sum())}")
    norms = np.linalg.norm(s, axis=1)
    if (norms[ok] < 1e-300).any():
        raise DataError("a line direction is zero")
    s = s / np.where(norms > 0, norms, 1.0)[:, None]
    w = np.ones(len(p)) if weights is None else np.asarray(weights, float)
    w = np.where(ok, w, 0.0)
    P = np.eye(3)[None] - np.einsum("mi,mj->mij", np.where(ok[:, None], s, 0.0), np.where(ok[:, None], s, 0.0))
    A = np.einsum("m,mij->ij", w, P)
    b = np.einsum("m,mij,mj->i", w, P, np.where(ok[:, None], p, 0.0))
    ev = np.linalg.eigvalsh(A)
    cond = float(ev[-1] / ev[0]) if ev[0] > 0 else np.inf
    x = np.linalg.lstsq(A, b, rcond=None)[0]
    diff = x - p
    dist = np.linalg.norm(diff - np.einsum("mi,mi->m", diff, s)[:, None] * s, axis=1)
    dist = np.where(ok, dist, np.nan)
    g = float(np.sqrt(np.nansum(dist**2)))
    return LinesPoint(x, dist, g, cond, bool(cond > 1e8))
