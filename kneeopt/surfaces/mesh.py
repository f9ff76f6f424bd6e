"""A surface mesh attached to a named body frame, in metres.

Bone meshes are closed; articular cartilage meshes are open sheets. Both are triangle meshes read with
trimesh (STL, OBJ, PLY) in a declared unit, converted once to metres here. A mesh whose size does not fit
its declared unit (a knee bone of 40 m or of 0.04 mm) is refused with the size it implies.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from ..errors import DataError

if TYPE_CHECKING:
    from ..files import StrPath

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

#: metres per unit of the units a mesh file may declare
UNITS_M = {"m": 1.0, "mm": 1e-3}
#: plausible largest extent [m] of one knee surface (a patellar cartilage sheet is ~3 cm across, a femur bone
#: cut at mid-shaft ~25 cm; a whole femur ~50 cm): a file outside this range is in another unit than declared
PLAUSIBLE_EXTENT_M = (0.005, 0.6)
SUFFIXES = (".stl", ".obj", ".ply")


@dataclass(frozen=True)
class Surface:
    """A triangle mesh in a body frame.

    Attributes
    ----------
    name : str
    body : str
        The body frame the vertices are expressed in (e.g. ``femur_distal_r``).
    vertices : (n, 3) array [m]
    faces : (m, 3) int array, indices into ``vertices``
    source : str
        The file it was read from (for messages).
    closed : bool
        Watertight (a bone) rather than an open sheet (an articular surface).
    """

    name: str
    body: str
    vertices: FloatArray
    faces: IntArray
    source: str = ""
    closed: bool = False
    _normals: list[FloatArray] = field(default_factory=list, repr=False, compare=False)

    @property
    def extent(self) -> float:
        """Largest side of the axis-aligned bounding box [m]."""
        return float(np.ptp(self.vertices, axis=0).max())

    @property
    def face_normals(self) -> FloatArray:
        """(m, 3) unit normals of the faces, by the winding (right-hand rule)."""
        v = self.vertices[self.faces]
        n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
        return np.asarray(n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300), float)

    @property
    def vertex_normals(self) -> FloatArray:
        """(n, 3) unit normals at the vertices: the area-weighted mean of the adjacent faces' normals."""
        if not self._normals:
            v = self.vertices[self.faces]
            n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])  # |n| = 2 x area
            acc = np.zeros_like(self.vertices)
            for k in range(3):
                np.add.at(acc, self.faces[:, k], n)
            norm = np.linalg.norm(acc, axis=1, keepdims=True)
            self._normals.append(np.asarray(acc / np.maximum(norm, 1e-300), float))
        return self._normals[0]

    def submesh(self, face_mask: npt.ArrayLike, name: str | None = None) -> Surface:
        """The faces where ``face_mask`` is true, with only the vertices they use (a crop)."""
        mask = np.asarray(face_mask, bool)
        if mask.shape != (len(self.faces),):
            raise DataError(f"{self.name}: a face mask of shape {mask.shape} for {len(self.faces)} faces")
        faces = self.faces[mask]
        used, inverse = np.unique(faces.ravel(), return_inverse=True)
        return Surface(name or self.name, self.body, self.vertices[used].copy(),
                       inverse.reshape(-1, 3).astype(np.int64), self.source, False)

    def crop_box(self, lower: npt.ArrayLike, upper: npt.ArrayLike, name: str | None = None) -> Surface:
        """The faces whose centroid lies in the box ``lower <= c <= upper`` (body frame) [m]."""
        c = self.vertices[self.faces].mean(axis=1)
        inside = np.all((c >= np.asarray(lower, float)) & (c <= np.asarray(upper, float)), axis=1)
        if not inside.any():
            raise DataError(f"{self.source or self.name}: no face of '{self.name}' inside the box "
                            f"{np.round(np.asarray(lower) * 1e3, 2).tolist()}..{np.round(np.asarray(upper) * 1e3, 2).tolist()} mm")
        return self.submesh(inside, name)


def _load_trimesh(path: Path) -> tuple[FloatArray, IntArray, bool]:
    import trimesh  # lazily: only mesh readers need it

    try:  # unprocessed first, so that a damaged vertex is seen rather than dropped
        raw = trimesh.load(str(path), force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types on damaged files
        raise DataError(f"{path}: not a readable {path.suffix[1:].upper()} mesh ({type(exc).__name__}: {exc})") from None
    vertices = np.asarray(getattr(raw, "vertices", np.empty((0, 3))), float).reshape(-1, 3)
    faces = np.asarray(getattr(raw, "faces", np.empty((0, 3))), np.int64).reshape(-1, 3)
    if len(faces) == 0 or len(vertices) < 3:
        raise DataError(f"{path}: the mesh has no triangles")
    if not np.isfinite(vertices).all():
        bad = int(np.argwhere(~np.isfinite(vertices).all(axis=1))[0, 0])
        raise DataError(f"{path}: vertex {bad} is not finite ({vertices[bad].tolist()})")
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise DataError(f"{path}: a triangle names vertex {int(faces.max())} of {len(vertices)}")
    mesh = trimesh.Trimesh(vertices, faces, process=True)  # shared vertices merged (an STL repeats them)
    vertices = np.asarray(mesh.vertices, float)
    faces = np.asarray(mesh.faces, np.int64)
    closed = bool(mesh.is_watertight) if len(faces) else False
    return vertices, faces, closed


def read_surface(path: StrPath, body: str, unit: str, name: str | None = None) -> Surface:
    """Read a triangle mesh (STL, OBJ or PLY) whose vertices are in ``body``'s frame, in ``unit`` ('m' or 'mm').

    Raises
    ------
    DataError
        A missing, unreadable, empty or non-finite mesh, an unknown unit, or a size implausible for the unit
        (the message gives the size the declared unit implies and the unit that would fit).
    """
    p = Path(path)
    if unit not in UNITS_M:
        raise DataError(f"{p}: unit '{unit}' of a mesh; valid: {', '.join(UNITS_M)}")
    if p.suffix.lower() not in SUFFIXES:
        raise DataError(f"{p}: a mesh file must be one of {', '.join(SUFFIXES)}, not '{p.suffix or '(no suffix)'}'")
    if not p.is_file():
        raise DataError(f"{p}: mesh file not found")
    vertices, faces, closed = _load_trimesh(p)
    if len(faces) == 0:
        raise DataError(f"{p}: the mesh has no triangles (every one degenerate)")
    vertices = vertices * UNITS_M[unit]
    surface = Surface(name or p.stem, body, vertices, faces, str(p), closed)
    _check_extent(surface, unit)
    return surface


def _check_extent(surface: Surface, unit: str) -> None:
    lo, hi = PLAUSIBLE_EXTENT_M
    size = surface.extent
    if lo <= size <= hi:
        return
    other = [u for u, f in UNITS_M.items() if lo <= size / UNITS_M[unit] * f <= hi and u != unit]
    hint = f"; is the file in {other[0]} rather than {unit}?" if other else ""
    shown = f"{size * 1e3:,.0f}" if size * 1e3 >= 100 else f"{size * 1e3:.3g}"
    raise DataError(f"{surface.source}: '{surface.name}' read in {unit} is {shown} mm across, outside "
                    f"the {lo * 1e3:g}-{hi * 1e3:g} mm a knee's bone or cartilage spans{hint}")
