"""A hand track of a view that cannot see the face, moved to the blob another view's hand ray meets.

A camera that sees the user's back or the side of the head has no face track, so nothing keeps its
hand tracks off the skin it does see of the head (an ear, the neck, a cheek at the rim): a hand that
passes near the head, or is re-acquired while the face is out of sight, can take that blob and
keep it, while the real hand, once it comes back into view, is left as a candidate nobody holds.
The view then reports a "clean" hand that no other view's hand ray meets, and the real one not at
all; the triangulator can only drop both.

A view that does see the face has labels the side-of-body prior and the face can check, and its
clean hand reports are rays the hand lies on.  :class:`HandRelink` uses them, on one tick only (a
hand moves 10 cm a tick at 3 m/s): for a camera that does not see the face (no clean face report of a
confirmed or face-sized face: :meth:`~kagami.blob_tracker.core.CameraTracker.sees_face`) and each hand that a
face-seeing camera reports cleanly (``source: "blob"``, confidence >= ``min_conf``) on the same
tick, it measures the gap (metres) between that ray and the ray of each of this camera's candidate
blobs that neither the face nor the head holds, and when

- exactly one candidate meets it (gap <= ``near_m``; the next best at least ``unique`` x farther
  and ``margin_m`` more) at a point within ``reach_m`` of the face, and
- this camera's own report of that hand misses the ray by more than ``far_m``, lies on the head,
  or is missing,

for ``confirm`` ticks in a row (one when it had no report), the hand's track is moved to that
candidate (a new track id; unsettled); a track that already holds it is left as it is (the tracker
did not report it for a reason: the blob is cut by the image border, or a merge it cannot place).
A blob the other hand's track holds is taken only when that track moves too (a hand hidden in this
view has its ray pass the other hand's blob by chance).  The face point is where the face-seeing
view's face ray meets a candidate of this view (that candidate is the head seen from behind or the
side: a hand on it is wrong), or where two face-seeing views' face rays meet; without one, nothing
is done, and neither when two guides name different candidates for one hand.

While no view sees the face (the user turned from every camera), two faceless views can still
settle a hand whose clean reports do not meet (their rays pass more than ``far_m`` apart): the view
whose report no candidate of the other meets, while exactly one free candidate of its own meets the
other's report, holds the wrong blob, and its track is moved there after ``confirm`` ticks in a row
(:meth:`HandRelink._mutual`); when both views, or neither, could be the wrong one, nothing is done.

The views of a tick are processed in turn: a faceless camera processed after a face-seeing one is
corrected at once (its report of this tick too, with confidence ``confidence``); one processed
before it is corrected when the face-seeing camera's reports come, from its next frame on.  A
camera that sees the face is left to the label check of :mod:`.agreement` and the guided search of
:mod:`.guided`.
"""
from __future__ import annotations

import logging

import numpy as np

from .agreement import HANDS, ray_gap, ray_meet, ray_midpoint
from .merge import is_clean, report
from .tracker import BLOB_CONF, BORDER_CONF, LABELS

log = logging.getLogger(__name__)


class HandRelink:
    """Cross-view correction of the hand tracks of the cameras that cannot see the face.

    Args:
        near_m: a candidate's ray meets the guide's within this (metres).
        far_m: this view's own report counts as wrong beyond this gap (metres).
        unique: the second-best candidate's gap must exceed ``unique`` x the best's ...
        margin_m: ... and the best's plus this (metres).
        confirm: ticks in a row a wrong report must be out-voted before its track moves.
        head_m: a candidate whose ray passes this close to a face-seeing view's face ray is the
            head seen from behind or the side (metres).
        reach_m: the hand lies within this distance of the face (metres).
        min_conf: a guide's smallest confidence.
        confidence: the confidence of a report from a moved track.
    """

    def __init__(self, near_m: float = 0.02, far_m: float = 0.06, unique: float = 3.0,
                 margin_m: float = 0.03, confirm: int = 2, head_m: float = 0.06, reach_m: float = 1.0,
                 min_conf: float = 0.8, confidence: float = 0.6):
        self.near_m, self.far_m = float(near_m), float(far_m)
        self.unique, self.margin_m = float(unique), float(margin_m)
        self.confirm, self.head_m, self.reach_m = int(confirm), float(head_m), float(reach_m)
        self.min_conf, self.confidence = float(min_conf), float(confidence)
        self.guides: dict[str, tuple[int, dict]] = {}    # face-seeing camera -> (tick, label -> (2,) px)
        self.faceless: dict[str, tuple[int, dict, set]] = {}  # other camera -> (tick, hand -> (2,) px or
        #                                                   None, the hands it reports cleanly)
        self._votes: dict[tuple[str, str], tuple[int, int, int]] = {}  # (camera, hand) -> (cand, n, tick)
        self.moves = 0

    def after_step(self, name: str, tick: int, blobs: dict, states: dict) -> int:
        """Camera ``name`` has processed ``tick``: if it sees the face, its clean reports guide the
        faceless cameras already done with this tick (their tracks corrected for their next frame);
        else it is corrected from the face-seeing cameras done with this tick (its tracks and
        ``blobs``, in place).  Returns the hand tracks moved."""
        state = states.get(name)
        if state is not None and state.sees_face(blobs.get("face"), self.min_conf):
            self.faceless.pop(name, None)
            self.guides[name] = (tick, {lab: np.asarray(blobs[lab]["centroid"], float) for lab in LABELS
                                        if is_clean(blobs.get(lab), self.min_conf)})
            return sum(self._correct(other, tick, own, None, states)
                       for other, (t, own, _) in list(self.faceless.items()) if t == tick)
        self.guides.pop(name, None)
        own = {h: None if blobs.get(h) is None else np.asarray(blobs[h]["centroid"], float) for h in HANDS}
        mine = {h for h in HANDS if is_clean(blobs.get(h), self.min_conf)}
        self.faceless[name] = (tick, own, mine)
        moved = self._correct(name, tick, own, blobs, states)
        if not moved and not any(t == tick for t, _ in self.guides.values()):
            moved = self._mutual(name, tick, own, mine, blobs, states)
        return moved

    def _mutual(self, name: str, tick: int, own: dict, mine: set, blobs: dict, states: dict) -> int:
        """No view sees the face on this tick: for each hand that this camera and another faceless
        one both report cleanly but whose rays do not meet (> ``far_m``), the view whose report
        nothing in the other view meets, while exactly one free candidate of it meets the other's
        report (:meth:`_lonely`), has its track moved there (``confirm`` ticks in a row): this
        camera at once, the other from its next frame."""
        moved = 0
        for other, (t, other_own, theirs) in list(self.faceless.items()):
            if other == name or t != tick or other not in states or name not in states \
                    or states[other].last_seg is None or states[name].last_seg is None:
                continue                        # (both views' blobs are needed to tell which is wrong)
            for hand in HANDS:
                if hand not in mine or hand not in theirs:
                    continue
                cam, other_cam = states[name].camera, states[other].camera
                if ray_gap(cam, own[hand][None], other_cam, other_own[hand][None])[0] <= self.far_m:
                    continue
                here = self._lonely(states[name], hand, states[other], other_own[hand])
                there = self._lonely(states[other], hand, states[name], own[hand])
                if (here is None) == (there is None):
                    continue                    # neither view, or both, could be the wrong one
                wrong, k, out = (name, here, blobs) if here is not None else (other, there, None)
                if self._corroborated(wrong, hand, tick, states, name, other):
                    continue
                prev, n, last = self._votes.get((wrong, hand), (-1, 0, -1))
                n = n + 1 if prev == k and last == tick - 1 else 1
                self._votes[(wrong, hand)] = (k, n, tick)
                if n >= self.confirm:
                    self._move(states[wrong], wrong, hand, k, out, "where the other faceless view's "
                               "report meets it (nothing there meets this view's)")
                    self._votes.pop((wrong, hand), None)
                    moved += 1
        return moved

    def _corroborated(self, cam: str, hand: str, tick: int, states: dict, *pair: str) -> bool:
        """Camera ``cam``'s clean report of ``hand`` on ``tick`` meets (within ``near_m``) that of a
        third faceless camera (not one of ``pair``): two views agree on it, the one they disagree
        with is the wrong one (the CMU clip where it puts the climber, 3 cameras: cam2's left-hand
        track had taken the face while cam0's and cam1's held the left hand)."""
        t, own, mine = self.faceless[cam]
        if hand not in mine:
            return False
        for third, (t3, own3, theirs) in self.faceless.items():
            if third in pair or t3 != tick or third not in states or hand not in theirs:
                continue
            if ray_gap(states[cam].camera, own[hand][None], states[third].camera,
                       own3[hand][None])[0] <= self.near_m:
                return True
        return False

    def _lonely(self, state, hand: str, other_state, other_px: np.ndarray) -> int | None:
        """The index of the one candidate of ``state``'s view not held by the other hand whose ray
        meets the other view's report ``other_px`` of ``hand`` (within ``near_m``, the next best
        ``unique`` x and ``margin_m`` farther), when this view's own report of ``hand`` is not on
        it; else None.  A blob this view's face track holds counts: neither view sees the face, and
        a face track re-acquired while the user turned away takes what it finds near the head (the
        CMU clip where it puts the climber, 2 cameras: cam1's face track held the right hand for 19
        frames while the right-hand track held the ear the face track had followed)."""
        seg, held = state.last_seg, state.tracker.assigned
        if seg is None or not seg.candidates:
            return None
        t = LABELS.index(hand)
        other_hand = LABELS.index(HANDS[1 - HANDS.index(hand)])
        cands = [k for k in range(len(seg.candidates)) if k != held[other_hand]]
        if not cands:
            return None
        px = np.array([seg.candidates[k].centroid for k in cands], float)
        gaps = ray_gap(state.camera, px, other_state.camera, np.repeat(other_px[None], len(cands), axis=0))
        i = self._unique(gaps)
        return None if i is None or held[t] == cands[i] else cands[i]

    def _unique(self, gaps: np.ndarray) -> int | None:
        """The index of the one gap (m) within ``near_m`` with the next best ``unique`` x and
        ``margin_m`` farther, else None."""
        order = np.argsort(gaps)
        best = float(gaps[order[0]])
        nxt = float(gaps[order[1]]) if len(order) > 1 else np.inf
        if not best <= self.near_m or nxt < max(self.unique * best, best + self.margin_m):
            return None
        return int(order[0])

    def _correct(self, name: str, tick: int, own: dict, blobs: dict | None, states: dict) -> int:
        """Correct camera ``name``'s hand tracks from this tick's guides (and ``blobs`` if given)."""
        state = states.get(name)
        seg = None if state is None else state.last_seg
        guides = {other: clean for other, (t, clean) in self.guides.items()
                  if t == tick and other != name and other in states}
        head = None if seg is None or not seg.candidates or not guides else self._head(state, guides, states)
        if head is None:
            return 0
        targets = {}
        held = state.tracker.assigned
        for hand in HANDS:
            j = self._target(state, hand, own[hand], guides, states, *head)
            if j is None or held[LABELS.index(hand)] == j:
                self._votes.pop((name, hand), None)    # (its track holds that blob: the tracker did not
                continue                               # report it, cut by the border or in a merge)
            prev, n, last = self._votes.get((name, hand), (-1, 0, -1))
            if last != tick:
                n = n + 1 if prev == j else 1
            self._votes[(name, hand)] = (j, n, tick)
            if n >= (1 if own[hand] is None else self.confirm):
                targets[hand] = j
        if len(set(targets.values())) < len(targets):    # both hands on one blob: hands together
            return 0
        for hand in list(targets):     # the other hand's blob only if that track moves too
            other = HANDS[1 - HANDS.index(hand)]
            if held[LABELS.index(other)] == targets[hand] and other not in targets:
                del targets[hand]
        for hand, j in targets.items():
            self._move(state, name, hand, j, blobs)
            self._votes.pop((name, hand), None)
        return len(targets)

    def _head(self, state, guides: dict, states: dict) -> tuple[np.ndarray, int | None] | None:
        """(the face's (3,) world point, the index of this view's candidate that is the head seen
        from behind or the side, or None): where a face-seeing view's face ray meets a candidate of
        this view (within ``head_m``; not one a guide's hand ray meets as well), else where two
        face-seeing views' face rays meet; None without either."""
        seg, cam = state.last_seg, state.camera
        px = np.array([c.centroid for c in seg.candidates], float)
        for other, clean in guides.items():
            if "face" not in clean:
                continue
            gaps, mids = ray_meet(cam, px, states[other].camera, np.repeat(clean["face"][None], len(px), axis=0))
            k = int(np.argmin(gaps))
            if not gaps[k] <= self.head_m:
                continue
            for g_name, g_clean in guides.items():
                for hand in HANDS:
                    if hand in g_clean and ray_gap(cam, px[k][None], states[g_name].camera,
                                                   g_clean[hand][None])[0] <= self.near_m:
                        return None               # a hand there, or the head: unsure
            return mids[k], k
        faces = [(states[o].camera, clean["face"]) for o, clean in guides.items() if "face" in clean]
        for (cam_a, pa), (cam_b, pb) in zip(faces, faces[1:]):
            if ray_gap(cam_a, pa[None], cam_b, pb[None])[0] <= self.head_m:
                return ray_midpoint(cam_a, pa, cam_b, pb), None
        return None

    def _target(self, state, hand: str, own: np.ndarray | None, guides: dict, states: dict,
                face: np.ndarray, head_k: int | None) -> int | None:
        """The candidate index the face-seeing cameras put ``hand`` on if this view's report ``own``
        (px) is wrong or missing, else None.
        A report on the head (``head_k``) is wrong; a candidate whose ray meets the guide's farther
        than ``reach_m`` from the ``face`` (world, metres) is not the hand."""
        seg, cam = state.last_seg, state.camera
        held = state.tracker.assigned
        cands = [k for k in range(len(seg.candidates)) if k not in (held[0], head_k)]
        if not cands:
            return None
        px = np.array([seg.candidates[k].centroid for k in cands], float)
        on_head = own is not None and head_k is not None and held[LABELS.index(hand)] == head_k
        chosen = None
        for other, clean in guides.items():
            if hand not in clean:
                continue
            guide_cam = states[other].camera
            gaps, mids = ray_meet(cam, px, guide_cam, np.repeat(clean[hand][None], len(cands), axis=0))
            gaps[np.linalg.norm(mids - face, axis=1) > self.reach_m] = np.inf
            i = self._unique(gaps)
            if i is None:
                continue
            if own is not None and not on_head and \
                    ray_gap(cam, own[None], guide_cam, clean[hand][None])[0] <= self.far_m:
                return None                     # this view's report fits a face-seeing view
            k = cands[i]
            if chosen is not None and chosen != k:
                return None                     # the guides disagree
            chosen = k
        return chosen

    def _move(self, state, name: str, hand: str, k: int, blobs: dict | None,
              why: str = "where a view that sees the face puts it") -> None:
        """Move ``hand``'s track of camera ``name`` to candidate ``k`` (and report it from there in
        ``blobs``, unless None: a camera whose reports of this tick are already out)."""
        tracker = state.tracker
        t = LABELS.index(hand)
        other = LABELS.index(HANDS[1 - HANDS.index(hand)])
        cand = state.last_seg.candidates[k]
        if tracker.assigned[0] == k:         # a face track that took this hand (see :meth:`_lonely`)
            log.info("%s: face track dropped: its blob at %s is the %s", name,
                     np.round(cand.centroid, 0).tolist(), hand)
            tracker.forget(0)
            if blobs is not None:
                blobs["face"] = None
        if tracker.assigned[other] == k:     # (moved itself just after, when both hands move)
            trk = tracker.tracks[other]
            trk.pos, trk.missing, trk.area, trk.settled = None, 10**6, 0.0, 0
            tracker.assigned[other] = -1
            if blobs is not None:
                blobs[LABELS[other]] = None
        tr = tracker.tracks[t]
        was = None if tr.pos is None else np.round(tr.pos, 0).tolist()
        tr.pos, tr.vel = cand.centroid.astype(float), np.zeros(2)
        tr.area, tr.size = float(cand.area), np.array(cand.bbox[2:], float)
        tr.missing = tr.hidden = tr.merged_frames = tr.settled = tr.frames_tracked = 0
        tr.merged, tr.border, tr.template = False, bool(cand.border), None
        tr.track_id = tracker.new_track_id()
        tracker.assigned[t] = k
        if blobs is not None:
            conf = self.confidence * (BORDER_CONF / BLOB_CONF if cand.border else 1.0)   # as the tracker's own
            blobs[hand] = report(cand.centroid, cand.area, cand.bbox, cand.orientation_rad, conf,
                                 tr.track_id, [])
        self.moves += 1
        log.info("%s: %s track moved from %s to the blob at %s, %s", name, hand, was,
                 np.round(cand.centroid, 0).tolist(), why)
