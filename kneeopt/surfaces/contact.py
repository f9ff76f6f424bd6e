"""Signed distance between a femoral and a tibial articular sheet, per compartment.

Each vertex ``p`` of the tibial sheet, placed in the femur frame by the pose, is compared with its nearest
femoral vertex ``v`` and that vertex's normal ``n`` (pointing out of the femur, towards the tibia):
``d = n . (p - v)`` is the gap (positive) or the penetration (negative) at ``p``, the distance to the femoral
sheet's tangent plane at ``v``. A vertex whose foot on that plane lies farther than ``reach`` from ``v`` is off
the femoral sheet and not counted. The compartment's distance is the least ``d`` over its vertices; the
contact point is that vertex, on the plateau. On the lenhart2015 cartilage (femoral vertices ~0.5 mm apart,
condyle radii ~20 mm) the tangent plane differs from the sheet by ~0.006 mm; where the sheets are apart the
result is checked against coal's exact mesh distance (:func:`coal_distance`; tests/test_surfaces.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..errors import DataError
from .mesh import FloatArray, Surface

#: compartments by the sign of the lateral coordinate in the tibia frame
COMPARTMENTS = ("medial", "lateral")
#: first-pass search radius [m] of a query: tibial vertices farther than this from every femoral vertex are
#: skipped (a second, unbounded pass runs where a whole compartment is farther)
NEAR_M = 5e-3


@dataclass(frozen=True)
class CompartmentGap:
    """The femoral-tibial distance in one compartment at one pose.

    Attributes
    ----------
    compartment : str
        ``medial`` or ``lateral``.
    distance : float [m]
        Least signed distance: positive a gap, negative a penetration; NaN when no tibial vertex faces the
        femoral sheet.
    point : (3,) array [m]
        Where it lies: the tibial sheet's vertex, in the tibia frame.
    """

    compartment: str
    distance: float
    point: FloatArray


class ArticularGap:
    """Femoral and tibial articular sheets, ready for signed-distance queries at many poses.

    Parameters
    ----------
    femur, tibia : Surface
        The sheets, each in its own bone's frame.
    lateral : (3,) array
        The tibia frame's lateral direction (``(0, 0, 1)`` for ISB-like frames of a right knee, ``(0, 0, -1)``
        for a left knee's, whose z is medial).
    reach : float [m]
        Largest distance from a tibial vertex's foot on the femoral tangent plane to its nearest femoral vertex.
    """

    def __init__(self, femur: Surface, tibia: Surface, lateral: npt.ArrayLike = (0.0, 0.0, 1.0),
                 reach: float = 1e-3):
        from scipy.spatial import cKDTree

        lat = np.asarray(lateral, float)
        if lat.shape != (3,) or not np.isclose(np.linalg.norm(lat), 1.0):
            raise DataError(f"the tibia's lateral direction must be a unit 3-vector, not {lat.tolist()}")
        self.femur = femur
        self.tibia = tibia
        self.reach = float(reach)
        self._tree = cKDTree(femur.vertices)
        self._normals = femur.vertex_normals
        self._tibia_tree = cKDTree(tibia.vertices)
        self._tibia_normals = tibia.vertex_normals
        self._lateral = lat
        self._parts = {"medial": tibia.vertices[tibia.vertices @ lat < 0],
                       "lateral": tibia.vertices[tibia.vertices @ lat >= 0]}
        for name, pts in self._parts.items():
            if len(pts) == 0:
                raise DataError(f"{tibia.source or tibia.name}: the tibial sheet has no {name} vertex")

    def tibia_part(self, compartment: str) -> FloatArray:
        """The tibial sheet's vertices of a compartment [m], tibia frame."""
        return np.asarray(self._parts[compartment], float)

    def femur_part(self, compartment: str) -> FloatArray:
        """The femoral sheet's vertices of a compartment [m], femur frame (split by the femur frame's z on the
        same side as the tibia's lateral direction: the bones' frames agree near extension)."""
        v = self.femur.vertices
        s = v @ self._lateral
        return np.asarray(v[s < 0] if compartment == "medial" else v[s >= 0], float)

    def femoral_signed_distances(self, T_tibia_femur: npt.ArrayLike, points_femur: FloatArray,
                                 within: float = np.inf) -> FloatArray:
        """(k,) signed distances [m] of femoral points (femur frame) to the tibial sheet; NaN off the sheet."""
        T = np.asarray(T_tibia_femur, float)
        q = points_femur @ T[:3, :3].T + T[:3, 3]
        return _signed(q, self.tibia.vertices, self._tibia_normals, self._tibia_tree, self.reach, within=within)

    def signed_distances(self, T_tibia_femur: npt.ArrayLike, points_tibia: FloatArray,
                         within: float = np.inf) -> FloatArray:
        """(k,) signed distances [m] of tibial points (tibia frame, [m]) to the femoral sheet; NaN off the sheet
        (and where no femoral vertex is within ``within`` [m])."""
        T = np.asarray(T_tibia_femur, float)
        R, p = T[:3, :3], T[:3, 3]
        q = (points_tibia - p) @ R  # in the femur frame: R^T (x - p)
        return _signed(q, self.femur.vertices, self._normals, self._tree, self.reach, within=within)

    def at(self, T_tibia_femur: npt.ArrayLike) -> list[CompartmentGap]:
        """The gap or penetration per compartment at the femur's pose in the tibia frame (4x4 [m])."""
        out = []
        for name in COMPARTMENTS:
            pts = self._parts[name]
            d = self.signed_distances(T_tibia_femur, pts, NEAR_M)  # the tree skips what is farther
            if np.isnan(d).all():  # the sheets are farther apart than NEAR_M here: the full query
                d = self.signed_distances(T_tibia_femur, pts)
            if np.isnan(d).all():
                out.append(CompartmentGap(name, float("nan"), np.full(3, np.nan)))
                continue
            i = int(np.nanargmin(d))
            out.append(CompartmentGap(name, float(d[i]), pts[i].copy()))
        return out

    def along(self, poses: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Distances (n, 2) [m] and contact points (n, 2, 3) [m] (medial, lateral) along poses (n, 4, 4)."""
        P = np.asarray(poses, float)
        dist = np.empty((len(P), 2))
        where = np.empty((len(P), 2, 3))
        for k, T in enumerate(P):
            for j, g in enumerate(self.at(T)):
                dist[k, j], where[k, j] = g.distance, g.point
        return dist, where


def _signed(q: FloatArray, vertices: FloatArray, normals: FloatArray, tree: object, reach: float,
            k: int = 4, within: float = np.inf) -> FloatArray:
    """Signed distance of points ``q`` to a sheet: to the tangent plane of the one of the ``k`` nearest vertices
    whose normal line passes closest to the point; NaN where that line passes farther than ``reach``, and where
    no vertex is within ``within`` [m] (a bound that lets the tree skip far points)."""
    dist, idx = tree.query(q, k=k, distance_upper_bound=within)  # type: ignore[attr-defined]
    far = ~np.isfinite(dist)
    idx = np.where(far, 0, idx)
    v, n = vertices[idx], normals[idx]  # (m, k, 3)
    d = np.einsum("mkj,mkj->mk", q[:, None, :] - v, n)
    off = np.linalg.norm(q[:, None, :] - v - d[..., None] * n, axis=2)
    off[far] = np.inf
    best = np.argmin(off, axis=1)
    rows = np.arange(len(q))
    return np.where(off[rows, best] <= reach, d[rows, best], np.nan)


def coal_distance(femur: Surface, tibia: Surface, T_tibia_femur: npt.ArrayLike) -> float:
    """coal's exact distance [m] between the two sheets as meshes (0 where they intersect): the check."""
    import coal

    def bvh(s: Surface) -> object:
        m = coal.BVHModelOBBRSS()
        m.beginModel(len(s.faces), len(s.vertices))
        m.addVertices(np.ascontiguousarray(s.vertices, float))
        m.addTriangles(np.ascontiguousarray(s.faces, np.int32))
        m.endModel()
        return m

    T = np.asarray(T_tibia_femur, float)
    res = coal.DistanceResult()
    d = coal.distance(bvh(femur), coal.Transform3s(T[:3, :3], T[:3, 3]), bvh(tibia), coal.Transform3s(),
                      coal.DistanceRequest(), res)
    return float(d)
