"""Motion-task analyses of seed 001 chapter 5 (MT1, MT2, MT3).

Input is a :class:`~kneeopt.motion.Motion` of the shank pattern in the thigh pattern
(``T^A T^B`` of the seed: fixed frame = thigh, moving frame = shank); everything is
computed in SI and reported in mm and degrees by ``to_dict``.

- MT1 (passive flexion-extension, section 5.4.1): the sagittal plane is the plane
  fitted to the shank origins; the origins are projected on it; a circle is fitted
  to the first two phases together (default: 0-20 deg and 20-50 deg of flexion from
  full extension) and, with that radius kept, to each phase alone; the distance
  between the two phase centres measures the sliding (Table 5.3). Because a path
  made of two arcs is not one circle, the common radius of that sequential
  procedure is biased, and so is the distance; kneeopt therefore also fits both
  phase circles at once with one free common radius and reports that distance as
  ``center_distance`` (both are in analysis.json).
- MT2 (passive internal-external rotation at 90 deg of flexion, 5.4.2): Rodrigues
  vectors of the rotations (Fig. 5.11b); the rotation of every pose relative to the
  neutral pose, about the principal axis of those rotations, gives the internal and
  external ranges and the complete rotation (Table 5.4).
- MT3 (semi-active flexion, 5.4.3): best-fit sphere of the origins and its residuals
  (Table 5.5, Fig. 5.14); screw axes of successive displacements and the absolute dot
  product of each with the flexion-extension axis, the normal of the plane fitted to
  the origins (Fig. 5.17); and the point closest to all screw axes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal, overload

import numpy as np
import numpy.typing as npt

from ..errors import DataError
from ..geometry import axis_angle_from_matrix, rotation_angle
from ..geometry.rotations import FloatArray
from ..kinematics.fits import (
    CircleFit,
    CommonRadiusFit,
    PlaneFit,
    SphereFit,
    fit_circle,
    fit_common_radius,
    fit_plane,
    fit_sphere,
    project_onto_plane,
)
from ..kinematics.screw import (
    LinesPoint,
    ScrewAxes,
    closest_point_to_lines,
    successive_screw_axes,
)
from ..motion import Motion
from ..units import DEG, MM

TASKS = ("mt1", "mt2", "mt3")


def _need(motion: Motion, n: int, task: str) -> None:
    if len(motion) < n:
        raise DataError(f"{task.upper()} needs at least {n} poses, the motion has {len(motion)}")


def _reference_index(motion: Motion, which: str | int) -> int:
    if which == "first":
        return 0
    if which == "last":
        return len(motion) - 1
    try:
        i = int(which)
    except (TypeError, ValueError):
        raise DataError(f"reference pose '{which}' must be 'first', 'last' or a pose index") from None
    if not -len(motion) <= i < len(motion):
        raise DataError(f"reference pose index {i} outside 0..{len(motion) - 1}")
    return i % len(motion)


def flexion_from(motion: Motion, ref: int) -> np.ndarray:
    """(n,) rotation angle [rad] of every pose relative to pose ``ref`` (the extension pose)."""
    R0 = motion.rotations[ref]
    return np.array([rotation_angle(R0.T @ R) for R in motion.rotations])


# --------------------------------------------------------------------------- MT1


@dataclass
class MT1Result:
    """Sagittal-plane analysis of a flexion-extension task (seed Table 5.3, Figs 5.8-5.10).

    plane : PlaneFit of the origins [m]; planar : (n, 2) projected origins in the plane frame [m];
    flexion : (n,) [rad] from the extension pose; phase : (n,) int, 1 and 2 for the two phases, 0 else;
    circle_all : free circle fitted to phases 1 and 2 together; circle_1, circle_2 : circles with
    circle_all's radius (or the radius given) fitted to each phase (the seed's sequential procedure);
    sequential_distance : [m] between their centres; joint : both phase circles fitted at once with
    one common free radius; center_distance : [m] between the joint fit's centres (the reported
    sliding; equal to sequential_distance when a radius is given).
    """

    plane: PlaneFit
    planar: np.ndarray
    flexion: np.ndarray
    phase: np.ndarray
    phase_limits: tuple[float, float]
    circle_all: CircleFit
    circle_1: CircleFit
    circle_2: CircleFit
    sequential_distance: float
    joint: CommonRadiusFit | None
    center_distance: float
    extension_index: int

    def to_dict(self) -> dict[str, object]:
        def circ(c: CircleFit) -> dict[str, object]:
            return {
                "center_mm": (c.center / MM).tolist(), "radius_mm": c.radius / MM, "rms_mm": c.rms / MM,
                "converged": c.converged, "ill_conditioned": c.ill_conditioned,
            }

        return {
            "task": "mt1",
            "n_poses": int(len(self.flexion)),
            "extension_pose": self.extension_index,
            "sagittal_plane": {
                "normal": self.plane.normal.tolist(), "point_mm": (self.plane.point / MM).tolist(),
                "rms_mm": self.plane.rms / MM, "ill_conditioned": self.plane.ill_conditioned,
            },
            "flexion_range_deg": [float(self.flexion.min() / DEG), float(self.flexion.max() / DEG)],
            "phase_limits_deg": [v / DEG for v in self.phase_limits],
            "phase_counts": [int((self.phase == k).sum()) for k in (1, 2)],
            "circle_both_phases": circ(self.circle_all),
            "circle_phase_1": circ(self.circle_1),
            "circle_phase_2": circ(self.circle_2),
            "sequential_center_distance_mm": self.sequential_distance / MM,
            "joint_common_radius": None if self.joint is None else {
                "centers_mm": (self.joint.centers / MM).tolist(), "radius_mm": self.joint.radius / MM,
                "rms_mm": self.joint.rms / MM, "ill_conditioned": self.joint.ill_conditioned,
            },
            "center_distance_mm": self.center_distance / MM,
        }


def analyze_mt1(
    motion: Motion,
    extension: str | int = "last",
    phase_limits_deg: tuple[float, float] = (20.0, 50.0),
    radius: float | None = None,
) -> MT1Result:
    """MT1 analysis.

    Parameters
    ----------
    motion : Motion of the shank pattern in the thigh pattern
    extension : 'first', 'last' or int
        The pose at full extension (the seed's MT1 ends there: default 'last').
    phase_limits_deg : (a, b)
        Phase 1 is flexion in [0, a] deg from extension, phase 2 in (a, b].
    radius : float, optional
        Radius [m] for the per-phase circles instead of the fitted common radius.
    """
    _need(motion, 6, "mt1")
    a, b = (float(v) * DEG for v in phase_limits_deg)
    if not 0 < a < b:
        raise DataError(f"phase limits must satisfy 0 < a < b, got {phase_limits_deg}")
    ref = _reference_index(motion, extension)
    origins = motion.translations
    plane = fit_plane(origins)
    proj = project_onto_plane(origins, plane, x_hint=origins[ref] - plane.point)
    flex = flexion_from(motion, ref)
    phase = np.where(flex <= a, 1, np.where(flex <= b, 2, 0))
    for k in (1, 2):
        if (phase == k).sum() < 3:
            raise DataError(
                f"MT1 phase {k} holds {(phase == k).sum()} poses (need 3); flexion spans "
                f"{flex.min() / DEG:.1f}-{flex.max() / DEG:.1f} deg from pose {ref}; check --extension and --phases"
            )
    both = fit_circle(proj.planar[phase > 0])
    r = both.radius if radius is None else float(radius)
    c1 = fit_circle(proj.planar[phase == 1], radius=r, start=(both.center, r))
    c2 = fit_circle(proj.planar[phase == 2], radius=r, start=(both.center, r))
    seq = float(np.linalg.norm(c1.center - c2.center))
    joint = None
    dist = seq
    if radius is None:
        joint = fit_common_radius([proj.planar[phase == 1], proj.planar[phase == 2]],
                                  start=(np.array([c1.center, c2.center]), r))
        dist = float(np.linalg.norm(joint.centers[0] - joint.centers[1]))
    return MT1Result(plane, proj.planar, flex, phase, (a, b), both, c1, c2, seq, joint, dist, ref)


# --------------------------------------------------------------------------- MT2


@dataclass
class MT2Result:
    """Internal-external rotation analysis (seed Table 5.4, Figs 5.11-5.12).

    rodrigues : (n, 3) Rodrigues vectors tan(theta/2) s of the rotations T^A -> T^B;
    successive_angle : (n - 1,) [rad] angle between successive Rodrigues vectors (dot product, as the seed);
    axis : (3,) rotation axis in the shank-pattern frame at the neutral pose;
    rotation : (n,) [rad] signed rotation about ``axis`` from the neutral pose (+ internal);
    internal, external, complete : [rad]; off_axis_max : [rad] largest rotation not about ``axis``.
    """

    rodrigues: np.ndarray
    successive_angle: np.ndarray
    axis: np.ndarray
    rotation: np.ndarray
    internal: float
    external: float
    complete: float
    off_axis_max: float
    neutral_index: int

    def to_dict(self) -> dict[str, object]:
        return {
            "task": "mt2",
            "n_poses": int(len(self.rotation)),
            "neutral_pose": self.neutral_index,
            "axis_in_shank_frame": self.axis.tolist(),
            "internal_deg": self.internal / DEG,
            "external_deg": self.external / DEG,
            "complete_rotation_deg": self.complete / DEG,
            "off_axis_max_deg": self.off_axis_max / DEG,
            "successive_rodrigues_angle_sum_deg": float(self.successive_angle.sum() / DEG),
        }


def _axis_spec(internal_axis: str | npt.ArrayLike | None) -> FloatArray | None:
    if internal_axis is None:
        return None
    if isinstance(internal_axis, str):
        t = internal_axis.strip().lower()
        names = {"x": 0, "y": 1, "z": 2}
        if t.lstrip("+-") in names:
            v: FloatArray = np.eye(3)[names[t.lstrip("+-")]] * (-1.0 if t.startswith("-") else 1.0)
            return v
        try:
            internal_axis = [float(x) for x in t.split(",")]
        except ValueError:
            raise DataError(f"internal axis '{internal_axis}' must be x, -y, ... or three numbers 'ax,ay,az'") from None
    v = np.asarray(internal_axis, float).reshape(-1)
    if v.shape != (3,) or not np.isfinite(v).all() or np.linalg.norm(v) == 0:
        raise DataError(f"internal axis {internal_axis!r} must be a non-zero finite 3-vector (x, -y, ... or 'ax,ay,az')")
    return v / np.linalg.norm(v)


def analyze_mt2(
    motion: Motion, neutral: str | int = "first", internal_axis: str | npt.ArrayLike | None = None
) -> MT2Result:
    """MT2 analysis.

    Parameters
    ----------
    motion : Motion of the shank pattern in the thigh pattern
    neutral : 'first', 'last' or int, the neutral pose (toes forward)
    internal_axis : str or (3,), optional
        Direction in the shank-pattern frame about which a positive (right-hand) rotation is
        internal, e.g. ``'y'`` or ``'-z'``; without it the fitted axis is oriented so that its
        largest component is positive, and internal/external may be swapped.
    """
    _need(motion, 3, "mt2")
    ref = _reference_index(motion, neutral)
    Rs = motion.rotations
    rod_list: list[FloatArray] = []
    for R in Rs:
        s, th = axis_angle_from_matrix(R)
        rod_list.append(np.tan(th / 2.0) * s if th < np.pi - 1e-9 else np.full(3, np.inf))
    rod: FloatArray = np.array(rod_list)
    u = rod / np.linalg.norm(rod, axis=1, keepdims=True).clip(1e-300)
    succ = np.arccos(np.clip(np.einsum("ij,ij->i", u[:-1], u[1:]), -1.0, 1.0))
    vec_list: list[FloatArray] = []
    for R in Rs:
        s, th = axis_angle_from_matrix(Rs[ref].T @ R)
        vec_list.append(s * th)
    vecs: FloatArray = np.array(vec_list)
    if np.abs(vecs).max() < 1e-12:
        raise DataError("MT2: the motion has no rotation relative to the neutral pose")
    _, _, Vt = np.linalg.svd(vecs, full_matrices=False)
    axis = Vt[0]
    given = _axis_spec(internal_axis)
    if given is not None:
        if axis @ given < 0:
            axis = -axis
    elif axis[int(np.argmax(np.abs(axis)))] < 0:
        axis = -axis
    rot = vecs @ axis
    off = np.linalg.norm(vecs - rot[:, None] * axis, axis=1)
    internal = float(max(rot.max(), 0.0))
    external = float(max(-rot.min(), 0.0))
    return MT2Result(rod, succ, axis, rot, internal, external, internal + external, float(off.max()), ref)


# --------------------------------------------------------------------------- MT3


@dataclass
class MT3Result:
    """Sphere and screw-axis analysis of a semi-active flexion (seed Table 5.5, Figs 5.13-5.17).

    sphere : SphereFit of the origins [m] (residuals: Fig. 5.14); plane : PlaneFit of the origins,
    whose normal is the flexion-extension axis; screw : ScrewAxes of successive displacements
    (fixed = thigh frame); projection : (m,) |s_i . n| (Fig. 5.17, NaN where the axis is undefined);
    centre_of_axes : LinesPoint closest to the defined screw axes.
    """

    sphere: SphereFit
    plane: PlaneFit
    screw: ScrewAxes
    projection: np.ndarray
    centre_of_axes: LinesPoint | None

    def to_dict(self) -> dict[str, object]:
        pr = self.projection[np.isfinite(self.projection)]
        out: dict[str, object] = {
            "task": "mt3",
            "n_poses": int(len(self.sphere.residuals)),
            "sphere": {
                "center_mm": (self.sphere.center / MM).tolist(), "radius_mm": self.sphere.radius / MM,
                "rms_mm": self.sphere.rms / MM, "mean_abs_residual_mm": float(np.mean(np.abs(self.sphere.residuals)) / MM),
                "max_abs_residual_mm": float(np.max(np.abs(self.sphere.residuals)) / MM),
                "converged": self.sphere.converged, "ill_conditioned": self.sphere.ill_conditioned,
            },
            "flexion_extension_axis": self.plane.normal.tolist(),
            "screw_axes": int(len(self.projection)),
            "screw_axes_defined": int(self.screw.defined.sum()),
            "projection_on_fe_axis": {
                "mean": float(pr.mean()) if pr.size else None, "min": float(pr.min()) if pr.size else None,
                "max": float(pr.max()) if pr.size else None,
            },
        }
        if self.centre_of_axes is not None:
            out["point_closest_to_screw_axes_mm"] = (self.centre_of_axes.point / MM).tolist()
            out["screw_axes_g_mm"] = self.centre_of_axes.g / MM
        return out


def analyze_mt3(motion: Motion, step: int = 1, min_angle_deg: float = 0.05) -> MT3Result:
    """MT3 analysis.

    Parameters
    ----------
    motion : Motion of the shank pattern in the thigh pattern
    step : int, poses between the two ends of each displacement
    min_angle_deg : float
        Displacements rotating less than this have no reliable screw axis and are left out
        (their projection is NaN).
    """
    _need(motion, 5, "mt3")
    origins = motion.translations
    sphere = fit_sphere(origins)
    plane = fit_plane(origins)
    screw = successive_screw_axes(motion, step=step, min_angle=min_angle_deg * DEG)
    proj = np.where(screw.defined, np.abs(screw.directions @ plane.normal), np.nan)
    centre = None
    if screw.defined.sum() >= 2:
        centre = closest_point_to_lines(screw.points[screw.defined], screw.directions[screw.defined])
    return MT3Result(sphere, plane, screw, proj, centre)


@overload
def analyze(motion: Motion, task: Literal["mt1"], **options: Any) -> MT1Result: ...
@overload
def analyze(motion: Motion, task: Literal["mt2"], **options: Any) -> MT2Result: ...
@overload
def analyze(motion: Motion, task: Literal["mt3"], **options: Any) -> MT3Result: ...
@overload
def analyze(motion: Motion, task: str, **options: Any) -> MT1Result | MT2Result | MT3Result: ...
def analyze(motion: Motion, task: str, **options: Any) -> MT1Result | MT2Result | MT3Result:
    """Dispatch to :func:`analyze_mt1`, :func:`analyze_mt2` or :func:`analyze_mt3`."""
    t = str(task).lower()
    if t not in TASKS:
        raise DataError(f"unknown task '{task}'; valid: {', '.join(TASKS)}")
    # the options are forwarded as keyword arguments to the analysis of the task
    tasks: dict[str, Callable[..., MT1Result | MT2Result | MT3Result]] = {
        "mt1": analyze_mt1, "mt2": analyze_mt2, "mt3": analyze_mt3
    }
    return tasks[t](motion, **options)
