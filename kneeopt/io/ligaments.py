"""Read ligament bundles from a CSV of path points (one row per point of a bundle).

Columns: ``bundle, point_index, point_type, body_frame, x_m, y_m, z_m`` and optionally
``linear_stiffness_N_per_strain, slack_length_m`` (as ``../shared/data/ligaments/lenhart2015_ligaments.csv``,
taken from an OpenSim model's Blankevoort1991 ligaments). Points are in metres in the named body's frame
(``/bodyset/`` is dropped). A bundle's ligament is its name without the bundle's suffix: ``ACLam1`` is a bundle
of the ACL, ``MCLd3`` of the MCL, ``pCAP2`` of ``pCAP``. A bundle's length is the straight line through its
points: wrapping over bone is not modelled.
"""

from __future__ import annotations

import csv
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from ..errors import DataError

if TYPE_CHECKING:
    from ..files import StrPath

FloatArray = npt.NDArray[np.float64]
REQUIRED = ("bundle", "point_index", "body_frame", "x_m", "y_m", "z_m")
#: ligaments whose bundles carry a suffix after the ligament's name
_NAMED = re.compile(r"^(ACL|PCL|MCL|LCL)")
#: the plausible largest coordinate of an attachment in its bone's frame [m] (a knee's bones are ~10 cm across
#: near the joint): millimetres read as metres are refused
MAX_COORDINATE_M = 0.5


@dataclass(frozen=True)
class Bundle:
    """One ligament bundle: its path points [m], each on a named body, and its slack length [m] (NaN if absent)."""

    name: str
    bodies: tuple[str, ...]
    points: FloatArray  # (k, 3) [m]
    slack_length: float
    stiffness: float  # [N/strain], NaN if absent

    @property
    def ligament(self) -> str:
        return ligament_of(self.name)

    def point_on(self, body: str) -> FloatArray:
        """The bundle's attachment on ``body`` [m] (its first point there)."""
        for b, p in zip(self.bodies, self.points):
            if b == body:
                return np.asarray(p, float)
        raise DataError(f"bundle '{self.name}' has no point on '{body}' (its points are on {', '.join(self.bodies)})")

    def length(self, poses: dict[str, FloatArray]) -> FloatArray:
        """(n,) length [m] along poses ``{body: (n, 4, 4) pose in a common frame}``: the polyline's length."""
        pts = []
        for b, p in zip(self.bodies, self.points):
            if b not in poses:
                raise DataError(f"bundle '{self.name}': no pose given for body '{b}'")
            T = poses[b]
            pts.append(np.einsum("nij,j->ni", T[:, :3, :3], p) + T[:, :3, 3])
        return np.asarray(sum(np.linalg.norm(b - a, axis=1) for a, b in zip(pts, pts[1:])), float)


def ligament_of(bundle: str) -> str:
    """The ligament a bundle belongs to: ``ACLam1`` -> ``ACL``, ``PFL3`` -> ``PFL``."""
    m = _NAMED.match(bundle)
    return m.group(1) if m else bundle.rstrip("0123456789")


def read_ligaments(path: StrPath) -> dict[str, Bundle]:
    """The bundles of a ligament CSV, by name, in the file's order.

    Raises
    ------
    DataError
        A missing file or column, a non-number or non-finite coordinate, a coordinate beyond
        :data:`MAX_COORDINATE_M`, a bundle with fewer than two points, or point indices out of order
        (each names the file and the line).
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise DataError(f"{p}: cannot read the ligament file ({exc.__class__.__name__})") from None
    rows = list(csv.DictReader(text.splitlines()))
    if not rows:
        raise DataError(f"{p}: no ligament rows")
    missing = [c for c in REQUIRED if c not in rows[0]]
    if missing:
        raise DataError(f"{p}: missing column(s) {', '.join(missing)}; a ligament CSV has {', '.join(REQUIRED)}")
    raw: dict[str, list[tuple[int, str, list[float], float, float]]] = {}
    for line, row in enumerate(rows, start=2):
        raw.setdefault(row["bundle"], []).append(_row(p, line, row))
    bundles = {}
    for name, pts in raw.items():
        idx = [r[0] for r in pts]
        if idx != sorted(idx) or len(set(idx)) != len(idx):
            raise DataError(f"{p}: bundle '{name}': point indices {idx} are not increasing")
        if len(pts) < 2:
            raise DataError(f"{p}: bundle '{name}' has {len(pts)} point; a bundle needs two")
        bundles[name] = Bundle(name, tuple(r[1] for r in pts), np.array([r[2] for r in pts], float),
                               pts[0][3], pts[0][4])
    return bundles


def _row(p: Path, line: int, row: dict[str, str]) -> tuple[int, str, list[float], float, float]:
    try:
        index = int(row["point_index"])
        xyz = [float(row[c]) for c in ("x_m", "y_m", "z_m")]
        slack = float(row.get("slack_length_m") or "nan")
        stiff = float(row.get("linear_stiffness_N_per_strain") or "nan")
    except (TypeError, ValueError):
        raise DataError(f"{p}: line {line}: bundle '{row.get('bundle')}': a number is not a number") from None
    if not all(math.isfinite(v) for v in xyz):
        raise DataError(f"{p}: line {line}: bundle '{row['bundle']}': coordinate {xyz} is not finite")
    if max(abs(v) for v in xyz) > MAX_COORDINATE_M:
        raise DataError(f"{p}: line {line}: bundle '{row['bundle']}': coordinate {xyz} m is more than "
                        f"{MAX_COORDINATE_M} m from its bone's origin; are the points in mm rather than m?")
    if not (math.isnan(slack) or slack > 0):
        raise DataError(f"{p}: line {line}: bundle '{row['bundle']}': slack length {slack} m must be positive")
    body = (row["body_frame"] or "").strip().removeprefix("/bodyset/")
    if not body:
        raise DataError(f"{p}: line {line}: bundle '{row['bundle']}': no body frame")
    return index, body, xyz, slack, stiff
