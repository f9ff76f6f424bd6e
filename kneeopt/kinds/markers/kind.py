"""Problem kind 'markers': a leg with a kneeopt knee fitted to a skin-marker trial (MKO per frame).

Stages, one function each, composed by :func:`run_markers`: :func:`read_trials`, :func:`load_knee`,
:func:`~.calibrate.calibrate` (the static trial), :func:`build_leg`, :func:`~.mko.fit_trial` (each
frame through the NLP layer, by its frame solver) and :func:`knee_motion` (the knee's anatomical angles and
translations). Before the work and after the fit, :mod:`.checks` refuses what no body or trial can be (frames past
the trial's end, a unit that makes a thigh 390 m long, a marker RMS of metres).
The typed :class:`MarkersResult` is written by :func:`write_markers`; its figures are drawn by
:mod:`kneeopt.viz.markers_figures`. The file format is in :mod:`.spec`.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...files import atomic_write_json, atomic_write_text
from ...io.markers import MarkerTrial, read_markers
from ...leg.build import hinge_knee_text, knee_of_side, leg_urdf
from ...model.mechanism import Mechanism
from ...model.urdf import parse_mechanism
from ...motion import Motion
from ..registry import ProblemKind, RunReport, Table, register_kind
from ..settings import solver_options_of
from .calibrate import Calibration, calibrate
from .checks import (
    check_cluster_scale,
    check_fit,
    check_frame_glitches,
    check_not_all_short,
    check_trial_span,
    frame_range,
    require_frames,
)
from .mko import TrialFit, fit_trial, fit_whole_trial
from .spec import MarkersSpec, load_markers_table

#: the largest closure residual a solved frame may keep [mm]
CLOSURE_LIMIT_MM = 1e-9


@dataclass
class MarkersResult:
    """A run of a 'markers' problem.

    Attributes
    ----------
    spec : MarkersSpec
    status : str
    trial : MarkerTrial
    calibration : Calibration
    knee : Mechanism
        The knee mechanism as read.
    leg : Mechanism
    leg_urdf : str
    fit : TrialFit
    motion : Motion or None
        ``T_shank_thigh`` of the solved frames, with the leg's anatomy (anatomical knee angles).
    time_s : (n,) array
        Time of every fitted frame [s].
    knee_scale : float or None
        The factor the knee was scaled by (subject's epicondyle width over the mechanism's), or None.
    """

    spec: MarkersSpec
    status: str
    trial: MarkerTrial
    calibration: Calibration
    knee: Mechanism
    leg: Mechanism
    leg_urdf: str
    fit: TrialFit
    motion: Motion | None
    time_s: np.ndarray
    knee_scale: float | None = None


def read_trials(spec: MarkersSpec) -> tuple[MarkerTrial, MarkerTrial]:
    """The trial and the static trial (the same file when no static trial is given), each refused when it holds
    zero frames or its markers span more or less than a body with the unit it declares."""
    trial = read_markers(spec.trial)
    static = trial if spec.static == spec.trial else read_markers(spec.static)
    require_frames(trial, "fitted")
    require_frames(static, "the static trial")
    check_trial_span(static)
    check_trial_span(trial)
    return trial, static


def fitted_frames(spec: MarkersSpec, trial: MarkerTrial, static: MarkerTrial) -> np.ndarray:
    """The 0-based frames to fit (``frames`` and ``every``), refused when ``frames`` or ``static.frames`` reach
    past their trial's end, or when every frame to fit is short of markers."""
    first, last = frame_range(spec.source, "frames", spec.frames, trial)
    frame_range(spec.source, "static.frames", spec.static_frames, static)
    frames = np.arange(first, last + 1, spec.every)
    check_not_all_short(trial, spec.marker_set, frames)
    return frames


def load_knee(spec: MarkersSpec) -> tuple[str, Mechanism]:
    """The knee mechanism's text and the mechanism, mirrored (one warning line) where it is a knee of the
    other side than the marker set's leg."""
    from ...files import read_text

    text = hinge_knee_text(side=spec.marker_set.side) if spec.knee == "hinge" else read_text(spec.knee,
                                                                                              "knee mechanism")
    knee = parse_mechanism(text, "hinge" if spec.knee == "hinge" else spec.knee)
    return knee_of_side(text, knee, spec.marker_set.side, f"the leg of {spec.marker_set.source}")


def scale_knee(knee: Mechanism, factor: float) -> tuple[str, Mechanism]:
    """The knee with every length parameter (points, link lengths, origins) times ``factor``: the same
    mechanism made for a larger or smaller knee (its angles unchanged, its translations scaled)."""
    from ...model.urdf import mechanism_to_urdf

    scaled = knee.with_parameters({n: p.value * factor for n, p in knee.parameters.items() if p.unit == "m"})
    text = mechanism_to_urdf(scaled)
    return text, parse_mechanism(text, f"{knee.source} (scaled by {factor:.4g})")


def build_leg(knee_text: str, knee: Mechanism, cal: Calibration, name: str) -> tuple[str, Mechanism]:
    text = leg_urdf(knee_text, knee, cal.geometry, name=name)
    return text, parse_mechanism(text, f"{name}.urdf")


def knee_motion(leg: Mechanism, fit: TrialFit, time_s: np.ndarray) -> Motion | None:
    """``T_shank_thigh`` of every solved frame, as a motion with the leg's anatomy."""
    from ...kinematics.state import Kinematics

    ok = fit.solved
    if not ok.any():
        return None
    kin = Kinematics(leg)
    poses = []
    for q in fit.configurations[ok]:
        kin.update(q, jacobians=False)
        poses.append(kin.relative_pose(leg.fixed_link, leg.moving_link).copy())
    return Motion(np.array(poses), fixed_frame=leg.fixed_link, moving_frame=leg.moving_link, time=time_s[ok],
                  anatomy=leg.anatomy, meta={"frames": fit.frames[ok]})


def _status(fit: TrialFit) -> str:
    bad = [(f, s) for f, s in zip(fit.frames, fit.status) if not s.startswith("skipped") and s != "solved"]
    if not fit.solved.any():
        if bad:
            return f"no frame was solved (frame {bad[0][0] + 1}: {bad[0][1]})"
        return (f"no frame was solved (every one of the {len(fit.frames)} frames skipped; frame "
                f"{int(fit.frames[0]) + 1}: {fit.status[0]})" if len(fit.frames) else "no frame was fitted")
    if bad:
        return f"{len(bad)} frames not solved (first: frame {bad[0][0] + 1}: {bad[0][1]})"
    worst = float(np.nanmax(fit.closure_mm[fit.solved]))
    if worst > CLOSURE_LIMIT_MM:
        return f"closure residual {worst:.3g} mm above {CLOSURE_LIMIT_MM:g} mm"
    return "solved"


def run_markers(spec: MarkersSpec, progress: Callable[[int, int], object] | None = None) -> MarkersResult:
    """Read, check (:mod:`.checks`), calibrate, build the leg, fit the frames and check the fit."""
    trial, static = read_trials(spec)
    frames = fitted_frames(spec, trial, static)
    knee_text, knee = load_knee(spec)
    cal = calibrate(static, spec.marker_set, knee, spec.static_frames)
    factor = None
    if spec.knee_epicondyle_width_m is not None:
        factor = cal.sizes_m["epicondyles"] / spec.knee_epicondyle_width_m
        knee_text, knee = scale_knee(knee, factor)
        cal = calibrate(static, spec.marker_set, knee, spec.static_frames)
    text, leg = build_leg(knee_text, knee, cal, spec.name)
    if trial is not static:
        check_cluster_scale(trial, cal.geometry.markers, static, cal.geometry.links)
    check_frame_glitches(trial, cal.geometry.markers, frames, cal.geometry.links)
    with solver_options_of(spec.source):
        if spec.method == "whole_trial":
            fit = fit_whole_trial(leg, knee, cal, trial, spec.marker_set, spec.smoothness, spec.window, frames,
                                  spec.solver, progress, spec.frame_solver)
        else:
            fit = fit_trial(leg, knee, cal, trial, spec.marker_set, frames, spec.solver, progress, spec.frame_solver)
    t = trial.time_s[frames]
    motion = knee_motion(leg, fit, t)
    check_fit(trial, fit.labels, fit.marker_mm, fit.solved, None if motion is None else motion.grood_suntay()[:, 3:])
    return MarkersResult(spec, _status(fit), trial, cal, knee, leg, text, fit, motion, t, factor)


# --------------------------------------------------------------------------- results


def residuals_csv_text(res: MarkersResult) -> str:
    """Marker residuals [mm] per frame (rows) and marker (columns); empty where a marker is missing or the
    frame was not solved."""
    fit = res.fit
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["frame", "time_s", "status", "closure_mm"] + [f"{m}_mm" for m in fit.labels])
    for i, f in enumerate(fit.frames):
        ok = fit.status[i] == "solved"
        row = [str(int(f) + res.trial.first_frame), f"{res.time_s[i]:.9g}", fit.status[i],
               f"{fit.closure_mm[i]:.3g}" if ok else ""]
        row += [f"{d:.6g}" if ok and np.isfinite(d) else "" for d in fit.marker_mm[i]]
        w.writerow(row)
    return buf.getvalue()


def configuration_columns(leg: Mechanism) -> list[str]:
    """Names of the leg's configuration coordinates in Pinocchio's order: ``<joint>[k]`` (a floating joint's
    x, y, z [m] then its quaternion x, y, z, w; a spherical joint's quaternion; one angle [rad] or length [m])."""
    pm = leg.pinocchio
    names = [""] * pm.model.nq
    for jname, js in pm.joints.items():
        for k in range(js.nq):
            names[js.idx_q + k] = f"{jname}[{k}]"
    return names


def configurations_csv_text(res: MarkersResult) -> str:
    """The leg's configuration per solved frame (SI, Pinocchio's layout), with the frame number and time: what
    ``kneeopt show`` animates."""
    fit = res.fit
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["frame", "time_s"] + configuration_columns(res.leg))
    for i, f in enumerate(fit.frames):
        if fit.status[i] == "solved":
            w.writerow([str(int(f) + res.trial.first_frame), f"{res.time_s[i]:.9g}"]
                       + [repr(float(v)) for v in fit.configurations[i]])
    return buf.getvalue()


def measured_markers_csv_text(res: MarkersResult) -> str:
    """The measured markers the fit used, per fitted frame: ``<label>_x_m, _y_m, _z_m`` in the laboratory [m],
    empty where missing."""
    fit = res.fit
    P = res.trial.subset(fit.labels).positions[fit.frames]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["frame", "time_s"] + [f"{m}_{a}_m" for m in fit.labels for a in "xyz"])
    for i, f in enumerate(fit.frames):
        w.writerow([str(int(f) + res.trial.first_frame), f"{res.time_s[i]:.9g}"]
                   + ["" if not np.isfinite(v) else repr(float(v)) for v in P[i].reshape(-1)])
    return buf.getvalue()


MOT_COLUMNS = ("knee_flexion", "knee_adduction", "knee_rotation", "knee_tx", "knee_ty", "knee_tz")


def mot_text(res: MarkersResult) -> str:
    """The knee's six anatomical coordinates per solved frame as an OpenSim motion file (``.mot``):
    angles in degrees (``inDegrees=yes``), translations in metres, against time [s]."""
    m = res.motion
    assert m is not None and m.time is not None
    gs = m.grood_suntay()
    lines = [f"{res.spec.name}", "version=1", f"nRows={len(m)}", f"nColumns={1 + len(MOT_COLUMNS)}", "inDegrees=yes",
             "# knee_flexion, knee_adduction, knee_rotation: Grood-Suntay flexion (+), adduction (+), internal",
             "# rotation (+) of the thigh on the shank in their anatomical frames; knee_tx, knee_ty, knee_tz: the",
             "# thigh origin (knee centre) in the shank frame, anterior, proximal, lateral (+) [m]", "endheader",
             "\t".join(("time",) + MOT_COLUMNS)]
    for i in range(len(m)):
        vals = [f"{np.degrees(gs[i, k]):.10g}" for k in range(3)] + [f"{gs[i, k]:.10g}" for k in range(3, 6)]
        lines.append("\t".join([f"{m.time[i]:.9g}", *vals]))
    return "\n".join(lines) + "\n"


def per_marker_rms(fit: TrialFit) -> dict[str, float]:
    ok = fit.solved
    out = {}
    for j, m in enumerate(fit.labels):
        d = fit.marker_mm[ok, j]
        d = d[np.isfinite(d)]
        out[m] = float(np.sqrt(np.mean(d * d))) if d.size else float("nan")
    return out


def result_json(res: MarkersResult) -> dict[str, Any]:
    fit, cal = res.fit, res.calibration
    ok = fit.solved
    d = fit.marker_mm[ok]
    rms_all = float(np.sqrt(np.nanmean(d * d))) if np.isfinite(d).any() else None
    out: dict[str, Any] = {
        "kind": "markers", "name": res.spec.name, "status": res.status, "method": res.spec.method,
        "trial": str(res.spec.trial), "static": str(res.spec.static), "knee": res.spec.knee,
        "rate_hz": res.trial.rate_hz,
        "frames": {"fitted": int(len(fit.frames)), "solved": int(ok.sum()),
                   "skipped": int(sum(s.startswith("skipped") for s in fit.status)),
                   "first": int(fit.frames[0]) + res.trial.first_frame if len(fit.frames) else None},
        "frames_short_of_markers": [
            {"frame": s.frame + res.trial.first_frame, "segment": s.segment, "visible": list(s.visible),
             "needed": s.needed} for s in fit.shortages],
        "closure_residual_max_mm": float(np.nanmax(fit.closure_mm[ok])) if ok.any() else None,
        "marker_rms_mm": rms_all,
        "marker_rms_per_marker_mm": per_marker_rms(fit),
        "frame_solver": res.spec.frame_solver,
        "iterations_mean": float(fit.iterations[ok].mean()) if ok.any() else None,
        "solve_time_per_frame_s": float(fit.solve_time_s[ok].mean()) if ok.any() else None,
        "frames_per_second": float(ok.sum() / fit.solve_time_s[ok].sum()) if ok.any() else None,
        "build_time_s": fit.build_time_s,
        "calibration": {
            "source": cal.source, "static_frames": [cal.frames[0] + 1, cal.frames[1] + 1],
            "sizes_mm": {k: v * 1e3 for k, v in cal.sizes_m.items()},
            "mesh_scale": cal.scale,
            "static_knee_deg_mm": dict(zip(["alpha_deg", "beta_deg", "gamma_deg", "px_mm", "py_mm", "pz_mm"],
                                           [float(np.degrees(v)) for v in cal.static_knee[:3]]
                                           + [float(v * 1e3) for v in cal.static_knee[3:]])),
            "markers_from_static": list(cal.markers_from_static),
            "knee_scaled": res.knee_scale is not None,
            "knee_scale": res.knee_scale,
            "knee_epicondyle_width_mm": (None if res.spec.knee_epicondyle_width_m is None
                                         else res.spec.knee_epicondyle_width_m * 1e3),
        },
    }
    if fit.whole_trial is not None:
        out["whole_trial"] = fit.whole_trial
    if res.motion is not None:
        gs = res.motion.grood_suntay()
        names = ["alpha_deg", "beta_deg", "gamma_deg", "px_mm", "py_mm", "pz_mm"]
        scale = [np.degrees(1.0)] * 3 + [1e3] * 3
        out["knee_ranges"] = {n: [float(gs[:, k].min() * scale[k]), float(gs[:, k].max() * scale[k])]
                              for k, n in enumerate(names)}
    return out


def write_markers(res: MarkersResult, out_dir: str | Path) -> list[Path]:
    """``result.json``, ``marker_residuals.csv``, ``markers.csv`` (the measured markers), ``configurations.csv``
    (the leg's configuration per solved frame), ``leg.urdf`` and, when any frame is solved, ``motion.csv`` and
    ``knee.mot`` (OpenSim)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = [atomic_write_text(out / "leg.urdf", res.leg_urdf),
             atomic_write_text(out / "marker_residuals.csv", residuals_csv_text(res)),
             atomic_write_text(out / "markers.csv", measured_markers_csv_text(res)),
             atomic_write_text(out / "configurations.csv", configurations_csv_text(res))]
    if res.motion is not None:
        frames = np.asarray(res.motion.meta["frames"]) + res.trial.first_frame
        files.append(res.motion.to_csv(out / "motion.csv", extra_columns={"frame": frames}))
        files.append(atomic_write_text(out / "knee.mot", mot_text(res)))
    else:
        (out / "motion.csv").unlink(missing_ok=True)
        (out / "knee.mot").unlink(missing_ok=True)
    files.append(atomic_write_json(out / "result.json", result_json(res)))
    return files


def summary_lines(res: MarkersResult) -> list[str]:
    j = result_json(res)
    fr = j["frames"]
    scaled = []
    if res.knee_scale is not None and res.spec.knee_epicondyle_width_m is not None:
        scaled.append(f"  knee scaled by {res.knee_scale:.4f} (epicondyle width "
                      f"{res.calibration.sizes_m['epicondyles'] * 1e3:.1f} mm over the mechanism's "
                      f"{res.spec.knee_epicondyle_width_m * 1e3:.1f} mm)")
    lines = [f"status: {res.status}", *res.calibration.lines(), *scaled,
             f"frames: {fr['solved']} solved of {fr['fitted']} fitted, {fr['skipped']} skipped (too few markers)"]
    if j["closure_residual_max_mm"] is not None:
        lines.append(f"closure residual: max {j['closure_residual_max_mm']:.3g} mm")
        lines.append(f"marker RMS: {j['marker_rms_mm']:.2f} mm; {j['frame_solver']}: {j['iterations_mean']:.1f} "
                     "iterations, "
                     f"{j['solve_time_per_frame_s'] * 1e3:.1f} ms a frame ({j['frames_per_second']:.0f} frames/s)")
    if fit_info := res.fit.whole_trial:
        nlps = fit_info["nlps"]
        assert isinstance(nlps, list)
        lines.append(f"whole-trial NLP: smoothness weight {res.spec.smoothness:g} per deg or mm, {len(nlps)} NLP(s) "
                     f"of {', '.join(str(n['samples']) for n in nlps)} frames, "
                     f"{', '.join(str(n['variables']) for n in nlps)} variables")
    if "knee_ranges" in j:
        r = j["knee_ranges"]
        lines.append("knee ranges: " + ", ".join(f"{k} [{v[0]:.1f}, {v[1]:.1f}]" for k, v in r.items()))
    return lines


class MarkersKind(ProblemKind[MarkersSpec]):
    """'markers': a leg with a kneeopt knee fitted to a marker trial, frame by frame."""

    name = "markers"
    progress_unit = "frames"

    def load(self, table: Table, source: Path) -> MarkersSpec:
        return load_markers_table(table, source)

    def run(self, spec: MarkersSpec, out_dir: Path, progress: Callable[[int, int], object] | None = None) -> RunReport:
        res = run_markers(spec, progress=progress)
        files = write_markers(res, out_dir)
        return RunReport(res.status, files, summary_lines(res), res)


register_kind(MarkersKind())
