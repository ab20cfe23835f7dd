"""Labels and tracks: face, left hand, right hand, followed from frame to frame (paper §2.1).

Each label has a track with a constant-velocity prediction.  Every frame one joint assignment of the
three tracks to the frame's candidate blobs (or to "missing") is chosen by exhaustive search over all
(K + 1)^3 possibilities (K <= 6 candidates: at most 343, scored at once with numpy).  Two tracks may
share a blob: that is a **merge** (a hand in front of the face, hands touching); the shared blob's area
must lie between the larger track's area and the sum of both.

What a merge reports (chosen to keep the triangulation honest): each merged label is placed by its
appearance template (masked normalised cross-correlation near its prediction, on the shared blob;
confidence <= 0.5); the face under a hand, unmatched, by the local centroid of the blob around its
prediction (0.4); a still hand under the other by what the other's ellipse leaves of the blob (0.3);
a hand hidden for at most 8 frames by its constant-velocity prediction while that lies on the
blob (0.15).  Every report says how it was found (``source``) and with whom it shares the blob
(``merged_with``), so the triangulator can weigh or reject it.  Otherwise the label is reported
missing (``None``): never invented.  A blob cut by the image border to less than 60 % of the
label's area (a hand leaving the view) is still followed but reported missing: its centroid is not
the hand's; one mostly in view reports with confidence 0.5.  A face blob much wider than tall
(``FACE_WIDE``) that no hand track shares holds a hand at its side that no track knows of yet (a
hand held beside the face from the start): the face is placed by the blob's tallest columns.

Lost labels are re-acquired with priors from the calibration: the face near where the rest pose
projects (or the whole-image search last found it) and about the size it should have, or near where
it was last seen at that size; a hand should lie on its own side of the body, judged
in the world: its ray meets the working plane in front of the user (seated at the origin,
docs/contracts.md) on the person's left (+X) or right (:func:`lateral_fn`, so oblique views work
too, where both hands may lie on one side of the face in the image; never hard-coded per camera).
"""
from __future__ import annotations

import dataclasses
import itertools
import logging

import cv2
import numpy as np
from kagami.runtime.body import EFFECTORS

from . import appearance
from .merge import report, tall_columns_centre
from .merge import resolve
from .segment import Segmentation
from .views import face_prior, lateral_fn, side_sign  # noqa: F401  (re-exported)

log = logging.getLogger(__name__)

LABELS = EFFECTORS
FACE, LEFT, RIGHT = 0, 1, 2
INF = 1e9
# while the facing is unknown, a hand taken on priors pays this for a blob the other hand's track
# continues on (1.25 m off on the CMU clip, the climber's back turned, with another change tried: a
# left-hand track missing for a frame took the right hand leaving at the border, whose track's miss
# cost little there; both views then held the hands swapped for 300 frames)
OTHER_HAND_CLAIM_COST = 6.0
FACE_UNPLACED_FRAMES = 2   # a face track a merge cannot place this many frames in a row is dropped
BLOB_CONF = 0.9            # a blob's report
BORDER_CONF = 0.5          # one cut by the image border (its centroid lies inward of the part's)
# a face blob this much wider than tall has a hand merged at its side (a face is taller than wide,
# 0.062 x 0.082 m): the CMU clip centred, frames 1-8, the left hand held beside the face from the
# start, before any hand track could share the blob; its centroid lay 3.3 px toward the hand
FACE_WIDE = 1.2


@dataclasses.dataclass
class Track:
    """State of one label (full-res pixels; ``missing`` counts frames since last seen)."""

    label: str
    pos: np.ndarray | None = None
    vel: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(2))
    area: float = 0.0
    size: np.ndarray = dataclasses.field(default_factory=lambda: np.array([20.0, 20.0]))
    missing: int = 10**6
    track_id: int = -1
    merged: bool = False
    border: bool = False
    merged_frames: int = 0
    hidden: int = 0
    frames_tracked: int = 0
    settled: int = 0          # frames seen apart since it last shared a blob with the other hand,
    #                           was re-acquired or came back from missing (identity less sure)
    template: appearance.Template | None = None

    def lost(self, lost_after: int) -> bool:
        return self.pos is None or self.missing > lost_after

    def predict(self) -> np.ndarray:
        return self.pos + self.vel


def _combos(k: int) -> np.ndarray:
    """(M, 3) every assignment of 3 tracks to candidates 0..k-1 or -1 (missing)."""
    return np.array(list(itertools.product(range(-1, k), repeat=3)), dtype=np.int64).reshape(-1, 3)


_COMBOS = {k: _combos(k) for k in range(0, 9)}


class LabelTracker:
    """Tracks of one camera.

    Args:
        image_size: (w, h) of the camera, pixels.
        side: :func:`side_sign` of the camera (used when ``lateral`` is None).
        lateral: :func:`lateral_fn` of the camera, the side test of a hand candidate.
        crossed_limit: frames both hands may sit clearly on the wrong sides before the labels are
            swapped back (2.5 s at 30 fps: longer than a crossing of the arms lasts).
        prior: :func:`face_prior` of the camera (or None: the upper middle of the image).
        lost_after: a label missing this many frames is re-acquired with priors only.
        sigma_px: base prediction uncertainty, pixels.
    """

    def __init__(self, image_size, side: float = 1.0, prior=None, lost_after: int = 8,
                 sigma_px: float = 10.0, lateral=None, crossed_limit: int = 75):
        self.w, self.h = int(image_size[0]), int(image_size[1])
        self.side = float(side)
        self.lateral = lateral
        self._lat = None
        if prior is None:
            prior = (np.array([self.w / 2, self.h / 3]), 0.02 * self.w * self.h)
        self.prior_uv, self.prior_area = np.asarray(prior[0], float), float(prior[1])
        self.lost_after = int(lost_after)
        self.sigma_px = float(sigma_px)
        self.tracks = [Track(lab) for lab in LABELS]
        self._next_id = 0
        self._crossed = 0
        self._frame = 0
        self.crossed_limit = int(crossed_limit)
        self.assigned: list[int] = [-1, -1, -1]   # candidate index per track this frame
        # where other views put both hands for this frame: [(uv full-res px, radius px)] x 2, or None;
        # a hand track is not started on a blob far from both (set by the cross-view checks, used once)
        self.hands_elsewhere: list[tuple[np.ndarray, float]] | None = None
        # no camera of the process tracks the face (the user turned from all of them, or is not found
        # yet): which way the user faces is unknown, and so is which side of the body is whose
        self.facing_unknown = False

    @property
    def tracks_face(self) -> bool:
        """This camera follows the face (its track is not lost)."""
        return not self.tracks[FACE].lost(self.lost_after)

    def new_track_id(self) -> int:
        """The next unused track id of this camera (a track started afresh)."""
        self._next_id += 1
        return self._next_id - 1

    def settled(self) -> int:
        """Frames both hands have been followed apart (see :attr:`Track.settled`)."""
        return min(self.tracks[LEFT].settled, self.tracks[RIGHT].settled)

    def swap_hands(self) -> None:
        """Exchange the hand labels (another view says they are swapped); both count as unsettled."""
        left, right = self.tracks[LEFT], self.tracks[RIGHT]
        left.label, right.label = "right_hand", "left_hand"
        self.tracks[LEFT], self.tracks[RIGHT] = right, left
        left.settled = right.settled = 0
        self._crossed = 0

    def relocate_face(self, uv, area: float) -> None:
        """A new face prior (full-res [u, v], expected area px), e.g. from the whole-image search;
        a lost face track forgets where it was, so it is re-acquired around the new prior."""
        self.prior_uv, self.prior_area = np.asarray(uv, float), float(area)
        face = self.tracks[FACE]
        if face.lost(self.lost_after):
            face.pos, face.area = None, 0.0
            for hand in self.tracks[1:]:      # a hand track that took the face while it was lost
                if hand.pos is not None and np.linalg.norm(hand.pos - self.prior_uv) < 0.5 * np.sqrt(self.prior_area):
                    hand.pos, hand.missing, hand.area = None, 10**6, 0.0

    def drop_wrong_side_hands(self, margin_m: float = 0.05) -> None:
        """Forget a hand track that lies clearly (> ``margin_m``) on the other hand's side of the
        body (after the midline moved): it is re-acquired, on its own side."""
        if self.lateral is None:
            return
        for t, want in ((LEFT, 1.0), (RIGHT, -1.0)):
            tr = self.tracks[t]
            if tr.pos is None or tr.lost(self.lost_after):
                continue
            lat = float(self.lateral(tr.pos[None])[0])
            if np.isfinite(lat) and want * lat < -margin_m:
                tr.pos, tr.missing, tr.area, tr.settled = None, 10**6, 0.0, 0
                log.info("%s track dropped: %.2f m on the wrong side of the body's midline", tr.label, lat)

    def forget(self, t: int) -> None:
        """Forget track ``t`` (re-acquired from the priors; its track id is not reused)."""
        self.tracks[t] = Track(LABELS[t])
        self.assigned[t] = -1

    def reset(self) -> None:
        """Forget every track (labels are re-acquired from the priors; track ids keep counting)."""
        self.tracks = [Track(lab) for lab in LABELS]
        self.assigned = [-1, -1, -1]

    # --- costs ----------------------------------------------------------------------------
    def _lateral_of(self, c: np.ndarray) -> np.ndarray:
        """:attr:`lateral` of this frame's candidate centroids, computed once per frame."""
        if self._lat is None or self._lat[0] is not c:
            self._lat = (c, self.lateral(c))
        return self._lat[1]

    def _acquire_cost(self, t: int, c: np.ndarray, a: np.ndarray, moving: np.ndarray,
                      elong: np.ndarray, border: np.ndarray, gated: bool, side: bool = True) -> np.ndarray:
        """(K,) cost of (re)starting track t on each candidate, from priors only (``side``: use
        the side-of-the-body prior; not for a hand that vanished into a merge: hands cross).  While
        no camera tracks the face (:attr:`facing_unknown`) every blob counts as on an unknown side:
        a user with their back to the cameras has the hands mirrored in the test (the CMU clip where
        it puts the climber, turned away: both views re-acquired the hands swapped, labels 70 %),
        and a lost track must not take a blob the other hand's track is following out of view."""
        face = self.tracks[FACE]
        face_ok = self.tracks_face
        if t == FACE:
            # within a few face widths of where it was last seen, or of where it is expected (the
            # face prior: a user who turned away for seconds may turn back anywhere near either),
            # at about that size: a far camera's small face is not re-acquired on a hand a metre
            # away (the desk rig's 0.15 w is ~1.5 widths)
            cost = np.full(len(c), np.inf)
            for ref, ref_area in self._face_places():        # the face track is lost here
                d = np.linalg.norm(c - ref, axis=1) / min(0.15 * self.w, 2.5 * np.sqrt(ref_area))
                cost = np.minimum(cost, d**2 + (np.log(a / ref_area) / 0.6) ** 2)
            return cost + 0.5 * (elong - 1.3) ** 2 + 2.0 * border
        want = 1.0 if t == LEFT else -1.0
        if self.lateral is not None:      # metres to the person's own left of the body's midline x = 0
            s = np.nan_to_num(want * self._lateral_of(c), nan=0.0) / 0.1
        else:                             # image columns, by the camera's side sign
            ref_u = face.pos[0] if face_ok else self.prior_uv[0]
            s = self.side * want * (c[:, 0] - ref_u) / 40.0
        cost = np.where(s > 0, 0.0, 3.0 + np.minimum(-s, 5.0))   # > 0: on the label's own side
        if not side:
            cost = np.zeros(len(c))
        elif self.facing_unknown:         # either side, as a blob whose side cannot be told (s = 0)
            cost = np.full(len(c), 3.0)
        ref_area = (face.area if face_ok else self.prior_area) * 0.35
        cost = cost + (np.log(a / ref_area) / 0.9) ** 2
        if gated:
            cost = cost + np.where(moving < 0.15, 2.0, 0.0)
        for ref, ref_area in self._face_places():   # a hand is not where the face is (or may be)
            cost = cost + np.where(np.linalg.norm(c - ref, axis=1) < 0.5 * np.sqrt(ref_area), 4.0, 0.0)
        if self.hands_elsewhere:   # two other views place both hands: a blob far from both is not a hand
            near = np.zeros(len(c), bool)
            for uv, r in self.hands_elsewhere:
                near |= np.linalg.norm(c - uv, axis=1) <= r
            cost = cost + np.where(near, 0.0, 6.0)
        me = self.tracks[t]
        if me.pos is not None:   # re-entry: mildly prefer where it was last seen
            cost = cost + 0.5 * (np.linalg.norm(c - me.pos, axis=1) / (0.3 * self.w)) ** 2
        return cost

    def _face_places(self) -> list[tuple[np.ndarray, float]]:
        """[(uv full-res px, area px)] where the face is (its track), or, while the track is lost,
        where it may be: the face prior, and where it was last seen (a user who turned away)."""
        face = self.tracks[FACE]
        if self.tracks_face:
            return [(face.pos, face.area)]
        places = [(self.prior_uv, self.prior_area)]
        if face.pos is not None and face.area > 0:
            places.append((face.pos, face.area))
        return places

    def _leaving(self, tr: Track, pred: np.ndarray) -> bool:
        """The track is predicted outside the image, or sat on its border moving outward."""
        if not (0 <= pred[0] <= self.w - 1 and 0 <= pred[1] <= self.h - 1):
            return True
        if not tr.border:
            return False
        margin = 0.6 * float(max(tr.size))
        vu, vv = tr.vel
        out = np.array([pred[0] < margin and vu < -0.5, pred[0] > self.w - 1 - margin and vu > 0.5,
                        pred[1] < margin and vv < -0.5, pred[1] > self.h - 1 - margin and vv > 0.5])
        return bool(out.any())

    def _costs(self, seg: Segmentation, gated: bool):
        cands = seg.candidates
        k = len(cands)
        c = np.array([x.centroid for x in cands]).reshape(k, 2)
        a = np.array([x.area for x in cands], float)
        moving = np.array([x.moving for x in cands], float)
        elong = np.array([x.elongation for x in cands], float)
        border = np.array([x.border for x in cands], float)
        boxes = np.array([x.bbox for x in cands], float).reshape(k, 4)
        single = np.full((3, k + 1), INF)
        shared = np.full((3, k + 1), INF)
        areas = np.zeros(3)
        cont = np.full((3, k), INF)      # as a continuation of the track (its prediction, its size)
        retake = np.full((3, k), INF)    # taken (again) on the priors
        for t, tr in enumerate(self.tracks):
            if tr.lost(self.lost_after):
                retake[t] = self._acquire_cost(t, c, a, moving, elong, border, gated)
                single[t, 0] = shared[t, 0] = 4.0
                continue
            pred = tr.predict()
            sig = (self.sigma_px + 0.5 * float(np.linalg.norm(tr.vel)) + 6.0 * tr.missing
                   + 3.0 * tr.hidden)
            d2 = np.sum((c - pred) ** 2, axis=1) / sig**2
            area_cost = (np.log(a / tr.area) / 0.45) ** 2
            area_cost = np.where((border > 0) | tr.border, 0.2 * area_cost, area_cost)   # partly out of view
            cont[t] = np.where(d2 < 60, d2 + area_cost, INF)
            # distance from the prediction to the blob's box (0 inside) for a shared blob
            dx = np.maximum(0, np.maximum(boxes[:, 0] - pred[0], pred[0] - boxes[:, 0] - boxes[:, 2]))
            dy = np.maximum(0, np.maximum(boxes[:, 1] - pred[1], pred[1] - boxes[:, 1] - boxes[:, 3]))
            db2 = (dx**2 + dy**2) / sig**2
            shared[t, 1:] = np.where(db2 < 30, db2 + 2.5, INF)
            if t != FACE and (tr.merged or tr.missing):
                # unsure where it is: a blob where a hand may plausibly be can take it again (a
                # placed member of a merge only if that beats a poor continuation clearly)
                acq = self._acquire_cost(t, c, a, moving, elong, border, gated, side=not tr.merged)
                extra = 1.0 if (tr.hidden or tr.missing) else 4.0
                retake[t] = acq + extra
            single[t, 0] = shared[t, 0] = 1.0 if self._leaving(tr, pred) else 9.0
            areas[t] = tr.area
        if self.facing_unknown:
            # no side cue: what tells the hands apart is each track's continuity, so a blob the
            # other hand's track continues on is that hand's, not one to take on priors
            for t, other in ((LEFT, RIGHT), (RIGHT, LEFT)):
                retake[t] = retake[t] + np.where(cont[other] < 12, OTHER_HAND_CLAIM_COST, 0.0)
        single[:, 1:] = np.minimum(cont, retake)
        # a blob a merged, hidden or just missed track could take, that nobody takes: a merge split
        unexplained = np.zeros(k)
        for t, tr in enumerate(self.tracks):
            if (tr.merged or tr.missing) and not tr.lost(self.lost_after):
                unexplained = np.maximum(unexplained, np.where(single[t, 1:] < 12, 3.0, 0.0))
        return single, shared, areas, a, unexplained

    def _choose(self, seg: Segmentation, gated: bool) -> np.ndarray:
        """(3,) the best assignment: candidate index per track, -1 = missing."""
        k = len(seg.candidates)
        combos = _COMBOS[k]
        single, shared, areas, a, unexplained = self._costs(seg, gated)
        col = combos + 1
        same = (combos[:, :, None] == combos[:, None, :]) & (combos[:, :, None] >= 0)   # (M, 3, 3)
        n_same = same.sum(axis=2)                                                          # (M, 3)
        is_shared = n_same >= 2
        rows = np.arange(3)[None, :]
        per = np.where(is_shared, shared[rows, col], single[rows, col])
        total = per.sum(axis=1)
        if k and is_shared.any():
            lo = np.max(np.where(same, areas[None, None, :], 0), axis=2)
            hi = np.sum(np.where(same, areas[None, None, :], 0), axis=2) * 1.15
            ak = np.where(combos >= 0, a[np.maximum(combos, 0)] if k else 1.0, 1.0)
            lo, hi = np.maximum(lo, 1.0), np.maximum(hi, 1.0)
            pen = np.where(ak < lo, (np.log(ak / lo) / 0.3) ** 2,
                           np.where(ak > hi, (np.log(ak / hi) / 0.3) ** 2, 0.0))
            total = total + np.sum(np.where(is_shared, pen / np.maximum(n_same, 1), 0.0), axis=1)
        if k and unexplained.any():
            taken = (combos[:, :, None] == np.arange(k)[None, None, :]).any(axis=1)     # (M, k)
            total = total + (~taken * unexplained[None, :]).sum(axis=1)
        return combos[int(np.argmin(total))]

    # --- the step -------------------------------------------------------------------------
    def step(self, seg: Segmentation, gated: bool = True, image: np.ndarray | None = None) -> dict:
        """Assign this frame's candidates to the labels and update the tracks.

        Args:
            seg: the frame's segmentation (candidates in full-res pixels).
            gated: the motion gate is active (static candidates cannot start a hand track).
            image: (H, W, 3) uint8 full-res BGR frame, for the appearance templates (None: none).
        Returns:
            label -> report dict (centroid, area, bbox, orientation_rad, confidence, track_id,
            merged_with) or None when the label is not seen.
        """
        gray = _LazyGray(image)
        choice = self._choose(seg, gated)
        self.hands_elsewhere = None        # told for this frame only
        self.assigned = [int(x) for x in choice]
        out = {}
        groups: dict[int, list[int]] = {}
        face_was_missing = self.tracks[FACE].missing
        for t, tr in enumerate(self.tracks):
            k = int(choice[t])
            if k < 0:
                tr.missing += 1
                tr.merged = False
                tr.merged_frames = tr.hidden = 0
                tr.vel = tr.vel * 0.5
                out[tr.label] = None
                continue
            cand = seg.candidates[k]
            partners = [self.tracks[j].label for j in range(3) if j != t and choice[j] == k]
            was_lost = tr.lost(self.lost_after)
            if was_lost:
                tr.track_id = self.new_track_id()
                tr.vel = np.zeros(2)
                tr.frames_tracked = 0
            if was_lost or tr.missing:
                tr.settled = 0
            if partners:
                groups.setdefault(k, []).append(t)
                if any(j != FACE and j != t and choice[j] == k for j in range(3)):
                    tr.settled = 0
            else:
                tr.settled += 1
                new = cand.centroid.astype(float)
                if not was_lost:
                    tr.vel = 0.5 * tr.vel + 0.5 * (new - tr.pos) if tr.missing == 0 and not tr.merged \
                        else 0.5 * (new - tr.pos) / (tr.missing + 1)
                tr.pos = new
                typical = (0.3 * self.tracks[FACE].area if t != FACE else 0.5 * self.prior_area)
                truncated = bool(cand.border) and cand.area < 0.6 * max(0.0 if was_lost else tr.area, typical)
                if not truncated or tr.area <= 0:   # a cut blob keeps the whole one's size (if known)
                    tr.area = cand.area if was_lost else 0.7 * tr.area + 0.3 * cand.area
                    tr.size = np.array(cand.bbox[2:], float)
                tr.border = bool(cand.border)
                tr.merged = False
                tr.merged_frames = tr.hidden = 0
                conf = (BLOB_CONF if not cand.border else BORDER_CONF) * (0.7 if was_lost else 1.0)
                if image is not None and conf >= 0.8 and (tr.template is None or tr.frames_tracked % 3 == 0):
                    tr.template = appearance.grab(gray.get(), seg.labels, cand.index, seg.scale, cand.bbox, new)
                placed = new
                if t == FACE and cand.bbox[2] > FACE_WIDE * cand.bbox[3]:
                    # a face blob wider than tall holds something at its side: the face is its tallest part
                    placed = tall_columns_centre(seg, cand)
                    placed = new if placed is None else placed
                # mostly out of view: its centroid is not the part's; followed, but reported missing
                out[tr.label] = None if truncated else report(placed, cand.area, cand.bbox, cand.orientation_rad,
                                                              conf, tr.track_id, [])
            tr.missing = 0
            tr.frames_tracked += 1
        for k, members in groups.items():
            out.update(resolve(self.tracks, members, seg, seg.candidates[k], gray.get()))
            face = self.tracks[FACE]
            if FACE in members and out.get(face.label) is None:
                # a face no merge can place is not seen (turned away from this view, only a hand's
                # blob left near it): missing, and dropped once unplaced twice in a row, instead of
                # living on by sharing the hands' blobs and taking their reports down to guesses
                face.missing = self.lost_after + 1 if face.hidden >= FACE_UNPLACED_FRAMES else face_was_missing + 1
        if self._crossed_too_long():
            self.swap_hands()
            out["left_hand"], out["right_hand"] = out["right_hand"], out["left_hand"]
            log.info("hands held crossed for %d frames: labels corrected by the side of the body",
                     self.crossed_limit)
        return out

    def _crossed_too_long(self) -> bool:
        """Both hands tracked, each clearly (> 8 cm) on the other's side of the body, for more than
        ``crossed_limit`` frames without either coming back to its own side, while this view sees
        the face: a swap that tracking could not see (hands cross for moments, not for seconds).
        Not while the face is lost here: the side test assumes a user facing the cameras, and a
        user who has turned away from them for seconds holds each hand on the other's side."""
        self._frame += 1
        if self._frame % 5:               # looked at every 5th frame: it is a slow safety net
            return False
        left, right = self.tracks[LEFT], self.tracks[RIGHT]
        if (self.lateral is None or left.pos is None or right.pos is None
                or left.lost(self.lost_after) or right.lost(self.lost_after)
                or not self.tracks_face):
            self._crossed = 0
            return False
        lat = self.lateral(np.array([left.pos, right.pos]))
        if not np.isfinite(lat).all():
            return False
        if lat[0] < -0.08 and lat[1] > 0.08:
            self._crossed += 5
        elif lat[0] > 0.0 or lat[1] < 0.0:        # either hand back on its own side
            self._crossed = 0
        if self._crossed > self.crossed_limit:
            self._crossed = 0
            return True
        return False


class _LazyGray:
    """The grey version of a frame, converted on first use only (templates need it now and then)."""

    def __init__(self, image: np.ndarray | None):
        self.image, self.gray = image, None

    def get(self) -> np.ndarray | None:
        if self.gray is None and self.image is not None:
            self.gray = cv2.cvtColor(self.image, cv2.COLOR_BGR2GRAY)
        return self.gray
