"""The 'subject' kind on the real data: her knee from her cartilage and ligaments, against her MRI.

One run of ``problems/jam_lenhart2015_subject.toml`` (about a minute) is shared by the tests."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import kneeopt
from kneeopt.kinematics.solver import ClosedLoopSolver

ROOT = Path(__file__).resolve().parents[1]
PROBLEM = ROOT / "problems" / "jam_lenhart2015_subject.toml"


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    from conftest import shared_data_dir

    d = shared_data_dir()
    if not (d / "jam_geometry").is_dir():
        msg = f"real data folder {d} (jam_geometry/) not found (set KNEEOPT_SHARED_DATA)"
        if os.environ.get("KNEEOPT_REQUIRE_SHARED_DATA") == "1":
            pytest.fail(msg)
        pytest.skip(msg)
    out = tmp_path_factory.mktemp("subject")
    with pytest.warns(UserWarning, match="nRows"):
        report = kneeopt.solve(PROBLEM, out)
    return report, out, json.loads((out / "result.json").read_text())


pytestmark = pytest.mark.shared_data


def test_the_run_writes_both_mechanisms_tables_and_figures(run):
    report, out, result = run
    assert report.status == "solved", report.status
    for name in ("jam_lenhart2015_subject_anatomical.urdf", "jam_lenhart2015_subject_calibrated.urdf", "fits.csv",
                 "fibres.csv", "prediction.csv", "cartilage.csv", "ligaments.csv", "prediction.png",
                 "cartilage.png", "ligaments.png"):
        assert (out / name).is_file(), name


def test_the_anatomical_mechanism_closes_at_her_measured_reference_pose_in_her_bone_frames(run):
    report, out, result = run
    mech = kneeopt.load(out / "jam_lenhart2015_subject_anatomical.urdf")
    assert mech.anatomy.femur == "femur_distal_r" and mech.anatomy.side == "right"
    q = pin.neutral(mech.model)
    assert np.abs(ClosedLoopSolver(mech).closure_residual(q)).max() < 1e-12  # [m]
    p = report.result.prediction
    i = result["reference_mri_frame"]
    # in the meshes' own frames: the mechanism's pose at the reference frame's flexion is the MRI's pose there
    assert np.allclose(p.predicted[i], p.measured[i], atol=1e-6)  # deg, mm


def test_fits_and_fibres_are_anatomical(run):
    _, _, result = run
    for c in result["contacts"]:
        assert 15 < c["radius_mm"] < 45 and c["sphere_rms_mm"] < 1.0 and c["plane_rms_mm"] < 1.0
        assert abs(c["plane_shift_mm"]) < 2.0  # the fitted surfaces nearly touch in the measured pose
        assert c["normal"][1] > 0.9  # the plateau faces the femur (proximal)
    medial, lateral = (c["centre_mm"][2] for c in result["contacts"])
    assert medial < 0 < lateral  # z lateral in her right knee's frames
    for f in result["fibres"]:
        assert f["length_change_mri_mm"] < 2.0, f  # nearly isometric over the MRI


def test_the_quadratic_floor_is_below_the_hinge_and_the_calibration_within_its_bound(run):
    report, _, result = run
    rms = result["prediction"]["rms"]
    for k in rms["hinge"]:
        assert rms["quadratic"][k] <= rms["hinge"][k] + 1e-12  # a constant is a quadratic
    cal = result["calibration"]
    assert cal["status"] == "solved"
    assert cal["largest_move_mm"] <= cal["bound_mm"] + 1e-6
    # fitted to all 60 frames, the calibrated knee is at least as close as the anatomical one overall
    norm = {k: np.ptp(report.result.prediction.measured[:, j]) for j, k in enumerate(rms["hinge"])}
    cost = lambda r: sum((r[k] / norm[k]) ** 2 for k in norm)  # noqa: E731
    assert cost(cal["rms_all_frames"]) < cost(rms["anatomical"])
    assert [f["fit"] for f in cal["held_out"]] == ["flexing", "extending"]
    assert all(f["fit_frames"] + f["test_frames"] == 60 for f in cal["held_out"])


def test_cartilage_along_the_motion_agrees_with_coal_and_the_mri_frames_check(run):
    _, _, result = run
    c = result["cartilage"]
    assert c["largest_difference_from_coal_mm"] < 0.05
    assert -0.40 < c["mri_max_penetration_mm"]["medial"] < -0.25  # a 0.3 mm gap medially at every MRI frame
    assert 0.75 < c["mri_max_penetration_mm"]["lateral"] < 0.85
    assert c["max_penetration_mm"]["lateral"] < 1.5  # the mechanism does not drive one bone into the other


def test_the_shipped_calibrated_knee_is_what_the_run_writes(run):
    """urdf/lenhart2015_subject_calibrated.urdf (her walk's knee) holds the run's calibrated numbers."""
    _, out, _ = run
    shipped = kneeopt.load(ROOT / "urdf" / "lenhart2015_subject_calibrated.urdf")
    written = kneeopt.load(out / "jam_lenhart2015_subject_calibrated.urdf")
    assert shipped.parameter_names == written.parameter_names
    assert np.abs(shipped.parameter_vector() - written.parameter_vector()).max() < 1e-6  # [m, rad]


def test_her_walk_through_her_own_knee(shared_data, tmp_path):
    """MKO of her overground walk with her calibrated knee: every frame solved, closed, and as close to the
    markers as the hinge (docs/subject.md: 10.08 against 10.12 mm)."""
    report = kneeopt.solve(ROOT / "problems" / "jam_lenhart2015_overground_subject.toml", tmp_path / "walk")
    fit = report.result.fit
    assert report.status == "solved"
    assert int(fit.solved.sum()) == 515
    assert np.nanmax(fit.closure_mm[fit.solved]) < 1e-7  # mm
    d = fit.marker_mm[fit.solved]
    assert np.sqrt(np.nanmean(d * d)) < 11.0  # mm
