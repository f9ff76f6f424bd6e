"""The motion type: a sequence of relative poses with an optional driver value per pose.

One type everywhere: a sweep of a mechanism, a reference motion for a fit, a
camera measurement and an MRI trial are all a :class:`Motion`.

CSV format (``Motion.to_csv`` / ``Motion.from_csv``): optional comment lines
``# fixed_frame=tibia``, ``# moving_frame=femur``, ``# driver=delta``, the anatomy
``# femur=LINK``, ``# tibia=LINK``, ``# side=right|left``, ``# anatomy=declared|assumed`` and,
for a bone whose frame is not ISB-like, ``# femur_axes=anterior=x proximal=-y lateral=z``
(signed axes or comma-separated unit vectors of the link frame), then a header and one row per
pose with the columns ``sample``, optionally ``time_s`` and ``driver_deg`` (or ``driver_mm``),
``alpha_deg, beta_deg, gamma_deg, px_mm, py_mm, pz_mm`` (anatomical Grood-Suntay angles and
the femur origin in the tibia frame, seed 000 Eq. 2.16-2.19, from :meth:`Motion.grood_suntay`)
and ``r11 ... r33`` (the rotation of ``T_fixed_moving``, row by row, written so that round
trips are exact). The reader takes the rotation from ``r11 ... r33`` when present, otherwise
from the angles, and the translation from px..pz through the anatomy (with the femur fixed,
px..pz are the femur origin in the tibia frame, not the pose's translation); it ignores
columns it does not know (a ``kneeopt sweep`` CSV is a motion file).

A motion without anatomy (no ``# femur=`` line) keeps the older meaning: its poses are the
femur's pose in the tibia frame, both frames ISB-like (x anterior, y proximal, z lateral for a
right knee), and its Grood-Suntay values are seed 000's formula applied to the poses as they are.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Collection, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, TypedDict, Unpack

import numpy as np
import numpy.typing as npt

from .errors import DataError
from .geometry import Anatomy, grood_suntay_from_poses, matrix_from_grood_suntay
from .geometry.rotations import FloatArray
from .units import DEG, MM

if TYPE_CHECKING:
    from .files import StrPath

R_COLUMNS = [f"r{i}{j}" for i in (1, 2, 3) for j in (1, 2, 3)]
#: largest |R^T R - I| accepted for a rotation (a motion CSV writes 17 digits)
ORTHONORMAL_TOL = 1e-6
GS_COLUMNS = ["alpha_deg", "beta_deg", "gamma_deg", "px_mm", "py_mm", "pz_mm"]



def _check_rotations(poses: FloatArray) -> None:
    """A :class:`DataError` naming the first sample (pose index) whose rotation is not one.

    ``poses``: (n, 4, 4) finite poses. A rotation is accepted when ``max |R^T R - I|`` is at most
    :data:`ORTHONORMAL_TOL` and its determinant is positive.
    """
    if not len(poses):
        return
    R = poses[:, :3, :3]
    err = np.abs(np.einsum("nji,njk->nik", R, R) - np.eye(3)).max(axis=(1, 2))
    bad = np.flatnonzero(err > ORTHONORMAL_TOL)
    if bad.size:
        i = int(bad[0])
        raise DataError(f"motion sample {i}: the rotation of pose {i} is not orthonormal (max |R^T R - I| = "
                        f"{err[i]:.3g}, at most {ORTHONORMAL_TOL:g}); {bad.size} of {len(poses)} poses are off")
    flipped = np.flatnonzero(np.linalg.det(R) < 0)
    if flipped.size:
        i = int(flipped[0])
        raise DataError(f"motion sample {i}: pose {i} holds a reflection (determinant -1), not a rotation")


class MotionFields(TypedDict, total=False):
    """The keyword arguments of :class:`Motion` after ``poses`` (for :meth:`Motion.from_grood_suntay`)."""

    driver: FloatArray | None
    driver_name: str | None
    driver_unit: str | None
    fixed_frame: str
    moving_frame: str
    time: FloatArray | None
    meta: dict[str, object]
    anatomy: Anatomy | None


@dataclass(frozen=True)
class Motion:
    """A sequence of poses ``T_fixed_moving``.

    Attributes
    ----------
    poses : (n, 4, 4) array
        Pose of the moving frame in the fixed frame [m], ``x_fixed = T @ x_moving``.
    driver : (n,) array or None
        Driver value per pose, SI (rad for angles, m for lengths).
    driver_name : str or None
    driver_unit : {'rad', 'm'} or None
    fixed_frame, moving_frame : str
    time : (n,) array or None
        Time per pose [s].
    anatomy : Anatomy or None
        Which frame is the femur and which the tibia, the side and the bones' axes: then
        ``fixed_frame`` and ``moving_frame`` are the two bones (either way round) and
        :meth:`grood_suntay` gives anatomical values. None: the poses are taken as the femur in
        the tibia frame, both ISB-like (the meaning motions had before anatomy existed).
    """

    poses: FloatArray
    driver: FloatArray | None = None
    driver_name: str | None = None
    driver_unit: str | None = None
    fixed_frame: str = "fixed"
    moving_frame: str = "moving"
    time: FloatArray | None = None
    meta: dict[str, object] = field(default_factory=dict, compare=False)
    anatomy: Anatomy | None = None

    def __post_init__(self) -> None:
        if self.anatomy is not None:
            self.anatomy.femur_is_fixed(self.fixed_frame, self.moving_frame)  # DataError unless the two bones
        poses = np.asarray(self.poses, dtype=float)
        if poses.ndim != 3 or poses.shape[1:] != (4, 4):
            raise DataError(f"motion poses must have shape (n, 4, 4), got {poses.shape}")
        bad = ~np.isfinite(poses).all(axis=(1, 2))
        if bad.any():
            raise DataError(f"motion pose {int(np.flatnonzero(bad)[0])} is not finite (NaN or inf)")
        _check_rotations(poses)
        object.__setattr__(self, "poses", poses)
        for name in ("driver", "time"):
            v = getattr(self, name)
            if v is not None:
                v = np.asarray(v, dtype=float).reshape(-1)
                if v.shape[0] != poses.shape[0]:
                    raise DataError(f"motion {name} has {v.shape[0]} values for {poses.shape[0]} poses")
                if not np.isfinite(v).all():
                    raise DataError(f"motion {name} value at pose {int(np.flatnonzero(~np.isfinite(v))[0])} is not finite")
                object.__setattr__(self, name, v)

    def __len__(self) -> int:
        n: int = self.poses.shape[0]
        return n

    # ------------------------------------------------------------------ views
    @property
    def rotations(self) -> FloatArray:
        """(n, 3, 3) rotations of the moving frame in the fixed frame."""
        return self.poses[:, :3, :3]

    @property
    def translations(self) -> FloatArray:
        """(n, 3) origins of the moving frame in the fixed frame [m]."""
        return self.poses[:, :3, 3]

    def grood_suntay(self) -> FloatArray:
        """(n, 6): alpha, beta, gamma [rad], px, py, pz [m] (seed 000 Eq. 2.16-2.19).

        With an anatomy: of ``T_tibia_femur`` in the bones' anatomical frames, whichever bone is
        fixed, signed so that they mean flexion, adduction, internal rotation and the femur origin's
        anterior, proximal, lateral offset on either side (:mod:`kneeopt.geometry.anatomy`). Without: of the
        poses as they are. The one source of every angle column kneeopt writes.
        """
        if self.anatomy is not None:
            return self.anatomy.grood_suntay(self.poses, self.fixed_frame, self.moving_frame)
        return grood_suntay_from_poses(self.poses)

    def inverse(self) -> Motion:
        """The same motion seen from the other body: poses ``T_moving_fixed``."""
        from .geometry import inverse_pose

        return Motion(
            inverse_pose(self.poses), self.driver, self.driver_name, self.driver_unit,
            self.moving_frame, self.fixed_frame, self.time, dict(self.meta), self.anatomy,
        )

    def subset(self, index: npt.ArrayLike) -> Motion:
        idx = np.asarray(index)
        if idx.size == 0:
            idx = idx.astype(int)
        return Motion(
            self.poses[idx],
            None if self.driver is None else self.driver[idx],
            self.driver_name, self.driver_unit, self.fixed_frame, self.moving_frame,
            None if self.time is None else self.time[idx], dict(self.meta), self.anatomy,
        )

    @classmethod
    def from_grood_suntay(cls, angles_rad: npt.ArrayLike, p_m: npt.ArrayLike,
                          **kwargs: Unpack[MotionFields]) -> Motion:
        """Build from (n, 3) Grood-Suntay angles [rad] and (n, 3) translations [m].

        With ``anatomy=`` (and ``fixed_frame``, ``moving_frame`` the two bones) the values are
        anatomical and :meth:`grood_suntay` gives them back; without, they are of the poses.
        """
        angles = np.atleast_2d(np.asarray(angles_rad, dtype=float))
        p = np.atleast_2d(np.asarray(p_m, dtype=float))
        anatomy = kwargs.get("anatomy")
        if anatomy is not None:
            poses = anatomy.poses_from_grood_suntay(np.column_stack([angles, p]),
                                                    kwargs.get("fixed_frame", "fixed"), kwargs.get("moving_frame", "moving"))
            return cls(poses, **kwargs)
        poses = np.tile(np.eye(4), (len(angles), 1, 1))
        for i, (a, b, g) in enumerate(angles):
            poses[i, :3, :3] = matrix_from_grood_suntay(a, b, g)
        poses[:, :3, 3] = p
        return cls(poses, **kwargs)

    # ------------------------------------------------------------------ CSV
    def to_csv_text(self, extra_columns: Mapping[str, npt.ArrayLike] | None = None) -> str:
        """The CSV text of this motion (see the module docstring)."""
        buf = io.StringIO()
        buf.write(f"# fixed_frame={self.fixed_frame}\n# moving_frame={self.moving_frame}\n")
        if self.anatomy is not None:
            for k, v in self.anatomy.comment_items().items():
                buf.write(f"# {k}={v}\n")
        if self.driver_name:
            buf.write(f"# driver={self.driver_name}\n")
        header = ["sample"]
        if self.time is not None:
            header.append("time_s")
        dcol = None
        if self.driver is not None:
            dcol = "driver_mm" if self.driver_unit == "m" else "driver_deg"
            header.append(dcol)
        header += GS_COLUMNS
        extra = extra_columns or {}
        header += list(extra)
        header += R_COLUMNS
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(header)
        gs = self.grood_suntay() + 0.0  # + 0.0: no '-0' in the file
        for i in range(len(self)):
            row = [str(i)]
            if self.time is not None:
                row.append(f"{self.time[i]:.9g}")
            if dcol and self.driver is not None:
                scale = MM if self.driver_unit == "m" else DEG
                row.append(f"{self.driver[i] / scale:.12g}")
            row += [f"{gs[i, k] / DEG:.12g}" for k in range(3)]
            row += [f"{gs[i, k] / MM:.12g}" for k in range(3, 6)]
            row += [f"{float(np.asarray(v)[i]):.12g}" for v in extra.values()]
            row += [f"{x:.17g}" for x in self.poses[i, :3, :3].reshape(-1)]
            w.writerow(row)
        return buf.getvalue()

    def to_csv(self, path: StrPath, extra_columns: Mapping[str, npt.ArrayLike] | None = None) -> Path:
        """Write atomically to ``path``."""
        from .files import atomic_write_text

        return atomic_write_text(path, self.to_csv_text(extra_columns))

    @classmethod
    def from_csv(cls, path: StrPath) -> Motion:
        """Read a motion CSV; errors name the file, the row and the column."""
        table = _CsvTable.read(Path(path))
        anatomy, fixed, moving = _csv_frames(table.path, table.meta)
        poses, gs_rows, driver, time = _csv_samples(table)
        if anatomy is not None:  # px..pz (and, without r11..r33, the angles) are anatomical
            if table.have_r:
                poses[:, :3, 3] = anatomy.pose_translations(gs_rows[:, 3:], poses[:, :3, :3], fixed, moving)
            else:
                poses = anatomy.poses_from_grood_suntay(gs_rows, fixed, moving)
        dname = table.driver_column
        try:
            motion = cls(
                poses, driver, table.meta.get("driver"),
                None if dname is None else ("rad" if dname == "driver_deg" else "m"),
                fixed, moving, time, {"source": str(table.path)}, anatomy,
            )
        except DataError as exc:
            raise DataError(f"{table.path}: {exc}") from None
        if table.have_angles:
            _check_angle_columns(table.path, motion, table.body, table.col, table.have_angles)
        return motion


@dataclass
class _CsvTable:
    """A motion CSV split into its comment items, its columns and its data rows (row 2 is the first)."""

    path: Path
    meta: dict[str, str]
    col: dict[str, int]
    body: list[list[str]]
    have_r: bool  #: the rotation is given as r11..r33
    have_angles: list[str]  #: angle columns written beside r11..r33
    driver_column: str | None

    @classmethod
    def read(cls, path: Path) -> _CsvTable:
        """Read ``path`` and check it has the columns of a motion."""
        from .files import read_text

        text = read_text(path, "motion file", kind="a motion file (CSV)")
        meta: dict[str, str] = {}
        lines: list[str] = []
        for line in text.splitlines():
            if line.startswith("#"):
                if "=" in line:
                    k, v = line[1:].split("=", 1)
                    meta[k.strip()] = v.strip()
                continue
            if line.strip():
                lines.append(line)
        if not lines:
            raise DataError(f"{path}: no header row")
        rows = list(csv.reader(lines))
        header = [h.strip() for h in rows[0]]
        body = rows[1:]
        if not body:
            raise DataError(f"{path}: no data rows")
        col = {h: i for i, h in enumerate(header)}
        have_r = all(c in col for c in R_COLUMNS)
        have_angles = [c for c in GS_COLUMNS[:3] if c in col] if have_r else []
        need = ["px_mm", "py_mm", "pz_mm"] + ([] if have_r else ["alpha_deg", "beta_deg", "gamma_deg"])
        missing = [c for c in need if c not in col]
        if missing:
            raise DataError(
                f"{path}: missing column(s) {', '.join(missing)}; a motion CSV needs px_mm, py_mm, pz_mm and "
                f"either r11..r33 or alpha_deg, beta_deg, gamma_deg"
            )
        driver_column = next((c for c in ("driver_deg", "driver_mm") if c in col), None)
        return cls(path, meta, col, body, have_r, have_angles, driver_column)

    def number(self, r: list[str], name: str, lineno: int) -> float:
        """The finite number in column ``name`` of row ``r`` (line ``lineno``)."""
        try:
            v = float(r[self.col[name]])
        except (ValueError, IndexError):
            raise DataError(f"{self.path}: row {lineno}, column {name}: not a number") from None
        if not np.isfinite(v):
            raise DataError(f"{self.path}: row {lineno}, column {name}: value is {r[self.col[name]].strip()}")
        return v

    def rotation(self, r: list[str], lineno: int) -> FloatArray:
        """The rotation matrix of columns r11..r33 of row ``r``, checked to be one."""
        R = np.array([self.number(r, c, lineno) for c in R_COLUMNS]).reshape(3, 3)
        err = float(np.abs(R.T @ R - np.eye(3)).max())
        if err > ORTHONORMAL_TOL:
            raise DataError(f"{self.path}: row {lineno}: columns r11..r33 are not a rotation matrix "
                            f"(R^T R differs from I by {err:.3g}; at most {ORTHONORMAL_TOL:g})")
        if np.linalg.det(R) < 0:
            raise DataError(f"{self.path}: row {lineno}: columns r11..r33 are a reflection (determinant -1), "
                            f"not a rotation")
        for c in self.have_angles:
            self.number(r, c, lineno)  # NaN or text in a redundant angle column is an error too
        return R


def _csv_frames(path: Path, meta: Mapping[str, str]) -> tuple[Anatomy | None, str, str]:
    """(anatomy, fixed frame, moving frame) of a motion CSV's comment items."""
    try:
        anatomy = Anatomy.from_comment_items(meta, str(path))
        fixed, moving = meta.get("fixed_frame", "fixed"), meta.get("moving_frame", "moving")
        if anatomy is not None:
            anatomy.femur_is_fixed(fixed, moving)
    except DataError as exc:
        raise DataError(f"{path}: {exc}" if not str(exc).startswith(str(path)) else str(exc)) from None
    return anatomy, fixed, moving


def _csv_samples(table: _CsvTable) -> tuple[FloatArray, FloatArray, FloatArray | None, FloatArray | None]:
    """(poses as written, Grood-Suntay rows [rad, m], driver [rad or m], time [s]) of a motion CSV's rows."""
    n = len(table.body)
    poses = np.tile(np.eye(4), (n, 1, 1))
    gs_rows = np.zeros((n, 6))
    dname = table.driver_column
    driver = np.empty(n) if dname else None
    time = np.empty(n) if "time_s" in table.col else None
    number = table.number
    for i, r in enumerate(table.body):
        lineno = i + 2
        p = [number(r, c, lineno) * MM for c in ("px_mm", "py_mm", "pz_mm")]
        if table.have_r:
            R = table.rotation(r, lineno)
        else:
            a, b, g = (number(r, c, lineno) * DEG for c in ("alpha_deg", "beta_deg", "gamma_deg"))
            gs_rows[i, :3] = a, b, g
            R = matrix_from_grood_suntay(a, b, g)
        poses[i, :3, :3] = R
        poses[i, :3, 3] = p
        gs_rows[i, 3:] = p
        if dname and driver is not None:
            driver[i] = number(r, dname, lineno) * (DEG if dname == "driver_deg" else MM)
        if time is not None:
            time[i] = number(r, "time_s", lineno)
    return poses, gs_rows, driver, time


def _written_tolerance_deg(text: str) -> float:
    """Half a unit in the last digit written in ``text`` (an angle in degrees), at least 1e-9 deg."""
    from decimal import Decimal, InvalidOperation

    try:
        exponent = Decimal(text.strip()).as_tuple().exponent
    except InvalidOperation:  # pragma: no cover - the cell was read as a number already
        return 1e-9
    if not isinstance(exponent, int):  # pragma: no cover - nan/inf are refused before
        return 1e-9
    return max(0.5 * 10.0**exponent, 1e-9)


def _check_angle_columns(path: StrPath, motion: Motion, body: list[list[str]], col: dict[str, int],
                         names: Collection[str]) -> None:
    """Angle columns written next to r11..r33 must be the rotation's Grood-Suntay angles.

    They are compared with :meth:`Motion.grood_suntay` (the function the writer uses to produce
    them), within half a unit of the last digit written in each cell (plus 1e-9 deg).
    """
    gs = motion.grood_suntay()[:, :3] / DEG
    for k, name in enumerate(GS_COLUMNS[:3]):
        if name not in names:
            continue
        j = col[name]
        for i, r in enumerate(body):
            written = float(r[j])
            diff = (written - gs[i, k] + 180.0) % 360.0 - 180.0
            tol = _written_tolerance_deg(r[j]) + 1e-9
            if abs(diff) > tol:
                raise DataError(
                    f"{path}: row {i + 2}, column {name}: {written:.9g} deg disagrees with the rotation in r11..r33 "
                    f"({gs[i, k]:.9g} deg, difference {diff:.3g} deg); the angle columns must be the rotation's "
                    f"Grood-Suntay angles, or be left out"
                )
