"""The live view's stage without sockets: feeds :class:`~kagami.renderer.hub.LiveHub` (what the web
page shows) from the bus, and writes the status panel's document.

- ``view`` (the renderer's JPEG, passed on as it came: the service keeps JPEGs encoded) is the room;
- ``frames`` with the same tick's ``blobs`` and ``markers`` are each camera's picture, overlays drawn
  lazily when a browser asks (:class:`~kagami.renderer.overlay.CameraOverlay`); with no tracker
  running, a camera's frames are shown bare;
- ``events`` are the latest events, ``scene`` the scene selector's state, ``status/*`` (read by the
  shell) a row per service; what is missing (a camera, the tracker, the renderer, a skeleton, a
  scene, a service) is said in words.

It runs in a process of its own (``live-view`` in config/pipeline.yaml), so the page keeps showing
cameras and status while the renderer is down, and a browser never waits for a render.
"""
from __future__ import annotations

import collections
import logging
import time
from typing import Callable

import numpy as np

from kagami.blob_tracker.core import check_frame
from kagami.runtime.errors import KagamiError
from kagami.runtime.messages import EncodedImage, Message
from kagami.triangulator.core import parse_blobs
from kagami.triangulator.panel import parse_markers

from .drawing import scene_parts
from .hub import LiveHub
from .options import LiveOptions
from .overlay import CameraOverlay, encode_jpeg
from .selector_view import selector_summary

log = logging.getLogger(__name__)

FRAMES_KEPT = 6                             # per camera, to pair a frame with its tick's blobs


class LiveView:
    """Args:
        opts: the live view's options; rig: the cameras (names, image sizes); hub: where pictures
            and status go.
        report: ``(kind, text)`` for bad input (``node.report_error``); count: ``(name, n)``.
        expected: instance names the status panel should list; absent: services of the graph
            that are not running.
    """

    def __init__(self, opts: LiveOptions, rig, hub: LiveHub,
                 report: Callable[[str, str], None], count: Callable[..., None],
                 expected: list[str] = (), absent: list[str] = ()):
        self.opts, self.rig, self.hub, self.report, self.count = opts, rig, hub, report, count
        self.cameras = list(rig.names)
        self.overlays = {c: CameraOverlay() for c in self.cameras}
        self.frames: dict[str, collections.OrderedDict] = {c: collections.OrderedDict() for c in self.cameras}
        self.blobs: dict[str, Message | None] = {c: None for c in self.cameras}
        self.markers: dict[str, Message | None] = {c: None for c in self.cameras}
        self.seen: dict[str, float] = {}            # family or "<family>/<camera>" -> monotonic time
        self.events: collections.deque = collections.deque(maxlen=30)
        self.selector: dict | None = None           # the scene selector's state (selector_view)
        self.heartbeats: dict[str, tuple[dict, float]] = {}
        self.expected, self.absent = list(expected), list(absent)
        self.room_note = ""                         # what the newest room picture lacks (the renderer says)
        self.started = time.monotonic()
        for name in ("room_pictures", "events"):
            count(name, 0)

    # --- inputs -----------------------------------------------------------------------------
    def take(self, msg: Message) -> None:
        """Keep what ``msg`` says and offer the hub what changed."""
        now, family = time.monotonic(), msg.family
        self.seen[family] = now
        body = msg.body if isinstance(msg.body, dict) else {}
        if family == "view":
            self._room(msg, body)
        elif family == "scene":
            problems = scene_parts(msg.body)[1]
            if problems:    # said once per message; the renderer skips the same parts
                self.report("malformed", f"scene seq {msg.seq}: {'; '.join(problems)}")
            self.selector = selector_summary(body)
        elif family == "events":
            self.count("events")
            self.events.append(f"{body.get('t_s', 0):.1f} s  {body.get('type', '?')}  {body.get('object', '')}"
                               + (f"  ({body['hand']})" if body.get("hand") else ""))
        elif family in ("frames", "blobs", "markers"):
            self._camera_input(msg, now)

    def _room(self, msg: Message, body: dict) -> None:
        image = body.get("image")
        if isinstance(image, EncodedImage):
            jpeg = image.data
        elif isinstance(image, np.ndarray) and image.ndim == 3:   # a decoded picture (a test, a replay tool)
            jpeg = encode_jpeg(np.ascontiguousarray(image), self.opts.jpeg_quality)
        else:
            self.report("malformed", f"view seq {msg.seq}: image is not a JPEG picture")
            return
        self.count("room_pictures")
        self.room_note = str(body.get("note") or "")
        self.hub.put_image("room", jpeg, {"seq": msg.seq, "stamp_ns": msg.stamp_ns,
                                          "render_ms": body.get("render_ms", 0.0), "note": body.get("note", "")})

    def _camera_input(self, msg: Message, now: float) -> None:
        """A frame, blobs or markers of one camera, checked as the tracker and the triangulator
        check them (a bad one is reported and changes nothing shown)."""
        cam = msg.topic.split("/", 1)[1] if "/" in msg.topic else ""
        body = msg.body if isinstance(msg.body, dict) else {}
        try:
            if cam not in self.frames:
                raise ValueError(f"camera {cam!r} is not in the rig ({', '.join(self.cameras)})")
            if body.get("camera") != cam:
                raise ValueError(f"the body says camera {body.get('camera')!r}; the topic says {cam!r}")
            if msg.family == "frames":
                image = check_frame(body.get("image"), self.rig[cam])
            elif msg.family == "blobs":
                parse_blobs(body, self.rig)
            else:
                parse_markers(body, None)
        except (KagamiError, ValueError) as exc:
            self.report("malformed", f"{msg.topic} seq {msg.seq}: {exc}")
            return
        self.seen[msg.topic] = now
        if msg.family == "frames":
            kept = self.frames[cam]
            kept[msg.seq] = (image, msg.stamp_ns)
            while len(kept) > FRAMES_KEPT:
                kept.popitem(last=False)
            if now - self.seen.get(f"blobs/{cam}", -1e9) > self.opts.stale_s:
                self._show_camera(cam, msg.seq)          # no tracker: show the image bare
        elif msg.family == "blobs":
            self.blobs[cam] = msg
            self.overlays[cam].remember(msg.seq, body)
            self._show_camera(cam, msg.seq)
        else:
            self.markers[cam] = msg

    def _show_camera(self, cam: str, seq: int) -> None:
        """Offer camera ``cam``'s frame of tick ``seq`` (else its newest) with the overlays."""
        if not self.frames[cam]:
            return
        kept = self.frames[cam]
        frame_seq = seq if seq in kept else next(reversed(kept))
        image, stamp = kept[frame_seq]
        blobs = self.blobs[cam].body if self.blobs[cam] is not None else None
        markers = self.markers[cam].body if self.markers[cam] is not None else None
        overlay, tracks = self.overlays[cam], {k: list(v) for k, v in self.overlays[cam].tracks.items()}
        quality, width = self.opts.jpeg_quality, self.opts.camera_width
        n_blobs = sum(1 for b in ((blobs or {}).get("blobs") or {}).values() if b)
        n_markers = len((markers or {}).get("markers") or [])
        note = "" if blobs is not None else "no tracker output"
        self.hub.put_image(f"camera/{cam}", meta={"seq": frame_seq, "stamp_ns": stamp, "blobs": n_blobs,
                                                  "markers": n_markers, "note": note},
                           make=lambda: encode_jpeg(overlay.draw(image, blobs, markers, tracks=tracks,
                                                                 width=width), quality))

    def on_status(self, body: dict) -> None:
        """A heartbeat from ``status/<instance>``."""
        if isinstance(body, dict) and isinstance(body.get("instance"), str):
            self.heartbeats[body["instance"]] = (body, time.monotonic())

    # --- output -----------------------------------------------------------------------------
    def status_doc(self, heartbeat_s: float = 1.0) -> dict:
        """What the status panel shows: a row per expected instance, events, what is missing."""
        now = time.monotonic()
        rows, missing = [], []
        grace = now - self.started < 5.0
        for name in self.expected:
            body, at = self.heartbeats.get(name, ({}, None))
            age = None if at is None else now - at
            state = body.get("state", "starting")
            if age is None or age > 3 * heartbeat_s:
                state = "starting" if grace else "down"
                if not grace:
                    missing.append(f"{name}: " + ("no heartbeat yet" if age is None else f"silent for {age:.0f} s"))
            rows.append({"service": name, "state": state, **{k: body.get(k) for k in (
                "rate_in_hz", "rate_out_hz", "proc_ms_p50", "latency_ms_p50", "dropped", "malformed",
                "restarts", "last_error")}})
        missing += [f"{name}: not running" for name in self.absent]
        for cam in self.cameras:
            age = now - self.seen.get(f"frames/{cam}", -1e9)
            if age > self.opts.stale_s:
                missing.append(f"camera {cam}: " + ("no image yet" if age > 1e8 else f"no image for {age:.0f} s"))
            elif now - self.seen.get(f"blobs/{cam}", -1e9) > self.opts.stale_s:
                missing.append(f"camera {cam}: no blobs (is the blob tracker running?)")
        if now - self.seen.get("view", -1e9) > self.opts.stale_s:
            missing.append("no room picture (is the renderer running?)")
        elif self.room_note:
            missing.append(f"{self.room_note} (is the pose synthesiser running?)")
        if now - self.seen.get("scene", -1e9) > self.opts.stale_s:
            missing.append("no scene: the avatar alone (is the affordance engine running?)")
        return {"services": rows, "events": list(self.events), "missing": missing, "selector": self.selector}
