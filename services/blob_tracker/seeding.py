"""Start-up of the colour model (``skin_model: auto``): which pixels are the user's skin.

Before anything is learned, skin-like clutter (cardboard, wood, beige walls) passes the permissive
YCrCb rule as easily as the face does, and may even touch it.  :func:`dominant_skin` picks, inside a
region, the skin-like colour that dominates *near a given point* (votes weighted by a Gaussian
around it), then keeps the connected patch of pixels of about that colour (hue within ``dh``,
saturation within ``ds``) that is large and near; a patch far too large or too small for a face
(a wall, a speck) sends it to the next most voted colour.  Used around the calibrated rest-pose face position for a
tentative model, and inside the tracked face blob for the final one.
"""
from __future__ import annotations

import cv2
import numpy as np

from .skin import BINS, DARK, permissive_mask, to_hsv
from .segment import DISC3, components


def dominant_skin(bgr: np.ndarray, region: np.ndarray | None, centre, sigma: float,
                  min_px: float, max_px: float, dh: int = 10, ds: int = 16, tries: int = 3) -> np.ndarray | None:
    """(H, W) uint8 0/255 mask of the dominant skin-coloured patch near ``centre``, or None.

    Args:
        bgr: (H, W, 3) uint8 image (reduced resolution is fine).
        region: (H, W) uint8 mask of where to look (None: everywhere).
        centre: (u, v) pixel the face is expected at, in ``bgr``'s pixels.
        sigma: Gaussian vote weight width, pixels (about the face radius).
        min_px, max_px: a patch of fewer or more pixels is not a face (try the next colour).
        dh, ds: hue and saturation tolerance around the winning colour (0..255 units).
        tries: colours tried, most voted first.
    """
    hsv = to_hsv(bgr)
    perm = permissive_mask(cv2.cvtColor(bgr, cv2.COLOR_BGR2YCrCb))
    perm[hsv[..., 2] < DARK] = 0
    if region is not None:
        perm = cv2.bitwise_and(perm, region)
    ys, xs = np.nonzero(perm)
    if len(xs) < min_px:
        return None
    w = np.exp(-((xs - centre[0]) ** 2 + (ys - centre[1]) ** 2) / (2.0 * sigma**2))
    width = 256 // BINS
    hb = hsv[ys, xs, 0] // width
    sb = hsv[ys, xs, 1] // width
    votes = np.bincount(hb.astype(np.int64) * BINS + sb, weights=w, minlength=BINS * BINS)
    votes = cv2.GaussianBlur(votes.reshape(BINS, BINS).astype(np.float32), (0, 0), 1.0)
    for _ in range(tries):
        hi, si = np.unravel_index(int(np.argmax(votes)), votes.shape)
        if votes[hi, si] <= 0:
            break
        votes[max(0, hi - 3):hi + 4, max(0, si - 3):si + 4] = 0      # next try: another colour
        patch = _patch(hsv, perm, ((hi + 0.5) * width, (si + 0.5) * width), centre, sigma, dh, ds)
        if patch is not None and min_px <= np.count_nonzero(patch) <= max_px:
            return patch
    return None


def _patch(hsv, perm, mode, centre, sigma, dh, ds) -> np.ndarray | None:
    """The connected patch of pixels of about colour ``mode`` (H, S) that best fits near ``centre``."""
    d_h = np.abs(((hsv[..., 0].astype(np.int16) - int(mode[0]) + 128) % 256) - 128)
    d_s = np.abs(hsv[..., 1].astype(np.int16) - int(mode[1]))
    near = ((d_h <= dh) & (d_s <= ds)).astype(np.uint8) * 255 & perm
    near = cv2.morphologyEx(near, cv2.MORPH_OPEN, DISC3)
    n, lab, stats, cents = components(near)
    if n < 2:
        return None
    d2 = ((cents[1:, 0] - centre[0]) ** 2 + (cents[1:, 1] - centre[1]) ** 2) / (2.0 * (2 * sigma) ** 2)
    score = stats[1:, cv2.CC_STAT_AREA] * np.exp(-d2)
    best = 1 + int(np.argmax(score))
    return (lab == best).astype(np.uint8) * 255
