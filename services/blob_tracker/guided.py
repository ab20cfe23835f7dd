"""A hand one view misses, looked for where another view says it is (a far camera's small hand).

A camera 4-5 m from the user sees a hand as a few dozen pixels, and at times as 6-11 skin pixels (a
hand edge-on, blended with the sleeve at its rim): the morphological opening and the size a new blob
needs (both there against noise) drop it in that view while another view tracks it well.  The other
view's ray through its hand is a segment of this view's image -- its epipolar line between the
depths where the ray passes within ``reach_m`` of the face -- and the hand is on it.

:class:`GuidedSearch` looks there, in this view's skin mask before the opening and without the
motion gate (a still hand has been absorbed by the background): skin components that cross the
band of ``band_px`` around the segment, that no other label's blob holds, of at least ``min_px``
working pixels and smaller than the face; the one with most pixels in the band is the hand.  It is
reported with ``source: "guided"`` and confidence ``confidence`` (the triangulator takes it like any
report: its ray meets the guiding view's by construction, which is why only a blob no other label
explains, of skin, within reach of the face, counts).  The face in 3D is where this view's face and
the guiding view's face rays meet (within ``face_gap_m``); without both, nothing is searched.

The views of a tick are processed in turn, so a camera is guided by the other cameras' reports of
the same tick or, for the camera processed first, of the tick before (the band widened by
``stale_px`` for what a hand moves in a tick).  Only clean reports guide (the label's own blob,
confidence >= ``min_conf``), never a guided one.
"""
from __future__ import annotations

import numpy as np
import cv2

from .agreement import HANDS, ray_gap, ray_midpoint
from .merge import report
from .segment import components
from .tracker import LABELS



class GuidedSearch:
    """Cross-view search for the hands a camera of this process misses.

    Args:
        reach_m: the hand lies within this distance of the face (metres).
        band_px: half-width of the searched band around the other view's ray (working pixels).
        stale_px: added to the band per tick of age of the guiding report.
        min_px: smallest component (working pixels).
        min_conf: the guiding report's smallest confidence.
        confidence: the confidence a guided report gets.
        face_gap_m: the two views' face rays must pass this close for a face point.
    """

    def __init__(self, reach_m: float = 1.0, band_px: float = 2.0, stale_px: float = 6.0, min_px: int = 3,
                 min_conf: float = 0.8, confidence: float = 0.45, face_gap_m: float = 0.05):
        self.reach_m, self.band_px, self.stale_px = float(reach_m), float(band_px), float(stale_px)
        self.min_px, self.min_conf, self.confidence = int(min_px), float(min_conf), float(confidence)
        self.face_gap_m = float(face_gap_m)
        self.latest: dict[str, tuple[int, dict]] = {}     # camera -> (tick, label -> (2,) clean px)

    def after_step(self, name: str, tick: int, blobs: dict, states: dict) -> int:
        """Record camera ``name``'s clean reports of ``tick``; fill the hands it misses (in
        ``blobs``, in place) from the other cameras.  Returns how many were found."""
        self.latest[name] = (tick, {lab: np.asarray(b["centroid"], float) for lab, b in blobs.items()
                                    if b is not None and b.get("source") == "blob"
                                    and b.get("confidence", 0.0) >= self.min_conf})
        state = states.get(name)
        if state is None or state.last_seg is None or state.last_seg.skin is None or blobs.get("face") is None:
            return 0
        found = 0
        for lab in HANDS:
            if blobs.get(lab) is not None:
                continue
            for other, (t, clean) in sorted(self.latest.items(), key=lambda kv: -kv[1][0]):
                age = tick - t
                if other == name or other not in states or not 0 <= age <= 1 or lab not in clean:
                    continue
                face = self._face(state.camera, blobs["face"]["centroid"], states[other].camera, clean)
                if face is None:
                    continue
                hit = self._search(state, lab, states[other].camera, clean[lab], face,
                                   self.band_px + age * self.stale_px)
                if hit is not None:
                    blobs[lab] = hit
                    found += 1
                    break
        return found

    def _face(self, cam, face_px, other_cam, clean: dict) -> np.ndarray | None:
        """(3,) world face point from this view's and the other view's face rays, or None."""
        if "face" not in clean:
            return None
        a, b = np.asarray(face_px, float)[None], clean["face"][None]
        if not ray_gap(cam, a, other_cam, b)[0] <= self.face_gap_m:
            return None
        return ray_midpoint(cam, a[0], other_cam, b[0])

    def _segment(self, cam, other_cam, px: np.ndarray, face: np.ndarray) -> np.ndarray | None:
        """(K, 2) full-res pixels of this view along the other view's ray through ``px`` where it
        passes within ``reach_m`` of ``face``; None where it never does or is out of view."""
        o, d = other_cam.rays(np.asarray(px, float)[None])
        o, d = o[0], d[0] / np.linalg.norm(d[0])
        s0 = float(d @ (face - o))
        miss2 = float(np.sum((o + s0 * d - face) ** 2))
        if miss2 >= self.reach_m ** 2:
            return None
        half = np.sqrt(self.reach_m ** 2 - miss2)
        s = np.linspace(max(0.05, s0 - half), s0 + half, 24)
        if s[-1] <= s[0]:
            return None
        pts = cam.project(o[None] + s[:, None] * d[None])
        far = 4.0 * max(cam.image_size)                 # just in front of the camera: far outside
        pts = pts[np.isfinite(pts).all(axis=1) & (np.abs(pts) < far).all(axis=1)]
        return pts if len(pts) >= 2 else None           # (a straight line: the points left still lie on it)

    def _search(self, state, lab: str, other_cam, px: np.ndarray, face: np.ndarray, band: float) -> dict | None:
        seg = state.last_seg
        line = self._segment(state.camera, other_cam, px, face)
        if line is None:
            return None
        unit = 1.0 / seg.scale
        shift = 0.5 * (unit - 1.0)
        h, w = seg.skin.shape
        work = ((line - shift) / unit)
        inside = (work[:, 0] > -band) & (work[:, 0] < w + band) & (work[:, 1] > -band) & (work[:, 1] < h + band)
        if inside.sum() < 2:
            return None
        strip = np.zeros((h, w), np.uint8)
        cv2.polylines(strip, [np.round(work).astype(np.int32).reshape(-1, 1, 2)], False, 255,
                      thickness=max(1, int(round(2 * band + 1))))
        bx, by, bw, bh = cv2.boundingRect(strip)
        if bw == 0 or bh == 0:
            return None
        m = 12                                   # margin: a component crossing the band, whole
        x0, y0, x1, y1 = max(0, bx - m), max(0, by - m), min(w, bx + bw + m), min(h, by + bh + m)
        skin = seg.skin[y0:y1, x0:x1].copy()
        taken = [seg.candidates[k].index for k in state.tracker.assigned if k >= 0]
        if taken:
            skin[np.isin(seg.labels[y0:y1, x0:x1], taken)] = 0     # what another label's blob holds
        n, comp, stats, cents = components(skin)
        if n < 2:
            return None
        in_band = np.bincount(comp[strip[y0:y1, x0:x1] > 0], minlength=n)[1:]
        areas = stats[1:, cv2.CC_STAT_AREA]
        face_area = max(state.tracker.tracks[0].area, 1.0) * seg.scale ** 2
        ok = (in_band > 0) & (areas >= self.min_px) & (areas < face_area)
        if not ok.any():
            return None
        best = 1 + int(np.argmax(np.where(ok, in_band, -1)))
        x, y, bw, bh, area = (int(v) for v in stats[best])
        centre = (cents[best] + (x0, y0)) * unit + shift
        box = (int((x + x0) * unit), int((y + y0) * unit), int(bw * unit), int(bh * unit))
        track = state.tracker.tracks[LABELS.index(lab)]
        return report(centre, area * unit * unit, box, 0.0, self.confidence, track.track_id, [], source="guided")
