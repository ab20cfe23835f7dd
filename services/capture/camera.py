"""Real cameras: OpenCV ``VideoCapture`` devices, as simultaneous as possible, reopened when they fail.

Each tick first ``grab()``s every open device, takes the wall-clock stamp, then ``retrieve()``s the
images, so the views of one tick are close in time.  A device whose grab or retrieve fails is
counted, released, and reopened later with capped exponential backoff (``backoff_min_s`` doubling
up to ``backoff_max_s``); the other devices keep going and the tick simply lacks that view.
"""
from __future__ import annotations

import dataclasses
import logging
import time
from typing import Callable

import cv2
import numpy as np

from kagami.runtime.cameras import Camera, CameraRig
from kagami.runtime.errors import CalibrationError, SourceError

from kagami.runtime.rates import RateMeter

from .sources import FrameSource, Tick

log = logging.getLogger(__name__)


def default_capture_factory(device: int | str):
    """Open ``device`` (index, path or URL) with OpenCV; the object may be not ``isOpened()``."""
    return cv2.VideoCapture(device)


@dataclasses.dataclass
class _Device:
    camera: Camera
    device: int | str
    cap: object | None = None
    failures: int = 0
    reconnects: int = 0
    backoff_s: float = 0.0
    retry_at: float = 0.0   # monotonic seconds; only meaningful while cap is None

    @property
    def label(self) -> str:
        return f"camera {self.camera.name} (device {self.device!r})"


class CameraSource(FrameSource):
    """Live devices matched by order to the cameras of a rig.

    Args:
        devices: device indices, paths or URLs, one per camera of ``rig`` (same order).
        rig: the calibration; each device must deliver its camera's ``image_size``.
        fps: a frame rate to request from the devices (None: leave the device's own).
        capture_factory: ``device -> object with the VideoCapture interface`` (tests inject one).
        backoff_min_s, backoff_max_s: the reconnect delay starts at min and doubles up to max.
        sleep: ``seconds -> bool`` used while every device is down (False = stop); the shell
            passes one that keeps the node's heartbeat going.
        clock: monotonic clock in seconds (tests inject one).
    Raises:
        CalibrationError when devices and cameras do not pair up or sizes disagree;
        SourceError when a device cannot be opened at start.
    """

    live = True

    def __init__(self, devices: list[int | str], rig: CameraRig, fps: float | None = None,
                 capture_factory: Callable | None = None, backoff_min_s: float = 0.5,
                 backoff_max_s: float = 8.0, sleep: Callable[[float], bool] | None = None,
                 clock: Callable[[], float] | None = None):
        if len(devices) != len(rig):
            raise CalibrationError(
                f"{rig.source}: {len(rig)} camera(s) ({', '.join(rig.names)}) but {len(devices)} "
                f"device(s) given ({', '.join(map(str, devices))}); give one device per calibrated "
                "camera, in the order of the calibration file")
        self.rig = rig
        self._factory = capture_factory or default_capture_factory
        self._request_fps = fps
        self._min = float(backoff_min_s)
        self._max = float(backoff_max_s)
        self._sleep = sleep or (lambda s: (time.sleep(s), True)[1])
        self._clock = clock or time.monotonic
        self._devices = [_Device(cam, dev) for cam, dev in zip(rig.cameras, devices)]
        self._index = 0
        self._meter = RateMeter()
        try:
            for d in self._devices:
                if not self._open(d):
                    raise SourceError(
                        f"{d.label} cannot be opened: check that it is connected, not used by another "
                        "program, and that the index/path is right (try `v4l2-ctl --list-devices`)")
                self._check_size(d)
        except Exception:
            self.close()
            raise
        fps_reported = self._devices[0].cap.get(cv2.CAP_PROP_FPS) or 0.0
        self.fps = float(fps or fps_reported or 30.0)

    # --- device handling ----------------------------------------------------------------------
    def _open(self, d: _Device) -> bool:
        try:
            cap = self._factory(d.device)
        except Exception as exc:  # a factory (or a backend) may raise on a bad URL
            log.warning("%s: open failed: %s", d.label, exc)
            return False
        if cap is None or not cap.isOpened():
            if cap is not None:
                cap.release()
            return False
        w, h = d.camera.image_size
        cap.set(cv2.CAP_PROP_FRAME_WIDTH, w)
        cap.set(cv2.CAP_PROP_FRAME_HEIGHT, h)
        if self._request_fps:
            cap.set(cv2.CAP_PROP_FPS, self._request_fps)
        d.cap = cap
        return True

    def _check_size(self, d: _Device) -> None:
        got = (int(d.cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(d.cap.get(cv2.CAP_PROP_FRAME_HEIGHT)))
        if got == (0, 0):  # some streams report no size before the first frame: checked per frame
            log.info("%s: size unknown until the first frame", d.label)
            return
        if got != tuple(d.camera.image_size):
            raise CalibrationError(
                f"{d.label} delivers {got[0]}x{got[1]} images but {self.rig.source} calibrates "
                f"{d.camera.name} at {d.camera.image_size[0]}x{d.camera.image_size[1]}; set the device "
                "to the calibrated size or recalibrate at the device's size (`kagami calibrate`)")

    def _fail(self, d: _Device, what: str, now: float) -> None:
        d.failures += 1
        if d.cap is not None:
            d.cap.release()
            d.cap = None
        d.backoff_s = self._min if d.backoff_s <= 0 else min(self._max, d.backoff_s * 2)
        d.retry_at = now + d.backoff_s
        log.warning("%s: %s (failure %d); reopening in %.1f s", d.label, what, d.failures, d.backoff_s)

    def _reconnect_due(self, now: float) -> None:
        for d in self._devices:
            if d.cap is None and now >= d.retry_at:
                if self._open(d):
                    d.reconnects += 1
                    log.info("%s: reopened (reconnect %d)", d.label, d.reconnects)
                else:
                    d.backoff_s = min(self._max, max(self._min, d.backoff_s * 2))
                    d.retry_at = now + d.backoff_s
                    log.warning("%s: still unavailable; next try in %.1f s", d.label, d.backoff_s)

    # --- FrameSource ------------------------------------------------------------------------------
    def read(self) -> Tick | None:
        """Grab all open devices, stamp, retrieve.  Never None: a live source has no end.

        When every device is down it waits (through ``sleep``) for the next reconnect attempt and
        returns a tick without images (and without consuming an ``index``); None only when
        ``sleep`` reports that the service is stopping.
        """
        now = self._clock()
        self._reconnect_due(now)
        open_devices = [d for d in self._devices if d.cap is not None]
        if not open_devices:
            wait = max(0.0, min(d.retry_at for d in self._devices) - now)
            if not self._sleep(min(wait, 0.5)):
                return None
            return Tick(index=self._index, frame_index=self._index, stamp_ns=time.time_ns(), images={})
        grabbed, stamps = [], []
        for d in open_devices:
            ok = self._call(d, "grab")
            stamps.append(time.time_ns())
            if ok:
                grabbed.append(d)
            else:
                self._fail(d, "grab failed", self._clock())
        images: dict[str, np.ndarray] = {}
        for d in grabbed:
            ok, img = self._call(d, "retrieve") or (False, None)
            if not ok or img is None:
                self._fail(d, "retrieve failed", self._clock())
                continue
            w, h = d.camera.image_size
            if img.ndim != 3 or img.shape[:2] != (h, w) or img.dtype != np.uint8:
                self._fail(d, f"delivered a {img.dtype} {img.shape} image, expected uint8 ({h}, {w}, 3)",
                           self._clock())
                continue
            d.backoff_s = 0.0
            images[d.camera.name] = img
        stamp = int(np.mean(stamps)) if stamps else time.time_ns()
        tick = Tick(index=self._index, frame_index=self._index, stamp_ns=stamp, images=images)
        if images:
            self._index += 1
            self._meter.tick(self._clock())
        return tick

    @staticmethod
    def _call(d: _Device, method: str):
        try:
            return getattr(d.cap, method)()
        except Exception as exc:  # a backend error is a failed read, not a crash
            log.warning("%s: %s raised %s", d.label, method, exc)
            return False

    def close(self) -> None:
        for d in self._devices:
            if d.cap is not None:
                d.cap.release()
                d.cap = None

    def stats(self) -> dict:
        return {
            "fps": self._meter.rate(),
            "read_failures": sum(d.failures for d in self._devices),
            "reconnects": sum(d.reconnects for d in self._devices),
            "cameras_up": sum(d.cap is not None for d in self._devices),
            "frames_read": self._index,
            "failures_by_camera": {d.camera.name: d.failures for d in self._devices},
        }
