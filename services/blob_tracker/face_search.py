"""Finding the user's face anywhere in view, from the calibrated cameras of one process.

The calibrated rest-pose face position (:func:`~kagami.blob_tracker.views.face_prior`) is where a
seated user's face usually is, not where it must be.  While a camera has no face track,
:class:`FaceSearch` looks at the skin-like blobs of every camera on the same tick (the permissive
colour rule until a skin model is learned, the learned model after) and keeps the pairs of blobs,
from two calibrated views, whose rays meet (within ``max_gap_m``) at a point that is

- at a human head's height (``z_range``),
- head-sized in both views at that depth (the blob's area back-projected to metres², within
  ``size_range`` of a face's ``FACE_AREA_M2``),

preferring the best size fit, the smallest ray gap and the highest point (the face is above the
hands, except for moments).  A camera that does track its face offers that blob alone.  The best
point becomes the face prior of every camera still looking (its projection and expected size,
:meth:`LabelTracker.relocate_face`), a camera still learning its colours re-seeds its tentative
skin model there, and the side-of-body test is re-centred on it (a user sitting or standing off the
origin keeps left and right).

The same check, on a settled background (the model ready), confirms a face before a camera learns
its final skin model from it: the face tracks of two views must meet at a head-sized point and
move (some of their pixels off the background, ``MIN_MOVING``) (:attr:`CameraTracker.face_confirmed`),
so skin-like furniture where the calibration expects a face is never learned as the user's skin; a
camera whose face track stays unconfirmed for ``UNCONFIRMED_FRAMES`` keeps searching, before and
after its skin model is learned (a user who turned away: the face track may have moved to a hand,
and a face found elsewhere replaces it).
Searches wait for the background model's first ``YOUNG_FRAMES`` (motion is what tells a user from
furniture of skin colour); until the model is ready, what moved is judged against the young one.
A face found by the search is head-sized (from half a frontal face); two views' face tracks, or a
blob cut by the image border, count from 0.3 of one.
"""
from __future__ import annotations

import logging
import math

import cv2
import numpy as np

from .agreement import ray_gap, ray_midpoint
from .core import UNCONFIRMED_FRAMES   # a face track no second view confirms this long is searched past
from .skin import DARK, permissive_mask
from .segment import DISC3, components

log = logging.getLogger(__name__)

FACE_AREA_M2 = math.pi * 0.062 * 0.082     # the face ellipse seen from the front (config/studio scene)
MIN_MOVING = 0.04           # share of a blob's pixels off the background: a live face sways, furniture not


def skin_blobs(tracker, max_blobs: int = 8) -> list[tuple[np.ndarray, float, float, bool]]:
    """[(centroid (2,) full-res px, area full-res px, moving 0..1, cut by the image border)] of a
    camera's skin-like blobs in its last frame: its segmentation's candidates once a skin model is
    final; else the permissive colour rule's components of the reduced image, and those of its
    moving part (a user who just came in stands out from skin-like furniture that way, even where
    they touch in the image)."""
    seg = tracker.last_seg
    if seg is None:
        return []
    fg = tracker.background.foreground(seg.small, young=True) if tracker.background.young_ready else None
    if tracker.seeding == "final":
        return [(c.centroid, float(c.area), _moving(tracker, k, fg), bool(c.border))
                for k, c in enumerate(seg.candidates)]
    small = seg.small
    ycc = cv2.cvtColor(small, cv2.COLOR_BGR2YCrCb)
    mask = permissive_mask(ycc)
    mask[ycc[..., 0] < DARK] = 0
    masks = [cv2.morphologyEx(mask, cv2.MORPH_OPEN, DISC3)]
    if fg is not None:
        masks.append(cv2.morphologyEx(cv2.bitwise_and(mask, fg), cv2.MORPH_OPEN, DISC3))
    unit = 1.0 / seg.scale
    shift = 0.5 * (unit - 1.0)
    out = []
    for m in masks:
        n, lab, stats, cents = components(m)
        order = np.argsort(-stats[1:, cv2.CC_STAT_AREA])[:max_blobs] + 1
        for k in order:
            area = float(stats[k, cv2.CC_STAT_AREA]) * unit * unit
            if area < tracker.min_area_px:
                continue
            moving = 0.0
            if fg is not None:
                x, y, w, h = (int(v) for v in stats[k, :4])
                comp = cv2.compare(lab[y:y + h, x:x + w], int(k), cv2.CMP_EQ)
                moving = cv2.countNonZero(cv2.bitwise_and(fg[y:y + h, x:x + w], comp)) / max(
                    1.0, float(stats[k, cv2.CC_STAT_AREA]))
            x, y, w, h = (int(v) for v in stats[k, :4])
            cut = x == 0 or y == 0 or x + w == m.shape[1] or y + h == m.shape[0]
            out.append((cents[k] * unit + shift, area, moving, cut))
    return out


def _moving(tracker, k: int, fg: np.ndarray | None = None) -> float:
    """Share (0..1) of candidate ``k``'s pixels that moved: the segmentation's figure once the
    background is ready; before, against the young model (the segmentation then calls all moving),
    whose foreground ``fg`` of the last frame a caller looking at several candidates passes once."""
    seg = tracker.last_seg
    cand = seg.candidates[k]
    if tracker.background.ready:
        return float(cand.moving)
    comp = cv2.compare(seg.labels, int(cand.index), cv2.CMP_EQ)
    if fg is None:
        fg = tracker.background.foreground(seg.small, young=True)
    return cv2.countNonZero(cv2.bitwise_and(fg, comp)) / max(1.0, float(cv2.countNonZero(comp)))


def _looking(tracker, cameras: int) -> bool:
    """The camera takes a face the search finds: it has no face track, or (``cameras`` >= 2) one no
    second view confirmed lately.  Not the latter while its background is young: confirmation
    waits for a settled one, and a face track at the face prior then is the seated user's, which a
    search on early motion (a hand raised to head height) must not move."""
    if not tracker.tracker.tracks_face:
        return True
    return cameras >= 2 and tracker.background.ready and unconfirmed(tracker)


def unconfirmed(tracker) -> bool:
    """No second view has agreed on this camera's face track for ``UNCONFIRMED_FRAMES``: it may
    follow a hand (the user turned away and the face went, a hand took its place), so the camera
    offers all its skin blobs to the search and takes a face found elsewhere."""
    return tracker.face_confirmed is None or tracker.frames - tracker.face_confirmed > UNCONFIRMED_FRAMES


def metric_area(camera, point: np.ndarray, area_px: float) -> tuple[float, float]:
    """(depth m, area m²) of a blob of ``area_px`` pixels at world ``point`` in ``camera``."""
    depth = float(camera.world_to_camera(point[None])[0, 2])
    return depth, area_px * (depth / camera.focal_px) ** 2


class FaceSearch:
    """Whole-image, multi-view face search for the trackers of one process.

    Args:
        rig: the calibrated cameras.
        every: ticks between searches while a camera has no face.
        max_gap_m: largest closest distance between the two rays of a face, metres.
        z_range: heights a face may be at, metres above the floor.
        size_range: accepted ratio of a blob's metric area to :data:`FACE_AREA_M2` for a face found
            by the search (from half a frontal face: less is a hand's palm or a turned face; the
            studio's palm facing the camera is 0.53 of its face).
        confirm_min: the smallest ratio that still confirms two views' face tracks (a face half
            out of view, turning or sliding in is smaller than a frontal one).
    """

    def __init__(self, rig, every: int = 3, max_gap_m: float = 0.05, z_range=(0.6, 2.2),
                 size_range=(0.5, 2.5), confirm_min: float = 0.3):
        self.rig = rig
        self.every = max(1, int(every))
        self.max_gap_m = float(max_gap_m)
        self.z_range = tuple(float(v) for v in z_range)
        self.size_range = tuple(float(v) for v in size_range)
        self.confirm_min = float(confirm_min)
        self.latest: dict[str, tuple[int, list]] = {}   # camera -> (tick, blobs offered)
        self.found: np.ndarray | None = None       # the last face point found (world, m)
        self.searches = 0

    def after_step(self, name: str, tick: int, trackers: dict) -> np.ndarray | None:
        """Call after camera ``name`` processed ``tick``; returns a face point when one was found
        and handed to the cameras that lack a face."""
        tr = trackers[name]
        tr.require_confirm = len(trackers) >= 2
        if not tr.background.young_ready:   # motion tells a user from skin-like furniture: wait for it
            return None
        face = tr.tracker.tracks[0]
        has_face = not face.lost(tr.tracker.lost_after) and face.pos is not None
        unsure = _looking(tr, len(trackers))
        search_tick = tick % self.every == 0
        blobs = []                  # (centroid, area px, moving, is the face track, cut by the border)
        if has_face:
            k = tr.tracker.assigned[0]
            moving = _moving(tr, k) if k >= 0 else 0.0
            blobs.append((face.pos.copy(), float(face.area), moving, True, bool(face.border)))
        if (not has_face or unsure) and search_tick:
            blobs += [(c, a, m, False, cut) for c, a, m, cut in skin_blobs(tr)]
        if not blobs:
            return None
        self.latest[name] = (tick, blobs)
        if tr.background.ready:          # a face learned from is confirmed on a settled background
            self._confirm(name, tick, trackers)
        looking = [n for n, t in trackers.items() if _looking(t, len(trackers))]
        if not looking or not search_tick:
            return None
        best = self._best(tick, trackers)
        if best is None:
            return None
        self.searches += 1
        self.found = best
        for n in looking:
            trackers[n].relocate_face(best)
        return best

    def _pairs(self, tick: int, trackers: dict, faces_only: bool = False):
        """(point, score, names) of every consistent, head-like pair of blobs on ``tick`` of which
        at least one differs from the background (``MIN_MOVING``)."""
        now = [(n, c) for n, (t, c) in self.latest.items() if t == tick and n in trackers]
        lo = self.confirm_min if faces_only else self.size_range[0]
        out = []
        for a in range(len(now)):
            for b in range(a + 1, len(now)):
                (na, ca), (nb, cb) = now[a], now[b]
                if faces_only:
                    ca, cb = [x for x in ca if x[3]], [x for x in cb if x[3]]
                if not ca or not cb:
                    continue
                cam_a, cam_b = trackers[na].camera, trackers[nb].camera
                pa = np.array([c[0] for c in ca], float)
                pb = np.array([c[0] for c in cb], float)
                ia, ib = np.meshgrid(np.arange(len(ca)), np.arange(len(cb)), indexing="ij")
                ia, ib = ia.ravel(), ib.ravel()
                gap = ray_gap(cam_a, pa[ia], cam_b, pb[ib])
                for k in np.flatnonzero(gap < self.max_gap_m):
                    X = ray_midpoint(cam_a, pa[ia[k]], cam_b, pb[ib[k]])
                    if not self.z_range[0] <= X[2] <= self.z_range[1]:
                        continue
                    fit = []
                    for cam, blob in ((cam_a, ca[ia[k]]), (cam_b, cb[ib[k]])):
                        depth, m2 = metric_area(cam, X, blob[1])
                        ratio = m2 / FACE_AREA_M2
                        low = self.confirm_min if blob[4] else lo      # a face cut by the border is smaller
                        if depth <= 0 or not low <= ratio <= self.size_range[1]:
                            break
                        fit.append(abs(math.log(ratio)))
                    else:
                        moving = 0.5 * (ca[ia[k]][2] + cb[ib[k]][2])
                        if max(ca[ia[k]][2], cb[ib[k]][2]) < MIN_MOVING:
                            continue
                        score = (sum(fit) + gap[k] / 0.02 - 0.5 * X[2] - 1.5 * moving
                                 - (1.0 if (ca[ia[k]][3] or cb[ib[k]][3]) else 0.0))
                        out.append((X, score, (na, nb)))
        return out

    def _best(self, tick: int, trackers: dict) -> np.ndarray | None:
        pairs = self._pairs(tick, trackers)
        if not pairs:
            return None
        X, score, names = min(pairs, key=lambda p: p[1])
        return X

    def _confirm(self, name: str, tick: int, trackers: dict) -> None:
        """Mark the cameras whose face tracks meet another view's at a head-sized point."""
        for X, _, names in self._pairs(tick, trackers, faces_only=True):
            if name in names:
                for n in names:
                    trackers[n].face_confirmed = trackers[n].frames
                    trackers[n].centre_body(X)
