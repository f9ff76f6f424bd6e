"""The scene of a 'markers' run: the leg with its bone meshes, the knee mechanism, the model and the measured
markers, animated over the fitted frames.

A run of ``kneeopt solve`` of a ``markers`` problem writes ``leg.urdf`` (the calibrated leg, its meshes resolved
to example-robot-data's install), ``configurations.csv`` (the leg's configuration at every solved frame) and
``markers.csv`` (the measured markers of every fitted frame); :func:`read_markers_run` reads them back and
:func:`markers_viewer` draws them with :class:`~kneeopt.viz.viewer.Viewer`: the leg's links placed by Pinocchio
at each frame, every named point of the leg (the model markers, the knee mechanism's points, the hip and ankle
centres) as a dot, the knee's links as cylinders, and each measured marker as a green dot joined to its model
marker. The laboratory's vertical axis is turned to meshcat's (z up). ``kneeopt show OUT_DIR`` does the same
from the command line.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..errors import DataError
from ..files import StrPath, read_text
from ..geometry.rotations import FloatArray
from ..model.mechanism import Mechanism
from .viewer import Style, Viewer

#: sizes for a whole leg walking a metre or more (the Viewer's are fractions of the scene's size)
LEG_STYLE = Style(point_radius=0.003, link_radius=0.0015, axis_length=0.05, axis_radius=0.0012, label_height=0.008,
                  mesh_opacity=0.45)


def up_rotation(run: MarkersRun) -> FloatArray:
    """The rotation (3, 3) that turns the laboratory's vertical axis (the one nearest the mean direction from the
    foot's origin to the pelvis's) to meshcat's +z, keeping the axes right-handed: a C3D is often z-up, a TRC
    y-up."""
    from ..kinematics.state import Kinematics

    kin = Kinematics(run.leg)
    links = [ln.name for ln in run.leg.links]
    pelvis = next((ln for ln in links if ln.endswith("pelvis")), None)
    foot = next((ln for ln in links if ln.endswith("_foot")), None)
    if pelvis is None or foot is None:
        return np.eye(3)
    d = np.zeros(3)
    for q in run.configurations:
        kin.update(q, jacobians=False)
        d += kin.placement(pelvis)[:3, 3] - kin.placement(foot)[:3, 3]
    k = int(np.argmax(np.abs(d)))
    up = np.zeros(3)
    up[k] = np.sign(d[k]) or 1.0
    if k == 2 and up[2] > 0:
        return np.eye(3)
    # a rotation taking 'up' to +z: about the axis up x z by the angle between them
    import pinocchio as pin

    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(up, z)
    if np.linalg.norm(axis) < 1e-12:  # -z: half a turn about x
        return np.diag([1.0, -1.0, -1.0])
    R: FloatArray = pin.exp3(axis / np.linalg.norm(axis) * np.arccos(np.clip(up @ z, -1.0, 1.0)))
    return R


@dataclass(frozen=True)
class MarkersRun:
    """What :func:`read_markers_run` reads from a 'markers' run's folder.

    Attributes
    ----------
    folder : Path
    leg : Mechanism
    frames : (n,) int array
        Solved frames, numbered as in the marker file.
    time_s : (n,) array
    configurations : (n, nq) array
    labels : list[str]
    measured : (n, k, 3) array
        Measured markers [m] at the solved frames, NaN where missing.
    rate_hz : float
        The trial's rate.
    marker_rms_mm : float or None
    """

    folder: Path
    leg: Mechanism
    frames: np.ndarray
    time_s: FloatArray
    configurations: FloatArray
    labels: list[str]
    measured: FloatArray
    rate_hz: float
    marker_rms_mm: float | None


def is_markers_run(folder: StrPath) -> bool:
    """Whether ``folder`` is a directory with the ``result.json`` of a 'markers' run."""
    p = Path(folder) / "result.json"
    if not p.is_file():
        return False
    try:
        return bool(json.loads(p.read_text()).get("kind") == "markers")
    except (OSError, ValueError, AttributeError):
        return False


def _rows(path: Path) -> tuple[list[str], list[list[str]]]:
    text = read_text(path, "markers run file")
    rows = list(csv.reader(text.splitlines()))
    if not rows:
        raise DataError(f"{path}: empty")
    return rows[0], rows[1:]


def _number(path: Path, line: int, column: str, cell: str) -> float:
    if cell == "":
        return float("nan")
    try:
        return float(cell)
    except ValueError:
        raise DataError(f"{path}: line {line}: column '{column}': '{cell}' is not a number") from None


def read_markers_run(folder: StrPath) -> MarkersRun:
    """The leg, its configurations and the measured markers of a 'markers' run (see the module docstring).

    Raises
    ------
    DataError
        A missing or damaged file of the run (the message names the file, line and column), a configuration
        that does not fit the leg, or a run without a solved frame.
    """
    from ..kinds.markers.kind import configuration_columns
    from ..model import load_mechanism

    base = Path(folder)
    result = json.loads(read_text(base / "result.json", "markers result"))
    for name in ("leg.urdf", "configurations.csv", "markers.csv"):
        if not (base / name).is_file():
            raise DataError(f"{base}: no {name} (a 'markers' run of an older kneeopt writes no configurations; "
                            f"solve the problem again)")
    leg = load_mechanism(base / "leg.urdf")
    cpath = base / "configurations.csv"
    head, rows = _rows(cpath)
    expected = ["frame", "time_s"] + configuration_columns(leg)
    if head != expected:
        raise DataError(f"{cpath}: line 1: the columns are not the configuration of {base / 'leg.urdf'} "
                        f"({len(head) - 2} coordinates, the leg has {len(expected) - 2})")
    if not rows:
        raise DataError(f"{cpath}: no solved frame to show")
    for i, r in enumerate(rows):
        if len(r) != len(head):
            raise DataError(f"{cpath}: line {i + 2}: {len(r)} cells, expected {len(head)}")
    data = np.array([[_number(cpath, i + 2, head[k], c) for k, c in enumerate(r)] for i, r in enumerate(rows)])
    if not np.isfinite(data).all():
        raise DataError(f"{cpath}: every row needs {len(head)} numbers")
    frames = data[:, 0].astype(int)
    mpath = base / "markers.csv"
    mhead, mrows = _rows(mpath)
    labels = [c[:-len("_x_m")] for c in mhead[2::3]]
    if mhead[:2] != ["frame", "time_s"] or mhead[2:] != [f"{m}_{a}_m" for m in labels for a in "xyz"]:
        raise DataError(f"{mpath}: line 1: expected frame, time_s and <marker>_x_m, _y_m, _z_m columns")
    by_frame: dict[int, list[float]] = {}
    for i, r in enumerate(mrows):
        if len(r) != len(mhead):
            raise DataError(f"{mpath}: line {i + 2}: {len(r)} cells, expected {len(mhead)}")
        by_frame[int(_number(mpath, i + 2, "frame", r[0]))] = [_number(mpath, i + 2, mhead[k + 2], c)
                                                               for k, c in enumerate(r[2:])]
    missing = [int(f) for f in frames if int(f) not in by_frame]
    if missing:
        raise DataError(f"{mpath}: frame {missing[0]} of {cpath.name} is not there")
    measured = np.array([by_frame[int(f)] for f in frames]).reshape(len(frames), len(labels), 3)
    return MarkersRun(base, leg, frames, data[:, 1], data[:, 2:], labels, measured, float(result.get("rate_hz", 30.0)),
                      result.get("marker_rms_mm"))


def markers_viewer(folder: StrPath | MarkersRun, style: Style | None = None, every: int = 1) -> Viewer:
    """A :class:`~kneeopt.viz.viewer.Viewer` of a 'markers' run, animated over its solved frames (every
    ``every``-th), at the trial's rate unless ``style`` says otherwise."""
    from .placements import placements_from_configurations

    run = folder if isinstance(folder, MarkersRun) else read_markers_run(folder)
    if every < 1:
        raise DataError(f"every must be a whole number >= 1, got {every}")
    keep = slice(None, None, every)
    st = style or replace(LEG_STYLE, fps=run.rate_hz / every)
    pl = placements_from_configurations(run.leg, run.configurations[keep])
    T_up = np.eye(4)
    T_up[:3, :3] = up_rotation(run)
    pl = replace(pl, links={k: np.einsum("ij,njk->nik", T_up, T) for k, T in pl.links.items()})
    v = Viewer(run.leg, motion=pl, style=st)
    v.add_markers(run.labels, run.measured[keep] @ T_up[:3, :3].T)
    n = len(run.frames[keep])
    rms = "" if run.marker_rms_mm is None else f"; marker RMS {run.marker_rms_mm:.2f} mm"
    v.notes.append(f"{run.folder}: {n} solved frames (frames {int(run.frames[0])} to {int(run.frames[-1])}"
                   f"{f', every {every}' if every > 1 else ''}), played at {st.fps:g} frames/s{rms}")
    return v
