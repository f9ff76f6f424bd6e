"""A calibrated pinhole camera with OpenCV's radial-tangential distortion (k1, k2, p1, p2, k3).

``camera.json`` (written by ``kneeopt calibrate``, read by ``kneeopt track``)::

    {
      "camera_matrix": [[fx, 0, cx], [0, fy, cy], [0, 0, 1]],   # pixels
      "dist_coeffs": [k1, k2, p1, p2, k3],
      "image_size": [width, height],                           # pixels
      "rms_px": 0.19,                                          # overall reprojection RMS
      "per_image": [{"image": "left01.jpg", "rms_px": 0.17}, ...],
      "skipped": [{"image": "...", "reason": "..."}],
      "board": "chess:9x6:1mm"
    }

Only the first three keys are needed to read a camera.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import cast

import cv2
import numpy as np
import numpy.typing as npt

from ..errors import DataError
from ..files import StrPath, atomic_write_json
from ..geometry.rotations import FloatArray

REQUIRED_KEYS = ("camera_matrix", "dist_coeffs", "image_size")


@dataclass(frozen=True)
class Camera:
    """Intrinsics of one camera.

    Attributes
    ----------
    camera_matrix : (3, 3) array
        ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`` [px].
    dist_coeffs : (5,) array
        k1, k2, p1, p2, k3 (OpenCV's model).
    image_size : (int, int)
        (width, height) [px].
    rms_px : float or None
        Overall reprojection RMS of the calibration [px].
    per_image : list of dict
        ``{"image": name, "rms_px": value}`` per image used.
    """

    camera_matrix: np.ndarray
    dist_coeffs: np.ndarray
    image_size: tuple[int, int]
    rms_px: float | None = None
    per_image: list[dict[str, object]] = field(default_factory=list)
    extra: dict[str, object] = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        K = np.asarray(self.camera_matrix, dtype=float)
        d = np.asarray(self.dist_coeffs, dtype=float).reshape(-1)
        if K.shape != (3, 3) or not np.isfinite(K).all():
            raise DataError(f"camera_matrix must be a finite 3x3 matrix, got shape {K.shape}")
        if K[0, 0] <= 0 or K[1, 1] <= 0:
            raise DataError("camera_matrix focal lengths fx, fy must be positive")
        if np.abs(K[2] - [0.0, 0.0, 1.0]).max() > 1e-12 or K[1, 0] != 0:
            raise DataError(f"camera_matrix must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]], got {K.tolist()}")
        if d.shape != (5,) or not np.isfinite(d).all():
            raise DataError(f"dist_coeffs must be 5 finite numbers (k1, k2, p1, p2, k3), got {d.size}")
        raw = self.image_size
        if (isinstance(raw, (str, bytes)) or not hasattr(raw, "__len__") or len(raw) != 2
                or not all(isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)
                           and float(v) == int(v) for v in raw)):
            raise DataError(f"image_size must be [width, height], two whole numbers of pixels, got {raw!r}")
        size = tuple(int(v) for v in raw)
        if min(size) <= 0:
            raise DataError(f"image_size must be [width, height] in pixels, got {list(raw)}")
        object.__setattr__(self, "camera_matrix", K)
        object.__setattr__(self, "dist_coeffs", d)
        object.__setattr__(self, "image_size", size)

    @property
    def fx(self) -> float:
        return float(self.camera_matrix[0, 0])

    @property
    def fy(self) -> float:
        return float(self.camera_matrix[1, 1])

    @property
    def cx(self) -> float:
        return float(self.camera_matrix[0, 2])

    @property
    def cy(self) -> float:
        return float(self.camera_matrix[1, 2])

    def project(self, points_camera: npt.ArrayLike) -> FloatArray:
        """Pixels (n, 2) of points (n, 3) [m] given in the camera frame (z forward, y down)."""
        p = np.asarray(points_camera, dtype=np.float64).reshape(-1, 3)
        img, _ = cv2.projectPoints(p, np.zeros(3), np.zeros(3), self.camera_matrix, self.dist_coeffs)
        # OpenCV returns float64 points for float64 input
        return cast(FloatArray, img.reshape(-1, 2))

    def undistort_pixels(self, pixels: npt.ArrayLike) -> FloatArray:
        """Normalised image coordinates (n, 2) (x/z, y/z) of distorted pixels (n, 2)."""
        p = np.asarray(pixels, dtype=np.float64).reshape(-1, 1, 2)
        crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-12)
        out = cv2.undistortPoints(p, self.camera_matrix, self.dist_coeffs, None, None, None, crit)
        # OpenCV returns float64 points for float64 input
        return cast(FloatArray, out.reshape(-1, 2))

    # ------------------------------------------------------------------ JSON
    def to_dict(self) -> dict[str, object]:
        out: dict[str, object] = {
            "camera_matrix": self.camera_matrix.tolist(),
            "dist_coeffs": self.dist_coeffs.tolist(),
            "dist_model": "k1, k2, p1, p2, k3",
            "image_size": list(self.image_size),
            "rms_px": self.rms_px,
            "per_image": list(self.per_image),
        }
        out.update(self.extra)
        return out

    def to_json(self, path: StrPath) -> Path:
        """Write ``camera.json`` atomically."""
        return atomic_write_json(path, self.to_dict())

    @classmethod
    def from_json(cls, path: StrPath) -> Camera:
        """Read a camera file; errors name the file and the missing or bad key."""
        path = Path(path)
        try:
            data = json.loads(path.read_text())
        except OSError as exc:
            raise DataError(f"{path}: cannot read camera file ({exc.strerror})") from None
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise DataError(f"{path}: camera file is not valid JSON ({exc})") from None
        if not isinstance(data, dict):
            raise DataError(f"{path}: camera file must hold a JSON object with keys {', '.join(REQUIRED_KEYS)}")
        missing = [k for k in REQUIRED_KEYS if k not in data]
        if missing:
            raise DataError(f"{path}: camera file lacks key(s) {', '.join(missing)}; needed: {', '.join(REQUIRED_KEYS)}")
        arrays: dict[str, FloatArray] = {}
        for key, shape in (("camera_matrix", "a 3x3 matrix of numbers"), ("dist_coeffs", "5 numbers")):
            try:
                arrays[key] = np.array(data[key], dtype=float)
            except (TypeError, ValueError):
                raise DataError(f"{path}: key '{key}' must be {shape}, got {data[key]!r}"[:300]) from None
        size = data["image_size"]
        try:
            return cls(arrays["camera_matrix"], arrays["dist_coeffs"], size, data.get("rms_px"),
                       list(data.get("per_image", []) or []))
        except DataError as exc:
            raise DataError(f"{path}: {exc}") from None
        except (TypeError, ValueError) as exc:
            raise DataError(f"{path}: {exc}") from None
