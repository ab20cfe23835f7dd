"""Calibration targets: a ChArUco board or a plain chessboard, parsed from a spec and detected.

Specs (``--board``):

- ``charuco:COLSxROWS:SQUARE:MARKER[:DICT]`` — COLS × ROWS *squares*, square and marker side in
  metres, ArUco dictionary (default ``DICT_5X5_100``); e.g. ``charuco:9x6:0.04:0.03``.
  Its (COLS-1)·(ROWS-1) inner corners carry ids, so a partly seen board still counts.
- ``chessboard:COLSxROWS:SQUARE`` — COLS × ROWS *inner corners* (OpenCV's pattern size), square in
  metres; e.g. ``chessboard:9x6:0.025``.  It must be seen whole.  Its corners are numbered from the
  corner whose first square (between corners 0, 1, COLS, COLS+1) is dark, so every camera agrees
  on the board frame.

Board frame (both): origin at the first inner corner / the board's top-left corner (OpenCV's),
x along the columns, y along the rows, z = x × y into the board (away from a camera facing it).
"""
from __future__ import annotations

import dataclasses
import logging

import cv2
import numpy as np

from kagami.runtime.errors import CalibrationError

log = logging.getLogger(__name__)

MIN_CORNERS = 6  # fewer corners in a view do not fix a board pose reliably


@dataclasses.dataclass
class Detection:
    """The board in one image: ``ids`` (N,) corner ids, ``image`` (N, 2) pixels, ``object`` (N, 3)
    board-frame metres (z = 0), and which ``detector`` found it (``charuco``, ``sector`` — OpenCV's
    sector-based chessboard detector — or ``classic``: adaptive threshold + quads + sub-pixel)."""

    ids: np.ndarray
    image: np.ndarray
    object: np.ndarray
    detector: str = "charuco"

    def __len__(self) -> int:
        return len(self.ids)

    def common(self, other: "Detection") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Corners both detections saw: object (K, 3), image of self (K, 2), image of other (K, 2)."""
        _, a, b = np.intersect1d(self.ids, other.ids, return_indices=True)
        return self.object[a], self.image[a], other.image[b]


class Board:
    """A parsed board spec (see the module docstring) that can find itself in images."""

    def __init__(self, spec: str):
        self.spec = spec
        parts = spec.split(":")
        kind = parts[0].lower()
        try:
            cols, rows = (int(v) for v in parts[1].lower().split("x"))
            square = float(parts[2])
            if kind == "charuco":
                marker = float(parts[3])
                dict_name = parts[4] if len(parts) > 4 else "DICT_5X5_100"
            elif kind != "chessboard" or len(parts) != 3:
                raise ValueError("unknown kind")
        except (IndexError, ValueError):
            raise CalibrationError(
                f"--board {spec!r}: expected charuco:COLSxROWS:SQUARE_M:MARKER_M[:DICT] (e.g. "
                "charuco:9x6:0.04:0.03:DICT_5X5_100) or chessboard:COLSxROWS:SQUARE_M (inner corners, "
                "e.g. chessboard:9x6:0.025)") from None
        if cols < 2 or rows < 2 or square <= 0:
            raise CalibrationError(f"--board {spec!r}: needs at least 2x2 and a positive square size")
        self.kind, self.cols, self.rows, self.square = kind, cols, rows, square
        if kind == "charuco":
            if not 0 < marker < square:
                raise CalibrationError(f"--board {spec!r}: the marker ({marker} m) must be smaller than "
                                       f"the square ({square} m)")
            if not hasattr(cv2.aruco, dict_name):
                raise CalibrationError(f"--board {spec!r}: unknown ArUco dictionary {dict_name!r} "
                                       "(e.g. DICT_4X4_50, DICT_5X5_100, DICT_6X6_250)")
            self.dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dict_name))
            self.marker = marker
            self.cv_board = cv2.aruco.CharucoBoard((cols, rows), square, marker, self.dictionary)
            self.detector = cv2.aruco.CharucoDetector(self.cv_board)
            n = (cols - 1) * (rows - 1)
            self.corners = np.asarray(self.cv_board.getChessboardCorners(), dtype=np.float64).reshape(n, 3)
        else:
            gx, gy = np.meshgrid(np.arange(cols), np.arange(rows))
            self.corners = np.stack([gx.ravel() * square, gy.ravel() * square, np.zeros(cols * rows)], axis=1)

    @property
    def n_corners(self) -> int:
        return len(self.corners)

    @property
    def size_m(self) -> tuple[float, float]:
        """Extent of the board's corner grid (x, y), metres."""
        return float(self.corners[:, 0].max()), float(self.corners[:, 1].max())

    def detect(self, image: np.ndarray) -> Detection | None:
        """Find the board in a BGR or grey image; None when it is not found (or too little of it)."""
        return self.find(image)[0]

    def find(self, image: np.ndarray) -> tuple[Detection | None, str]:
        """The board in one image and a sentence saying which detector found it, or why none did.

        A chessboard is tried with the sector-based detector first (the more accurate one) and,
        where it fails (blur, low contrast, strong perspective in real photographs), with the
        classic detector (adaptive threshold, normalised image) refined by ``cornerSubPix``.
        """
        gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        if self.kind == "charuco":
            ch_corners, ch_ids, _, marker_ids = self.detector.detectBoard(gray)
            n = 0 if ch_ids is None else len(ch_ids)
            if n < MIN_CORNERS:
                markers = 0 if marker_ids is None else len(marker_ids)
                return None, (f"ChArUco: {n} corner(s) from {markers} marker(s), {MIN_CORNERS} needed "
                              "(board out of view, too small, blurred, or another dictionary?)")
            ids = ch_ids.reshape(-1).astype(np.int64)
            pts = ch_corners.reshape(-1, 2).astype(np.float64)
            return Detection(ids=ids, image=pts, object=self.corners[ids]), f"ChArUco: {n} corners"
        pattern = (self.cols, self.rows)
        found, pts = cv2.findChessboardCornersSB(gray, pattern,
                                                 cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_ACCURACY)
        detector = "sector"
        if not found:
            found, pts = cv2.findChessboardCorners(
                gray, pattern, cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
            detector = "classic"
            if found:
                pts = cv2.cornerSubPix(gray, pts.astype(np.float32), (11, 11), (-1, -1),
                                       (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.01))
        if not found:
            contrast = float(np.percentile(gray, 95) - np.percentile(gray, 5))
            return None, (f"chessboard {self.cols}x{self.rows}: neither the sector-based nor the classic "
                          f"detector found the whole grid (image contrast {contrast:.0f} grey levels; the "
                          "board must be seen whole, with every inner corner)")
        pts = self._canonical(gray, pts.reshape(-1, 2).astype(np.float64))
        ids = np.arange(len(pts))
        return (Detection(ids=ids, image=pts, object=self.corners[ids], detector=detector),
                f"chessboard: found by the {detector} detector")

    def _canonical(self, gray: np.ndarray, pts: np.ndarray) -> np.ndarray:
        """Chessboard corners in the order where the square between corners 0, 1, COLS, COLS+1 is
        dark (OpenCV may return the grid turned by 180°, which would flip the board frame between
        cameras)."""
        c = self.cols

        def brightness(i):
            centre = pts[[i, i + 1, i + c, i + c + 1]].mean(axis=0)
            x, y = (int(round(v)) for v in centre)
            patch = gray[max(y - 1, 0):y + 2, max(x - 1, 0):x + 2]
            return float(patch.mean()) if patch.size else 0.0
        return pts[::-1].copy() if brightness(0) > brightness(1) else pts

    def render(self, px_per_square: int = 80, margin_squares: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
        """A picture of the board (grey uint8, white margin) for synthetic views.

        Returns:
            image (H, W) and H_tex (3, 3): board-frame (x, y, 1) metres -> image pixel coordinates
            with pixel centres at integers (a board point at edge coordinate e lies at e - 0.5).
        """
        s = px_per_square / self.square                          # px per metre
        pad = int(round(margin_squares * px_per_square))
        if self.kind == "charuco":
            img = self.cv_board.generateImage((self.cols * px_per_square, self.rows * px_per_square),
                                              marginSize=0, borderBits=1)
            outer = 0.0                                          # origin at the outer corner
        else:
            cols, rows = self.cols + 1, self.rows + 1
            tile = (np.add.outer(np.arange(rows), np.arange(cols)) % 2 == 1).astype(np.uint8) * 255
            img = np.kron(tile, np.ones((px_per_square, px_per_square), np.uint8))
            outer = self.square                                  # inner corner 0 is one square in
        img = cv2.copyMakeBorder(img, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=255)
        off = pad + outer * s - 0.5
        H_tex = np.array([[s, 0, off], [0, s, off], [0, 0, 1.0]])
        return img, H_tex
