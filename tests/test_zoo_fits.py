"""Zoo models fitted like the seeds' knees: the estimation kind with each model's own parameter names, against
Walker 1988 and the in-vivo MRI knee (shared data); and the ``sto`` reference of estimation problem files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import kneeopt
from kneeopt.kinds.estimation import load_estimation
from kneeopt.kinds.registry import ProblemFileError
from kneeopt.kinematics.sweep import sweep
from kneeopt.model import load_mechanism

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ["feikes2003_walker1988", "sancisi2017_walker1988", "feikes2003_mri", "sancisi2017_mri"]


def _rms_deg(motion, reference, column: int) -> float:
    return float(np.degrees(np.sqrt(np.mean((motion.grood_suntay()[:, column] - reference.grood_suntay()[:, column]) ** 2))))


@pytest.mark.shared_data
@pytest.mark.parametrize("name", PROBLEMS)
def test_a_zoo_fit_solves_and_its_fitted_file_moves_as_reported(shared_data, tmp_path, name):
    """The fit solves; the written fitted.urdf, swept by the closed-loop solver at the reference's flexion values
    from the fit's first sample configuration, gives the motion the NLP reports (1e-6 deg) and fits the
    reference better than the published knee does (its beta at least twice as well)."""
    report = kneeopt.solve(ROOT / "problems" / f"{name}.toml", tmp_path / "out")
    res = report.result
    assert report.status == "solved"
    spec = res.spec
    alpha = spec.driver_values()
    order = np.argsort(alpha)
    fitted_mech = load_mechanism(tmp_path / "out" / "fitted.urdf")
    fitted = sweep(fitted_mech, "flexion", alpha[order], q_start=res.solution.configurations[order[0]])
    assert fitted.feasible.all() and fitted.residual.max() < 1e-12
    nlp = res.fitted_motion.grood_suntay()[order]
    assert np.abs(np.degrees(fitted.motion.grood_suntay()[:, 1:3] - nlp[:, 1:3])).max() < 1e-6
    initial = sweep(spec.mechanism, "flexion", alpha).motion
    for col in (1, 2):  # beta, gamma: the angles, which no offset absorbs
        assert _rms_deg(res.fitted_motion, spec.reference, col) <= _rms_deg(initial, spec.reference, col) + 1e-9
    assert _rms_deg(res.fitted_motion, spec.reference, 1) < 0.5 * _rms_deg(initial, spec.reference, 1)


@pytest.mark.shared_data
def test_the_fitted_sancisi_knee_swept_from_its_reference_configuration_follows_the_fits_branch(shared_data, tmp_path):
    """What ``kneeopt sweep fitted.urdf`` does for the fitted Sancisi knee: the file's reference configuration (the
    published pose, which the fitted parameters no longer close) is assembled at its own flexion and every value
    is reached from there by continuation, on the fit's branch (docs/zoo.md says so). A Newton step from the
    reference to each value once landed on another branch, gamma differing by degrees."""
    report = kneeopt.solve(ROOT / "problems" / "sancisi2017_walker1988.toml", tmp_path / "out")
    res = report.result
    alpha = res.spec.driver_values()
    own = sweep(load_mechanism(tmp_path / "out" / "fitted.urdf"), "flexion", alpha)
    diff = np.degrees(np.abs(own.motion.grood_suntay()[:, 2] - res.fitted_motion.grood_suntay()[:, 2])).max()
    assert diff < 1e-6 and own.start_assembly == 1


@pytest.mark.shared_data
@pytest.mark.parametrize("name", PROBLEMS)
def test_zoo_problem_files_load_with_the_model_s_own_parameter_names(shared_data, name):
    spec = load_estimation(ROOT / "problems" / f"{name}.toml")
    names = [p.name for p in spec.free]
    assert {"ACL", "PCL", "MCL", "medial_radius", "c_med_x", "acl_t_z"} <= set(names)
    assert len(names) == 29
    if name.endswith("_mri"):
        assert len(spec.reference) == 60 and spec.reference.anatomy is not None
        alpha = np.degrees(spec.reference.grood_suntay()[:, 0])
        assert 5 < alpha.min() < 15 and 40 < alpha.max() < 50


@pytest.mark.shared_data
@pytest.mark.parametrize("edit,key,message", [
    (lambda s: s.replace('femur_body = "femur_distal_r"\n', ""), "reference.femur_body", "missing"),
    (lambda s: s.replace('femur_body = "femur_distal_r"', 'femur_body = "patella"'), "reference.sto", "patella"),
    (lambda s: s.replace('[reference]\n', '[reference]\nmotion = "x.csv"\n'), "reference.motion", "exactly one"),
])
def test_bad_sto_references_name_the_key(shared_data, tmp_path, edit, key, message):
    text = (ROOT / "problems" / "feikes2003_mri.toml").read_text()
    text = text.replace('"../urdf/', f'"{ROOT}/urdf/')
    path = tmp_path / "p.toml"
    path.write_text(edit(text))
    with pytest.raises(ProblemFileError, match=message) as exc:
        load_estimation(path)
    assert f"key '{key}'" in str(exc.value), str(exc.value)
