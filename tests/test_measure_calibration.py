"""Calibration on OpenCV's real sample images, against OpenCV's published result, and its errors."""

import json

import numpy as np
import pytest

from kneeopt.errors import DataError
from kneeopt.measure.boards import Board
from kneeopt.measure.calibration import calibrate
from kneeopt.measure.camera import Camera

# Reference: OpenCV's own regression test for these 13 images (left01..left14 without 10, 9x6, square 1,
# cornerSubPix half window 5, cv2.calibrateCamera with flags 0):
# opencv/opencv, modules/python/test/test_calibration.py. It asserts |rms - 0.196334638034| < 0.01,
# an L1 distance of the camera matrices below 10 px, and (current version) of the distortion vectors below
# 0.001. That last tolerance fails with OpenCV 5.1 even when running OpenCV's own script (L1 about 0.006):
# k2 and k3 are strongly correlated, so we check the distortion *field* in pixels over the image instead.
REF_RMS = 0.196334638034
REF_K = np.array([[532.80992189, 0.0, 342.4952186], [0.0, 532.93346422, 233.8879292], [0.0, 0.0, 1.0]])
REF_DIST = np.array([-2.81325576e-01, 2.91130406e-02, 1.21234330e-03, -1.40825372e-04, 1.54865844e-01])


@pytest.fixture
def left_images(shared_data):
    names = sorted((shared_data / "opencv_chessboard").glob("left*.jpg"))
    assert len(names) == 13
    return names


def test_calibration_matches_opencv_published_result(left_images):
    res = calibrate(left_images, Board.parse("chess:9x6:1mm"), subpix_window=5)
    cam = res.camera
    assert len(res.used) == 13 and not res.skipped
    assert abs(cam.rms_px - REF_RMS) < 0.01
    assert np.abs(cam.camera_matrix - REF_K).sum() < 10.0
    assert np.abs(cam.camera_matrix - REF_K).max() < 1.0
    # distortion field: the same normalised rays land within 0.1 px under both models
    rays = np.stack(np.meshgrid(np.linspace(-0.55, 0.55, 12), np.linspace(-0.42, 0.42, 9)), -1).reshape(-1, 2)
    pts = np.column_stack([rays, np.ones(len(rays))])
    ref = Camera(REF_K, REF_DIST, (640, 480))
    mine = Camera(REF_K, cam.dist_coeffs, (640, 480))
    assert np.abs(mine.project(pts) - ref.project(pts)).max() < 0.1
    assert np.abs(cam.dist_coeffs - REF_DIST).sum() < 0.05
    assert len(cam.per_image) == 13
    # overall RMS is the pooled per-image RMS (all images have 54 corners)
    assert np.sqrt(np.mean(res.per_image_rms_px**2)) == pytest.approx(cam.rms_px, rel=1e-4)


def test_calibrate_cli_writes_camera_and_figure(left_images, tmp_path, monkeypatch):
    import kneeopt.cli as c

    bad = tmp_path / "broken.jpg"
    bad.write_bytes(b"not an image")
    blank = tmp_path / "blank.png"
    import cv2

    cv2.imwrite(str(blank), np.full((480, 640), 128, np.uint8))
    args = ["calibrate", *map(str, left_images[:5]), str(bad), str(blank), "--board", "9x6", "--square-mm", "1",
            "--out", str(tmp_path / "out")]
    assert c.main(args) == 0
    data = json.loads((tmp_path / "out" / "camera.json").read_text())
    for key in ("camera_matrix", "dist_coeffs", "rms_px", "image_size", "per_image"):
        assert key in data
    assert len(data["dist_coeffs"]) == 5 and data["image_size"] == [640, 480]
    assert {s["image"] for s in data["skipped"]} == {"broken.jpg", "blank.png"}
    assert (tmp_path / "out" / "calibration_errors.png").stat().st_size > 1000
    cam = Camera.from_json(tmp_path / "out" / "camera.json")
    assert cam.image_size == (640, 480)


def test_too_few_views_and_bad_board(left_images, tmp_path, monkeypatch, capsys):
    with pytest.raises(DataError, match="need at least 3"):
        calibrate(left_images[:2], Board.parse("chess:9x6:1mm"))
    import kneeopt.cli as c

    rc = c.main(["calibrate", *map(str, left_images[:4]), "--board", "7x7", "--square-mm", "1", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert rc == 1 and "not found" in err and err.count("\n") == 1
    empty = tmp_path / "empty"
    empty.mkdir()
    assert c.main(["calibrate", str(empty), "--board", "9x6", "--square-mm", "1", "--out", str(tmp_path)]) == 1
    assert "holds no images" in capsys.readouterr().err


def test_camera_file_missing_key(tmp_path):
    p = tmp_path / "camera.json"
    p.write_text(json.dumps({"camera_matrix": np.eye(3).tolist(), "image_size": [640, 480]}))
    with pytest.raises(DataError, match="lacks key.*dist_coeffs"):
        Camera.from_json(p)
    p.write_text("{not json")
    with pytest.raises(DataError, match="not valid JSON"):
        Camera.from_json(p)
