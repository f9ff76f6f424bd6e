"""Board specs, synthetic rendering and two-board tracking against ground truth, and the track CLI."""

import json

import cv2
import numpy as np
import pytest

from kneeopt.errors import DataError
from kneeopt.geometry import inverse_pose, rotation_angle
from kneeopt.measure.boards import Board
from kneeopt.measure.camera import Camera
from kneeopt.measure.synthetic import BoardView, SyntheticCamera, genie_nano_camera, look_at_pose, vga_camera
from kneeopt.measure.tracking import track
from kneeopt.motion import Motion
from kneeopt.units import DEG, MM

THIGH = "chess:9x6:10mm"
SHANK = "chess:7x4:10mm"


@pytest.mark.parametrize(
    "spec, match",
    [
        ("chess:9x6", "too few fields"),
        ("chessboard:9x6:10mm", "valid: chess, charuco"),
        ("chess:9by6:10mm", "COLSxROWS"),
        ("chess:9x6:-1mm", "not a length"),
        ("charuco:5x7:10mm:12mm", "smaller than the square"),
        ("charuco:5x7:10mm:7mm:9X9_1", "unknown ArUco dictionary"),
        ("charuco:5x7:10mm:7mm:4X4_50:40", "needs marker ids"),
    ],
)
def test_board_spec_errors(spec, match):
    with pytest.raises(DataError, match=match):
        Board.parse(spec)


def test_board_spec_units():
    b = Board.parse("chess:9x6:1.5cm")
    assert b.square == pytest.approx(0.015) and b.inner_size == (9, 6)
    c = Board.parse("charuco:7x5:10mm:7mm:4X4_50:17")
    assert c.inner_size == (6, 4) and c.first_id == 17 and c.object_points().shape == (24, 3)


def _scene(rng, k):
    Ta = look_at_pose([-0.11 + 0.01 * rng.normal(), -0.05, 0.65], tilt_deg=(10 * rng.normal(), 20 + 10 * rng.normal(), 5 * rng.normal()))
    Tb = look_at_pose([0.08 + 0.01 * rng.normal(), 0.05, 0.65 + 0.02 * rng.normal()],
                      tilt_deg=(10 * rng.normal(), -20 + 10 * rng.normal(), 90 + 20 * rng.normal()))
    return Ta, Tb


def test_tracking_matches_truth_at_65cm(rng):
    cam = genie_nano_camera()
    sc = SyntheticCamera(cam)
    thigh, shank = Board.parse(THIGH), Board.parse(SHANK)
    truth, images = [], []
    for k in range(6):
        Ta, Tb = _scene(rng, k)
        truth.append(inverse_pose(Ta) @ Tb)
        images.append(sc.render([BoardView(thigh, Ta), BoardView(shank, Tb)], noise=1.0, blur_px=1.2, rng=rng))
    res = track(images, cam, thigh, shank)
    assert not res.failures and len(res.motion) == 6
    for T, Tt in zip(res.motion.poses, truth):
        assert np.linalg.norm(T[:3, 3] - Tt[:3, 3]) < 0.1 * MM
        assert rotation_angle(Tt[:3, :3].T @ T[:3, :3]) < 0.05 * DEG
    assert max(f.rms_thigh_px for f in res.frames) < 0.1


def test_charuco_pair_at_65cm(rng):
    # ChArUco boards of the same 10 mm squares have fewer corners and a smaller refinement window
    # (the markers must stay out of it) than chessboards: measured about 0.2 mm and 0.07 deg here
    cam = genie_nano_camera()
    sc = SyntheticCamera(cam)
    thigh = Board.parse("charuco:10x7:10mm:7mm:4X4_50:0")
    shank = Board.parse("charuco:6x5:10mm:7mm:4X4_50:35")
    for k in range(3):
        Ta, Tb = _scene(rng, k)
        img = sc.render([BoardView(thigh, Ta), BoardView(shank, Tb)], noise=1.0, blur_px=1.2, rng=rng)
        res = track([img], cam, thigh, shank)
        assert res.motion is not None, res.frames[0].reason
        Tt = inverse_pose(Ta) @ Tb
        T = res.motion.poses[0]
        assert np.linalg.norm(T[:3, 3] - Tt[:3, 3]) < 0.5 * MM
        assert rotation_angle(Tt[:3, :3].T @ T[:3, :3]) < 0.15 * DEG


def test_failed_frames_are_listed(rng):
    cam = vga_camera()
    sc = SyntheticCamera(cam, supersample=2)
    thigh, shank = Board.parse("chess:9x6:15mm"), Board.parse("chess:7x4:15mm")
    Ta = look_at_pose([-0.1, 0.0, 0.6])
    Tb = look_at_pose([0.1, 0.0, 0.6], tilt_deg=(0, 0, 90))
    both = sc.render([BoardView(thigh, Ta), BoardView(shank, Tb)])
    only_thigh = sc.render([BoardView(thigh, Ta)])
    res = track([both, only_thigh, np.zeros((100, 100), np.uint8)], cam, thigh, shank)
    assert [f.ok for f in res.frames] == [True, False, False]
    assert res.frames[1].reason == "shank board not found"
    assert "image size" in res.frames[2].reason
    assert len(res.motion) == 1


def test_ambiguous_boards_are_rejected():
    cam = vga_camera()
    with pytest.raises(DataError, match="cannot be told apart"):
        track([], cam, Board.parse(THIGH), Board.parse("chess:9x6:5mm"))
    with pytest.raises(DataError, match="symmetric"):
        track([], cam, Board.parse("chess:7x7:10mm"), Board.parse(SHANK))
    with pytest.raises(DataError, match="share marker ids"):
        track([], cam, Board.parse("charuco:7x5:20mm:14mm"), Board.parse("charuco:5x5:20mm:14mm:4X4_50:3"))


def test_track_cli(tmp_path, rng, monkeypatch, capsys):
    import kneeopt.cli as c

    cam = vga_camera()
    cam.to_json(tmp_path / "camera.json")
    sc = SyntheticCamera(cam, supersample=2)
    thigh, shank = Board.parse("chess:9x6:15mm"), Board.parse("chess:7x4:15mm")
    frames = tmp_path / "frames"
    frames.mkdir()
    for k in range(4):
        Ta = look_at_pose([-0.2, -0.05, 0.6])
        Tb = look_at_pose([0.14, -0.05 + 0.005 * k, 0.6], tilt_deg=(0, 0, 90 + 3 * k))
        cv2.imwrite(str(frames / f"f{k}.png"), sc.render([BoardView(thigh, Ta), BoardView(shank, Tb)], 1.0, 0.8, rng))
    (frames / "f9.png").write_bytes(b"garbage")
    out = tmp_path / "out"
    rc = c.main(["track", str(frames), "--camera", str(tmp_path / "camera.json"), "--thigh", thigh.spec,
                 "--shank", shank.spec, "--out", str(out), "--fps", "10"])
    assert rc == 0
    m = Motion.from_csv(out / "motion.csv")
    assert len(m) == 4 and m.time is not None
    rep = json.loads((out / "tracking.json").read_text())
    assert rep["failed"][0]["image"] == "f9.png" and "cannot read image" in rep["failed"][0]["reason"]
    assert "rms_shank_px" in (out / "motion.csv").read_text()
    # errors: bad board spec, camera file with a missing key, empty folder
    capsys.readouterr()
    assert c.main(["track", str(frames), "--camera", str(tmp_path / "camera.json"), "--thigh", "chess:9x6",
                   "--shank", shank.spec, "--out", str(out)]) == 1
    assert "board spec" in capsys.readouterr().err
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"camera_matrix": np.eye(3).tolist(), "dist_coeffs": [0] * 5}))
    assert c.main(["track", str(frames), "--camera", str(bad), "--thigh", thigh.spec, "--shank", shank.spec,
                   "--out", str(out)]) == 1
    assert "lacks key(s) image_size" in capsys.readouterr().err
    (tmp_path / "none").mkdir()
    assert c.main(["track", str(tmp_path / "none"), "--camera", str(tmp_path / "camera.json"), "--thigh", thigh.spec,
                   "--shank", shank.spec, "--out", str(out)]) == 1
    assert "holds no images" in capsys.readouterr().err
    assert isinstance(Camera.from_json(tmp_path / "camera.json"), Camera)
