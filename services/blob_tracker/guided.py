"""A hand one view misses, looked for where another view says it is (a far camera's small hand).

A camera 4-5 m from the user sees a hand as a few dozen pixels, and at times as 6-11 skin pixels (a
hand edge-on, blended with the sleeve at its rim): the morphological opening and the size a new blob
needs (both there against noise) drop it in that view while another view tracks it well.  The other
view's ray through its hand is a segment of this view's image -- its epipolar line between the
depths where the ray passes within ``reach_m`` of the face -- and the hand is on it.

:class:`GuidedSearch` looks there, in this view's skin mask before the opening and without the
motion gate (a still hand has been absorbed by the background): skin components that cross the band
of ``band_px`` around the segment, that no label this view reports holds (nor the rim the opening
took off it: that is the same hand, its centroid beside the hand's), and that is not the blob both
hand tracks share (a merge of the two hands: its centroid is neither's, and with the cameras side
by side its ray meets the other view's hand ray along the epipolar line, 14 cm off on scripted tea
in the room rig; once one hand is found away from it, it is the other hand's alone and searched for
that one), of at least ``min_px`` working pixels and smaller than the face; the one with most
pixels in the band is the hand.  One component found for both hands (two views' guides on one hand,
one of them mislabelled) goes to the hand whose track in this view was last nearest it, and the
other hand is looked for elsewhere.  A hand this view reports on a blob of its own within a face
width of its face track (the larger of the track's area and the face prior's) is looked for too,
along the guides whose ray misses it by over ``head_gap_m``: a far camera that sees the head from
behind sees it as fragments of skin (ears, neck), the face track on one and a hand track on
another; a hand really by the head, which the guide's ray meets, is kept.  It is reported with
``source: "guided"`` and confidence ``confidence``, lowered as the tracker lowers its own where
the image border cuts the component (a hand entering the view: its centroid lies 4-10 px inward of
the hand's on the CMU clip 1.25 m off).  The triangulator takes it like any report (its ray meets
the guiding view's by construction, which is why only a blob no other label explains, of skin,
within reach of where the hand can be, counts).  Where it can be, tightest first
(:meth:`GuidedSearch._bound`):

- within ``hand_reach_m`` + ``hand_speed_m`` a tick of the 3D point where two views last met on
  it cleanly, for ``hand_memory`` ticks;
- within ``reach_m`` of the face: where this view's and the guide's face rays meet (within
  ``face_gap_m``); in a camera that cannot see the face (the user's back or side towards it), on
  the guide's face ray at the depth its size gives
  (:data:`~kagami.blob_tracker.face_search.FACE_AREA_M2`), the reach widened by ``depth_slack`` of
  that depth, and a component whose ray passes within ``head_m`` of the guide's face ray is not
  taken (the head's own skin seen from the side);
- within ``span_m`` of the other hand's recent 3D point (no view sees the face: the user turned
  away from every camera);
- within the reach of the last face point, widened by ``face_speed_m`` a tick, for
  ``face_memory`` ticks;
- else nothing is searched.

The views of a tick are processed in turn, so a camera is guided by the other cameras' reports of
the same tick or, for the camera processed first, of the tick before (the band widened by
``stale_px`` for what a hand moves in a tick).  Only clean reports guide (the label's own blob,
confidence >= ``min_conf``), never a guided one.
"""
from __future__ import annotations

import numpy as np
import cv2

from .agreement import HANDS, ray_gap, ray_meet
from .face_search import FACE_AREA_M2
from .merge import is_clean, report
from .segment import DISC5, components, touches_border
from .tracker import BLOB_CONF, BORDER_CONF, LABELS, LEFT, RIGHT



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
        depth_slack: share of the face's depth added to the reach where the depth comes from the
            guide's face size (this view has no face).
        head_m: in a view without a face, a component whose ray passes this close to the guide's
            face ray is the head, not a hand (metres).
        face_memory: ticks a face point is used after the last view that placed it lost the face ...
        face_speed_m: ... with the reach widened by this much a tick (metres: 0.03 is 0.9 m/s).
        hand_memory: ticks a hand's last 3D point (two clean views meeting within ``hand_gap_m``)
            bounds its search instead, within ``hand_reach_m`` + ``hand_speed_m`` a tick (0.1 m a
            tick is 3 m/s at 30 fps).
        span_m: with neither that nor a face, a hand lies within this of the other hand's last 3D
            point (metres: both arms outstretched).
        head_gap_m: a hand reported on a fragment of the head is looked for along a guide's ray that
            misses its ray by more than this (metres).
    """

    def __init__(self, reach_m: float = 1.0, band_px: float = 2.0, stale_px: float = 6.0, min_px: int = 3,
                 min_conf: float = 0.8, confidence: float = 0.45, face_gap_m: float = 0.05,
                 depth_slack: float = 0.25, head_m: float = 0.06, face_memory: int = 60,
                 face_speed_m: float = 0.03, hand_memory: int = 10, hand_gap_m: float = 0.02,
                 hand_reach_m: float = 0.1, hand_speed_m: float = 0.1, span_m: float = 1.8,
                 head_gap_m: float = 0.05):
        self.reach_m, self.band_px, self.stale_px = float(reach_m), float(band_px), float(stale_px)
        self.min_px, self.min_conf, self.confidence = int(min_px), float(min_conf), float(confidence)
        self.face_gap_m, self.depth_slack, self.head_m = float(face_gap_m), float(depth_slack), float(head_m)
        self.latest: dict[str, tuple[int, dict]] = {}     # camera -> (tick, label -> (2,) clean px)
        self.face_areas: dict[str, float] = {}             # camera -> its clean face's area (px)
        self.face_memory, self.face_speed_m = int(face_memory), float(face_speed_m)
        self.last_face: tuple[int, np.ndarray, float] | None = None    # (tick, (3,) point, reach m)
        self.hand_memory, self.hand_gap_m = int(hand_memory), float(hand_gap_m)
        self.hand_reach_m, self.hand_speed_m, self.span_m = float(hand_reach_m), float(hand_speed_m), float(span_m)
        self.hands3d: dict[str, tuple[int, np.ndarray]] = {}             # hand -> (tick, (3,) point)
        self.head_gap_m = float(head_gap_m)

    def after_step(self, name: str, tick: int, blobs: dict, states: dict) -> int:
        """Record camera ``name``'s clean reports of ``tick``; fill the hands it misses (in
        ``blobs``, in place) from the other cameras, and replace a hand it reports on a fragment of
        the head where a guide's ray finds it elsewhere.  Returns how many were found."""
        clean = {lab: b for lab, b in blobs.items() if is_clean(b, self.min_conf)}
        self.latest[name] = (tick, {lab: np.asarray(b["centroid"], float) for lab, b in clean.items()})
        if "face" in clean:
            self.face_areas[name] = float(clean["face"]["area"])
        self._remember_hands(name, tick, states)
        state = states.get(name)
        if state is None or state.last_seg is None or state.last_seg.skin is None:
            return 0
        missing = [lab for lab in HANDS if blobs.get(lab) is None]
        on_head = [lab for lab in HANDS if self._on_head(state, blobs.get(lab))]
        if not missing and not on_head and tick % 5:     # the face point is kept fresh every 5th tick
            return 0
        own_face = blobs.get("face")
        guides = []                              # (other, age, clean, face point, reach, guide's face px)
        for other, (t, clean) in sorted(self.latest.items(), key=lambda kv: -kv[1][0]):
            age = tick - t
            if other == name or other not in states or not 0 <= age <= 1:
                continue
            if own_face is not None:
                face, reach, head = self._face(state.camera, own_face["centroid"], states[other].camera,
                                               clean), self.reach_m, None
            else:
                face, reach = self._face_by_size(states[other].camera, clean, self.face_areas.get(other))
                head = clean.get("face")
            if face is not None:
                self.last_face = (tick, face, reach)
            guides.append((other, age, clean, face, reach, head))
        held = state.tracker.assigned
        reported = [k for lab, k in zip(LABELS, held) if k >= 0 and blobs.get(lab) is not None]
        shared = held[LEFT] if held[LEFT] >= 0 and held[LEFT] == held[RIGHT] else -1
        if shared >= 0:
            reported.append(shared)       # both hands' merge: its centroid is neither hand's
        hits = {}                                  # hand -> (report, (h, w) uint8 mask of its component)
        for lab in missing:
            mask = np.zeros_like(state.last_seg.skin)
            hit = self._find(state, lab, tick, guides, states, reported, mask)
            if hit is not None:
                hits[lab] = (hit, mask)
        if len(hits) == 2 and np.logical_and(*(m for _, m in hits.values())).any():
            # one component found for both hands: the hand whose track was last nearest it keeps it
            keep = min(missing, key=lambda lab: self._track_gap(state, lab, hits[lab][0]))
            lose = missing[1 - missing.index(keep)]
            claimed = hits[keep][1].copy()
            hit = self._find(state, lose, tick, guides, states, reported, claimed)
            hits = {keep: hits[keep]} | ({lose: (hit, claimed)} if hit is not None else {})
        if shared >= 0 and len(hits) == 1 and len(missing) == 2:
            # one hand found away from the blob both tracks share: that blob is the other hand's alone
            lab = missing[1 - missing.index(next(iter(hits)))]
            reported.remove(shared)
            claimed = next(iter(hits.values()))[1].copy()
            hit = self._find(state, lab, tick, guides, states, reported, claimed)
            if hit is not None:
                hits[lab] = (hit, claimed)
        for lab in on_head:       # a hand report on the head, which a guide's ray through that hand misses
            claimed = np.zeros_like(state.last_seg.skin)
            for _, mask in hits.values():
                claimed |= mask
            misses = [g for g in guides if lab in g[2] and ray_gap(
                state.camera, np.asarray(blobs[lab]["centroid"], float)[None], states[g[0]].camera,
                g[2][lab][None])[0] > self.head_gap_m]
            hit = self._find(state, lab, tick, misses, states, reported, claimed)
            if hit is not None:
                hits[lab] = (hit, claimed)
        for lab, (hit, _) in hits.items():
            blobs[lab] = hit
            self.latest[name][1].pop(lab, None)      # a replaced report guides no other view
        return len(hits)

    def _on_head(self, state, b: dict | None) -> bool:
        """Report ``b`` is a blob of its own within a face width (the larger of the face track's area
        and the face prior's) of where this view's face track is: a fragment of the head's skin
        (ears, neck: the head seen from behind) a hand track took."""
        face = state.tracker.tracks[0]
        if b is None or b.get("source") != "blob" or b.get("merged_with") or face.pos is None:
            return False
        width = np.sqrt(max(face.area, state.tracker.prior_area))
        return float(np.linalg.norm(np.asarray(b["centroid"], float) - face.pos)) < width

    @staticmethod
    def _track_gap(state, lab: str, hit: dict) -> float:
        """Pixels from where hand ``lab``'s track in this view last was to ``hit``'s centroid (inf
        for a track never placed)."""
        pos = state.tracker.tracks[LABELS.index(lab)].pos
        return float(np.linalg.norm(np.asarray(hit["centroid"]) - pos)) if pos is not None else np.inf

    def _find(self, state, lab: str, tick: int, guides: list, states: dict, reported: list,
              claimed: np.ndarray) -> dict | None:
        """Hand ``lab``'s guided report along the first guide that gives one (see :meth:`_search`;
        ``claimed`` is not searched, and the component found is added to it), or None."""
        for other, age, clean, face, reach, head in guides:
            if lab not in clean:
                continue
            centre, radius = self._bound(lab, tick, face, reach)
            if centre is None:
                continue
            hit = self._search(state, lab, states[other].camera, clean[lab], centre,
                               self.band_px + age * self.stale_px, radius, head, reported, claimed)
            if hit is not None:
                return hit
        return None

    def _face(self, cam, face_px, other_cam, clean: dict) -> np.ndarray | None:
        """(3,) world face point from this view's and the other view's face rays, or None."""
        if "face" not in clean:
            return None
        gap, mid = ray_meet(cam, np.asarray(face_px, float)[None], other_cam, clean["face"][None])
        return mid[0] if gap[0] <= self.face_gap_m else None

    def _remember_hands(self, name: str, tick: int, states: dict) -> None:
        """The 3D point of each hand two cameras report cleanly on ``tick`` (rays within
        ``hand_gap_m``), kept with its tick."""
        tick_a, mine = self.latest[name]
        for other, (t, clean) in self.latest.items():
            if other == name or t != tick_a or other not in states or name not in states:
                continue
            both = [lab for lab in HANDS if lab in mine and lab in clean]
            if not both:
                continue
            cam_a, cam_b = states[name].camera, states[other].camera
            gaps, mids = ray_meet(cam_a, np.array([mine[lab] for lab in both]), cam_b,
                                  np.array([clean[lab] for lab in both]))
            for lab, gap, mid in zip(both, gaps, mids):
                if gap <= self.hand_gap_m:
                    self.hands3d[lab] = (tick, mid)

    def _bound(self, lab: str, tick: int, face, reach: float) -> tuple[np.ndarray | None, float]:
        """(centre (3,), radius m) of where hand ``lab`` may be, tightest first: near where two views
        just met on it; within ``reach`` of the face point of this tick; within ``span_m`` of where
        they just met on the other hand; within the widened reach of the last face point; else
        (None, 0)."""
        seen = self.hands3d.get(lab)
        if seen is not None and 0 < tick - seen[0] <= self.hand_memory:
            return seen[1], self.hand_reach_m + self.hand_speed_m * (tick - seen[0])
        if face is not None:
            return face, reach
        other = self.hands3d.get(HANDS[1 - HANDS.index(lab)])
        if other is not None and 0 <= tick - other[0] <= self.hand_memory:
            return other[1], self.span_m + self.hand_speed_m * (tick - other[0])
        if self.last_face is not None and 0 <= tick - self.last_face[0] <= self.face_memory:
            return self.last_face[1], self.last_face[2] + self.face_speed_m * (tick - self.last_face[0])
        return None, 0.0

    def _face_by_size(self, other_cam, clean: dict, area: float | None) -> tuple[np.ndarray | None, float]:
        """((3,) world face point on the guide's face ray at the depth its area gives, or None; the
        reach to use around it, metres)."""
        if "face" not in clean or not area or area <= 0:
            return None, self.reach_m
        o, d = other_cam.rays(clean["face"][None])
        fx, fy = other_cam.K[0, 0], other_cam.K[1, 1]
        depth = float(np.sqrt(FACE_AREA_M2 * fx * fy / area))      # along the optical axis
        d = d[0] / np.linalg.norm(d[0])
        s = depth / max(float(d @ other_cam.forward), 1e-3)
        return o[0] + s * d, self.reach_m + self.depth_slack * depth

    def _segment(self, cam, other_cam, px: np.ndarray, face: np.ndarray, reach: float) -> np.ndarray | None:
        """(K, 2) full-res pixels of this view along the other view's ray through ``px`` where it
        passes within ``reach`` (metres) of ``face``; None where it never does or is out of view."""
        o, d = other_cam.rays(np.asarray(px, float)[None])
        o, d = o[0], d[0] / np.linalg.norm(d[0])
        s0 = float(d @ (face - o))
        miss2 = float(np.sum((o + s0 * d - face) ** 2))
        if miss2 >= reach ** 2:
            return None
        half = np.sqrt(reach ** 2 - miss2)
        s = np.linspace(max(0.05, s0 - half), s0 + half, 24)
        if s[-1] <= s[0]:
            return None
        pts = cam.project(o[None] + s[:, None] * d[None])
        far = 4.0 * max(cam.image_size)                 # just in front of the camera: far outside
        pts = pts[np.isfinite(pts).all(axis=1) & (np.abs(pts) < far).all(axis=1)]
        return pts if len(pts) >= 2 else None           # (a straight line: the points left still lie on it)

    def _search(self, state, lab: str, other_cam, px: np.ndarray, face: np.ndarray, band: float,
                reach: float, head_px: np.ndarray | None = None, held: list | None = None,
                claimed: np.ndarray | None = None) -> dict | None:
        """The guided report of ``lab`` in this view, or None (``head_px``: the guide's face pixel,
        for a view without a face, whose ray no hand found here may pass within ``head_m``;
        ``held``: the candidates of the labels this view reports, not searched, with the rim the
        opening took off them (a held hand's fringe is that hand, its centroid close to the hand's);
        None: every candidate a track holds -- a face track that holds a hand but reports nothing
        does not hide it; ``claimed``: the (h, w) uint8 working-resolution mask of what was found
        for the other hand this tick, not searched, and the component found here added to it)."""
        seg = state.last_seg
        line = self._segment(state.camera, other_cam, px, face, reach)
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
        taken = [seg.candidates[k].index for k in (state.tracker.assigned if held is None else held) if k >= 0]
        if taken:               # what another label's blob holds, with its rim
            hold = np.isin(seg.labels[y0:y1, x0:x1], taken).astype(np.uint8)
            skin[cv2.dilate(hold, DISC5) > 0] = 0
        if claimed is not None:
            skin[claimed[y0:y1, x0:x1] > 0] = 0
        n, comp, stats, cents = components(skin)
        if n < 2:
            return None
        in_band = np.bincount(comp[strip[y0:y1, x0:x1] > 0], minlength=n)[1:]
        areas = stats[1:, cv2.CC_STAT_AREA]
        face_area = max(state.tracker.tracks[0].area or state.tracker.prior_area, 1.0) * seg.scale ** 2
        ok = (in_band > 0) & (areas >= self.min_px) & (areas < face_area)
        if not ok.any():
            return None
        best = 1 + int(np.argmax(np.where(ok, in_band, -1)))
        x, y, bw, bh, area = (int(v) for v in stats[best])
        centre = (cents[best] + (x0, y0)) * unit + shift
        if head_px is not None and ray_gap(state.camera, centre[None], other_cam, head_px[None])[0] <= self.head_m:
            return None
        if claimed is not None:
            claimed[y0:y1, x0:x1][comp == best] = 255
        box = (int((x + x0) * unit), int((y + y0) * unit), int(bw * unit), int(bh * unit))
        track = state.tracker.tracks[LABELS.index(lab)]
        cut = touches_border(x + x0, y + y0, bw, bh, w, h)
        conf = self.confidence * (BORDER_CONF / BLOB_CONF if cut else 1.0)
        return report(centre, area * unit * unit, box, 0.0, conf, track.track_id, [], source="guided")
