"""A synthetic camera: images of planar patterns at known poses, for tests and accuracy studies.

Each output pixel is the box average of ``supersample**2`` rays. A ray through a
(distorted) pixel is found by undistorting the pixel with the camera's own
model (``cv2.undistortPoints`` iterated to convergence, cached per pixel and interpolated for sub-
pixels), intersected with each board's plane, and looked up in the board's
printed texture. Then an optional Gaussian blur (``blur_px``, the optics) and
additive Gaussian noise (``noise``, gray levels of 0..255, the sensor) are
applied, and the image is quantised to uint8.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import NamedTuple, cast

import cv2
import numpy as np
import numpy.typing as npt

from ..errors import DataError
from ..geometry import matrix_from_axis_angle, pose_from
from ..geometry.rotations import FloatArray
from ..units import DEG
from .boards import Board
from .camera import Camera

# a board's printed pattern: float32 image in [0, 1], board coordinates x0, y0 [m] of its pixel (0, 0),
# metres per pixel
Texture = tuple[npt.NDArray[np.float32], float, float, float]


class BoardView(NamedTuple):
    """A board and its pose ``T_camera_board`` (4, 4) [m] (camera frame: z forward, x right, y down)."""

    board: Board
    T_camera_board: FloatArray


def genie_nano_camera(focal_mm: float = 8.0, distortion: bool = True) -> Camera:
    """A camera like the seed's Teledyne Genie Nano C2020 (2064 x 1544 px of 3.45 um) with a ``focal_mm`` lens.

    The distortion coefficients are a typical mild barrel (k1 = -0.08, k2 = 0.1, small tangential
    terms), or zero with ``distortion=False``.
    """
    f = focal_mm * 1e-3 / 3.45e-6
    K = np.array([[f, 0.0, 1031.7], [0.0, f * 1.0005, 771.2], [0.0, 0.0, 1.0]])
    d = np.array([-0.08, 0.10, 2e-4, -3e-4, 0.0]) if distortion else np.zeros(5)
    return Camera(K, d, (2064, 1544))


def vga_camera(distortion: bool = True) -> Camera:
    """A 640 x 480 camera (f = 700 px) with barrel distortion, like OpenCV's sample images."""
    K = np.array([[700.0, 0.0, 322.5], [0.0, 700.0, 238.0], [0.0, 0.0, 1.0]])
    d = np.array([-0.25, 0.08, 1e-3, -5e-4, 0.0]) if distortion else np.zeros(5)
    return Camera(K, d, (640, 480))


def look_at_pose(
    position_m: npt.ArrayLike,
    target_m: npt.ArrayLike = (0.0, 0.0, 0.0),
    tilt_deg: Iterable[float] = (0.0, 0.0, 0.0),
) -> FloatArray:
    """Pose ``T_camera_board`` of a board centred at ``position_m`` (camera frame), facing the camera,
    then rotated by ``tilt_deg`` = (about board x, about board y, about board z) [deg]."""
    R: FloatArray = np.eye(3)
    for axis, a in zip(np.eye(3), tilt_deg):
        R = R @ matrix_from_axis_angle(axis, a * DEG)
    return pose_from(R, np.asarray(position_m, dtype=float))


@dataclass
class SyntheticCamera:
    """Renders boards at known poses with a known :class:`Camera`.

    Parameters
    ----------
    camera : Camera
    supersample : int
        Rays per pixel along each axis (4 gives edges accurate to about 0.01 px).
    black, white, background : float
        Gray levels in [0, 1] of the printed black, the paper and the scene behind the boards.
    """

    camera: Camera
    supersample: int = 4
    black: float = 0.12
    white: float = 0.88
    background: float = 0.45

    def __post_init__(self) -> None:
        if self.supersample < 1:
            raise DataError("supersample must be at least 1")
        w, h = self.camera.image_size
        u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
        n = self.camera.undistort_pixels(np.column_stack([u.ravel(), v.ravel()]))
        self._nx = n[:, 0].reshape(h, w).astype(np.float32)
        self._ny = n[:, 1].reshape(h, w).astype(np.float32)
        self._textures: dict[str, Texture] = {}

    def _texture(self, board: Board) -> Texture:
        key = board.spec or repr(board)
        if key not in self._textures:
            self._textures[key] = board.texture(64)
        return self._textures[key]

    def _roi(self, view: BoardView) -> tuple[int, int, int, int] | None:
        xmin, xmax, ymin, ymax = view.board.extent()
        t = np.linspace(0.0, 1.0, 25)
        edge = np.concatenate(
            [
                np.column_stack([xmin + (xmax - xmin) * t, np.full_like(t, ymin)]),
                np.column_stack([xmin + (xmax - xmin) * t, np.full_like(t, ymax)]),
                np.column_stack([np.full_like(t, xmin), ymin + (ymax - ymin) * t]),
                np.column_stack([np.full_like(t, xmax), ymin + (ymax - ymin) * t]),
            ]
        )
        pts = np.column_stack([edge, np.zeros(len(edge))])
        T = view.T_camera_board
        pc = pts @ T[:3, :3].T + T[:3, 3]
        if (pc[:, 2] <= 1e-3).any():
            raise DataError("a synthetic board is behind or too close to the camera")
        px = self.camera.project(pc)
        w, h = self.camera.image_size
        x0, y0 = np.floor(px.min(axis=0)).astype(int) - 4
        x1, y1 = np.ceil(px.max(axis=0)).astype(int) + 5
        x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w), min(y1, h)
        if x1 <= x0 or y1 <= y0:
            return None
        return x0, y0, x1, y1

    def render_float(self, views: list[BoardView]) -> npt.NDArray[np.float32]:
        """Noise-free image (h, w) float32 in [0, 1] (no blur, no quantisation)."""
        w, h = self.camera.image_size
        img = np.full((h, w), self.background, np.float32)
        depth = np.full((h, w), np.inf, np.float32)
        s = self.supersample
        for view in views:
            roi = self._roi(view)
            if roi is None:
                continue
            x0, y0, x1, y1 = roi
            # sub-pixel centres; with s = 2, 4 or 8 they fall on cv2.remap's 1/32-px grid exactly
            sub = ((np.arange((x1 - x0) * s) + 0.5) / s - 0.5 + x0).astype(np.float32)
            suby = ((np.arange((y1 - y0) * s) + 0.5) / s - 0.5 + y0).astype(np.float32)
            mx, my = np.meshgrid(sub, suby)
            nx = cv2.remap(self._nx, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
            ny = cv2.remap(self._ny, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
            R = view.T_camera_board[:3, :3].astype(np.float32)
            p = view.T_camera_board[:3, 3].astype(np.float32)
            nrm = R[:, 2]
            denom = nrm[0] * nx + nrm[1] * ny + nrm[2]
            with np.errstate(divide="ignore", invalid="ignore"):
                lam = (nrm @ p) / denom  # depth z of the ray's hit point
            X = lam * nx - p[0]
            Y = lam * ny - p[1]
            Z = lam - p[2]
            bx = R[0, 0] * X + R[1, 0] * Y + R[2, 0] * Z  # board coordinates [m]
            by = R[0, 1] * X + R[1, 1] * Y + R[2, 1] * Z
            tex, tx0, ty0, scale = self._texture(view.board)
            xmin, xmax, ymin, ymax = view.board.extent()
            inside = (lam > 0) & (bx >= xmin) & (bx <= xmax) & (by >= ymin) & (by <= ymax)
            tu = (bx - np.float32(tx0)) * np.float32(1.0 / scale)
            tv = (by - np.float32(ty0)) * np.float32(1.0 / scale)
            val = cv2.remap(tex, tu, tv, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
            val = self.black + (self.white - self.black) * val
            # compose at the pixel level: a pixel belongs to the nearer board where that board covers it
            frac = cv2.resize(inside.astype(np.float32), (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA)
            v_in = cv2.resize(np.where(inside, val, 0.0).astype(np.float32), (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA)
            zmean = float(p[2])
            region = img[y0:y1, x0:x1]
            dregion = depth[y0:y1, x0:x1]
            nearer = zmean < dregion
            mixed = v_in + (1.0 - frac) * region
            region[nearer] = mixed[nearer]
            dregion[nearer & (frac > 0)] = zmean
        return img

    def render(
        self, views: list[BoardView], noise: float = 0.0, blur_px: float = 0.0, rng: np.random.Generator | None = None
    ) -> npt.NDArray[np.uint8]:
        """Grayscale uint8 image (h, w) of the boards.

        Parameters
        ----------
        views : list of BoardView
        noise : float
            Standard deviation of additive Gaussian noise [gray levels of 0..255].
        blur_px : float
            Standard deviation of a Gaussian blur [px] (0: none).
        rng : numpy Generator, needed when ``noise > 0``.
        """
        img: npt.NDArray[np.float32] = self.render_float(views) * 255.0
        if blur_px > 0:
            # the blur keeps the float32 depth of its input
            img = cast(npt.NDArray[np.float32], cv2.GaussianBlur(img, (0, 0), blur_px))
        if noise > 0:
            if rng is None:
                raise DataError("a random generator is needed to add noise")
            img = img + np.float32(noise) * rng.standard_normal(img.shape, dtype=np.float32)
        return np.clip(np.rint(img), 0, 255).astype(np.uint8)
