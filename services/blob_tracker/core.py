"""One camera's blob tracker: frame in, labelled blobs (and markers) out — no sockets.

:class:`CameraTracker` glues the pieces: segment (skin x motion gate) -> assign labels -> update the
background (frozen inside tracked blobs) -> seed / refresh the skin model from the face and the
tracked blobs.  :func:`check_frame` is the gate every frame passes first.

Start-up with ``skin_model: auto`` (:mod:`.seeding`): on the first frame (and every 30 frames
until it works) a *tentative* hue-saturation model is seeded from the skin-like colour that
dominates where the calibration puts a seated user's face; the motion gate stays off until the
model is seeded and the background has settled.  Once the face track has held for ``seed_after``
frames, the model is seeded afresh (*final*) from the dominant colour inside the face blob.  Then
every ``refresh_every`` frames the histograms blend in pixels of the confidently tracked blobs
(rate ``refresh_rate``), following slow changes of light.  With ``share_skin`` (one process serving
several cameras) a camera still learning adopts the first final model of another camera
(:func:`share_skin`) and re-acquires its labels: an oblique view may see skin-coloured clutter
where its face should be before it sees the face.
"""
from __future__ import annotations

import logging
import time

import cv2
import numpy as np

from .background import BackgroundModel
from .errors import FrameError, SkinModelError
from .markers import MarkerDetector
from kagami.runtime.options import resolve

from .options import Options, tracker_defaults
from .segment import DISC3, DISC5, Segmenter
from .seeding import dominant_skin
from .skin import SkinModel
from .merge import is_clean
from .tracker import LABELS, LEFT, RIGHT, LabelTracker, face_prior, lateral_fn, side_sign
from .views import working_size

UNCONFIRMED_FRAMES = 30   # a face track no second view confirmed this long is not trusted (face_search)
FACE_SLIVER = 0.3         # an unconfirmed face report under this share of the prior's area: not a face

log = logging.getLogger(__name__)

DEFAULTS = tracker_defaults()   # the per-camera fields of :class:`~kagami.blob_tracker.options.Options`


def check_frame(image, camera) -> np.ndarray:
    """The frame as a contiguous (H, W, 3) uint8 array, or FrameError saying what is wrong.

    Args:
        image: the ``image`` of a ``frame`` message.
        camera: the calibrated :class:`~kagami.runtime.cameras.Camera` it claims to come from.
    """
    if not isinstance(image, np.ndarray):
        raise FrameError(f"{camera.name}: frame image is a {type(image).__name__}, not an array; "
                         "send a uint8 (H, W, 3) BGR array")
    if image.size == 0:
        raise FrameError(f"{camera.name}: empty frame (shape {image.shape}); check the camera")
    if image.dtype != np.uint8:
        raise FrameError(f"{camera.name}: frame dtype is {image.dtype}, expected uint8 BGR")
    if image.ndim != 3 or image.shape[2] != 3:
        raise FrameError(f"{camera.name}: frame shape {image.shape} is not (H, W, 3) BGR")
    w, h = camera.image_size
    if image.shape[:2] != (h, w):
        raise FrameError(f"{camera.name}: frame is {image.shape[1]}x{image.shape[0]} but the "
                         f"calibration says {w}x{h}; recalibrate or fix the capture size")
    return np.ascontiguousarray(image)


class CameraTracker:
    """Everything the blob tracker keeps about one camera.

    Args:
        camera: its calibration (image size, side of the person's left, face prior).
        options: the tracker's :class:`~kagami.blob_tracker.options.Options`, or a dict of some of
            its per-camera fields (:data:`DEFAULTS`; missing ones take the default).
        skin: a loaded :class:`SkinModel` (copied per camera), or None to learn it (auto).
    """

    def __init__(self, camera, options: "Options | dict | None" = None, skin: SkinModel | None = None):
        if isinstance(options, Options):
            o = options
        else:  # a dict of some fields (benches, tests): checked and converted once, here
            o = resolve("blob-tracker", Options, {k: v for k, v in (options or {}).items() if k in DEFAULTS},
                        where="the caller")
        self.o = o
        self.camera = camera
        self.skin = skin.copy() if skin is not None else SkinModel(threshold=o.skin_threshold)
        self.auto = skin is None
        self.seeding = "final" if skin is not None else "none"   # none | tentative | final
        self._seeded_at = 0
        self.found_tentative = False     # the tentative model is the colour where the face search found it
        self.background = BackgroundModel(o.bg_threshold, o.bg_rate)
        self.scale, self.min_area_px = working_size(camera, o.scale, o.min_area_px, o.min_face_px)
        self.segmenter = Segmenter(self.skin, self.background, self.scale, self.min_area_px,
                                   o.max_candidates, o.refine)
        self.tracker = LabelTracker(camera.image_size, side_sign(camera), face_prior(camera),
                                    lost_after=o.lost_after, lateral=lateral_fn(camera))
        self.markers = MarkerDetector(o.marker_dictionary, idle_every=o.marker_idle_every,
                                      full_every=o.marker_full_every) if o.markers else None
        self.keep: np.ndarray | None = None
        self.face_confirmed: int | None = None   # frame a second view last agreed on the face track
        self._prior_keep: np.ndarray | None = None   # reduced-res disc at a searched face prior
        self._body_centre: np.ndarray | None = None   # (x, y) of the user's midline, metres
        self.require_confirm = False             # final seeding waits for that (set with >= 2 views)
        self.frames = 0
        self.timing_ms = {"segment": 0.0, "track": 0.0, "update": 0.0, "markers": 0.0}
        self.last_seg = None

    def step(self, image: np.ndarray) -> dict:
        """Process one checked frame.

        Returns:
            {"blobs": label -> report or None, "missing": [labels], "candidates": int,
             "markers": [{id, corners}] or None when markers are off}.
        """
        t0 = time.perf_counter()
        if self.auto and self.seeding == "none" and self.frames % 30 == 0:
            self._seed_from_prior(self.segmenter.small(image))
        gated = self.skin.seeded and self.background.ready
        keep = self.keep
        if self._prior_keep is not None and not self.tracker.tracks_face:
            keep = self._prior_keep if keep is None else cv2.bitwise_or(keep, self._prior_keep)
        seg = self.segmenter.segment(image, keep=keep, gate=gated, hold=self.keep)
        t1 = time.perf_counter()
        blobs = self.tracker.step(seg, gated=gated, image=image)
        t2 = time.perf_counter()
        tracked = self._tracked_mask(seg)
        self.keep = cv2.dilate(tracked, DISC5, iterations=2) if tracked is not None else None
        self.background.update(seg.small, frozen=self.keep)
        self._learn_skin(seg, blobs)
        t3 = time.perf_counter()
        marks = self.markers.detect(image) if self.markers is not None else None
        t4 = time.perf_counter()
        for key, dt in zip(self.timing_ms, (t1 - t0, t2 - t1, t3 - t2, t4 - t3)):
            self.timing_ms[key] = dt * 1e3
        self.frames += 1
        self.last_seg = seg
        return {"blobs": blobs, "missing": [lab for lab in LABELS if blobs[lab] is None],
                "candidates": len(seg.candidates), "markers": marks}

    def sees_face(self, face: dict | None, min_conf: float = 0.0) -> bool:
        """This camera's ``face`` report (its ``blobs["face"]``) shows the face: a clean report
        (:func:`~kagami.blob_tracker.merge.is_clean`) of a face track another view confirmed in the
        last ``UNCONFIRMED_FRAMES``, or else no less than ``FACE_SLIVER`` of the face area the face
        prior expects where the user is.  What lets a view guide the others' hand labels
        (:mod:`.relink`, :mod:`.agreement`).  An unconfirmed face smaller than that is the edge of a
        face turning away, or a hand the face track took while the user faced away from this camera
        (CMU clip held out, 3 cameras: 12-45 px against 169 for 1.5 s, unconfirmed for 200 frames;
        the face was 85-182 px).  The same share as the smallest that confirms two views' faces
        (:mod:`.face_search`)."""
        if not is_clean(face, min_conf):
            return False
        if self.face_confirmed is not None and self.frames - self.face_confirmed <= UNCONFIRMED_FRAMES:
            return True
        prior = float(self.tracker.prior_area or 0.0)
        return prior <= 0 or float(face.get("area", 0.0)) >= FACE_SLIVER * prior

    def face_search_summary(self, searches: int = 0) -> str:
        """What this camera has tried to find the face (for the no-face report)."""
        prior = self.tracker.prior_uv
        return (f"looked near the face prior ({prior[0]:.0f}, {prior[1]:.0f}) px with the "
                f"{self.seeding} skin model ({len(self.last_seg.candidates) if self.last_seg else 0} "
                f"skin blobs in the last frame) and searched the whole image of every camera for "
                f"head-sized skin blobs that agree across views ({searches} found so far)")

    def adopt(self, donor: SkinModel, name: str = "?") -> None:
        """Take another camera's learned skin model as this camera's (start-up shortcut: a side view
        may see clutter near where its face should be before it sees the face)."""
        self.skin.take(donor)
        self.seeding = "final"
        self._restart_background()
        if self.face_confirmed is None or self.frames - self.face_confirmed > 5:
            self.tracker.reset()      # what it tracked under the old model may have been clutter
            self.keep = None          # (a face another view confirmed just now is kept)
        else:
            self._forget_clutter_hands(self.last_seg)
        log.info("%s: skin model adopted from %s", self.camera.name, name)

    def _forget_clutter_hands(self, seg) -> None:
        """A hand track whose blob in ``seg`` (the frame its assignment was made on) is mostly not
        skin under the model just learned followed clutter of the earlier model's colour: it is
        forgotten, and re-acquired under this one (cam1 of the room rig followed a still 340 px
        patch of furniture for 10 frames; its size then refused the 17 px hand every other frame)."""
        if seg is None or not self.skin.seeded:
            return
        mask = self.skin.threshold_mask(self.skin.probability(seg.small))
        for t in (LEFT, RIGHT):
            k = self.tracker.assigned[t]
            if k < 0 or k >= len(seg.candidates):
                continue
            comp = seg.labels == seg.candidates[k].index
            if np.count_nonzero(mask[comp]) < 0.5 * np.count_nonzero(comp):
                log.info("%s: %s track dropped: its blob at %s is not skin under the model just learned",
                         self.camera.name, self.tracker.tracks[t].label,
                         np.round(seg.candidates[k].centroid, 1).tolist())
                self.tracker.forget(t)

    def _restart_background(self) -> None:
        """A model learned after the background settled: the background starts again, so its
        warm-up (motion gate off) lets still hands, absorbed meanwhile, be acquired."""
        if self.background.ready:
            self.background.reset()

    def _tracked_mask(self, seg) -> np.ndarray | None:
        idx = sorted({int(seg.candidates[k].index) for k in self.tracker.assigned if k >= 0})
        if not idx:
            return None
        mask = cv2.compare(seg.labels, idx[0], cv2.CMP_EQ)
        for k in idx[1:]:
            mask = cv2.bitwise_or(mask, cv2.compare(seg.labels, k, cv2.CMP_EQ))
        return mask

    def _learn_skin(self, seg, blobs) -> None:
        if self.auto and self.seeding != "final":
            self._auto_seed(seg, blobs)
            return
        every = self.o.refresh_every
        if not self.skin.seeded or every <= 0 or self.frames % every:
            return
        self._refresh(seg, blobs)

    def _auto_seed(self, seg, blobs) -> None:
        """Start-up of ``skin_model: auto`` (see the module docstring)."""
        face = self.tracker.tracks[0]
        k_face = self.tracker.assigned[0]
        s = seg.scale
        shift = 0.5 * (1.0 / s - 1.0)
        single = k_face >= 0 and blobs["face"] is not None and not blobs["face"]["merged_with"]
        confirmed = not self.require_confirm or (self.face_confirmed is not None
                                                 and self.frames - self.face_confirmed <= 5)
        if single and confirmed and face.frames_tracked >= self.o.seed_after:
            comp = cv2.compare(seg.labels, int(seg.candidates[k_face].index), cv2.CMP_EQ)
            centre = (face.pos - shift) * s
            r = np.sqrt(face.area / np.pi) * s
            skin = dominant_skin(seg.small, cv2.erode(comp, DISC3), centre, r, 0.3 * face.area * s * s,
                                 1.5 * face.area * s * s)
            if skin is not None:
                scene = cv2.bitwise_not(cv2.dilate(comp, DISC5, iterations=3))
                try:
                    self.skin.seed(seg.small, skin, scene)
                except SkinModelError:      # a far, small face: too few usable pixels yet
                    return
                self.seeding = "final"
                self._restart_background()
                self._forget_clutter_hands(seg)
                log.info("%s: skin model seeded from the face blob at %s (frame %d)", self.camera.name,
                         np.round(face.pos, 1).tolist(), self.frames)
            return
        if self.seeding == "tentative" and self.frames - self._seeded_at > 60:
            self.skin.reset()
            self.seeding = "none"
            log.info("%s: no face found with the tentative skin model; back to the fixed rule",
                     self.camera.name)

    def relocate_face(self, point: np.ndarray) -> bool:
        """The face was found at world ``point`` (3,) metres by the whole-image search: it becomes
        this camera's face prior, the side-of-body test is centred on it, and a camera still
        learning its colours re-seeds its tentative model there.  False if it is not in view."""
        uv = self.camera.project(np.asarray(point, float)[None])[0]
        if not np.isfinite(uv).all() or not self.camera.in_image(uv[None])[0]:
            return False
        prior = face_prior(self.camera, face_point=point)
        if prior is None:
            return False
        face = self.tracker.tracks[0]
        unsure = self.seeding != "final" or (self.face_confirmed is None
                                              or self.frames - self.face_confirmed > UNCONFIRMED_FRAMES)
        if unsure and face.pos is not None and np.linalg.norm(face.pos - prior[0]) > np.sqrt(prior[1]):
            face.pos, face.missing, face.area = None, 10**6, 0.0     # it followed something else
        self.tracker.relocate_face(*prior)
        self.centre_body(point)
        if self.last_seg is not None:     # a still face there passes the motion gate until tracked
            sc = self.segmenter.scale
            disc = np.zeros(self.last_seg.mask.shape, np.uint8)
            cv2.circle(disc, (int(prior[0][0] * sc), int(prior[0][1] * sc)),
                       int(1.5 * np.sqrt(prior[1] / np.pi) * sc) + 2, 255, -1)
            self._prior_keep = disc
        if self.auto and self.seeding != "final" and self.last_seg is not None:
            self._seed_from_prior(self.last_seg.small, found=True)
        return True

    def centre_body(self, face_point: np.ndarray, move_m: float = 0.05) -> None:
        """Centre the side-of-body test (:func:`lateral_fn`) on a face found at ``face_point``
        (world metres): the user's midline runs through it, the working plane 11 cm in front.

        The first time it moves off the default midline, hands labelled under that one are judged
        again (a user who walked in elsewhere).  Later moves only re-centre it: the hands are being
        followed, and the side test assumes a user facing the way the world frame expects, so it
        would take the hands of a user who has turned round (the CMU clip's climber, 1.4 m off the
        origin, facing a side camera) for each other."""
        p = np.asarray(face_point, float)
        if self._body_centre is not None and np.linalg.norm(p[:2] - self._body_centre) < move_m:
            return
        first = self._body_centre is None and np.linalg.norm(p[:2] - (0.0, -0.19)) > 0.1
        self._body_centre = p[:2].copy()
        self.tracker.lateral = lateral_fn(self.camera, plane_y=float(p[1]) - 0.11, centre_x=float(p[0]))
        if first:
            self.tracker.drop_wrong_side_hands()

    def _seed_from_prior(self, small: np.ndarray, found: bool = False) -> None:
        """Tentative model from the colour that dominates where the face prior puts the face (the
        calibrated rest pose, or, ``found``, where the whole-image search found it)."""
        (u, v), area = self.tracker.prior_uv, self.tracker.prior_area
        s = self.segmenter.scale
        shift = 0.5 * (1.0 / s - 1.0)
        r = np.sqrt(area / np.pi) * s
        centre = (np.array([u, v]) - shift) * s
        region = np.zeros(small.shape[:2], np.uint8)
        cv2.circle(region, (int(centre[0]), int(centre[1])), int(3 * r), 255, -1)
        skin = dominant_skin(small, region, centre, r, 0.2 * area * s * s, 2.5 * area * s * s)
        if skin is None:
            return
        scene = cv2.bitwise_not(cv2.dilate(skin, DISC5, iterations=3))
        try:
            self.skin.seed(small, skin, scene)
        except SkinModelError:              # a small prior (a far camera): too few pixels to learn from
            return
        self.seeding = "tentative"
        self._seeded_at = self.frames
        self.found_tentative = found
        log.info("%s: tentative skin model from the colour at the %s face position %s", self.camera.name,
                 "found" if found else "calibrated", np.round([u, v], 1).tolist())

    def adopt_tentative(self, donor: SkinModel, name: str = "?") -> None:
        """Take another camera's tentative model, learned where the face search found the face, as
        this camera's tentative one: a camera whose calibrated face position showed no skin-like
        colour otherwise stays on the fixed rule, whose face blob takes in the neck and a hand
        beside it until a final model comes (the CMU clip where it puts the climber: cam1's face
        blob 220 px against 120, 3 px off, the face 5-6 cm off in 3D for 4 frames)."""
        self.skin.take(donor)
        self.seeding, self._seeded_at, self.found_tentative = "tentative", self.frames, False
        log.info("%s: tentative skin model adopted from %s", self.camera.name, name)

    def _refresh(self, seg, blobs) -> None:
        good = [seg.candidates[k].index for t, k in enumerate(self.tracker.assigned)
                if k >= 0 and blobs[LABELS[t]] is not None and blobs[LABELS[t]]["confidence"] >= 0.8]
        if not good:
            return
        mask = np.isin(seg.labels, good).astype(np.uint8) * 255
        mask = cv2.erode(mask, DISC5)
        scene = cv2.bitwise_not(cv2.dilate(mask, DISC5, iterations=2))
        rate = self.o.refresh_rate
        self.skin.update(seg.small, mask, scene, rate_skin=rate, rate_scene=rate / 2)


def share_skin(states: dict) -> None:
    """Cameras still learning their skin model (``auto``) adopt the first learned one of the others;
    until one is learned, cameras with no model at all adopt a tentative one seeded where the face
    search found the face (:meth:`CameraTracker.adopt_tentative`).

    Args:
        states: camera name -> :class:`CameraTracker` served by one process.
    """
    donors = [(n, s) for n, s in states.items() if s.auto and s.seeding == "final"]
    if not donors:
        found = [(n, s) for n, s in states.items()
                 if s.auto and s.seeding == "tentative" and s.found_tentative]
        if found:
            for n, s in states.items():
                if s.auto and s.seeding == "none":
                    s.adopt_tentative(found[0][1].skin, found[0][0])
        return
    name, donor = donors[0]
    for n, s in states.items():
        if s.auto and s.seeding != "final":
            s.adopt(donor.skin, name)
