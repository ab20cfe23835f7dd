"""A blob shared by several labels (a hand in front of the face, hands touching): where each is.

See :func:`resolve`.  Positions are full-resolution pixels; the segmentation's labels are at its
reduced resolution.
"""
from __future__ import annotations

import cv2
import numpy as np

from . import appearance
from .segment import Segmentation, components

FACE = 0
HIDDEN_FRAMES = 8           # a hidden hand is reported at its prediction this many frames at most


def resolve(tracks: list, members: list[int], seg: Segmentation, cand, gray) -> dict:
    """Update the tracks sharing one blob; label -> report, or None where the blob hides it.

    Args:
        tracks: the tracker's three :class:`~kagami.blob_tracker.tracker.Track` (face, left, right).
        members: indices of the tracks sharing ``cand`` (a :class:`Candidate` of ``seg``).
        gray: (H, W) uint8 full-res grey frame for the templates, or None.

    Each member's appearance template is searched around its prediction (on the shared blob
    only); two hands matched at the same place are both left unplaced (the hands look alike: the
    match says nothing about which is which; a hand in front of the face may overlap it).  A
    placed member reports with confidence <= 0.5 (half its match score).  Without a match:

    - the face, if dominant (1.8x the others' area: the face under a hand), takes the local
      centroid of the blob around its prediction (confidence 0.4);
    - a hand that was still takes the centroid of what the placed members' ellipses leave of the
      blob, if that is at least 30 % of its area and near its prediction (confidence 0.3: a hand
      lying still while the other passes over it);
    - otherwise it is hidden (behind the other hand): kept at its constant-velocity prediction,
      reported there (confidence 0.15, source ``predicted``) while that lies on the shared blob for
      at most ``HIDDEN_FRAMES`` frames, missing after that.
    """
    found = {}
    for t in members:
        tr = tracks[t]
        f = None
        if gray is not None and tr.template is not None:
            f = appearance.locate(gray, tr.template, tr.predict(), 0.5 * float(max(tr.size)) + 8)
            if f is not None and _label_at(seg, f[0]) != cand.index:
                f = None        # a match must lie on the shared blob
            if f is not None and t != FACE and _nearer_another_hand(tracks, members, t, f[0]):
                f = None        # it found the other hand (hands look alike): not this one
        found[t] = f
    placed = []
    for t in members:                 # two hands matched at one place: neither is trusted
        f = found[t]
        if f is None:
            continue
        clash = [j for j in placed if FACE not in (t, j) and np.linalg.norm(f[0] - found[j][0])
                 < 0.5 * min(tracks[t].size.min(), tracks[j].size.min())]
        if clash:
            found[t] = None
            for j in clash:
                found[j] = None
                placed.remove(j)
        else:
            placed.append(t)
    out = {}
    for t in members:
        tr = tracks[t]
        partners = [tracks[j].label for j in members if j != t]
        dominant = t == FACE and all(tr.area >= 1.8 * tracks[j].area for j in members if j != t)
        pred = tr.predict()
        tr.merged = True
        tr.merged_frames += 1
        if found[t] is not None:
            est, conf, source = found[t][0], 0.5 * found[t][1], "template"
            tr.vel = 0.7 * tr.vel + 0.3 * (est - tr.pos)
            tr.hidden = 0
        elif dominant:
            est, conf, source = _mean_shift(seg, cand.index, pred, tr.size), 0.4, "local"
            tr.vel = 0.7 * tr.vel
            tr.hidden = 0
        elif placed and float(np.linalg.norm(tr.vel)) < 3.0 and (rest := _remainder(
                seg, cand.index, [tracks[j] for j in placed], 0.3 * tr.area)) is not None \
                and np.linalg.norm(rest - pred) < 0.6 * float(max(tr.size)):
            est, conf, source = rest, 0.3, "remainder"   # what the placed members leave
            tr.vel = 0.5 * tr.vel                         # a still hand stays still
            tr.hidden = 0
        else:
            tr.pos = tr.pos + tr.vel
            tr.vel = 0.98 * tr.vel          # constant velocity through a short occlusion
            tr.hidden += 1
            if tr.hidden > HIDDEN_FRAMES or _label_at(seg, tr.pos) != cand.index:
                out[tr.label] = None
                continue
            est, conf, source = tr.pos, 0.15, "predicted"   # briefly hidden, still on the blob
        tr.pos = est
        w, h = tr.size
        box = (int(round(est[0] - w / 2)), int(round(est[1] - h / 2)), int(w), int(h))
        out[tr.label] = report(est, tr.area, box, cand.orientation_rad, conf, tr.track_id, partners,
                                source)
    return out


def _nearer_another_hand(tracks: list, members: list[int], t: int, p: np.ndarray) -> bool:
    """The point ``p`` lies nearer another merged hand's prediction than hand ``t``'s own."""
    own = float(np.linalg.norm(p - tracks[t].predict()))
    return any(float(np.linalg.norm(p - tracks[j].predict())) < own
               for j in members if j not in (t, FACE))


def _remainder(seg: Segmentation, index: int, placed: list, min_area: float) -> np.ndarray | None:
    """Centroid (full-res [u, v]) of the largest part of blob ``index`` outside the ellipses
    (each track's box-inscribed ellipse at its position) of the ``placed`` tracks, or None if that
    part is smaller than ``min_area`` full-res pixels."""
    unit = 1.0 / seg.scale
    shift = 0.5 * (unit - 1.0)
    mask = cv2.compare(seg.labels, int(index), cv2.CMP_EQ)
    for tr in placed:
        c = (tr.pos - shift) / unit
        axes = (int(max(1, tr.size[0] / unit / 2)), int(max(1, tr.size[1] / unit / 2)))
        cv2.ellipse(mask, (int(round(c[0])), int(round(c[1]))), axes, 0, 0, 360, 0, -1)
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    n, lab, stats, cents = components(mask)
    if n < 2:
        return None
    best = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    if stats[best, cv2.CC_STAT_AREA] * unit * unit < min_area:
        return None
    return cents[best] * unit + shift


def _label_at(seg: Segmentation, p) -> int:
    """Component label at full-res pixel ``p`` (0 outside the image)."""
    unit = 1.0 / seg.scale
    x, y = int(round((p[0] - 0.5 * (unit - 1)) / unit)), int(round((p[1] - 0.5 * (unit - 1)) / unit))
    h, w = seg.labels.shape
    return int(seg.labels[y, x]) if 0 <= x < w and 0 <= y < h else 0


def is_clean(b: dict | None, min_conf: float = 0.0) -> bool:
    """A report of the label's own blob (``source: "blob"``) with confidence >= ``min_conf``: what
    the cross-view checks trust another camera's report to be."""
    return b is not None and b.get("source") == "blob" and b.get("confidence", 0.0) >= min_conf


def report(c, area, bbox, theta, conf, tid, merged_with, source="blob") -> dict:
    """One label's entry of the ``blobs`` message (docs/contracts.md, schemas/blobs.schema.json)."""
    return {"centroid": [float(c[0]), float(c[1])], "area": float(area),
            "bbox": [int(v) for v in bbox], "orientation_rad": float(theta),
            "confidence": float(round(conf, 3)), "track_id": int(tid), "merged_with": list(merged_with),
            "source": source}


def tall_columns_centre(seg: Segmentation, cand, frac: float = 0.8) -> np.ndarray | None:
    """Full-res [u, v] centroid of candidate ``cand``'s pixels in the columns at least ``frac`` as
    tall as its tallest column; None if it has none."""
    unit = 1.0 / seg.scale
    shift = 0.5 * (unit - 1.0)
    h, w = seg.labels.shape
    bx, by, bw, bh = cand.bbox
    x0, y0 = max(0, int(bx / unit) - 1), max(0, int(by / unit) - 1)
    x1, y1 = min(w, int((bx + bw) / unit) + 2), min(h, int((by + bh) / unit) + 2)
    comp = seg.labels[y0:y1, x0:x1] == cand.index
    heights = comp.sum(axis=0)
    if not heights.any():
        return None
    tall = heights >= frac * heights.max()
    ys, xs = np.nonzero(comp & tall[None, :])
    return np.array([xs.mean() + x0, ys.mean() + y0]) * unit + shift


def _mean_shift(seg: Segmentation, index: int, start: np.ndarray, size: np.ndarray, steps: int = 4) -> np.ndarray:
    """Centroid of component ``index``'s pixels in a window of ``size`` (full-res w, h) moved from
    ``start`` (full-res [u, v]) a few mean-shift steps; the start if the window holds none."""
    unit = 1.0 / seg.scale
    shift = 0.5 * (unit - 1.0)
    p = (np.asarray(start, float) - shift) / unit
    half = np.maximum(np.asarray(size, float) / unit / 2, 2.0)
    lab = seg.labels
    h, w = lab.shape
    for _ in range(steps):
        x0, x1 = int(max(0, p[0] - half[0])), int(min(w, p[0] + half[0] + 1))
        y0, y1 = int(max(0, p[1] - half[1])), int(min(h, p[1] + half[1] + 1))
        if x1 <= x0 or y1 <= y0:
            break
        ys, xs = np.nonzero(lab[y0:y1, x0:x1] == index)
        if len(xs) == 0:
            break
        q = np.array([xs.mean() + x0, ys.mean() + y0])
        if np.linalg.norm(q - p) < 0.25:
            p = q
            break
        p = q
    return p * unit + shift
