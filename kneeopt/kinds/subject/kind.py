"""The 'subject' problem kind: her own knee from her anatomy, predicted against her MRI, checked by her
cartilage and ligaments (docs/subject.md)."""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np

from ...geometry import Anatomy
from ...motion import Motion
from ..registry import ProblemKind, Progress, RunReport, Table, register_kind
from .run import COORDINATES, SubjectResult, run_subject
from .spec import SubjectSpec, load_subject_table


def _csv(header: list[str], rows: list[list[object]]) -> str:
    out = io.StringIO()
    out.write(",".join(header) + "\n")
    for r in rows:
        out.write(",".join(format(v, ".10g") if isinstance(v, float) else str(v) for v in r) + "\n")
    return out.getvalue()


def _fits_csv(res: SubjectResult) -> str:
    rows: list[list[object]] = []
    for size, fits in sorted(res.anatomical.fits_by_size.items()):
        for f in fits:
            rows.append([size * 1e3, f.compartment, *(f.centre * 1e3), f.radius * 1e3, f.sphere_rms * 1e3, f.n_femur,
                         *(f.plane_point * 1e3), *f.normal, f.plane_rms * 1e3, f.n_tibia])
    return _csv(["contact_distance_mm", "compartment", "centre_x_mm", "centre_y_mm", "centre_z_mm", "radius_mm",
                 "sphere_rms_mm", "femur_vertices", "plane_x_mm", "plane_y_mm", "plane_z_mm", "normal_x", "normal_y",
                 "normal_z", "plane_rms_mm", "tibia_vertices"], rows)


def _fibres_csv(res: SubjectResult) -> str:
    rows: list[list[object]] = [[f.ligament, *(f.femur_point * 1e3), *(f.tibia_point * 1e3),
                                 float(f.lengths.mean() * 1e3), f.length_change * 1e3, f.candidates]
                                for f in res.anatomical.fibres]
    return _csv(["ligament", "femur_x_mm", "femur_y_mm", "femur_z_mm", "tibia_x_mm", "tibia_y_mm", "tibia_z_mm",
                 "mean_length_mm", "length_change_mm", "candidate_pairs"], rows)


def _prediction_csv(res: SubjectResult) -> str:
    p = res.prediction
    rows: list[list[object]] = [[float(p.flexion_deg[i]), *map(float, p.measured[i]), *map(float, p.predicted[i])]
                                for i in range(len(p.flexion_deg))]
    return _csv(["flexion_deg", *(f"mri_{c}" for c in COORDINATES), *(f"anatomical_{c}" for c in COORDINATES)], rows)


def _cartilage_csv(res: SubjectResult) -> str:
    c = res.cartilage
    rows: list[list[object]] = [[float(c.flexion_deg[i]), *map(float, c.distance_mm[i]),
                                 float(c.contact_mm[i, 0, 0]), float(c.contact_mm[i, 0, 2]),
                                 float(c.contact_mm[i, 1, 0]), float(c.contact_mm[i, 1, 2])]
                                for i in range(len(c.flexion_deg))]
    return _csv(["flexion_deg", "medial_distance_mm", "lateral_distance_mm", "medial_contact_x_mm",
                 "medial_contact_z_mm", "lateral_contact_x_mm", "lateral_contact_z_mm"], rows)


def _ligaments_csv(res: SubjectResult) -> str:
    lg = res.ligaments
    rows: list[list[object]] = [["mechanism", float(lg.flexion_deg[i]), *map(float, lg.strain[i])]
                                for i in range(len(lg.flexion_deg))]
    rows += [["mri", float(lg.mri_flexion_deg[i]), *map(float, lg.mri_strain[i])]
             for i in range(len(lg.mri_flexion_deg))]
    return _csv(["motion", "flexion_deg", *lg.bundles], rows)


def result_json(res: SubjectResult) -> dict[str, object]:
    a, p, c, lg = res.anatomical, res.prediction, res.cartilage, res.ligaments
    iso = [n for k, n in enumerate(lg.bundles) if np.ptp(lg.mri_strain[:, k]) < 0.02]
    slack_mri = [n for k, n in enumerate(lg.bundles) if (lg.mri_strain[:, k] < 0).all()]
    return {
        "kind": "subject", "name": res.spec.name, "status": res.status,
        "mechanism_anatomical": f"{res.spec.name}_anatomical.urdf",
        "reference_mri_frame": a.reference_frame,
        "contacts": [{"compartment": x.fit.compartment, "centre_mm": (x.fit.centre * 1e3).tolist(),
                      "radius_mm": x.fit.radius * 1e3, "sphere_rms_mm": x.fit.sphere_rms * 1e3,
                      "normal": x.fit.normal.tolist(), "plane_rms_mm": x.fit.plane_rms * 1e3,
                      "plane_shift_mm": x.shift * 1e3} for x in a.contacts],
        "fibres": [{"ligament": f.ligament, "length_change_mri_mm": f.length_change * 1e3,
                    "mean_length_mm": float(f.lengths.mean() * 1e3)} for f in a.fibres],
        "prediction": {"rms": p.rms, "max": p.max, "feasible_flexion_deg": p.interval_deg,
                       "mri_frames_unsolved": p.unsolved},
        "cartilage": {"max_penetration_mm": {k: float(-np.nanmin(c.distance_mm[:, j]))
                                             for j, k in enumerate(("medial", "lateral"))},
                      "mri_max_penetration_mm": {k: float(-np.nanmin(c.mri_distance_mm[:, j]))
                                                 for j, k in enumerate(("medial", "lateral"))},
                      "feasible_flexion_deg": c.interval_deg, "query_ms_per_pose": c.query_ms,
                      "coal_ms_per_pose": c.coal_ms, "largest_difference_from_coal_mm": c.coal_difference_mm},
        "ligaments": {"bundles": len(lg.bundles), "isometric_over_mri (strain range < 0.02)": iso,
                      "slack_over_mri": slack_mri, "wrapping": "not modelled (straight lines)"},
        "calibration": _calibration_json(res),
        "timings_s": res.timings_s,
    }


def _calibration_json(res: SubjectResult) -> dict[str, object]:
    c = res.calibration
    moved = {n: c.parameters_mm[n] - c.anatomical_mm[n] for n in c.parameters_mm}
    return {"mechanism_calibrated": f"{res.spec.name}_calibrated.urdf", "status": c.status, "bound_mm": c.bound_mm,
            "rms_all_frames": c.rms_all, "parameters_mm": c.parameters_mm, "anatomical_mm": c.anatomical_mm,
            "moved_mm": moved, "largest_move_mm": max((abs(v) for v in moved.values()), default=0.0),
            "at_bound": c.at_bound,
            "held_out": [{"fit": f.fit, "test": f.test, "fit_frames": len(f.fit_frames),
                          "test_frames": len(f.test_frames), "status": f.status, "fit_rms": f.fit_rms,
                          "test_rms": f.test_rms, "test_max": f.test_max,
                          "anatomical_test_rms": f.anatomical_test_rms} for f in c.folds],
            "ipopt_time_s": c.solve_time_s}


def write_subject(res: SubjectResult, out_dir: str | os.PathLike[str]) -> list[Path]:
    from ...files import atomic_write_json, atomic_write_text

    out = Path(out_dir)
    return [atomic_write_json(out / "result.json", result_json(res)),
            atomic_write_text(out / f"{res.spec.name}_anatomical.urdf", res.anatomical.urdf),
            atomic_write_text(out / f"{res.spec.name}_calibrated.urdf", res.calibration.urdf),
            atomic_write_text(out / "fits.csv", _fits_csv(res)),
            atomic_write_text(out / "fibres.csv", _fibres_csv(res)),
            atomic_write_text(out / "prediction.csv", _prediction_csv(res)),
            atomic_write_text(out / "cartilage.csv", _cartilage_csv(res)),
            atomic_write_text(out / "ligaments.csv", _ligaments_csv(res)),
            mri_motion(res).to_csv(out / "mri_motion.csv")]


def mri_motion(res: SubjectResult) -> Motion:
    """Her MRI as a motion of the femur in the tibia frame with its flexion as the driver: `kneeopt show
    NAME_anatomical.urdf --motion mri_motion.csv` solves the mechanism at each frame's flexion and draws the MRI's
    pose beside it as a ghost."""
    spec = res.spec
    poses = res.mri_poses
    return Motion(poses, driver=np.radians(res.prediction.flexion_deg), driver_name="flexion", driver_unit="rad",
                  fixed_frame=spec.tibia, moving_frame=spec.femur, anatomy=Anatomy(spec.femur, spec.tibia, spec.side))


def summary_lines(res: SubjectResult) -> list[str]:
    a, p, c = res.anatomical, res.prediction, res.cartilage
    lines = [f"status: {res.status}"]
    for x in a.contacts:
        f = x.fit
        lines.append(f"{f.compartment} condyle: sphere centre ({', '.join(f'{v:.2f}' for v in f.centre * 1e3)}) mm, "
                     f"radius {f.radius * 1e3:.2f} mm, rms {f.sphere_rms * 1e3:.3f} mm; plateau plane rms "
                     f"{f.plane_rms * 1e3:.3f} mm, moved {x.shift * 1e3:.3f} mm to touch at the reference")
    for fb in a.fibres:
        lines.append(f"{fb.ligament} fibre: length {fb.lengths.mean() * 1e3:.2f} mm, changes "
                     f"{fb.length_change * 1e3:.3f} mm over the MRI ({fb.candidates} candidate pairs)")
    for model in ("anatomical", "hinge", "quadratic"):
        r = p.rms[model]
        lines.append(f"{model:>10} vs MRI rms: adduction {r['adduction_deg']:.3f} deg, rotation {r['rotation_deg']:.3f} "
                     f"deg, px {r['px_mm']:.3f} mm, py {r['py_mm']:.3f} mm, pz {r['pz_mm']:.3f} mm")
    cal = res.calibration
    for fold in cal.folds:
        r, a0 = fold.test_rms, fold.anatomical_test_rms
        lines.append(f"calibrated on {fold.fit} ({len(fold.fit_frames)} frames), on {fold.test} "
                     f"({len(fold.test_frames)}): rms "
                     + ", ".join(f"{k.split('_')[0]} {r[k]:.3f}" for k in COORDINATES)
                     + " (anatomical " + ", ".join(f"{a0[k]:.3f}" for k in COORDINATES) + ") deg/mm")
    moved = max((abs(cal.parameters_mm[n] - cal.anatomical_mm[n]) for n in cal.parameters_mm), default=0.0)
    lines.append("calibrated on all frames: rms " + ", ".join(f"{k.split('_')[0]} {cal.rms_all[k]:.3f}" for k in COORDINATES)
                 + f" deg/mm; geometry moved up to {moved:.3f} mm (bound {cal.bound_mm:g} mm; {len(cal.at_bound)} "
                 f"parameter(s) at the bound)")
    lines.append(f"mechanism's flexion interval(s): {p.interval_deg} deg; cartilage check over "
                 f"{c.flexion_deg.min() if len(c.flexion_deg) else float('nan'):.0f}.."
                 f"{c.flexion_deg.max() if len(c.flexion_deg) else float('nan'):.0f} deg")
    lines.append(f"max penetration: medial {-np.nanmin(c.distance_mm[:, 0]):.3f} mm, lateral "
                 f"{-np.nanmin(c.distance_mm[:, 1]):.3f} mm (MRI: {-np.nanmin(c.mri_distance_mm[:, 0]):.3f}, "
                 f"{-np.nanmin(c.mri_distance_mm[:, 1]):.3f} mm); query {c.query_ms:.2f} ms/pose (coal's mesh "
                 f"distance {c.coal_ms:.2f} ms/pose, largest difference {c.coal_difference_mm:.4f} mm)")
    lines.append(f"anatomy to mechanism {a.build_time_s:.2f} s")
    return lines


class SubjectKind(ProblemKind[SubjectSpec]):
    """'subject': one person's knee built from her cartilage and ligaments, checked against her MRI."""

    name = "subject"
    progress_unit = "stages"

    def load(self, table: Table, source: Path) -> SubjectSpec:
        return load_subject_table(table, source)

    def run(self, spec: SubjectSpec, out_dir: Path, progress: Progress | None = None) -> RunReport:
        res = run_subject(spec, progress)
        return RunReport(res.status, write_subject(res, out_dir), summary_lines(res), res)


register_kind(SubjectKind())
