"""From one person's anatomy to a mechanism: articular contact regions found from the data, spheres and planes
fitted to them, isometric fibres chosen within the ligaments' attachments (Sancisi and Parenti-Castelli 2011).

Every function takes bone-frame geometry in metres and relative poses ``T_tibia_femur`` (the femur's pose in the
tibia frame, (n, 4, 4) [m]); none reads files or knows a problem file.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ...errors import DataError
from ...io.ligaments import Bundle
from ...kinematics.fits import fit_plane, fit_sphere
from ...surfaces.contact import COMPARTMENTS, ArticularGap
from ...surfaces.mesh import FloatArray

#: default distance [m] within which femoral and tibial cartilage "face each other" (the contact region)
CONTACT_DISTANCE_M = 2e-3


@dataclass(frozen=True)
class ContactRegion:
    """Where the femoral and tibial sheets face each other within ``distance`` at some pose, in one compartment.

    ``femur_points`` are in the femur frame, ``tibia_points`` in the tibia frame [m]."""

    compartment: str
    distance: float
    femur_points: FloatArray
    tibia_points: FloatArray


@dataclass(frozen=True)
class CompartmentFit:
    """A sphere fitted to a condyle's region and a plane to the plateau's, in the bones' frames [m].

    ``normal`` points from the tibia towards the femur (proximally). RMS values are the fits' residuals [m]."""

    compartment: str
    centre: FloatArray
    radius: float
    sphere_rms: float
    plane_point: FloatArray
    normal: FloatArray
    plane_rms: float
    n_femur: int
    n_tibia: int


@dataclass(frozen=True)
class Fibre:
    """An isometric fibre of a ligament: attachments on femur and tibia [m] and its length over the motion [m]."""

    ligament: str
    femur_point: FloatArray
    tibia_point: FloatArray
    lengths: FloatArray
    candidates: int

    @property
    def length_change(self) -> float:
        """max - min of the length over the motion [m]."""
        return float(np.ptp(self.lengths)) if len(self.lengths) else 0.0


def contact_regions(gap: ArticularGap, poses: npt.ArrayLike, distance: float = CONTACT_DISTANCE_M
                    ) -> list[ContactRegion]:
    """The contact region of each compartment: the vertices of either sheet within ``distance`` [m] of the other
    at any of ``poses`` (n, 4, 4), femoral ones in the femur frame, tibial ones in the tibia frame."""
    return contact_regions_by_size(gap, poses, [distance])[distance]


def contact_regions_by_size(gap: ArticularGap, poses: npt.ArrayLike, distances: Sequence[float]
                            ) -> dict[float, list[ContactRegion]]:
    """:func:`contact_regions` for several distances [m] at once (one pass over the poses)."""
    P = np.asarray(poses, float)
    if P.ndim != 3 or P.shape[1:] != (4, 4) or len(P) == 0:
        raise DataError(f"contact regions need poses of shape (n, 4, 4), n >= 1, not {P.shape}")
    if not distances or min(distances) <= 0:
        raise DataError(f"contact distances must be positive, not {list(distances)}")
    bound = max(distances) + gap.reach
    nearest: dict[str, tuple[FloatArray, FloatArray]] = {}
    for name in COMPARTMENTS:
        t_pts, f_pts = gap.tibia_part(name), gap.femur_part(name)
        t_min = np.full(len(t_pts), np.inf)
        f_min = np.full(len(f_pts), np.inf)
        for T in P:  # the least |distance| of each vertex to the other sheet over the poses
            t_min = np.fmin(t_min, np.abs(gap.signed_distances(T, t_pts, bound)))
            f_min = np.fmin(f_min, np.abs(gap.femoral_signed_distances(T, f_pts, bound)))
        nearest[name] = (f_min, t_min)
    return {d: [ContactRegion(name, d, gap.femur_part(name)[nearest[name][0] <= d],
                              gap.tibia_part(name)[nearest[name][1] <= d]) for name in COMPARTMENTS]
            for d in distances}


def fit_compartment(region: ContactRegion, proximal: npt.ArrayLike = (0.0, 1.0, 0.0)) -> CompartmentFit:
    """A sphere to the femoral region, a plane to the tibial region (its normal towards ``proximal``)."""
    for what, pts in (("femoral", region.femur_points), ("tibial", region.tibia_points)):
        if len(pts) < 4:
            raise DataError(f"the {region.compartment} {what} contact region within {region.distance * 1e3:g} mm has "
                            f"{len(pts)} vertices; a fit needs 4: widen the contact distance")
    s = fit_sphere(region.femur_points)
    pl = fit_plane(region.tibia_points)
    n = np.asarray(pl.normal, float)
    if n @ np.asarray(proximal, float) < 0:
        n = -n
    return CompartmentFit(region.compartment, np.asarray(s.center, float), float(s.radius), float(s.rms),
                          np.asarray(pl.point, float), n, float(pl.rms), len(region.femur_points),
                          len(region.tibia_points))


def isometric_fibre(bundles: Sequence[Bundle], poses: npt.ArrayLike, femur: str, tibia: str) -> Fibre:
    """The femoral and tibial attachment pair of a ligament's bundles whose distance changes least over
    ``poses`` (the femur's pose in the tibia frame, (n, 4, 4)); with one pose, the bundles' centroids.

    Candidates are every femoral attachment with every tibial one, and the two centroids."""
    if not bundles:
        raise DataError("an isometric fibre needs at least one bundle")
    lig = bundles[0].ligament
    F = np.array([b.point_on(femur) for b in bundles])
    Tb = np.array([b.point_on(tibia) for b in bundles])
    F = np.vstack([F, F.mean(axis=0)])
    Tb = np.vstack([Tb, Tb.mean(axis=0)])
    P = np.asarray(poses, float)
    Fw = np.einsum("nij,kj->nki", P[:, :3, :3], F) + P[:, None, :3, 3]  # (n, kf, 3) in the tibia frame
    L = np.linalg.norm(Fw[:, :, None, :] - Tb[None, None, :, :], axis=-1)  # (n, kf, kt)
    if len(P) == 1:
        i, j = len(F) - 1, len(Tb) - 1
    else:
        spread = np.ptp(L, axis=0)
        i, j = (int(v) for v in np.unravel_index(int(np.argmin(spread)), spread.shape))
    return Fibre(lig, F[i], Tb[j], L[:, i, j], len(F) * len(Tb))
