"""The joint centre of a motion from its finite screw axes (seed 000 section 2.3, Eq. 2.20).

For a spherical motion every screw axis of a displacement passes through the centre, in
the fixed frame; the displacements seen in the moving frame (``inv(T_i) T_j``) have axes through
the same material point in moving coordinates. :func:`joint_centre` returns the closed-form point closest to the axes in both
frames, with ``g`` of Eq. 2.20.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from .screw import LinesPoint, ScrewAxes, closest_point_to_lines, successive_screw_axes

if TYPE_CHECKING:
    from ..motion import Motion


class CentreResult(NamedTuple):
    """Joint centre of a motion.

    Attributes
    ----------
    fixed, moving : LinesPoint
        The point [m] in the fixed frame (from the moving body's axes) and in the moving frame
        (from the displacements in the moving frame), with ``g`` [m].
    axes_fixed, axes_moving : ScrewAxes
    mapped : (3,) array
        The fixed-frame point mapped into the moving frame by each pose, averaged [m]
        (equal to ``moving.point`` for a spherical motion).
    time_s : float
        Wall time of the closed form (both frames).
    fixed_frame, moving_frame : str
    """

    fixed: LinesPoint
    moving: LinesPoint
    axes_fixed: ScrewAxes
    axes_moving: ScrewAxes
    mapped: np.ndarray
    time_s: float
    fixed_frame: str
    moving_frame: str


def joint_centre(motion: Motion) -> CentreResult:
    """Closed-form joint centre of a motion (poses ``T_fixed_moving``) in both frames."""
    t0 = time.perf_counter()
    af = successive_screw_axes(motion, frame="fixed")
    am = successive_screw_axes(motion, frame="moving")
    cf = closest_point_to_lines(af.points, af.directions)
    cm = closest_point_to_lines(am.points, am.directions)
    dt = time.perf_counter() - t0
    R, p = motion.rotations, motion.translations
    mapped = np.einsum("nji,nj->ni", R, cf.point[None] - p).mean(axis=0)
    return CentreResult(cf, cm, af, am, mapped, dt, motion.fixed_frame, motion.moving_frame)
