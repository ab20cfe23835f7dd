"""Start-up of the colour model (``skin_model: auto``): which pixels are the user's skin.

Before anything is learned, skin-like clutter (cardboard, wood, beige walls) passes the permissive
YCrCb rule as easily as the face does, and may even touch it.  :func:`dominant_skin` picks, inside a
region, the skin-like colour that dominates *near a given point* (votes weighted by a Gaussian
around it), then keeps the largest connected patch of pixels of about that colour (hue within
``dh``, saturation within ``ds``).  Used around the calibrated rest-pose face position for a
tentative model, and inside the tracked face blob for the final one.
"""
from __future__ import annotations

import cv2
import numpy as np

from .skin import BINS, DARK, permissive_mask, to_hsv

_K3 = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (3, 3))


def dominant_skin(bgr: np.ndarray, region: np.ndarray | None, centre, sigma: float,
                  min_px: float, dh: int = 10, ds: int = 16) -> np.ndarray | None:
    """(H, W) uint8 0/255 mask of the dominant skin-coloured patch near ``centre``, or None.

    Args:
        bgr: (H, W, 3) uint8 image (reduced resolution is fine).
        region: (H, W) uint8 mask of where to look (None: everywhere).
        centre: (u, v) pixel the face is expected at, in ``bgr``'s pixels.
        sigma: Gaussian vote weight width, pixels (about the face radius).
        min_px: fewer pixels in the winning patch -> None.
        dh, ds: hue and saturation tolerance around the winning colour (0..255 units).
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
    h0, s0 = (np.array(np.unravel_index(int(np.argmax(votes)), votes.shape)) + 0.5) * width
    d_h = np.abs(((hsv[..., 0].astype(np.int16) - int(h0) + 128) % 256) - 128)
    d_s = np.abs(hsv[..., 1].astype(np.int16) - int(s0))
    near = ((d_h <= dh) & (d_s <= ds)).astype(np.uint8) * 255 & perm
    near = cv2.morphologyEx(near, cv2.MORPH_OPEN, _K3)
    n, lab, stats, cents = cv2.connectedComponentsWithStats(near)
    if n < 2:
        return None
    # the patch nearest the centre among the big ones (a weight per patch: area x closeness)
    d2 = ((cents[1:, 0] - centre[0]) ** 2 + (cents[1:, 1] - centre[1]) ** 2) / (2.0 * (2 * sigma) ** 2)
    score = stats[1:, cv2.CC_STAT_AREA] * np.exp(-d2)
    best = 1 + int(np.argmax(score))
    if stats[best, cv2.CC_STAT_AREA] < min_px:
        return None
    return (lab == best).astype(np.uint8) * 255
