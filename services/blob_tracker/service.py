"""The blob-tracker service shell: ``frames/<camera>`` in, ``blobs/<camera>`` and ``markers/<camera>`` out.

One process serves every camera of the rig (``cameras: all``, a tracker state per camera, keyed by
the topic's camera) or only some (``cameras: [cam0]``; the launcher's per-camera replicas set
``ctx.camera``).  A camera that first appears mid-run gets a fresh state (counted in
``cameras_started``); frames that cannot be processed (wrong size for the calibration, wrong dtype
or channels, empty, a camera not in the rig) are reported as ``malformed`` and skipped.
"""
from __future__ import annotations

import logging
import time
from pathlib import Path

from kagami.runtime.errors import ConfigError, KagamiError

from .core import DEFAULTS, CameraTracker, check_frame, share_skin
from .errors import FrameError
from .skin import SkinModel

log = logging.getLogger(__name__)

OPTIONS = {
    "cameras": "all",        # "all" | [camera names] served by this process
    "skin_model": "auto",    # "auto" (learn from the face at start-up) | path of `kagami calibrate skin` output
    **DEFAULTS,
}

_RESTART_GAP = 30            # a camera silent for this many ticks starts afresh


def load_skin(spec) -> SkinModel | None:
    """``auto`` -> None (learn it); a path (absolute, or relative to cwd or the project) -> the model."""
    if spec in (None, "", "auto"):
        return None
    path = Path(str(spec))
    if not path.is_absolute() and not path.is_file():
        from kagami.runtime.paths import project_root
        path = project_root() / path
    return SkinModel.load(path)


def served_cameras(options: dict, ctx) -> set[str] | None:
    """The camera names this process serves, None for all of the rig."""
    spec = options.get("cameras", "all")
    if spec in (None, "all"):
        return {ctx.camera} if getattr(ctx, "camera", None) else None
    if isinstance(spec, str):
        spec = [spec]
    if not isinstance(spec, (list, tuple)) or not all(isinstance(c, str) for c in spec):
        raise ConfigError(f"blob-tracker option cameras={spec!r}: give 'all' or a list of camera names")
    return set(spec)


class BlobTrackerShell:
    """Per-camera states and the per-message work, separate from the loop so tests can drive it."""

    def __init__(self, options: dict, rig):
        if rig is None:
            raise ConfigError("blob-tracker needs the camera calibration (ctx.rig): start it with "
                              "--cameras <cameras.yaml> or from `kagami up`")
        self.options = options
        self.rig = rig
        self.skin = load_skin(options.get("skin_model", "auto"))
        self.states: dict[str, CameraTracker] = {}
        self.last_seq: dict[str, int] = {}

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
        state = self.states.get(cam_name)
        last = self.last_seq.get(cam_name)
        if state is not None and last is not None and not (last < msg.seq <= last + _RESTART_GAP):
            log.info("%s: seq jumped %s -> %s; starting this camera afresh", cam_name, last, msg.seq)
            state = None
        if state is None:
            state = CameraTracker(camera, self.options, self.skin)
            if cam_name not in self.states:
                node.count("cameras_started")
                log.info("%s: first frame (seq %d); tracking it", cam_name, msg.seq)
            self.states[cam_name] = state
        self.last_seq[cam_name] = msg.seq
        if self.options.get("share_skin", True) and state.seeding != "final":
            share_skin(self.states)
        t0 = time.perf_counter()
        out = state.step(image)
        ms = (time.perf_counter() - t0) * 1e3
        blobs = {"camera": cam_name, "image_size": list(camera.image_size), "blobs": out["blobs"],
                 "missing": out["missing"], "candidates": out["candidates"],
                 "skin_model": state.seeding, "processing_ms": round(ms, 3)}
        pubs = [("blobs/" + cam_name, "blobs", blobs)]
        if out["markers"] is not None:
            pubs.append(("markers/" + cam_name, "markers", {"camera": cam_name, "markers": out["markers"]}))
        return pubs


def run(node, ctx) -> None:
    """Track blobs of every frame received until told to stop."""
    options = dict(OPTIONS)
    options.update(ctx.options or {})
    shell = BlobTrackerShell(options, ctx.rig)
    serve = served_cameras(options, ctx)
    log.info("blob-tracker: cameras %s, skin model %s, markers %s", sorted(serve) if serve else "all",
             options["skin_model"], options["markers"])
    for msg in node.messages():
        if msg.family != "frames":
            node.count("unexpected_topic")
            continue
        try:
            pubs = shell.handle(msg, serve, node)
        except FrameError as exc:
            node.report_error("malformed", str(exc))
            continue
        except KagamiError as exc:
            node.report_error("error", f"{msg.topic} seq {msg.seq}: {exc}")
            continue
        for topic, schema, body in pubs:
            node.publish(topic, schema, body, parent=msg)
