"""Planar patterns (chessboards and ChArUco boards): specification, detection, texture.

Board spec syntax (what the CLI's ``--board``, ``--thigh`` and ``--shank`` take)::

    chess:COLSxROWS:SQUARE            e.g. chess:9x6:10mm
    charuco:COLSxROWS:SQUARE:MARKER[:DICT[:FIRST_ID]]
                                      e.g. charuco:7x5:10mm:7mm:4X4_50:0

- ``chess``: COLS x ROWS are the *inner corners* (OpenCV's pattern size), the
  pattern has (COLS + 1) x (ROWS + 1) squares.
- ``charuco``: COLS x ROWS are the *squares*; the inner corners are
  (COLS - 1) x (ROWS - 1). MARKER is the ArUco marker side, smaller than the
  square. DICT is an OpenCV predefined dictionary without its ``DICT_`` prefix
  (default ``4X4_50``); FIRST_ID (default 0) is the id of the board's first
  marker, so that two ChArUco boards in one view use disjoint ids.
- Lengths take a unit suffix ``mm``, ``cm`` or ``m``; a bare number is in mm.

Board frame: origin at the first inner corner (chess) or at the outer corner of
the first square (ChArUco, OpenCV's convention), x along a row, y along a
column, z = x cross y into the board's back. Object points are in metres.

Detected chessboard corners are put in a canonical order (OpenCV may return
them mirrored or rotated by 180 degrees): the grid is made right-handed in the
image and the square diagonally outside the first corner is black. This makes
the pose unique when one of COLS, ROWS is even and the other odd; boards
used for tracking must be of that kind (checked by :func:`check_trackable`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import NamedTuple, cast

import cv2
import numpy as np
import numpy.typing as npt

from ..errors import DataError
from ..geometry.rotations import FloatArray
from ..units import MM

_LEN = re.compile(r"^\s*([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*(mm|cm|m)?\s*$")
_SIZE = re.compile(r"^\s*(\d+)\s*[xX]\s*(\d+)\s*$")
_UNITS = {"mm": MM, "cm": 10 * MM, "m": 1.0, None: MM}
SPEC_HELP = (
    "board spec must be 'chess:COLSxROWS:SQUARE' (inner corners, e.g. chess:9x6:10mm) or "
    "'charuco:COLSxROWS:SQUARE:MARKER[:DICT[:FIRST_ID]]' (squares, e.g. charuco:7x5:10mm:7mm:4X4_50:0)"
)


def _dictionaries() -> dict[str, int]:
    return {n[5:]: getattr(cv2.aruco, n) for n in dir(cv2.aruco) if n.startswith("DICT_") and n[5:].upper() == n[5:]}


#: the range of square and marker sizes a board spec accepts [m], and the most squares or corners per side
MIN_LENGTH_M = 1e-4
MAX_LENGTH_M = 1.0
MAX_PER_SIDE = 100
#: fewest ChArUco corners a view must show to count as a detection: a board's pose needs 4 points
#: (planar PnP); a view with fewer is "not found"
MIN_CHARUCO_CORNERS = 4


def parse_length(text: str, what: str, spec: str) -> float:
    """A length with an optional unit suffix (mm, cm, m; bare numbers are mm) -> metres."""
    m = _LEN.match(text)
    if not m:
        raise DataError(f"board spec '{spec}': {what} '{text}' is not a length (e.g. 10mm, 1.5cm); {SPEC_HELP}")
    value = float(m.group(1)) * _UNITS[m.group(2)]
    if value <= 0:
        raise DataError(f"board spec '{spec}': {what} must be positive")
    if not MIN_LENGTH_M <= value <= MAX_LENGTH_M:
        raise DataError(f"board spec '{spec}': {what} '{text}' is outside {MIN_LENGTH_M * 1e3:g} mm .. "
                        f"{MAX_LENGTH_M:g} m")
    return value


class Detection(NamedTuple):
    """Corners of one board found in one image.

    image_points : (n, 2) float64, pixels
    object_points : (n, 3) float64, metres, in the board frame
    ids : (n,) int, corner ids (row-major index of the inner corner)
    """

    image_points: FloatArray
    object_points: FloatArray
    ids: npt.NDArray[np.int_]


@dataclass(frozen=True)
class Board:
    """A planar pattern: a chessboard or a ChArUco board.

    Attributes
    ----------
    kind : {'chess', 'charuco'}
    cols, rows : int
        Inner corners (chess) or squares (ChArUco), as in the spec.
    square : float
        Square side [m].
    marker : float or None
        ArUco marker side [m] (ChArUco only).
    dictionary : str or None
        Predefined dictionary name without ``DICT_`` (ChArUco only).
    first_id : int
        Id of the first marker (ChArUco only).
    spec : str
        The text this board was parsed from.
    """

    kind: str
    cols: int
    rows: int
    square: float
    marker: float | None = None
    dictionary: str | None = None
    first_id: int = 0
    spec: str = ""

    # ------------------------------------------------------------------ construction
    @classmethod
    def parse(cls, spec: str) -> Board:
        """Parse a board spec (see the module docstring); raises :class:`DataError` with the valid syntax."""
        parts = [p.strip() for p in str(spec).split(":")]
        kind = parts[0].lower()
        if kind not in ("chess", "charuco"):
            raise DataError(f"board spec '{spec}': unknown board kind '{parts[0]}'; valid: chess, charuco. {SPEC_HELP}")
        if len(parts) < 3:
            raise DataError(f"board spec '{spec}': too few fields; {SPEC_HELP}")
        m = _SIZE.match(parts[1])
        if not m:
            raise DataError(f"board spec '{spec}': size '{parts[1]}' must be COLSxROWS, e.g. 9x6; {SPEC_HELP}")
        cols, rows = int(m.group(1)), int(m.group(2))
        if max(cols, rows) > MAX_PER_SIDE:
            raise DataError(f"board spec '{spec}': size '{parts[1]}' has more than {MAX_PER_SIDE} per side")
        square = parse_length(parts[2], "square size", spec)
        if kind == "chess":
            if len(parts) != 3:
                raise DataError(f"board spec '{spec}': a chess board has exactly 3 fields; {SPEC_HELP}")
            if cols < 3 or rows < 3:
                raise DataError(f"board spec '{spec}': a chessboard needs at least 3x3 inner corners")
            return cls("chess", cols, rows, square, spec=str(spec))
        if not 4 <= len(parts) <= 6:
            raise DataError(f"board spec '{spec}': a charuco board has 4 to 6 fields; {SPEC_HELP}")
        if cols < 3 or rows < 3:
            raise DataError(f"board spec '{spec}': a ChArUco board needs at least 3x3 squares")
        marker = parse_length(parts[3], "marker size", spec)
        if marker >= square:
            raise DataError(f"board spec '{spec}': marker size must be smaller than the square size")
        dictionary = (parts[4] if len(parts) > 4 and parts[4] else "4X4_50").upper()
        if dictionary.startswith("DICT_"):
            dictionary = dictionary[5:]
        dicts = _dictionaries()
        if dictionary not in dicts:
            raise DataError(f"board spec '{spec}': unknown ArUco dictionary '{dictionary}'; valid: {', '.join(sorted(dicts))}")
        first_id = 0
        if len(parts) > 5:
            try:
                first_id = int(parts[5])
            except ValueError:
                raise DataError(f"board spec '{spec}': FIRST_ID '{parts[5]}' is not an integer") from None
        board = cls("charuco", cols, rows, square, marker, dictionary, first_id, str(spec))
        n_markers = (cols * rows) // 2
        size = cv2.aruco.getPredefinedDictionary(dicts[dictionary]).bytesList.shape[0]
        if first_id < 0 or first_id + n_markers > size:
            raise DataError(
                f"board spec '{spec}': the board needs marker ids {first_id}..{first_id + n_markers - 1} but "
                f"dictionary {dictionary} has ids 0..{size - 1}"
            )
        return board

    # ------------------------------------------------------------------ geometry
    @property
    def inner_size(self) -> tuple[int, int]:
        """(cols, rows) of inner corners."""
        return (self.cols, self.rows) if self.kind == "chess" else (self.cols - 1, self.rows - 1)

    @property
    def n_corners(self) -> int:
        c, r = self.inner_size
        return c * r

    def object_points(self) -> FloatArray:
        """(n, 3) inner-corner coordinates [m] in the board frame, row-major (id = row * cols + col)."""
        c, r = self.inner_size
        j, i = np.mgrid[0:r, 0:c]
        pts = np.zeros((r * c, 3))
        pts[:, 0] = i.ravel() * self.square
        pts[:, 1] = j.ravel() * self.square
        if self.kind == "charuco":
            charuco = cast(cv2.aruco.CharucoBoard, self.opencv_board())  # a ChArUco spec has an OpenCV board
            pts = np.asarray(charuco.getChessboardCorners(), dtype=np.float64).reshape(-1, 3)
        return pts

    def extent(self) -> tuple[float, float, float, float]:
        """(xmin, xmax, ymin, ymax) [m] of the printed pattern (squares plus a one-square white margin)."""
        s = self.square
        if self.kind == "chess":
            return (-2 * s, (self.cols + 1) * s, -2 * s, (self.rows + 1) * s)
        return (-s, (self.cols + 1) * s, -s, (self.rows + 1) * s)

    def opencv_board(self) -> cv2.aruco.CharucoBoard | None:
        """The ``cv2.aruco.CharucoBoard`` of a ChArUco spec (None for a chessboard)."""
        if self.kind != "charuco":
            return None
        # a ChArUco board always has a dictionary and a marker size
        d = cv2.aruco.getPredefinedDictionary(_dictionaries()[cast(str, self.dictionary)])
        n = (self.cols * self.rows) // 2
        ids = np.arange(self.first_id, self.first_id + n, dtype=np.int32)
        return cv2.aruco.CharucoBoard((self.cols, self.rows), self.square, cast(float, self.marker), d, ids)

    def describe(self) -> str:
        if self.kind == "chess":
            return f"chessboard {self.cols}x{self.rows} inner corners, square {self.square / MM:g} mm"
        return (
            f"ChArUco {self.cols}x{self.rows} squares, square {self.square / MM:g} mm, "
            f"marker {cast(float, self.marker) / MM:g} mm, "
            f"{self.dictionary}, first id {self.first_id}"
        )

    # ------------------------------------------------------------------ texture
    def texture(self, px_per_square: int = 32) -> tuple[np.ndarray, float, float, float]:
        """A float32 image of the printed pattern in [0, 1] and its placement.

        Returns
        -------
        image : (h, w) float32
        x0, y0 : float
            Board-frame coordinates [m] of the image's pixel (0, 0) centre.
        scale : float
            Metres per texture pixel.
        """
        xmin, xmax, ymin, ymax = self.extent()
        scale = self.square / px_per_square
        w = int(round((xmax - xmin) / scale))
        h = int(round((ymax - ymin) / scale))
        if self.kind == "chess":
            v, u = np.mgrid[0:h, 0:w]
            x = xmin + (u + 0.5) * scale
            y = ymin + (v + 0.5) * scale
            # squares are indexed so that the square at (-1, -1) (outside the first corner) is black
            qi = np.floor(x / self.square).astype(int)
            qj = np.floor(y / self.square).astype(int)
            black = ((qi + qj) % 2 == 0) & (qi >= -1) & (qi <= self.cols - 1) & (qj >= -1) & (qj <= self.rows - 1)
            img = np.where(black, 0.0, 1.0).astype(np.float32)
        else:
            margin = px_per_square
            charuco = cast(cv2.aruco.CharucoBoard, self.opencv_board())  # a ChArUco spec has an OpenCV board
            inner = charuco.generateImage((w - 2 * margin, h - 2 * margin), marginSize=0, borderBits=1)
            img = np.ones((h, w), np.float32)
            img[margin : h - margin, margin : w - margin] = inner.astype(np.float32) / 255.0
        return img, xmin + 0.5 * scale, ymin + 0.5 * scale, scale

    # ------------------------------------------------------------------ detection
    def detect(self, gray: np.ndarray, subpix_window: int | None = None) -> Detection | None:
        """Find this board in a grayscale uint8 image; None when it is not found (for a ChArUco
        board: when fewer than :data:`MIN_CHARUCO_CORNERS` of its corners are).

        Chessboard corners are refined to subpixel accuracy with ``cv2.cornerSubPix``
        (half window ``subpix_window`` px; None: a quarter of the smallest corner spacing, 3 to 11 px)
        and put in canonical order.
        """
        if self.kind == "chess":
            found, corners = cv2.findChessboardCorners(gray, (self.cols, self.rows), flags=CHESS_FLAGS)
            if not found:
                return None
            term = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 40, 0.001)
            win = _window(subpix_window, _min_spacing(corners.reshape(-1, 2), self.cols))
            corners = cv2.cornerSubPix(gray, corners, (win, win), (-1, -1), term)
            pts = _canonical_order(gray, corners.reshape(-1, 2).astype(np.float64), self.cols, self.rows)
            return Detection(pts, self.object_points(), np.arange(self.n_corners))
        detector = _charuco_detector(self)
        corners, ids, _, _ = detector.detectBoard(gray)
        if ids is None or len(ids) < MIN_CHARUCO_CORNERS:
            return None
        # OpenCV's Mat stub loses the dtype; astype(int) gives the default integer
        ids = cast(npt.NDArray[np.int_], ids.reshape(-1).astype(int))
        obj = self.object_points()[ids]
        corners = corners.reshape(-1, 1, 2).astype(np.float32)
        # the detector's own refinement is coarse; refine like a chessboard, window below half a square
        spacing = _charuco_spacing(corners.reshape(-1, 2), ids, self.cols - 1)
        # markers sit (square - marker) / 2 from the corners: keep their edges out of the window
        margin_px = spacing * (1.0 - cast(float, self.marker) / self.square) / 2.0
        win = max(1, min(_window(subpix_window, spacing), int(margin_px) - 1))
        term = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 40, 0.001)
        corners = cv2.cornerSubPix(gray, corners, (win, win), (-1, -1), term)
        return Detection(corners.reshape(-1, 2).astype(np.float64), obj, ids)


#: OpenCV's default flags plus FAST_CHECK, which rejects images without the board in
#: milliseconds instead of seconds (it changes no corner that is found)
CHESS_FLAGS = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_FAST_CHECK

_DETECTORS: dict[str, cv2.aruco.CharucoDetector] = {}


def _charuco_detector(board: Board) -> cv2.aruco.CharucoDetector:
    key = board.spec or repr(board)
    det = _DETECTORS.get(key)
    if det is None:
        params = cv2.aruco.CharucoParameters()
        det = cv2.aruco.CharucoDetector(cast(cv2.aruco.CharucoBoard, board.opencv_board()), params)
        _DETECTORS[key] = det
    return det


def _window(requested: int | None, spacing_px: float) -> int:
    """Half window of ``cornerSubPix``: never reaching the neighbouring corners."""
    limit = max(2, int(spacing_px / 2) - 1)
    if requested is None:
        return int(np.clip(round(spacing_px / 4), 3, 11)) if limit >= 3 else limit
    return max(1, min(int(requested), limit))


def _min_spacing(pts: np.ndarray, cols: int) -> float:
    d = np.linalg.norm(np.diff(pts.reshape(-1, cols, 2), axis=1), axis=2)
    return float(d.min()) if d.size else 10.0


def _charuco_spacing(pts: np.ndarray, ids: np.ndarray, cols: int) -> float:
    """Smallest image distance [px] between horizontally adjacent ChArUco corners found."""
    where = {int(i): k for k, i in enumerate(ids)}
    d = [np.linalg.norm(pts[where[i + 1]] - pts[k]) for i, k in where.items() if (i + 1) % cols and i + 1 in where]
    return float(min(d)) if d else 10.0


def _sample(gray: np.ndarray, p: np.ndarray) -> float:
    h, w = gray.shape[:2]
    x = int(np.clip(round(p[0]), 0, w - 1))
    y = int(np.clip(round(p[1]), 0, h - 1))
    return float(gray[max(0, y - 1) : y + 2, max(0, x - 1) : x + 2].mean())


def _canonical_order(gray: np.ndarray, pts: np.ndarray, cols: int, rows: int) -> np.ndarray:
    """Reorder chessboard corners: right-handed grid in the image, black square outside corner 0.

    The squares diagonally outside the first and the last inner corner differ in colour when
    cols + rows is odd; the black one marks corner 0.
    """
    grid = pts.reshape(rows, cols, 2)
    a = grid[0, 1] - grid[0, 0]
    b = grid[1, 0] - grid[0, 0]
    if a[0] * b[1] - a[1] * b[0] < 0:  # mirrored (image y points down: right-handed means cross > 0)
        grid = grid[::-1, :, :]  # flipping the rows keeps the row length and restores the handedness
    first = grid[0, 0] + 0.5 * (grid[0, 0] - grid[1, 1])
    last = grid[-1, -1] + 0.5 * (grid[-1, -1] - grid[-2, -2])
    if _sample(gray, first) > _sample(gray, last):
        grid = grid[::-1, ::-1, :]  # rotation by 180 degrees in the board plane
    return grid.reshape(-1, 2).copy()


def check_trackable(board: Board, role: str) -> None:
    """Raise :class:`DataError` if a board's pose would be ambiguous (symmetric chessboard)."""
    if board.kind == "chess" and (board.cols + board.rows) % 2 == 0:
        raise DataError(
            f"{role} board '{board.spec}': a chessboard with {board.cols}x{board.rows} inner corners is symmetric, so "
            f"its pose is ambiguous; use one even and one odd count (e.g. 9x6) or a charuco board"
        )


def check_distinct(a: Board, b: Board) -> None:
    """Two boards seen in one image must be told apart."""
    if a.kind == "chess" and b.kind == "chess" and a.inner_size == b.inner_size:
        raise DataError(
            f"thigh and shank chessboards both have {a.cols}x{a.rows} inner corners, so they cannot be told apart; "
            f"use different corner counts or charuco boards with different ids"
        )
    if a.kind == "charuco" and b.kind == "charuco" and a.dictionary == b.dictionary:
        na, nb = (a.cols * a.rows) // 2, (b.cols * b.rows) // 2
        if a.first_id < b.first_id + nb and b.first_id < a.first_id + na:
            raise DataError(
                f"thigh and shank charuco boards share marker ids of dictionary {a.dictionary}; give one a FIRST_ID "
                f"of at least {a.first_id + na}"
            )
