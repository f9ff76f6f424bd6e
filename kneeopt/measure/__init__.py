"""Measurement with a camera: boards, calibration, tracking, accuracy (ISO 5725 / ASTM E691), synthetic views."""

from .accuracy import AccuracyStudy, accuracy_study, astm_precision
from .boards import Board, Detection, parse_length
from .calibration import CalibrationResult, calibrate
from .camera import Camera
from .images import expand_images, load_gray
from .synthetic import BoardView, SyntheticCamera, genie_nano_camera, look_at_pose, vga_camera
from .tracking import BoardPose, FrameResult, TrackingResult, detect_boards, estimate_pose, track, track_frame

__all__ = [
    "AccuracyStudy", "Board", "BoardPose", "BoardView", "CalibrationResult", "Camera", "Detection", "FrameResult",
    "SyntheticCamera", "TrackingResult", "accuracy_study", "astm_precision", "calibrate", "detect_boards",
    "estimate_pose", "expand_images", "genie_nano_camera", "load_gray", "look_at_pose", "parse_length", "track",
    "track_frame", "vga_camera",
]
