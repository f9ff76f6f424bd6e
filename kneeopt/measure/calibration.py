"""Camera calibration from views of a planar pattern (Zhang's method, seed section 4.2, via OpenCV).

The model has k1, k2, p1, p2, k3 (``cv2.calibrateCamera`` with its default flags).
Images in which the board is not found are listed with the reason and skipped;
fewer than three usable views is an error.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import cast

import cv2
import numpy as np

from ..errors import DataError
from ..geometry.rotations import FloatArray
from .boards import Board, Detection
from .camera import Camera
from .images import ImageSource, load_gray

MIN_VIEWS = 3


@dataclass
class CalibrationResult:
    """Result of :func:`calibrate`.

    Attributes
    ----------
    camera : Camera
        Intrinsics, overall RMS and per-image RMS [px].
    used : list of str
        Names of the images used, in order.
    per_image_rms_px : (n,) array
        Reprojection RMS of each used image [px].
    skipped : list of (str, str)
        (image name, reason) of each image left out.
    poses : list of (4, 4) arrays
        ``T_camera_board`` [m] of each used image.
    """

    camera: Camera
    used: list[str]
    per_image_rms_px: FloatArray
    skipped: list[tuple[str, str]] = field(default_factory=list)
    poses: list[FloatArray] = field(default_factory=list)


def _name(src: ImageSource, k: int) -> str:
    return Path(src).name if isinstance(src, (str, Path)) else f"image{k:03d}"


def calibrate(
    images: Sequence[ImageSource], board: Board, subpix_window: int | None = None, min_views: int = MIN_VIEWS
) -> CalibrationResult:
    """Calibrate one camera from images of ``board``.

    Parameters
    ----------
    images : list of paths or grayscale uint8 arrays, all of one size
    board : Board
        Chessboard or ChArUco board (see :mod:`kneeopt.measure.boards`).
    subpix_window : int, optional
        Half window [px] of the corner refinement (None: adapted to the square size).
    min_views : int
        Fewest usable views accepted (at least 3).

    Returns
    -------
    CalibrationResult

    Raises
    ------
    DataError
        No images, images of different sizes, or fewer than ``min_views`` usable views
        (the message lists why each image was skipped).
    """
    if not images:
        raise DataError("no images to calibrate from")
    obj_pts, img_pts, used, skipped = [], [], [], []
    size: tuple[int, int] | None = None
    for k, src in enumerate(images):
        name = _name(src, k)
        try:
            gray = load_gray(src)
        except DataError as exc:
            skipped.append((name, str(exc)))
            continue
        this = (gray.shape[1], gray.shape[0])
        if size is None:
            size = this
        elif this != size:
            skipped.append((name, f"image size {this[0]}x{this[1]} differs from the first image's {size[0]}x{size[1]}"))
            continue
        det: Detection | None = board.detect(gray, subpix_window)
        if det is None:
            skipped.append((name, f"{board.describe()} not found"))
            continue
        if board.kind == "charuco" and len(det.ids) < 6:
            skipped.append((name, f"only {len(det.ids)} ChArUco corners found (need 6)"))
            continue
        obj_pts.append(det.object_points.astype(np.float32))
        img_pts.append(det.image_points.astype(np.float32).reshape(-1, 1, 2))
        used.append(name)
    if len(used) < max(min_views, MIN_VIEWS):
        why = "; ".join(f"{n}: {r}" for n, r in skipped) or "none skipped"
        raise DataError(
            f"only {len(used)} of {len(images)} images are usable for calibration, need at least "
            f"{max(min_views, MIN_VIEWS)} (board {board.spec or board.describe()}); skipped: {why}"
        )
    # at least MIN_VIEWS images were used, so the first of them has set the size
    image_size = cast(tuple[int, int], size)
    rms, K, dist, rvecs, tvecs = cv2.calibrateCamera(obj_pts, img_pts, image_size, None, None)
    dist = np.asarray(dist, dtype=float).reshape(-1)[:5]
    per_image = np.empty(len(used))
    poses: list[FloatArray] = []
    for i, (o, p, r, t) in enumerate(zip(obj_pts, img_pts, rvecs, tvecs)):
        proj, _ = cv2.projectPoints(o, r, t, K, dist)
        per_image[i] = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - p.reshape(-1, 2)) ** 2, axis=1))))
        T = np.eye(4)
        T[:3, :3] = cv2.Rodrigues(r)[0]
        T[:3, 3] = np.asarray(t).reshape(3)
        poses.append(T)
    camera = Camera(
        K, dist, image_size, float(rms),
        [{"image": n, "rms_px": float(e)} for n, e in zip(used, per_image)],
        extra={"skipped": [{"image": n, "reason": r} for n, r in skipped], "board": board.spec or board.describe()},
    )
    return CalibrationResult(camera, used, per_image, skipped, poses)
