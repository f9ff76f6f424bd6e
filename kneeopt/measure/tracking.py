"""Pose of planar patterns in images, and the relative pose of two patterns as a motion.

The thigh pattern is the fixed frame (the seed's T^A) and the shank pattern the
moving frame (T^B): each frame gives ``T_thigh_shank = inv(T_camera_thigh) @
T_camera_shank`` (seed section 4.1, Eq. 3.37).
"""

from __future__ import annotations

import sys
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple, cast

import cv2
import numpy as np

from ..errors import DataError
from ..geometry import inverse_pose, pose_from
from ..geometry.rotations import FloatArray
from ..motion import Motion
from .boards import Board, Detection, check_distinct, check_trackable
from .camera import Camera
from .images import ImageSource, load_gray


class BoardPose(NamedTuple):
    """Pose of one board in one image.

    T_camera_board : (4, 4) pose [m]; rms_px : reprojection RMS [px]; n_points : corners used.
    """

    T_camera_board: FloatArray
    rms_px: float
    n_points: int


def estimate_pose(detection: Detection, camera: Camera) -> BoardPose:
    """Pose of a detected planar board: IPPE (planar PnP) refined by Levenberg-Marquardt.

    Raises :class:`DataError` when fewer than 4 corners were found.
    """
    obj = np.ascontiguousarray(detection.object_points, dtype=np.float64)
    img = np.ascontiguousarray(detection.image_points, dtype=np.float64)
    if len(obj) < 4:
        raise DataError(f"only {len(obj)} corners found; a pose needs at least 4")
    ok, rvec, tvec = cv2.solvePnP(obj, img, camera.camera_matrix, camera.dist_coeffs, flags=cv2.SOLVEPNP_IPPE)
    if not ok:
        raise DataError("pose estimation failed (solvePnP)")
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 50, 1e-12)
    rvec, tvec = cv2.solvePnPRefineLM(obj, img, camera.camera_matrix, camera.dist_coeffs, rvec, tvec, crit)
    proj, _ = cv2.projectPoints(obj, rvec, tvec, camera.camera_matrix, camera.dist_coeffs)
    rms = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - img) ** 2, axis=1))))
    R, _ = cv2.Rodrigues(rvec)
    return BoardPose(pose_from(R, tvec.reshape(3)), rms, len(obj))


def detect_boards(gray: np.ndarray, boards: list[Board]) -> list[Detection | None]:
    """Detect several boards in one image.

    Chessboards are searched from the largest corner count down and each found
    one is painted over (its convex hull, grown by one square) before the next
    search, so that a smaller pattern is never found inside a larger one.
    """
    out: list[Detection | None] = [None] * len(boards)
    work = gray
    order = sorted(range(len(boards)), key=lambda i: (boards[i].kind != "chess", -boards[i].n_corners))
    for i in order:
        b = boards[i]
        det = b.detect(work)
        out[i] = det
        if det is not None and b.kind == "chess" and i != order[-1]:
            hull = cv2.convexHull(det.image_points.astype(np.float32))
            grid = det.image_points.reshape(b.rows, b.cols, 2)
            step = float(np.median(np.linalg.norm(np.diff(grid, axis=1), axis=2)))
            c = hull.reshape(-1, 2).mean(axis=0)
            h = hull.reshape(-1, 2)
            grown = c + (h - c) * (1.0 + 1.2 * step / max(np.linalg.norm(h - c, axis=1).min(), 1.0))
            if work is gray:
                work = gray.copy()
            cv2.fillConvexPoly(work, np.round(grown).astype(np.int32), int(np.median(gray)))
    return out


class FrameResult(NamedTuple):
    """One image of a tracked sequence.

    ok : bool; reason : why it failed ('' when ok); T_thigh_shank : (4, 4) or None;
    rms_thigh_px, rms_shank_px : reprojection RMS [px] (nan when not found).
    """

    # the field shadows tuple.index (typeshed types it as a method); renaming it would change the public API
    index: int  # type: ignore[assignment]
    name: str
    ok: bool
    reason: str
    T_thigh_shank: FloatArray | None
    T_camera_thigh: FloatArray | None
    T_camera_shank: FloatArray | None
    rms_thigh_px: float
    rms_shank_px: float


@dataclass
class TrackingResult:
    """Relative poses of the shank pattern in the thigh pattern, frame by frame.

    Attributes
    ----------
    motion : Motion or None
        Poses ``T_thigh_shank`` [m] of the frames that succeeded (None if none did);
        ``motion.meta['frames']`` lists their indices and image names.
    frames : list of FrameResult
        Every frame in input order.
    """

    motion: Motion | None
    frames: list[FrameResult] = field(default_factory=list)

    @property
    def failures(self) -> list[FrameResult]:
        return [f for f in self.frames if not f.ok]

    @property
    def succeeded(self) -> list[FrameResult]:
        return [f for f in self.frames if f.ok]


def track_frame(gray: np.ndarray, camera: Camera, thigh: Board, shank: Board, index: int = 0, name: str = "") -> FrameResult:
    """Detect both boards in one grayscale image and compute ``T_thigh_shank``."""
    if gray.shape[1::-1] != camera.image_size:
        return FrameResult(index, name, False, f"image size {gray.shape[1]}x{gray.shape[0]} differs from the "
                           f"camera's {camera.image_size[0]}x{camera.image_size[1]}", None, None, None, np.nan, np.nan)
    dets = detect_boards(gray, [thigh, shank])
    missing = [role for role, d in zip(("thigh", "shank"), dets) if d is None]
    if missing:
        return FrameResult(index, name, False, f"{' and '.join(missing)} board not found", None, None, None, np.nan, np.nan)
    try:
        # both were found (none is missing)
        pa = estimate_pose(cast(Detection, dets[0]), camera)
        pb = estimate_pose(cast(Detection, dets[1]), camera)
    except DataError as exc:
        return FrameResult(index, name, False, str(exc), None, None, None, np.nan, np.nan)
    T = inverse_pose(pa.T_camera_board) @ pb.T_camera_board
    return FrameResult(index, name, True, "", T, pa.T_camera_board, pb.T_camera_board, pa.rms_px, pb.rms_px)


def track(
    images: Iterable[ImageSource],
    camera: Camera,
    thigh: Board,
    shank: Board,
    progress: bool = False,
    frame_rate_hz: float | None = None,
) -> TrackingResult:
    """Track the thigh and shank patterns through a sequence of images.

    Parameters
    ----------
    images : iterable of paths or (h, w) uint8 arrays (color arrays are converted to gray)
    camera : Camera
    thigh, shank : Board
        The fixed (thigh) and moving (shank) patterns; they must be told apart
        (different chessboard sizes or disjoint ChArUco ids) and must not be symmetric.
    progress : bool
        Show a progress bar (tqdm, on stderr).
    frame_rate_hz : float, optional
        If given, ``motion.time`` is ``index / frame_rate_hz`` [s].

    Returns
    -------
    TrackingResult
        Frames that failed are kept with their reason; an unreadable file fails its frame.
    """
    check_trackable(thigh, "thigh")
    check_trackable(shank, "shank")
    check_distinct(thigh, shank)
    items = list(images)
    it = items
    if progress:
        from tqdm import tqdm

        it = tqdm(items, desc="tracking", unit="img", file=sys.stderr, disable=len(items) < 2)
    frames: list[FrameResult] = []
    for k, src in enumerate(it):
        name = Path(src).name if isinstance(src, (str, Path)) else f"frame{k:05d}"
        try:
            gray = load_gray(src)
        except DataError as exc:
            frames.append(FrameResult(k, name, False, str(exc), None, None, None, np.nan, np.nan))
            continue
        frames.append(track_frame(gray, camera, thigh, shank, k, name))
    good = [f for f in frames if f.ok]
    motion = None
    if good:
        # frames that succeeded carry their pose
        poses = np.stack([cast(FloatArray, f.T_thigh_shank) for f in good])
        time = None if frame_rate_hz is None else np.array([f.index for f in good], float) / frame_rate_hz
        motion = Motion(
            poses, fixed_frame="thigh_pattern", moving_frame="shank_pattern", time=time,
            meta={"frames": [(f.index, f.name) for f in good], "thigh": thigh.spec, "shank": shank.spec},
        )
    return TrackingResult(motion, frames)
