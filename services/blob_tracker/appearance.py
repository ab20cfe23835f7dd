"""Appearance templates: where a hand is while it shares a blob with the face or the other hand.

Inside a merged blob colour says nothing (all skin), but the hand's outline and shading still do.
Each track keeps a grey full-resolution patch of its last confidently seen blob, with the blob's
mask; during a merge the smaller members are searched for with masked normalised cross-correlation
(``cv2.matchTemplate``, ``TM_CCORR_NORMED`` on mean-removed patches) in a window around their
prediction.  A weak best match (< ``min_score``) gives nothing, and the caller falls back.
"""
from __future__ import annotations

import dataclasses

import cv2
import numpy as np


@dataclasses.dataclass
class Template:
    """A grey patch (h, w) float32, its mask (h, w) uint8, and the blob centroid inside it (u, v)."""

    patch: np.ndarray
    mask: np.ndarray
    offset: np.ndarray


def grab(gray: np.ndarray, labels: np.ndarray, index: int, scale: float, bbox, centroid,
         pad: int = 3, min_std: float = 4.0) -> Template | None:
    """The template of one blob.

    Args:
        gray: (H, W) uint8 full-resolution grey frame.
        labels: (h, w) int32 reduced-resolution component labels; ``index`` is the blob's.
        scale: reduced / full resolution.
        bbox: the blob's full-res (x, y, w, h); centroid: its full-res [u, v].
        min_std: grey-level spread inside the blob below which it is too flat to be a template.
    """
    H, W = gray.shape
    x, y, w, h = bbox
    x0, y0 = max(0, x - pad), max(0, y - pad)
    x1, y1 = min(W, x + w + pad), min(H, y + h + pad)
    if x1 - x0 < 6 or y1 - y0 < 6:
        return None
    patch = gray[y0:y1, x0:x1].astype(np.float32)
    # the blob's own pixels, from the reduced-resolution labels, at full resolution
    unit = 1.0 / scale
    lx0, ly0 = int(x0 / unit), int(y0 / unit)
    lx1, ly1 = int(np.ceil(x1 / unit)), int(np.ceil(y1 / unit))
    small = (labels[ly0:ly1, lx0:lx1] == index).astype(np.uint8) * 255
    up = cv2.resize(small, (int((lx1 - lx0) * unit), int((ly1 - ly0) * unit)), interpolation=cv2.INTER_NEAREST)
    ox, oy = int(x0 - lx0 * unit), int(y0 - ly0 * unit)
    mask = np.zeros(patch.shape, np.uint8)
    sub = up[oy:oy + patch.shape[0], ox:ox + patch.shape[1]]
    mask[:sub.shape[0], :sub.shape[1]] = sub
    inner = cv2.erode(mask, np.ones((5, 5), np.uint8))
    if np.count_nonzero(inner) < 20 or float(patch[inner > 0].std()) < min_std:
        return None            # a flat blob carries no appearance of its own
    mask = cv2.dilate(mask, np.ones((3, 3), np.uint8))
    return Template(patch, mask, np.asarray(centroid, float) - (x0, y0))


def locate(gray: np.ndarray, tpl: Template, around: np.ndarray, radius: float,
           min_score: float = 0.7) -> tuple[np.ndarray, float] | None:
    """Best match of ``tpl`` with its centroid within ``radius`` px of ``around`` (full-res [u, v]).

    Returns:
        (centroid (2,), score) or None when the window leaves the image or the match is weak.
    """
    H, W = gray.shape
    th, tw = tpl.patch.shape
    r = int(np.ceil(radius))
    x0 = int(round(around[0] - tpl.offset[0])) - r
    y0 = int(round(around[1] - tpl.offset[1])) - r
    x0c, y0c = max(0, x0), max(0, y0)
    x1c, y1c = min(W, x0 + tw + 2 * r), min(H, y0 + th + 2 * r)
    if x1c - x0c < tw + 2 or y1c - y0c < th + 2:
        return None
    win = gray[y0c:y1c, x0c:x1c].astype(np.float32)
    res = cv2.matchTemplate(win, tpl.patch, cv2.TM_CCOEFF_NORMED, mask=tpl.mask)
    res[~np.isfinite(res)] = -1.0
    # prefer matches near the prediction: -0.1 at radius / 2, -0.4 at the radius
    ys, xs = np.mgrid[0:res.shape[0], 0:res.shape[1]]
    cx, cy = around[0] - tpl.offset[0] - x0c, around[1] - tpl.offset[1] - y0c
    pen = 0.4 * ((xs - cx) ** 2 + (ys - cy) ** 2) / max(radius, 1.0) ** 2
    _, _, _, loc = cv2.minMaxLoc((res - pen).astype(np.float32))
    score = float(res[loc[1], loc[0]])
    if score < min_score:
        return None
    # sub-pixel peak by a parabola through the neighbours
    px, py = float(loc[0]), float(loc[1])
    lx, ly = loc
    if 0 < lx < res.shape[1] - 1:
        a, b, c = res[ly, lx - 1], res[ly, lx], res[ly, lx + 1]
        den = a - 2 * b + c
        px += 0.5 * (a - c) / den if den < 0 else 0.0
    if 0 < ly < res.shape[0] - 1:
        a, b, c = res[ly - 1, lx], res[ly, lx], res[ly + 1, lx]
        den = a - 2 * b + c
        py += 0.5 * (a - c) / den if den < 0 else 0.0
    return np.array([x0c + px, y0c + py]) + tpl.offset, float(score)
