"""The renderer stage without sockets: keeps the newest inputs, decides when to render, renders,
and feeds the live view (:class:`~kagami.renderer.hub.LiveHub`) and an optional video file.

When to render (one picture per capture tick, newest state wins): a ``skeleton`` triggers a render;
while no skeleton arrived for ``idle_s``, a ``scene`` does; while neither did, a camera frame does
(so the room keeps coming, and ``rate: max`` keeps following the renderer, with a stage down).
A trigger whose seq was already rendered is skipped (:class:`~kagami.runtime.ticks.TickOrder`), but
a source that restarted (seq from 0 again, stamped later) is rendered afresh, and the first tick
re-sent by the source's handshake sets :attr:`LiveView.first_again`: the shell sends that picture
again for a source that has not seen it.
"""
from __future__ import annotations

import collections
import dataclasses
import logging
import time
from typing import Callable

import cv2
import numpy as np

from kagami.runtime.messages import EncodedImage, Message
from kagami.runtime.ticks import TickOrder

from .core import RoomRenderer
from .hub import LiveHub
from .options import Options
from .overlay import CameraOverlay, encode_jpeg
from .selector_view import selector_summary
from .viewpoint import viewpoint

log = logging.getLogger(__name__)

TRIGGERS = ("skeleton", "scene", "frames")  # by priority
FRAMES_KEPT = 6                             # per camera, to pair a frame with its tick's blobs


class LiveView:
    """Args:
        opts: the renderer's options; rig: the cameras (names, and a viewpoint camera).
        model: the skeleton model; hub: where the live view's pictures and status go (or None).
        report: ``(kind, text)`` for bad input (``node.report_error``); count: ``(name, n)``.
        expected: instance names the status panel should list; absent: services of the graph
            that are not running.
    """

    def __init__(self, opts: Options, rig, model, hub: LiveHub | None,
                 report: Callable[[str, str], None], count: Callable[..., None],
                 expected: list[str] = (), absent: list[str] = ()):
        self.opts, self.hub, self.report, self.count = opts, hub, report, count
        self.cameras = list(rig.names) if rig is not None else []
        cam = viewpoint(opts.width, opts.height, opts.eye, opts.target, opts.focal, rig,
                        None if opts.viewpoint == "free" else opts.viewpoint)
        self.room = RoomRenderer(cam, model, room=opts.room, platform=opts.platform, shading=opts.shading,
                                 threads=opts.gl_threads)
        self.overlays = {c: CameraOverlay() for c in self.cameras}
        self.frames: dict[str, collections.OrderedDict] = {c: collections.OrderedDict() for c in self.cameras}
        self.blobs: dict[str, Message | None] = {c: None for c in self.cameras}
        self.markers: dict[str, Message | None] = {c: None for c in self.cameras}
        self.seen: dict[str, float] = {}            # family or "<family>/<camera>" -> monotonic time
        self.seqs = {"skeleton": -1, "scene": -1}
        self.events: collections.deque = collections.deque(maxlen=30)
        self.selector: dict | None = None           # the scene selector's state (selector_view)
        self.heartbeats: dict[str, tuple[dict, float]] = {}
        self.expected, self.absent = list(expected), list(absent)
        self.ticks = TickOrder()                    # the ticks rendered since the source (re)started
        self.first_again = False                    # the last input re-sent the first tick rendered
        self.render_error: str | None = None
        self.started = time.monotonic()
        self.video = None
        for name in ("renders", "render_failures", "bad_parts", "events"):
            count(name, 0)

    # --- inputs -----------------------------------------------------------------------------
    def take(self, msg: Message) -> bool:
        """Keep what ``msg`` says; True when it should trigger a render now."""
        now, family = time.monotonic(), msg.family
        self.seen[family] = now
        body = msg.body if isinstance(msg.body, dict) else {}
        if family == "skeleton":
            try:
                self.room.set_skeleton(body)
                self.seqs["skeleton"] = msg.seq
            except (ValueError, KeyError, TypeError, AttributeError) as exc:
                self.report("malformed", f"skeleton seq {msg.seq}: {exc}; the avatar is hidden until a good one")
        elif family == "scene":
            problems = self.room.set_scene(body)
            self.seqs["scene"] = msg.seq
            self.selector = selector_summary(body)
            for p in problems:
                self.count("bad_parts")
                self.report("malformed", f"scene seq {msg.seq}: {p}")
        elif family == "events":
            self.count("events")
            self.events.append(f"{body.get('t_s', 0):.1f} s  {body.get('type', '?')}  {body.get('object', '')}"
                               + (f"  ({body['hand']})" if body.get("hand") else ""))
        elif family in ("frames", "blobs", "markers"):
            self._camera_input(msg, now)
        self.first_again = False
        if family not in TRIGGERS:
            return False
        order = self.ticks.classify(msg.seq, msg.stamp_ns, msg.topic)
        if order == "restart":
            log.info("%s seq %d after %d, stamped later: the source restarted; rendering afresh",
                     msg.topic, msg.seq, self.ticks.last_seq)
            self.ticks.restart()
            order = "new"
        self.ticks.saw(msg.seq, msg.stamp_ns, msg.topic)
        self.first_again = order == "first_again"
        return order == "new" and family == self._trigger(now)

    def _trigger(self, now: float) -> str:
        for family in TRIGGERS:
            if now - self.seen.get(family, -1e9) <= self.opts.idle_s:
                return family
        return "frames"

    def _camera_input(self, msg: Message, now: float) -> None:
        cam = msg.topic.split("/", 1)[1] if "/" in msg.topic else ""
        if cam not in self.frames:
            self.report("malformed", f"{msg.topic}: camera {cam!r} is not in the rig ({', '.join(self.cameras)})")
            return
        self.seen[msg.topic] = now
        if msg.family == "frames":
            image = msg.body.get("image")
            if not isinstance(image, np.ndarray) or image.ndim != 3 or image.shape[2] != 3:
                self.report("malformed", f"{msg.topic} seq {msg.seq}: image is not an (H, W, 3) array")
                return
            kept = self.frames[cam]
            kept[msg.seq] = (image, msg.stamp_ns)
            while len(kept) > FRAMES_KEPT:
                kept.popitem(last=False)
            if now - self.seen.get(f"blobs/{cam}", -1e9) > self.opts.idle_s:
                self._show_camera(cam, msg.seq)          # no tracker: show the image bare
        elif msg.family == "blobs":
            if not isinstance(msg.body.get("blobs"), dict):
                self.report("malformed", f"{msg.topic} seq {msg.seq}: blobs must be a map label -> blob or null")
                return
            self.blobs[cam] = msg
            self.overlays[cam].remember(msg.seq, msg.body)
            self._show_camera(cam, msg.seq)
        else:
            if not isinstance(msg.body.get("markers"), list):
                self.report("malformed", f"{msg.topic} seq {msg.seq}: markers must be a list of {{id, corners}}")
                return
            self.markers[cam] = msg

    def _show_camera(self, cam: str, seq: int) -> None:
        """Offer camera ``cam``'s frame of tick ``seq`` (else its newest) with the overlays."""
        if self.hub is None or not self.frames[cam]:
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
    def render(self, parent: Message) -> tuple[np.ndarray, dict] | None:
        """Render the current state for tick ``parent.seq``: (BGR picture, ``view`` body), or None
        when rendering failed (reported, counted)."""
        t0 = time.perf_counter()
        try:
            bgr = self.room.render(bgr=True)
        except Exception as exc:  # noqa: BLE001 - GL errors come in many types; the live view goes on
            self.count("render_failures")
            self.render_error = f"rendering failed: {exc}"
            self.report("render", self.render_error)
            return None
        self.render_error = None
        jpeg = encode_jpeg(bgr, self.opts.jpeg_quality)
        render_ms = (time.perf_counter() - t0) * 1e3
        self.ticks.handle(parent.seq, parent.stamp_ns, [parent.topic])
        self.count("renders")
        body = {"image": EncodedImage(jpeg, bgr.shape), "viewpoint": self.room.camera.name,
                "width": bgr.shape[1], "height": bgr.shape[0], "render_ms": round(render_ms, 3),
                "skeleton_seq": self.seqs["skeleton"], "scene_seq": self.seqs["scene"],
                "avatar": bool(self.room.avatar.visible), "parts": len(self.room.parts.shown)}
        if self.hub is not None:
            self.hub.put_image("room", jpeg, {"seq": parent.seq, "stamp_ns": parent.stamp_ns,
                                              "render_ms": render_ms, "note": self._room_note()})
        if self.opts.video:
            self._write_video(bgr)
        return bgr, body

    def _room_note(self) -> str:
        now = time.monotonic()
        if now - self.seen.get("skeleton", -1e9) > self.opts.stale_s:
            return "no skeleton: the room without the avatar"
        return ""

    def _write_video(self, bgr: np.ndarray) -> None:
        if self.video is None:
            fourcc = cv2.VideoWriter_fourcc(*("mp4v" if self.opts.video.lower().endswith(".mp4") else "MJPG"))
            self.video = cv2.VideoWriter(self.opts.video, fourcc, self.opts.video_fps, (bgr.shape[1], bgr.shape[0]))
            if not self.video.isOpened():
                self.report("video", f"cannot write {self.opts.video}; give a writable .mp4 or .avi path")
                self.opts = _without_video(self.opts)
                self.video = None
                return
            log.info("writing the rendered run to %s", self.opts.video)
        self.video.write(bgr)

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
        for family, what in (("skeleton", "no skeleton: no avatar (is the pose synthesiser running?)"),
                             ("scene", "no scene: the avatar alone (is the affordance engine running?)")):
            if now - self.seen.get(family, -1e9) > self.opts.stale_s:
                missing.append(what)
        if self.render_error:
            missing.append(f"renderer: {self.render_error}")
        return {"services": rows, "events": list(self.events), "missing": missing, "selector": self.selector}

    def close(self) -> None:
        if self.video is not None:
            self.video.release()
            log.info("wrote %s", self.opts.video)
        self.room.close()


def _without_video(opts: Options) -> Options:
    return dataclasses.replace(opts, video=None)
