"""Reading images and expanding image arguments (files and folders) with clear errors."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import cv2
import numpy as np

from ..errors import DataError

ImageSource = str | Path | np.ndarray
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm")


def expand_images(args: Iterable[str | Path]) -> list[Path]:
    """Files and folders -> a list of image files (a folder gives its images, sorted by name).

    Raises :class:`DataError` when a path does not exist or no image is found.
    """
    out: list[Path] = []
    for a in args:
        p = Path(a)
        if p.is_dir():
            found = sorted(q for q in p.iterdir() if q.suffix.lower() in IMAGE_SUFFIXES and q.is_file())
            if not found:
                raise DataError(f"{p}: folder holds no images ({', '.join(IMAGE_SUFFIXES)})")
            out.extend(found)
        elif p.exists():
            out.append(p)
        else:
            raise DataError(f"{p}: no such file or folder")
    if not out:
        raise DataError("no images given")
    return out


def load_gray(src: ImageSource) -> np.ndarray:
    """A grayscale uint8 image from a path or an array; :class:`DataError` names an unreadable file."""
    if isinstance(src, np.ndarray):
        img = src
    else:
        read: np.ndarray | None = cv2.imread(str(src), cv2.IMREAD_GRAYSCALE)
        if read is None:
            raise DataError(f"{src}: cannot read image (missing, not an image, or unsupported format)")
        return read
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    if img.ndim != 2:
        raise DataError(f"an image must be (h, w) or (h, w, 3), got shape {img.shape}")
    if img.dtype != np.uint8:
        img = np.clip(img, 0, 255).astype(np.uint8)
    return img
