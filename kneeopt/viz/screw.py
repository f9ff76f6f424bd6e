"""Screw axes between successive poses and the point nearest to them, for the views.

For poses ``T[i]`` (``T_fixed_moving``) the displacement of the moving body from
pose i to pose i+1, in the fixed frame, is ``D = T[i+1] @ inv(T[i])``. By Chasles'
theorem ``D`` is a rotation by ``angle`` about a line (the screw axis, through
``point`` along unit ``direction``) and a slide ``translation`` along it. For small
steps the axes approximate the instantaneous screw axes of seed 000 (Eq. 2.20:
their common point is the spherical joint's centre A3). The joint centre is the
least-squares point nearest to all axes.

The axes themselves come from :mod:`kneeopt.kinematics.screw`; this module adds the
joint centre and the shape the figures and the 3D views take.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..errors import DataError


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


def successive_screw_axes(poses, min_angle: float = 1e-6) -> ScrewAxesResult:
    """Screw axes of the displacements between successive poses (n, 4, 4) or a Motion, with the joint centre.

    The axes come from :func:`kneeopt.kinematics.screw.successive_screw_axes` (fixed frame);
    steps rotating by less than ``min_angle`` [rad] are left out.

    Raises
    ------
    DataError
        Fewer than two rotating steps: no joint centre can be found.
    """
    from ..kinematics import screw

    ax = screw.successive_screw_axes(poses, frame="fixed", min_angle=min_angle)
    keep = ax.defined & (ax.angles >= min_angle)
    if keep.sum() < 2:
        raise DataError(f"screw axes: {int(keep.sum())} of {len(keep)} successive steps rotate by more than "
                        f"{np.degrees(min_angle):g} deg; at least two are needed")
    P, S = ax.points[keep], ax.directions[keep]
    centre, rms = nearest_point_to_lines(P, S)
    return ScrewAxesResult(P, S, ax.angles[keep], ax.translations[keep], centre, rms)


def nearest_point_to_lines(points, directions) -> tuple[np.ndarray, float]:
    """Least-squares point (3,) [m] nearest to lines and its rms distance [m]; NaN when the lines are parallel."""
    from ..kinematics.screw import closest_point_to_lines

    res = closest_point_to_lines(points, directions)
    if res.ill_conditioned:
        return np.full(3, np.nan), float("nan")
    return res.point, float(np.sqrt(np.nanmean(res.distances**2)))
