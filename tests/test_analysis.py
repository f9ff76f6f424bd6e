"""Motion-task analyses MT1-MT3 on synthetic motions with known parameters, and the CLI."""

import json

import numpy as np
import pytest

from kneeopt.analysis import analyze, analyze_mt1, analyze_mt2, analyze_mt3
from kneeopt.analysis.synthetic_motions import mt1_motion, mt2_motion, mt3_motion
from kneeopt.errors import DataError
from kneeopt.geometry import matrix_from_axis_angle
from kneeopt.units import DEG, MM


@pytest.fixture
def cli(monkeypatch):
    import kneeopt.cli as c

    return c.main


def test_mt1_recovers_sliding_and_radius():
    m = mt1_motion(radius=0.040, sliding=0.0027, R_plane=matrix_from_axis_angle([1, 2, 3], 0.7), origin=[0.1, 0.2, 0.3])
    r = analyze_mt1(m)
    assert abs(r.center_distance - 0.0027) < 1e-9
    assert abs(r.joint.radius - 0.040) < 1e-9
    assert r.plane.rms < 1e-12
    assert (r.phase == 1).sum() in (20, 21) and (r.phase > 0).sum() in (50, 51)  # 1-deg samples, 0..50 deg
    # the literal sequential procedure is biased on a two-arc path; with the true radius it is exact
    assert abs(r.sequential_distance - 0.0027) > 1e-4
    assert abs(analyze_mt1(m, radius=0.040).center_distance - 0.0027) < 1e-9


def test_mt1_no_sliding_gives_zero():
    assert analyze_mt1(mt1_motion(sliding=0.0)).center_distance < 1e-9


def test_mt2_recovers_rotation_range():
    r = analyze_mt2(mt2_motion(external=14.7 * DEG, internal=13.2 * DEG), internal_axis="y")
    assert abs(r.external - 14.7 * DEG) < 1e-9 and abs(r.internal - 13.2 * DEG) < 1e-9
    assert abs(r.complete - 27.9 * DEG) < 1e-9
    assert r.off_axis_max < 1e-9
    np.testing.assert_allclose(r.axis, [0, 1, 0], atol=1e-9)
    swapped = analyze_mt2(mt2_motion(external=14.7 * DEG, internal=13.2 * DEG), internal_axis="-y")
    assert abs(swapped.internal - 14.7 * DEG) < 1e-9


def test_mt3_recovers_sphere_and_centre():
    c = np.array([0.111, 0.036, -0.028])
    x0 = np.array([0.03, -0.10, 0.02])
    r = analyze_mt3(mt3_motion(centre=c, x0=x0, coupling=0.2))
    assert np.abs(r.sphere.center - c).max() < 1e-9 and abs(r.sphere.radius - np.linalg.norm(x0)) < 1e-9
    assert np.abs(r.sphere.residuals).max() < 1e-9
    # every screw axis of a spherical motion passes through the centre
    assert np.abs(r.centre_of_axes.point - c).max() < 1e-9 and r.centre_of_axes.g < 1e-9
    # the axis is tilted from the flexion axis by the coupling: |s . n| ~ 1 / sqrt(1 + k^2)
    assert np.nanmean(r.projection) == pytest.approx(1 / np.sqrt(1 + 0.2**2), abs=5e-3)


def test_mt3_pure_flexion_projects_to_one():
    r = analyze_mt3(mt3_motion(coupling=0.0))
    assert np.nanmin(r.projection) > 1 - 1e-9


def test_unknown_task_and_short_motion():
    with pytest.raises(DataError, match="valid: mt1, mt2, mt3"):
        analyze(mt3_motion(), "mt4")
    with pytest.raises(DataError, match="at least"):
        analyze_mt3(mt3_motion().subset([0, 1]))


@pytest.mark.parametrize("task", ["mt1", "mt2", "mt3"])
def test_analyze_cli_writes_json_and_figures(tmp_path, cli, task):
    m = {"mt1": mt1_motion(), "mt2": mt2_motion(), "mt3": mt3_motion()}[task]
    m.to_csv(tmp_path / "motion.csv")
    out = tmp_path / "out"
    assert cli(["analyze", str(tmp_path / "motion.csv"), "--task", task, "--out", str(out)]) == 0
    data = json.loads((out / "analysis.json").read_text())
    assert data["task"] == task
    assert list(out.glob("*.png"))
    if task == "mt1":
        assert data["center_distance_mm"] == pytest.approx(2.5, abs=1e-6)
    if task == "mt3":
        assert data["sphere"]["radius_mm"] == pytest.approx(np.linalg.norm([30, -100, 20]), abs=1e-6)
    assert MM == 1e-3


def test_analyze_cli_missing_file(tmp_path, cli, capsys):
    assert cli(["analyze", str(tmp_path / "nope.csv"), "--task", "mt1", "--out", str(tmp_path)]) == 1
    assert "cannot read motion file" in capsys.readouterr().err
