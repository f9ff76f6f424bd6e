"""Read OpenSim ``.sto`` tables of 4x4 body transforms into :class:`~kneeopt.motion.Motion`.

A ``.sto`` file starts with a header of ``key=value`` lines that ends with
``endheader``, then one tab-separated row of column names (``time`` first) and one
row per frame. Body transforms are 16 columns ``<body>_T11 ... <body>_T44``, the
ground-from-body transform (metres), row by row. The header's ``nRows`` is only
checked: the rows present are trusted, and a mismatch gives a warning.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import DataError, UnknownNameError
from ..geometry.rotations import FloatArray
from ..motion import Motion

if TYPE_CHECKING:
    from ..files import StrPath

_SUFFIXES = [f"_T{i}{j}" for i in range(1, 5) for j in range(1, 5)]
#: largest |R^T R - I| of a body transform's rotation: the JAM MRI trial's rotations are orthonormal
#: to 4e-6 only (its simulation's accuracy), a damaged or scaled rotation is far off
RIGID_TOL = 1e-4
#: largest femur-tibia translation [m] :func:`read_sto_motion` accepts by default: a knee's bones are
#: centimetres apart, and millimetres read as metres put them metres apart
MAX_KNEE_TRANSLATION_M = 0.5


class StoHeaderWarning(UserWarning):
    """The header of a ``.sto`` file disagrees with its table (e.g. a wrong ``nRows``)."""


@dataclass(frozen=True)
class StoTable:
    """A parsed ``.sto`` file.

    Attributes
    ----------
    header : dict[str, str]
        ``key=value`` lines of the header.
    columns : list[str]
        Column names, ``time`` first.
    data : (n, k) array
    source : str
    """

    header: dict[str, str]
    columns: list[str]
    data: FloatArray
    source: str = ""
    meta: dict[str, list[int]] = field(default_factory=dict, compare=False)

    @property
    def time(self) -> FloatArray:
        """(n,) the first column (OpenSim's time; a frame number in some files)."""
        return self.data[:, 0]

    @property
    def bodies(self) -> list[str]:
        """Names of the bodies with all 16 transform columns."""
        names = [c[: -len("_T11")] for c in self.columns if c.endswith("_T11")]
        return [b for b in names if all(b + s in self.columns for s in _SUFFIXES)]

    def transforms(self, body: str) -> FloatArray:
        """(n, 4, 4) ground-from-body transforms ``T_ground_body`` [m] of one body."""
        if body not in self.bodies:
            partial = [c for c in self.columns if c.startswith(body + "_T")]
            if partial:
                missing = [body + s for s in _SUFFIXES if body + s not in self.columns]
                raise DataError(f"{self.source}: body '{body}' lacks transform column(s) {', '.join(missing)}; "
                                f"a body needs {body}_T11 ... {body}_T44")
            err = UnknownNameError("body", body, self.bodies)
            err.args = (f"{self.source}: {err.args[0]} (a body is 16 columns {body}_T11 ... {body}_T44)",)
            raise err
        idx = [self.columns.index(body + s) for s in _SUFFIXES]
        T: FloatArray = self.data[:, idx].reshape(-1, 4, 4)
        bottom = np.abs(T[:, 3] - np.array([0.0, 0.0, 0.0, 1.0])).max(axis=1)
        if (bottom > 1e-9).any():
            i = int(np.argmax(bottom))
            raise DataError(f"{self.source}: line {self._line(i)}: body '{body}' row 4 of the transform "
                            f"({body}_T41 ... {body}_T44) is not [0 0 0 1]")
        R = T[:, :3, :3]
        err = np.abs(np.einsum("nji,njk->nik", R, R) - np.eye(3)).max(axis=(1, 2))
        if (err > RIGID_TOL).any():
            i = int(np.argmax(err))
            raise DataError(f"{self.source}: line {self._line(i)}: body '{body}' transform is not rigid: its "
                            f"rotation ({body}_T11 ... {body}_T33) has R^T R differing from I by {err[i]:.3g} "
                            f"(at most {RIGID_TOL:g})")
        det = np.linalg.det(R)
        if (det < 0).any():
            i = int(np.flatnonzero(det < 0)[0])
            raise DataError(f"{self.source}: line {self._line(i)}: body '{body}' transform is not rigid: its "
                            f"rotation is a reflection (determinant {det[i]:.3g})")
        return T

    def _line(self, frame: int) -> int | str:
        lines = self.meta.get("lines")
        return lines[frame] if lines else f"of frame {frame}"


def read_sto(path: StrPath) -> StoTable:
    """Parse an OpenSim ``.sto`` file.

    Raises
    ------
    DataError
        Unreadable file, no ``endheader``, a row of the wrong width or a value that is not a finite number
        (the message names the file, line and column).

    Warns
    -----
    StoHeaderWarning
        When ``nRows`` or ``nColumns`` in the header disagree with the table; the table wins.
    """
    from ..files import read_text

    path = Path(path)
    lines = read_text(path, ".sto file", kind="an OpenSim .sto file").splitlines()
    header: dict[str, str] = {}
    end = None
    for k, line in enumerate(lines):
        s = line.strip()
        if s.lower() == "endheader":
            end = k
            break
        if "=" in s:
            key, v = s.split("=", 1)
            header[key.strip()] = v.strip()
    if end is None:
        raise DataError(f"{path}: no 'endheader' line: not an OpenSim .sto file")
    body = [(k + 1, ln) for k, ln in enumerate(lines[end + 1:], start=end + 1) if ln.strip()]
    if not body:
        raise DataError(f"{path}: no column names after 'endheader'")
    columns = [c.strip() for c in body[0][1].split("\t")]
    rows: list[list[float]] = []
    linenos: list[int] = []
    for lineno, ln in body[1:]:
        linenos.append(lineno)
        parts = ln.split("\t")
        if len(parts) != len(columns):
            raise DataError(f"{path}: line {lineno}: {len(parts)} values for {len(columns)} columns")
        try:
            vals = [float(x) for x in parts]
        except ValueError:
            bad = next(c for c, x in zip(columns, parts) if not _is_number(x))
            raise DataError(f"{path}: line {lineno}, column {bad}: not a number") from None
        if not all(np.isfinite(vals)):
            bad = columns[int(np.flatnonzero(~np.isfinite(vals))[0])]
            raise DataError(f"{path}: line {lineno}, column {bad}: value is not finite")
        rows.append(vals)
    if not rows:
        raise DataError(f"{path}: no data rows")
    data: FloatArray = np.array(rows)
    for key, actual in (("nRows", len(rows)), ("nColumns", len(columns))):
        if key in header:
            try:
                said = int(header[key])
            except ValueError:
                said = None
            if said != actual:
                warnings.warn(f"{path}: header says {key}={header[key]} but the table has {actual}; "
                              f"using the {actual} present", StoHeaderWarning, stacklevel=2)
    return StoTable(header, columns, data, str(path), {"lines": linenos})


def _is_number(x: str) -> bool:
    try:
        float(x)
        return True
    except ValueError:
        return False


def read_sto_motion(path: StrPath, fixed_body: str, moving_body: str, *, fixed_frame: str | None = None,
                    moving_frame: str | None = None,
                    max_translation_m: float | None = MAX_KNEE_TRANSLATION_M) -> Motion:
    """The pose of ``moving_body`` relative to ``fixed_body``, frame by frame, as a :class:`Motion`.

    ``T_fixed_moving[i] = inv(T_ground_fixed[i]) @ T_ground_moving[i]`` [m]. The first
    column becomes the motion's ``time``. Frame names default to the body names.
    Both bodies' transforms must be rigid (:data:`RIGID_TOL`). A relative translation longer
    than ``max_translation_m`` (default 0.5 m, for femur and tibia; ``None`` for other bodies)
    is an error: it is what millimetres read as metres look like.
    """
    tab = read_sto(path)
    Tf = tab.transforms(fixed_body)
    Tm = tab.transforms(moving_body)
    R = np.einsum("nji,njk->nik", Tf[:, :3, :3], Tm[:, :3, :3])
    p = np.einsum("nji,nj->ni", Tf[:, :3, :3], Tm[:, :3, 3] - Tf[:, :3, 3])
    if max_translation_m is not None and len(p):
        dist = np.linalg.norm(p, axis=1)
        i = int(np.argmax(dist))
        if dist[i] > max_translation_m:
            raise DataError(f"{path}: line {tab._line(i)}: '{moving_body}' is {dist[i]:.4g} m from '{fixed_body}', "
                            f"more than the {max_translation_m:g} m a knee allows; are the translations in "
                            f"millimetres? an OpenSim .sto holds metres")
    # the file's rotations carry about 16 digits; re-orthonormalise so that round-off cannot pile up
    U, _, Vt = np.linalg.svd(R)
    R = U @ Vt
    poses = np.tile(np.eye(4), (len(R), 1, 1))
    poses[:, :3, :3] = R
    poses[:, :3, 3] = p
    try:
        return Motion(poses, fixed_frame=fixed_frame or fixed_body, moving_frame=moving_frame or moving_body,
                      time=tab.time, meta={"source": str(path), "header": tab.header})
    except DataError as exc:
        raise DataError(f"{path}: {exc}") from None
