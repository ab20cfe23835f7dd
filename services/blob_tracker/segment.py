"""Skin segmentation of one frame: colour model x motion gate, morphology, connected components.

Work happens at reduced resolution (``scale``, default 1/2: a quarter of the pixels), then each
kept component is refined at full resolution inside its bounding box, so centroids keep full-res,
sub-pixel precision.  Pixel convention: the centre of the top-left pixel is (0, 0); a half-res pixel
i covers full-res pixels 2i and 2i+1, so its centre is full-res 2i + 0.5.
"""
from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np

from .background import BackgroundModel
from .skin import SkinModel

# the 3x3 and 5x5 discs of every opening, closing and dilation of a skin mask in the tracker
DISC3 = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (3, 3))
DISC5 = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))


@dataclasses.dataclass
class Candidate:
    """One skin blob of a frame (full-resolution pixel units).

    Attributes:
        index: its component label in :attr:`Segmentation.labels`.
        centroid: (2,) [u, v] sub-pixel centroid.
        area: pixel count at full resolution.
        bbox: (x, y, w, h) integer bounding box.
        orientation_rad: major-axis angle from the image +u axis toward +v, in (-pi/2, pi/2].
        elongation: major / minor axis length ratio (>= 1).
        moving: fraction of its pixels that differ from the background (0..1).
        skin: mean skin probability of its pixels (0..1).
        border: it touches the image border.
        fill: share of its bounding box it covers (an ellipse ~0.785, a box 1.0).
    """

    index: int
    centroid: np.ndarray
    area: float
    bbox: tuple[int, int, int, int]
    orientation_rad: float
    elongation: float
    moving: float
    skin: float
    border: bool
    fill: float = 0.785


@dataclasses.dataclass
class Segmentation:
    """The result of one frame: candidates (largest first) and the reduced-resolution images.

    Attributes:
        candidates: kept blobs, largest first.
        labels: (h, w) int32 component labels at reduced resolution (0 = none).
        mask: (h, w) uint8 final skin mask at reduced resolution.
        small: (h, w, 3) uint8 BGR image at reduced resolution.
        scale: reduced / full resolution.
        skin: (h, w) uint8 skin mask at reduced resolution before the motion gate and the
            morphology (where a hand too small to be a blob may still be looked for).
    """

    candidates: list[Candidate]
    labels: np.ndarray
    mask: np.ndarray
    small: np.ndarray
    scale: float
    skin: np.ndarray | None = None


def components(mask: np.ndarray):
    """8-connected components of an (h, w) uint8 mask (non-zero = in), with their stats.

    Returns:
        ``cv2.connectedComponentsWithStats``'s (n, (h, w) int32 labels, (n, 5) stats, (n, 2)
        centroids), label 0 the background.  Grana's algorithm gives the same labels as OpenCV's
        default for 8-connectivity (Spaghetti) in a third of the time here: 0.27 against 0.74 ms
        at 320x240, 0.9 against 2.7 ms at 640x480 (one thread, OpenCV 5.1).
    """
    return cv2.connectedComponentsWithStatsWithAlgorithm(mask, 8, cv2.CV_32S, cv2.CCL_GRANA)


def touches_border(x: int, y: int, bw: int, bh: int, w: int, h: int) -> bool:
    """A component's bounding box (x, y, bw, bh) reaches the edge of a (w, h) image: the part may go
    on outside it, and its centroid lies inward of the part's."""
    return x == 0 or y == 0 or x + bw == w or y + bh == h


def restore_held(raw: np.ndarray, opened: np.ndarray, hold: np.ndarray, min_px: int = 4) -> np.ndarray:
    """``opened`` (the (h, w) uint8 skin mask ``raw`` after its 3x3 opening) with the blobs of
    ``raw`` that the opening erased whole put back, where they overlap ``hold`` (a track's region
    last frame).  The opening removes specks of noise, and with them a hand 2-3 px wide (a far
    camera's hand edge-on: the CMU clip where it puts the climber, 11-15 px, for 8 frames); a
    blob where a hand was tracked a frame ago is that hand, not noise.  (A blob to put back has
    pixels in ``hold`` that the opening erased: where there are none, as in most frames, the
    whole-mask labelling is skipped.)"""
    lost = cv2.bitwise_and(cv2.bitwise_and(raw, hold), cv2.bitwise_not(opened))
    if not cv2.countNonZero(lost):
        return opened
    n, labels, stats, _ = components(raw)
    if n <= 1:
        return opened
    touched = np.zeros(n, bool)
    touched[np.unique(labels[hold > 0])] = True
    near = cv2.dilate(opened, DISC5, iterations=2)    # (what survived, and what the closing joins to it)
    touched[np.unique(labels[near > 0])] = False
    touched[0] = False
    touched[1:] &= stats[1:, cv2.CC_STAT_AREA] >= min_px
    if not touched.any():
        return opened
    return cv2.bitwise_or(opened, (touched[labels] * 255).astype(np.uint8))


def moments_blob(mask: np.ndarray, offset=(0.0, 0.0), unit: float = 1.0):
    """Centroid, area, orientation and elongation of a binary mask from its image moments.

    Args:
        mask: (h, w) uint8 mask (non-zero = in).
        offset: (u, v) added to the centroid after scaling (ROI origin, pixel-centre shift).
        unit: full-res pixels per mask pixel (2 for a half-res mask).
    Returns:
        (centroid (2,), area in full-res px, orientation_rad, elongation) or None if empty.
    """
    m = cv2.moments(mask, binaryImage=True)
    if m["m00"] <= 0:
        return None
    cu, cv = m["m10"] / m["m00"], m["m01"] / m["m00"]
    mu20, mu02, mu11 = m["mu20"] / m["m00"], m["mu02"] / m["m00"], m["mu11"] / m["m00"]
    theta = 0.5 * math.atan2(2 * mu11, mu20 - mu02)
    common = math.sqrt(max(0.0, 4 * mu11**2 + (mu20 - mu02) ** 2))
    l1, l2 = (mu20 + mu02 + common) / 2, (mu20 + mu02 - common) / 2
    elong = math.sqrt(l1 / l2) if l2 > 1e-9 else 10.0
    centroid = np.array([cu * unit + offset[0], cv * unit + offset[1]])
    return centroid, m["m00"] * unit * unit, theta, elong


class Segmenter:
    """Skin blobs of one camera's frames.

    Args:
        skin: the colour model (seeded or not; unseeded uses the permissive rule).
        background: the motion model of this camera.
        scale: working resolution, (0, 1]; 0.5 halves each side.
        min_area_px: smallest blob kept, in full-res pixels.
        max_candidates: at most this many blobs (the largest) are returned.
        refine: recompute each blob's moments at full resolution inside its bbox.
        keep_fraction: a blob overlapping ``hold`` (where a track was last frame) is kept down to
            this fraction of ``min_area_px``: a small hand at the size limit (a far camera's 11-17 px
            hand) is not dropped and re-acquired on alternate frames.
    """

    def __init__(self, skin: SkinModel, background: BackgroundModel, scale: float = 0.5,
                 min_area_px: float = 120.0, max_candidates: int = 6, refine: bool = True,
                 keep_fraction: float = 0.5):
        self.skin = skin
        self.background = background
        self.scale = float(scale)
        self.min_area_px = float(min_area_px)
        self.max_candidates = int(max_candidates)
        self.refine = bool(refine)
        self.keep_fraction = float(keep_fraction)

    def small(self, image: np.ndarray) -> np.ndarray:
        if self.scale >= 1.0:
            return image
        h, w = image.shape[:2]
        size = (max(1, round(w * self.scale)), max(1, round(h * self.scale)))
        return cv2.resize(image, size, interpolation=cv2.INTER_AREA)

    def segment(self, image: np.ndarray, keep: np.ndarray | None = None, gate: bool = True,
                hold: np.ndarray | None = None) -> Segmentation:
        """Segment one (H, W, 3) uint8 BGR frame.

        Args:
            image: the full-resolution frame.
            keep: optional (h, w) uint8 mask at reduced resolution where skin is accepted even if
                it does not move (the tracked blobs' last regions, dilated).
            gate: apply the motion gate (False at start-up, to find a still face).
            hold: optional (h, w) uint8 mask at reduced resolution of the tracked blobs' last
                regions: a blob overlapping it is kept down to ``keep_fraction`` of the minimum
                area (hysteresis: a track is followed through frames where it is smaller than a
                new blob must be).
        """
        small = self.small(image)
        if self.skin.seeded:
            prob = self.skin.probability(small)
            skin = self.skin.threshold_mask(prob)
        else:
            prob, skin = None, self.skin.mask(small)
        fg = self.background.foreground(small)
        if gate and self.background.ready:
            allowed = fg if keep is None else cv2.bitwise_or(fg, keep)
            mask = cv2.bitwise_and(skin, allowed)
        else:
            mask = skin
        opened = cv2.morphologyEx(mask, cv2.MORPH_OPEN, DISC3)
        if hold is not None and gate and self.background.ready:
            opened = restore_held(mask, opened, hold)
        mask = cv2.morphologyEx(opened, cv2.MORPH_CLOSE, DISC5)
        n, labels, stats, cents = components(mask)
        unit = 1.0 / self.scale
        shift = 0.5 * (unit - 1.0)             # half-res pixel centre -> full-res coordinates
        areas = stats[1:, cv2.CC_STAT_AREA].astype(np.float64) * unit * unit
        smallest = np.full(len(areas), self.min_area_px)
        if hold is not None and self.keep_fraction < 1.0 and len(areas):
            # hysteresis: a blob where a track was is followed down to keep_fraction of the minimum
            held = np.bincount(labels[hold > 0], minlength=n)[1:] > 0
            smallest[held] *= self.keep_fraction
        order = [i + 1 for i in np.argsort(-areas) if areas[i] >= smallest[i]][: self.max_candidates]
        cands = []
        h, w = mask.shape
        for k in order:
            x, y, bw, bh = (int(v) for v in stats[k, :4])
            comp = cv2.compare(labels[y:y + bh, x:x + bw], int(k), cv2.CMP_EQ)       # 0/255
            n_px = float(stats[k, cv2.CC_STAT_AREA])
            moving = cv2.countNonZero(cv2.bitwise_and(fg[y:y + bh, x:x + bw], comp)) / n_px
            skin_mean = (cv2.mean(prob[y:y + bh, x:x + bw], mask=comp)[0] / 255.0
                         if prob is not None else 0.5)
            border = touches_border(x, y, bw, bh, w, h)
            res = self._refine(image, comp, x, y, unit) if self.refine and unit > 1.0 else None
            if res is None:
                res = moments_blob(comp, offset=(x * unit + shift, y * unit + shift), unit=unit)
                fx, fy = int(x * unit), int(y * unit)
                fbox = (fx, fy, int(bw * unit), int(bh * unit))
            else:
                res, fbox = res
            cent, area, theta, elong = res
            fill = n_px / float(bw * bh)
            cands.append(Candidate(k, cent, area, fbox, theta, elong, moving, skin_mean, border, fill))
        return Segmentation(cands, labels, mask, small, self.scale, skin)

    def _refine(self, image, comp, x, y, unit):
        """Full-res moments of the skin pixels inside the up-scaled component (None if empty)."""
        H, W = image.shape[:2]
        x0, y0 = int(x * unit), int(y * unit)
        x1 = min(W, int((x + comp.shape[1]) * unit))
        y1 = min(H, int((y + comp.shape[0]) * unit))
        roi = image[y0:y1, x0:x1]
        if roi.size == 0:
            return None
        up = cv2.resize(comp, (x1 - x0, y1 - y0), interpolation=cv2.INTER_NEAREST)
        up = cv2.dilate(up, DISC3)
        sk = self.skin.mask(roi, blur=5)
        full = cv2.bitwise_and(sk, sk, mask=up)
        full = cv2.morphologyEx(full, cv2.MORPH_CLOSE, DISC5)
        full = cv2.bitwise_and(full, full, mask=up)
        res = moments_blob(full, offset=(x0, y0), unit=1.0)
        if res is None or res[1] < 0.3 * cv2.countNonZero(comp) * unit * unit:
            return None
        bx, by, bw, bh = cv2.boundingRect(full)
        return res, (x0 + bx, y0 + by, bw, bh)
