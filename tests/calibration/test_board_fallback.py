"""Chessboards as real photographs show them: where the sector-based detector fails, the classic one
(adaptive threshold + normalise, then cornerSubPix) finds the board, and every picture says which
detector found it or why none did."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from kagami.calibration.board import Board

BOARD = Board("chessboard:9x6:0.025")


def photographed(blur_px: float, contrast: float, perspective: float, seed: int):
    """A rendered chessboard seen at an angle, blurred, washed out, noisy and JPEG-compressed, with
    the true pixel positions of its inner corners (54, 2)."""
    rng = np.random.default_rng(seed)
    img, H_tex = BOARD.render(px_per_square=40)
    h, w = img.shape
    d = perspective * w
    src = np.float32([[0, 0], [w, 0], [w, h], [0, h]])
    dst = np.float32([[d, 0.1 * h], [w - 0.2 * d, 0], [w, h], [0.3 * d, h - 0.1 * d]]) + 80
    M = cv2.getPerspectiveTransform(src, dst)
    out = cv2.warpPerspective(img, M, (w + 160, h + 160), borderValue=200).astype(float)
    out = cv2.GaussianBlur((out - 128) * contrast + 128, (0, 0), blur_px)
    out = np.clip(out + rng.normal(0, 3, out.shape), 0, 255).astype(np.uint8)
    out = cv2.imdecode(cv2.imencode(".jpg", out, [cv2.IMWRITE_JPEG_QUALITY, 70])[1], cv2.IMREAD_GRAYSCALE)
    board_xy1 = np.c_[BOARD.corners[:, :2], np.ones(BOARD.n_corners)]
    tex = board_xy1 @ H_tex.T
    tex = tex[:, :2] / tex[:, 2:]
    # warpPerspective maps pixel centres (integers) through M
    true = cv2.perspectiveTransform(tex.reshape(-1, 1, 2).astype(np.float64), M.astype(np.float64))
    return out, true.reshape(-1, 2)


@pytest.mark.parametrize("blur_px,perspective,seed", [(1.5, 0.25, 1), (2.5, 0.0, 2), (2.5, 0.4, 3),
                                                      (3.5, 0.25, 4)])
def test_classic_detector_finds_low_contrast_blurred_boards_the_sector_detector_misses(blur_px, perspective, seed):
    image, true = photographed(blur_px, contrast=0.1, perspective=perspective, seed=seed)
    sector, _ = cv2.findChessboardCornersSB(image, (9, 6), cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_ACCURACY)
    assert not sector, "this picture no longer defeats the sector-based detector: make it harder"
    det, why = BOARD.find(image)
    assert det is not None, why
    assert det.detector == "classic" and "classic" in why
    err = np.linalg.norm(det.image - true, axis=1)
    # 25 grey levels of contrast under 3 levels of noise: a noise-limited fit, unbiased
    assert np.median(err) < 1.2 and err.max() < 4.0, f"corner error median {np.median(err):.2f} px"
    assert np.linalg.norm(np.mean(det.image - true, axis=0)) < 0.3


def test_a_clear_board_is_found_by_the_sector_detector_first():
    image, true = photographed(1.0, contrast=1.0, perspective=0.25, seed=5)
    det, why = BOARD.find(image)
    assert det is not None and det.detector == "sector", why
    assert np.median(np.linalg.norm(det.image - true, axis=1)) < 0.3


def test_a_picture_without_the_board_says_why():
    blank = np.full((480, 640), 128, np.uint8)
    det, why = BOARD.find(blank)
    assert det is None
    assert "neither the sector-based nor the classic detector" in why and "9x6" in why
    assert BOARD.detect(blank) is None
