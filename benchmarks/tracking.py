"""Benchmark: two-board tracking at 640x480 and 13-image calibration.

Run: python benchmarks/tracking.py [--shared-data DIR]
Ends with the line ``tracking_images_per_s=N calibration_s=T``.
"""

from __future__ import annotations

import sys as _sys
from pathlib import Path as _Path

_sys.path.insert(0, str(_Path(__file__).resolve().parents[1]))  # run from a checkout without installing

import argparse
import os
import time
from pathlib import Path

import numpy as np

from kneeopt.measure.boards import Board
from kneeopt.measure.calibration import calibrate
from kneeopt.measure.synthetic import BoardView, SyntheticCamera, look_at_pose, vga_camera
from kneeopt.measure.tracking import track


def main() -> None:
    ap = argparse.ArgumentParser()
    default = os.environ.get("KNEEOPT_SHARED_DATA", str(Path(__file__).resolve().parents[1].parent / "shared" / "data"))
    ap.add_argument("--shared-data", default=default)
    ap.add_argument("--frames", type=int, default=120)
    args = ap.parse_args()

    rng = np.random.default_rng(1)
    cam = vga_camera()
    sc = SyntheticCamera(cam, supersample=2)
    thigh, shank = Board.parse("chess:9x6:15mm"), Board.parse("chess:7x4:15mm")
    images = []
    for k in range(args.frames):
        a = 2 * np.pi * k / args.frames
        Ta = look_at_pose([-0.2, -0.05, 0.6], tilt_deg=(5 * np.sin(a), 10, 0))
        Tb = look_at_pose([0.14, -0.05 + 0.01 * np.sin(a), 0.6], tilt_deg=(0, -10, 90 + 10 * np.sin(a)))
        images.append(sc.render([BoardView(thigh, Ta), BoardView(shank, Tb)], 1.0, 0.8, rng))
    t0 = time.perf_counter()
    res = track(images, cam, thigh, shank)
    dt = time.perf_counter() - t0
    ok = len(res.succeeded)
    print(f"tracked {ok}/{len(images)} synthetic 640x480 frames with two chessboards in {dt:.3f} s")
    # baseline in the same process: OpenCV alone, the least any tracker must do per image
    # (both chessboards found with the fast check, one solvePnP each; no subpixel refinement)
    import cv2

    K, dist = np.asarray(cam.camera_matrix), np.asarray(cam.dist_coeffs)
    boards = [(b, np.asarray(b.object_points(), dtype=np.float32)) for b in (thigh, shank)]
    t0 = time.perf_counter()
    for img in images:
        gray = img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        for b, obj in boards:
            found, corners = cv2.findChessboardCorners(gray, (b.cols, b.rows), flags=cv2.CALIB_CB_FAST_CHECK)
            if found:
                cv2.solvePnP(obj, corners, K, dist)
    base = time.perf_counter() - t0
    print(f"OpenCV alone (detection + solvePnP, no refinement, no relative poses): {len(images) / base:.1f} "
          f"images/s; kneeopt's tracking takes {dt / base:.2f} times as long")

    left = sorted((Path(args.shared_data) / "opencv_chessboard").glob("left*.jpg"))
    if len(left) == 13:
        t0 = time.perf_counter()
        cal = calibrate(left, Board.parse("chess:9x6:1mm"), subpix_window=5)
        cal_s = time.perf_counter() - t0
        print(f"calibrated from {len(cal.used)} OpenCV sample images, rms {cal.camera.rms_px:.4f} px")
    else:
        cal_s = float("nan")
        print(f"OpenCV sample images not found under {args.shared_data}")
    print(f"tracking_images_per_s={len(images) / dt:.1f} calibration_s={cal_s:.3f}")


if __name__ == "__main__":
    main()
