"""What the blob-tracker service does per message, apart from the loop (tests drive it directly).

:class:`BlobTrackerShell` keeps one :class:`~kagami.blob_tracker.core.CameraTracker` per camera
(keyed by the topic's camera), the cross-camera checks (:mod:`.crossview`: hand labels, face
search, guided hand search) and a watch per
camera that says, in the log and in status, when no face has been found for ``no_face_warn_s`` of
capture time: which camera, and what was tried.
"""
from __future__ import annotations

import logging
import time
from pathlib import Path

from kagami.runtime.errors import ConfigError

from .core import CameraTracker, check_frame
from .crossview import CrossView
from .errors import FrameError
from .options import Options
from .skin import SkinModel

log = logging.getLogger(__name__)

RESTART_GAP = 30            # a camera silent for this many ticks starts afresh


def load_skin(spec) -> SkinModel | None:
    """``auto`` -> None (learn it); a path (absolute, or relative to cwd or the project) -> the model."""
    if spec in (None, "", "auto"):
        return None
    path = Path(str(spec))
    if not path.is_absolute() and not path.is_file():
        from kagami.runtime.paths import project_root
        path = project_root() / path
    return SkinModel.load(path)


def served_cameras(options: Options, ctx) -> set[str] | None:
    """The camera names this process serves, None for all of the rig."""
    spec = options.cameras
    if spec in (None, "all"):
        return {ctx.camera} if getattr(ctx, "camera", None) else None
    return {spec} if isinstance(spec, str) else set(spec)


class BlobTrackerShell:
    """Per-camera states and the per-message work."""

    def __init__(self, options: Options, rig):
        if rig is None:
            raise ConfigError("blob-tracker needs the camera calibration (ctx.rig): start it with "
                              "--cameras <cameras.yaml> or from `kagami up`")
        self.options = options
        self.core_options = options
        self.rig = rig
        self.skin = load_skin(options.skin_model)
        self.states: dict[str, CameraTracker] = {}
        self.last_seq: dict[str, int] = {}
        self.last_out: dict[str, tuple[int, int, list]] = {}   # camera -> (seq, stamp_ns, what it published)
        self.cross = CrossView(rig, options)
        self.face_seen_ns: dict[str, int] = {}     # camera -> capture time of its last face (or start)
        self.warned_ns: dict[str, int] = {}

    def handle(self, msg, serve: set[str] | None, node) -> list[tuple[str, str, dict]]:
        """(topic, schema, body) to publish for one ``frames/<camera>`` message.

        Raises:
            FrameError: the frame cannot be processed (the caller counts it as malformed).
        """
        body = msg.body if isinstance(msg.body, dict) else {}
        cam_name = msg.topic.split("/", 1)[1] if "/" in msg.topic else body.get("camera")
        if body.get("camera") not in (None, cam_name):
            raise FrameError(f"{msg.topic}: body names camera {body.get('camera')!r}; the topic and "
                             "the body must name the same camera")
        if serve is not None and cam_name not in serve:
            node.count("frames_ignored")
            return []
        if cam_name not in self.rig.names:
            raise FrameError(f"{msg.topic}: camera {cam_name!r} is not in the calibration "
                             f"({', '.join(self.rig.names)}); add it to the cameras file")
        camera = self.rig[cam_name]
        image = check_frame(body.get("image"), camera)
        last = self.last_out.get(cam_name)
        if last is not None and last[:2] == (msg.seq, msg.stamp_ns):
            # the same tick again: the source's first-tick handshake re-sends it until the last
            # stages report it.  Answered again, not tracked again: how many copies come depends on
            # how fast the stages start, and stepping each would make the run depend on it.
            node.count("frames_resent")
            return last[2]
        state = self._state(cam_name, camera, msg.seq, node)
        t0 = time.perf_counter()
        out, events = self.cross.step(cam_name, msg.seq, image, self.states)
        for event in events:
            node.count(event)
        ms = (time.perf_counter() - t0) * 1e3
        self._watch_face(cam_name, state, out["blobs"]["face"] is not None, msg.stamp_ns, node)
        blobs = {"camera": cam_name, "image_size": list(camera.image_size), "blobs": out["blobs"],
                 "missing": [lab for lab, b in out["blobs"].items() if b is None],
                 "candidates": out["candidates"], "skin_model": state.seeding,
                 "processing_ms": round(ms, 3)}
        pubs = [("blobs/" + cam_name, "blobs", blobs)]
        if out["markers"] is not None:
            pubs.append(("markers/" + cam_name, "markers", {"camera": cam_name, "markers": out["markers"]}))
        self.last_out[cam_name] = (msg.seq, msg.stamp_ns, pubs)
        return pubs

    def _state(self, cam_name: str, camera, seq: int, node) -> CameraTracker:
        state = self.states.get(cam_name)
        last = self.last_seq.get(cam_name)
        # the same seq again is a source re-sending its first tick (the first-tick handshake)
        if state is not None and last is not None and not (last <= seq <= last + RESTART_GAP):
            log.info("%s: seq jumped %s -> %s; starting this camera afresh", cam_name, last, seq)
            state = None
        if state is None:
            state = CameraTracker(camera, self.core_options, self.skin)
            if cam_name not in self.states:
                node.count("cameras_started")
                log.info("%s: first frame (seq %d); tracking it", cam_name, seq)
            self.states[cam_name] = state
            self.face_seen_ns.pop(cam_name, None)
        self.last_seq[cam_name] = seq
        return state

    def _watch_face(self, cam_name: str, state: CameraTracker, face: bool, stamp_ns: int, node) -> None:
        """Report a camera that has found no face for ``no_face_warn_s`` (again every 10 x that)."""
        if face or cam_name not in self.face_seen_ns:
            self.face_seen_ns[cam_name] = stamp_ns
            self.warned_ns.pop(cam_name, None)
            return
        limit_ns = int(self.options.no_face_warn_s * 1e9)
        gone_ns = stamp_ns - self.face_seen_ns[cam_name]
        last = self.warned_ns.get(cam_name)
        if gone_ns < limit_ns or (last is not None and stamp_ns - last < 10 * limit_ns):
            return
        self.warned_ns[cam_name] = stamp_ns
        node.report_error("no_face", f"{cam_name}: no face found for {gone_ns * 1e-9:.1f} s; "
                          f"{state.face_search_summary(self.cross.search.searches)}; is the user in view and lit?")
