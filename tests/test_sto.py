"""OpenSim .sto reader: body transforms to a Motion; the header's nRows is checked, the rows are trusted."""

from __future__ import annotations

import numpy as np
import pytest

from kneeopt.errors import DataError, UnknownNameError
from kneeopt.geometry import inverse_pose
from kneeopt.io.sto import StoHeaderWarning, read_sto, read_sto_motion
from kneeopt.motion import Motion

MRI = "jam/dynamic_mri_passive_body_transformations.sto"


def write_sto(path, poses_a, poses_b, n_rows=None):
    cols = ["time"] + [f"{b}_T{i}{j}" for b in ("a", "b") for i in range(1, 5) for j in range(1, 5)]
    lines = [f"nColumns={len(cols)}", f"nRows={len(poses_a) if n_rows is None else n_rows}", "endheader",
             "\t".join(cols)]
    for k, (A, B) in enumerate(zip(poses_a, poses_b)):
        lines.append("\t".join([repr(0.1 * k)] + [repr(float(v)) for v in np.concatenate([A.ravel(), B.ravel()])]))
    path.write_text("\n".join(lines) + "\n")
    return path


def random_poses(rng, n):
    from scipy.spatial.transform import Rotation

    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, :3] = Rotation.random(n, random_state=int(rng.integers(1 << 30))).as_matrix()
    T[:, :3, 3] = rng.normal(scale=0.1, size=(n, 3))
    return T


def test_relative_pose_of_synthetic_file(tmp_path, rng):
    A, B = random_poses(rng, 7), random_poses(rng, 7)
    path = write_sto(tmp_path / "x.sto", A, B)
    m = read_sto_motion(path, "a", "b")
    np.testing.assert_allclose(m.poses, inverse_pose(A) @ B, atol=1e-14)
    np.testing.assert_allclose(m.time, 0.1 * np.arange(7))
    assert (m.fixed_frame, m.moving_frame) == ("a", "b")


def test_wrong_row_count_warns_and_trusts_rows(tmp_path, rng):
    path = write_sto(tmp_path / "x.sto", random_poses(rng, 5), random_poses(rng, 5), n_rows=3)
    with pytest.warns(StoHeaderWarning, match="nRows=3 but the table has 5"):
        tab = read_sto(path)
    assert tab.data.shape[0] == 5


def test_errors_name_file_line_and_body(tmp_path, rng):
    path = write_sto(tmp_path / "x.sto", random_poses(rng, 3), random_poses(rng, 3))
    with pytest.raises(UnknownNameError, match="valid: a, b"):
        read_sto(path).transforms("femur")
    bad = tmp_path / "bad.sto"
    text = path.read_text().splitlines()
    text[5] = text[5].replace(text[5].split("\t")[3], "nan?", 1)
    bad.write_text("\n".join(text))
    with pytest.raises(DataError, match="line 6, column a_T13"):
        read_sto(bad)
    (tmp_path / "nohead.sto").write_text("time\ta\n1\t2\n")
    with pytest.raises(DataError, match="endheader"):
        read_sto(tmp_path / "nohead.sto")


def test_mri_trial(shared_data, tmp_path):
    with pytest.warns(StoHeaderWarning, match="nRows=48 but the table has 60"):
        m = read_sto_motion(shared_data / MRI, "femur_distal_r", "tibia_proximal_r")
    assert len(m) == 60
    # JAM knee: R = Rz(-flexion) Rx(adduction) Ry(rotation)
    flex = -np.degrees(np.arctan2(-m.rotations[:, 0, 1], m.rotations[:, 1, 1]))
    assert 24 < flex[0] < 28 and 44 < flex.max() < 48 and 8 < flex.min() < 11 and 23 < flex[-1] < 27
    assert np.argmax(flex) < np.argmin(flex)  # flexes first, then extends: not a monotonic sweep
    # CSV round trip is exact in the rotations and to 1e-9 mm in the translations
    back = Motion.from_csv(m.to_csv(tmp_path / "mri.csv"))
    np.testing.assert_allclose(back.poses, m.poses, atol=1e-12)
