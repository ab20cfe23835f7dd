"""Frame sources of the capture service: one interface, three kinds (docs/design.md §2).

A :class:`FrameSource` delivers *ticks*: the images of all cameras taken at one moment, plus the
ground truth when the source knows it.  Sources are pure (no sockets): the service shell
(:mod:`kagami.capture.service`) paces them and publishes what they deliver.

- ``synthetic`` — :class:`SyntheticSource`, the scripted performer of the synthetic studio;
- ``camera:<ids>`` — :class:`kagami.capture.camera.CameraSource`, OpenCV ``VideoCapture`` devices;
- ``video:<dir>`` — :class:`kagami.capture.video.VideoFolderSource`, one video per camera.

:func:`open_source` builds one from a ``--source`` spec.
"""
from __future__ import annotations

import dataclasses
import logging
import time
from pathlib import Path
from typing import Callable

import numpy as np

from kagami.runtime.cameras import CameraRig
from kagami.runtime.errors import ConfigError, SourceError
from kagami.runtime.rates import RateMeter

log = logging.getLogger(__name__)

SOURCE_KINDS = ("synthetic", "camera:<ids>", "video:<dir>", "mcap:<file>")


@dataclasses.dataclass
class Tick:
    """The views of one capture moment.

    Attributes:
        index: tick number, strictly increasing from 0 (becomes the messages' ``seq``).
        frame_index: position in the underlying script/video (equals ``index`` unless looping).
        stamp_ns: wall-clock time in ns: at grab for cameras; for synthetic and video sources the
            time the tick was read (the shell replaces it with the publication time it paces to).
        images: camera name -> uint8 (H, W, 3) BGR image; a camera that failed is simply absent.
        truth: body of the ``truth`` message (plain Python types), or None when unknown.
    """

    index: int
    frame_index: int
    stamp_ns: int
    images: dict[str, np.ndarray]
    truth: dict | None = None


class FrameSource:
    """What every source offers.

    Attributes:
        rig: the :class:`CameraRig` whose cameras the images belong to.
        fps: nominal rate in ticks per second (the video's or script's rate; the camera's).
        live: True when the source paces itself (cameras: ``read`` blocks until the next frame);
            False when the shell must pace it (synthetic, video).
    """

    rig: CameraRig
    fps: float
    live: bool = False
    keeps_stamps: bool = False  # a recording: publish each tick's recorded stamp_ns, not now

    def read(self) -> Tick | None:
        """The next tick, or None at the end of the source."""
        raise NotImplementedError

    def close(self) -> None:
        """Release devices and files (idempotent)."""

    def stats(self) -> dict:
        """Counters for status: at least ``fps`` (measured) and ``read_failures``, ``reconnects``."""
        return {}

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class SyntheticSource(FrameSource):
    """The synthetic studio (:class:`kagami.studio.studio.Studio`) as a source.

    Finite: it ends after the scenario's last frame unless ``loop`` (then it restarts the script,
    ``index`` keeps increasing, ``frame_index`` restarts at 0).
    """

    def __init__(self, rig: CameraRig, scenario: str = "tea", seed: int = 0, fps: float = 30.0,
                 loop: bool = False, studio_factory: Callable | None = None,
                 height_m: float | None = None, noise: bool = True, motion: str | None = None,
                 place: str | None = None, enter_s: float = 0.0):
        """``height_m``: the performer's height (None: the skeleton's reference); ``noise``: False
        for clean images (no sensor noise, blur or light drift)."""
        if studio_factory is None:
            from kagami.studio.studio import Studio as studio_factory  # noqa: N813
        self.rig = rig
        self.fps = float(fps)
        self.loop = bool(loop)
        extra = {k: v for k, v in (("height_m", height_m), ("noise", noise)) if v not in (None, True)}
        if motion or place or enter_s:       # captured motion / placement (kagami.studio.captured)
            from kagami.studio.captured import Placement
            extra.update(motion=motion or None, place=Placement.parse(place, enter_s))
        self.studio = studio_factory(rig, scenario=scenario, seed=seed, fps=self.fps, **extra)
        self.n_frames = int(self.studio.n_frames)
        if self.n_frames <= 0:
            raise SourceError(f"synthetic studio: scenario {scenario!r} has no frames at {fps} fps")
        self._index = 0
        self._meter = RateMeter()

    def read(self) -> Tick | None:
        frame_index = self._index % self.n_frames
        if self._index >= self.n_frames and not self.loop:
            return None
        frame = self.studio.frame(frame_index)
        tick = Tick(index=self._index, frame_index=frame_index, stamp_ns=time.time_ns(),
                    images=dict(frame.images), truth=frame.truth)
        self._index += 1
        self._meter.tick(time.monotonic())
        return tick

    def stats(self) -> dict:
        return {"fps": self._meter.rate(), "read_failures": 0, "reconnects": 0,
                "frames_read": self._index}


def parse_source(spec: str) -> tuple[str, str]:
    """Split a ``--source`` spec into (kind, argument): ``"video:/d"`` -> ``("video", "/d")``.

    Raises ConfigError for an unknown kind or a missing argument.
    """
    spec = str(spec or "").strip()
    kind, _, arg = spec.partition(":")
    kind = kind.strip().lower()
    if kind == "synthetic" and not arg:
        return "synthetic", ""
    if kind in ("camera", "video", "mcap") and arg.strip():
        return kind, arg.strip()
    raise ConfigError(f"--source {spec!r}: expected one of {', '.join(SOURCE_KINDS)} "
                      "(e.g. camera:0,1 or video:recordings/tea)")


def parse_devices(arg: str) -> list[int | str]:
    """``"0,1"`` -> ``[0, 1]``; paths and URLs stay strings (``"/dev/video2,rtsp://h/s"``)."""
    devices: list[int | str] = []
    for part in arg.split(","):
        part = part.strip()
        if not part:
            raise ConfigError(f"--source camera:{arg}: empty device in the list; "
                              "give device indices or paths separated by commas, e.g. camera:0,1")
        devices.append(int(part) if part.isdigit() else part)
    return devices


def open_source(spec: str, options, rig: CameraRig | None = None, **factories) -> FrameSource:
    """Build the source a ``--source`` spec names.

    Args:
        spec: ``synthetic``, ``camera:<ids>``, ``video:<dir>`` or ``mcap:<file>``.
        options: the capture :class:`~kagami.capture.options.Options` (a plain dict of some of its
            fields is resolved into one first, checked and converted).
        rig: the rig the launcher resolved (used when ``options.cameras`` is not given).
        factories: ``studio_factory`` / ``capture_factory`` / ``sleep`` / ``clock`` for tests.
    Raises:
        ConfigError, SourceError, CalibrationError naming what is wrong and the fix.
    """
    from kagami.runtime.options import resolve

    from .options import Options

    opts = options if isinstance(options, Options) else resolve("capture", Options, options, where="the caller")
    kind, arg = parse_source(spec)
    if opts.cameras:
        rig = CameraRig.load(Path(opts.cameras))
    if kind == "video":
        from kagami.capture.video import VideoFolderSource
        return VideoFolderSource(arg, rig=rig if opts.cameras else None, loop=bool(opts.loop),
                                 verify=opts.verify, capture_factory=factories.get("capture_factory"))
    if kind == "mcap":  # a recording (kagami record): its frames and its cameras
        from kagami.capture.mcap_source import McapSource
        return McapSource(arg, rig=rig if opts.cameras else None, loop=bool(opts.loop))
    if rig is None:
        raise ConfigError(f"--source {spec}: no camera calibration; give --cameras <cameras.yaml> "
                          "(the cameras are matched to the devices by order)")
    if kind == "synthetic":
        return SyntheticSource(rig, scenario=opts.scenario, seed=opts.seed, fps=opts.fps,
                               loop=opts.loop is not False,  # the studio loops unless told not to
                               studio_factory=factories.get("studio_factory"),
                               height_m=opts.performer_height_m, noise=opts.noise,
                               motion=opts.motion, place=opts.place, enter_s=opts.enter_s)
    from kagami.capture.camera import CameraSource
    return CameraSource(parse_devices(arg), rig,
                        fps=opts.rate if isinstance(opts.rate, float) else None,
                        capture_factory=factories.get("capture_factory"),
                        backoff_min_s=opts.reconnect_min_s, backoff_max_s=opts.reconnect_max_s,
                        sleep=factories.get("sleep"), clock=factories.get("clock"))
