"""Calibration of the leg from a static trial: anatomical frames, joint centres, marker positions, the knee's place.

From the mean of the static frames:

1. the ISB-like frames of pelvis, thigh, shank and foot from the landmarks
   (:mod:`kneeopt.leg.anatomy`; the hip centre by Harrington et al. 2007);
2. the segments' sizes (hip to knee, knee to ankle, inter-ASIS and epicondyle widths), refused when no body
   has them with the unit the file declares (:mod:`.checks`), and the leg's joint centres in its link frames, so
   the leg is the subject's, not the human model's;
3. the position of every marker the marker set leaves to the static trial, in its link's frame;
4. the knee mechanism's femur and tibia frames in the thigh and shank: the tibia frame at the
   shank's origin (the knee centre), and the femur frame where the mechanism, assembled at the static
   trial's knee flexion, puts it, so that the static pose is a pose of the mechanism.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import DataError, InfeasiblePoseError
from ...geometry import Anatomy
from ...geometry.rotations import FloatArray
from ...io.markers import MarkerTrial
from ...leg.anatomy import foot_frame, harrington_hip_centre, pelvis_frame, shank_frame, thigh_frame
from ...leg.build import LegGeometry, knee_anatomy
from ...leg.human import human_leg, placed_visuals
from ...model.mechanism import Mechanism
from .checks import check_knee_translation, check_marker_reach, check_segment_sizes
from .markerset import MarkerSet


@dataclass(frozen=True)
class Calibration:
    """What the static trial gave (SI; ``T_lab_*`` in the static trial's laboratory frame)."""

    geometry: LegGeometry
    T_lab: dict[str, FloatArray]
    static_knee: FloatArray  # (6,) anatomical Grood-Suntay of the static pose [rad, m]
    sizes_m: dict[str, float]
    scale: dict[str, float]  # subject / human model, per link (meshes)
    markers_from_static: tuple[str, ...]
    knee_configuration: FloatArray
    source: str
    frames: tuple[int, int]  # first and last static frame used (0-based, inclusive)

    def lines(self) -> list[str]:
        s = self.sizes_m
        return [f"calibration from {self.source} (frames {self.frames[0] + 1}-{self.frames[1] + 1}, mean)",
                f"  thigh {s['thigh'] * 1e3:.1f} mm, shank {s['shank'] * 1e3:.1f} mm, epicondyle width "
                f"{s['epicondyles'] * 1e3:.1f} mm, inter-ASIS {s['asis'] * 1e3:.1f} mm",
                f"  static knee: flexion {np.degrees(self.static_knee[0]):.2f} deg, adduction "
                f"{np.degrees(self.static_knee[1]):.2f} deg, internal rotation {np.degrees(self.static_knee[2]):.2f} deg",
                f"  {len(self.markers_from_static)} marker positions from the static trial"]


def _mean_positions(trial: MarkerTrial, frames: tuple[int, int]) -> dict[str, FloatArray]:
    P = trial.positions[frames[0]:frames[1] + 1]
    out = {}
    with np.errstate(invalid="ignore"):
        for m, lb in enumerate(trial.labels):
            col = P[:, m]
            ok = np.isfinite(col).all(axis=1)
            if ok.any():
                out[lb] = col[ok].mean(axis=0)
    return out


def _landmark(ms: MarkerSet, mean: dict[str, FloatArray], role: str, source: str) -> FloatArray:
    labels = ms.landmark(role)
    missing = [lb for lb in labels if lb not in mean]
    if missing:
        raise DataError(f"{source}: landmark '{role}' marker(s) {', '.join(missing)} are not in the static frames "
                        f"(absent or missing in every frame)")
    out: FloatArray = np.mean([mean[lb] for lb in labels], axis=0)
    return out


def calibrate(static: MarkerTrial, ms: MarkerSet, knee: Mechanism, frames: tuple[int, int] | None = None) -> Calibration:
    """Calibrate the leg (see the module docstring) from ``static`` frames ``frames`` (default: all)."""
    src = static.source
    fr = (0, static.n_frames - 1) if frames is None else frames
    if not (0 <= fr[0] <= fr[1] < static.n_frames):
        raise DataError(f"{src}: static frames {fr[0] + 1}-{fr[1] + 1} are outside the trial's 1-{static.n_frames}")
    mean = _mean_positions(static, fr)
    side = ms.side
    knee_side = knee_anatomy(knee).side
    if knee_side != side:
        raise DataError(f"{knee.source}: the knee mechanism is a {knee_side} knee, but the leg of {ms.source} is the "
                        f"{side} one; give a {side} knee (`kneeopt mirror` writes the mirrored mechanism)")

    def lm(role: str) -> FloatArray:
        return _landmark(ms, mean, role, src)

    ra, la = lm("right_asis"), lm("left_asis")
    mid_psis = lm("sacrum") if "sacrum" in ms.landmarks else (lm("right_psis") + lm("left_psis")) / 2
    T_pelvis = pelvis_frame(ra, la, mid_psis)
    hip_p = harrington_hip_centre(ra, la, mid_psis, side)
    hip = T_pelvis[:3, :3] @ hip_p + T_pelvis[:3, 3]
    le, me = lm("lateral_epicondyle"), lm("medial_epicondyle")
    T_thigh = thigh_frame(hip, le, me, side)
    knee_c = T_thigh[:3, 3]
    lmal, mmal = lm("lateral_malleolus"), lm("medial_malleolus")
    T_shank = shank_frame(knee_c, lmal, mmal, side)
    ankle = (lmal + mmal) / 2
    T_foot = foot_frame(ankle, lm("heel"), lm("toe"), T_shank[:3, 2])
    pelvis, thigh, shank, foot = ("middle_pelvis", f"{side}_upperleg", f"{side}_lowerleg", f"{side}_foot")
    T_lab = {pelvis: T_pelvis, thigh: T_thigh, shank: T_shank, foot: T_foot}
    sizes = {"thigh": float(np.linalg.norm(hip - knee_c)), "shank": float(np.linalg.norm(knee_c - ankle)),
             "epicondyles": float(np.linalg.norm(le - me)), "asis": float(np.linalg.norm(ra - la)),
             "malleoli": float(np.linalg.norm(lmal - mmal))}
    check_segment_sizes(static, sizes)  # before the knee is assembled: a static trial in another unit stops here

    def local(link: str, x: FloatArray) -> FloatArray:
        T = T_lab[link]
        out: FloatArray = T[:3, :3].T @ (x - T[:3, 3])
        return out

    markers: dict[str, tuple[str, FloatArray]] = {}
    from_static = []
    for m in ms.markers:
        if m.position_m is not None:
            markers[m.name] = (m.link, np.array(m.position_m))
            continue
        if m.name not in mean:
            raise DataError(f"{src}: marker '{m.name}' of {ms.source} takes its position from the static trial, "
                            "but the static frames do not hold it")
        markers[m.name] = (m.link, local(m.link, mean[m.name]))
        from_static.append(m.name)
    check_marker_reach(ms, markers, sizes, static, from_static)
    # the knee: assembled at the static flexion, placed so that the static pose is one of its poses
    T_shank_thigh = np.linalg.inv(T_shank) @ T_thigh
    leg_anatomy = Anatomy(thigh, shank, side)
    static_knee = leg_anatomy.grood_suntay(T_shank_thigh[None], shank, thigh)[0]
    q_knee, T_tibia_femur = _knee_at_flexion(knee, float(static_knee[0]))
    # the tibia's anatomical frame (axes A, origin o in its link: x_link = A x_anat + o) is the shank's
    an = knee_anatomy(knee)
    T_tibia_anat = np.eye(4)
    T_tibia_anat[:3, :3], T_tibia_anat[:3, 3] = an.A_tibia, np.asarray(an.tibia_origin, dtype=float)
    T_shank_tibia: FloatArray = np.asarray(np.linalg.inv(T_tibia_anat), dtype=np.float64)
    T_thigh_femur = np.linalg.inv(T_shank_thigh) @ T_shank_tibia @ T_tibia_femur
    T_femur_anat = np.eye(4)
    T_femur_anat[:3, :3], T_femur_anat[:3, 3] = an.A_femur, np.asarray(an.femur_origin, dtype=float)
    check_knee_translation(str(knee.source), T_shank_tibia @ T_tibia_femur @ T_femur_anat, float(static_knee[0]))
    # meshes of the human model, scaled to the subject
    h = human_leg(side)
    s_thigh = sizes["thigh"] / h.thigh_length
    s_shank = sizes["shank"] / h.shank_length
    s_pelvis = abs(float(hip_p[2])) / abs(float(h.hip_in_pelvis[2]))
    hip_in_thigh = local(thigh, hip)
    visuals = {
        pelvis: placed_visuals(h.visuals.get(pelvis, ""), s_pelvis, hip_p - s_pelvis * h.hip_in_pelvis),
        thigh: placed_visuals(h.visuals.get(thigh, ""), s_thigh, hip_in_thigh),
        shank: placed_visuals(h.visuals.get(shank, ""), s_shank, np.zeros(3)),
        foot: placed_visuals(h.visuals.get(foot, ""), 1.0, local(foot, ankle)),
    }
    geometry = LegGeometry(side, hip_p, hip_in_thigh, local(shank, ankle), local(foot, ankle), T_thigh_femur,
                           T_shank_tibia, markers, visuals)
    return Calibration(geometry, T_lab, static_knee, sizes,
                       {pelvis: s_pelvis, thigh: s_thigh, shank: s_shank, foot: 1.0}, tuple(from_static), q_knee,
                       src, fr)


def _knee_at_flexion(knee: Mechanism, alpha: float) -> tuple[FloatArray, FloatArray]:
    """The knee assembled at anatomical flexion ``alpha`` [rad]: its configuration and ``T_tibia_femur``."""
    from ...kinematics.solver import ClosedLoopSolver
    from ...kinematics.state import Kinematics

    solver = ClosedLoopSolver(knee, "flexion")
    try:
        sol = solver.solve(alpha)
    except InfeasiblePoseError as exc:
        raise InfeasiblePoseError(f"{knee.source}: the knee cannot be assembled at the static trial's flexion "
                                  f"{np.degrees(alpha):.2f} deg: {exc}") from None
    q: FloatArray = np.array(sol.q, dtype=np.float64)
    kin = Kinematics(knee).update(q, jacobians=False)
    an = knee_anatomy(knee)
    T_tf: FloatArray = np.array(kin.relative_pose(an.tibia, an.femur), dtype=np.float64)
    return q, T_tf
