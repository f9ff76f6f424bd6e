"""The shipped problem files run end to end with ``kneeopt solve``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from kneeopt.cli import main
from kneeopt.kinds.knee4dof.synthetic import synthetic_workspace
from kneeopt.motion import Motion

ROOT = Path(__file__).resolve().parents[1]


def test_shipped_synthetic_workspace_is_the_generated_one():
    shipped = Motion.from_csv(ROOT / "data" / "arredondo2019_synthetic_workspace.csv")
    np.testing.assert_allclose(shipped.poses, synthetic_workspace().workspace.poses, atol=1e-11)


def test_synthetic_problem_comes_back_exactly(tmp_path):
    assert main(["solve", str(ROOT / "problems" / "arredondo2019_synthetic.toml"), "--out", str(tmp_path)]) == 0
    r = json.loads((tmp_path / "result.json").read_text())
    for m in ("sequential", "nlp"):
        e = r["pose_error"][m]
        assert e["max_angle_deg"] < 1e-9 and e["max_distance_mm"] < 1e-9
    for lig, v in r["ligaments"].items():
        assert v["rms_after_mm"] < 1e-6, lig
        assert v["rms_before_mm"] > 1.0
    for f in ("closest_poses.csv", "ligament_lengths.csv", "reached_motion.csv", "pose_error.png", "adjustment.png"):
        assert (tmp_path / f).stat().st_size > 0


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_mri_problem_end_to_end(shared_data, tmp_path):
    assert main(["solve", str(ROOT / "problems" / "arredondo2019_mri.toml"), "--out", str(tmp_path)]) == 0
    r = json.loads((tmp_path / "result.json").read_text())
    assert r["samples"] == 60
    assert r["pose_error"]["nlp"]["worse_than_sequential_at"] == []
    assert r["pose_error"]["nlp"]["nlp_metric_total"] < r["pose_error"]["sequential"]["nlp_metric_total"]
    for lig, v in r["ligaments"].items():
        assert v["rms_after_mm"] < v["rms_before_mm"], lig
    rows = np.genfromtxt(tmp_path / "closest_poses.csv", delimiter=",", names=True)
    assert np.all(rows["nlp_nlp_metric"] <= rows["sequential_nlp_metric"] * (1 + 1e-9) + 1e-12)
