"""The renderer stage without sockets: keeps the newest skeleton and scene, decides when to render,
renders, and writes an optional video file (after the picture went out).  What it renders goes
out as ``view``; the live view (:mod:`kagami.renderer.live_service`, a process of its own) shows it.

When to render (one picture per capture tick, newest state wins): a ``skeleton`` triggers a render;
while no skeleton arrived for ``idle_s``, a ``scene`` does; while neither did, a camera frame does
(so the room keeps coming, and ``rate: max`` keeps following the renderer, with a stage down).
A trigger whose seq was already rendered is skipped (:class:`~kagami.runtime.ticks.TickOrder`), but
a source that restarted (seq from 0 again, stamped later) is rendered afresh, and the first tick
re-sent by the source's handshake sets :attr:`RenderStage.first_again`: the shell sends that picture
again for a source that has not seen it.
"""
from __future__ import annotations

import dataclasses
import logging
import time
from typing import Callable

import cv2
import numpy as np

from kagami.runtime.messages import EncodedImage, Message
from kagami.runtime.ticks import TickOrder

from .core import RoomRenderer
from .options import Options
from .overlay import encode_jpeg
from .viewpoint import viewpoint

log = logging.getLogger(__name__)

TRIGGERS = ("skeleton", "scene", "frames")  # by priority


class RenderStage:
    """Args:
        opts: the renderer's options; rig: the cameras (a viewpoint camera, the frames' topics).
        model: the skeleton model.
        report: ``(kind, text)`` for bad input (``node.report_error``); count: ``(name, n)``.
    """

    def __init__(self, opts: Options, rig, model, report: Callable[[str, str], None], count: Callable[..., None]):
        self.opts, self.report, self.count = opts, report, count
        cam = viewpoint(opts.width, opts.height, opts.eye, opts.target, opts.focal, rig,
                        None if opts.viewpoint == "free" else opts.viewpoint)
        self.room = RoomRenderer(cam, model, room=opts.room, platform=opts.platform, shading=opts.shading,
                                 threads=opts.gl_threads)
        self.seen: dict[str, float] = {}            # family -> monotonic time
        self.seqs = {"skeleton": -1, "scene": -1}
        self.ticks = TickOrder()                    # the ticks rendered since the source (re)started
        self.first_again = False                    # the last input re-sent the first tick rendered
        self.video = None
        for name in ("renders", "render_failures", "bad_parts"):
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
            for p in problems:
                self.count("bad_parts")
                self.report("malformed", f"scene seq {msg.seq}: {p}")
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

    # --- output -----------------------------------------------------------------------------
    def render(self, parent: Message) -> tuple[np.ndarray, dict] | None:
        """Render the current state for tick ``parent.seq``: (BGR picture, ``view`` body), or None
        when rendering failed (reported, counted)."""
        t0 = time.perf_counter()
        try:
            bgr = self.room.render(bgr=True)
        except Exception as exc:  # noqa: BLE001 - GL errors come in many types; the pipeline goes on
            self.count("render_failures")
            self.report("render", f"rendering failed: {exc}")
            return None
        jpeg = encode_jpeg(bgr, self.opts.jpeg_quality)
        render_ms = (time.perf_counter() - t0) * 1e3
        self.ticks.handle(parent.seq, parent.stamp_ns, [parent.topic])
        self.count("renders")
        body = {"image": EncodedImage(jpeg, bgr.shape), "viewpoint": self.room.camera.name,
                "width": bgr.shape[1], "height": bgr.shape[0], "render_ms": round(render_ms, 3),
                "skeleton_seq": self.seqs["skeleton"], "scene_seq": self.seqs["scene"],
                "avatar": bool(self.room.avatar.visible), "parts": len(self.room.parts.shown),
                "note": self._room_note()}
        return bgr, body

    def _room_note(self) -> str:
        if time.monotonic() - self.seen.get("skeleton", -1e9) > self.opts.stale_s:
            return "no skeleton: the room without the avatar"
        return ""

    def write_video(self, bgr: np.ndarray) -> None:
        """Add a rendered picture to ``video`` (when set): after it was published, so the encoding
        never delays ``view``."""
        if not self.opts.video:
            return
        if self.video is None:
            fourcc = cv2.VideoWriter_fourcc(*("mp4v" if self.opts.video.lower().endswith(".mp4") else "MJPG"))
            self.video = cv2.VideoWriter(self.opts.video, fourcc, self.opts.video_fps, (bgr.shape[1], bgr.shape[0]))
            if not self.video.isOpened():
                self.report("video", f"cannot write {self.opts.video}; give a writable .mp4 or .avi path")
                self.opts = dataclasses.replace(self.opts, video=None)
                self.video = None
                return
            log.info("writing the rendered run to %s", self.opts.video)
        self.video.write(bgr)

    def close(self) -> None:
        if self.video is not None:
            self.video.release()
            log.info("wrote %s", self.opts.video)
        self.room.close()
