"""CameraSource with a stand-in for cv2.VideoCapture: grab/retrieve order, failures, reconnects."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from kagami.capture.camera import CameraSource
from kagami.capture.sources import open_source, parse_devices, parse_source
from kagami.runtime.cameras import Camera, CameraRig
from kagami.runtime.errors import CalibrationError, ConfigError, SourceError


class FakeClock:
    def __init__(self):
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


class FakeCapture:
    """The VideoCapture interface; ``script`` holds per-read outcomes ("ok", "grab", "retrieve")."""

    log: list = []

    def __init__(self, device, size=(64, 48), opened=True, script=()):
        self.device, self.size, self.opened = device, size, opened
        self.script = list(script)
        self.props = {cv2.CAP_PROP_FRAME_WIDTH: size[0], cv2.CAP_PROP_FRAME_HEIGHT: size[1],
                      cv2.CAP_PROP_FPS: 25.0}
        self.released = False
        self.n = 0
        self._next = "ok"

    def isOpened(self):  # noqa: N802 (the OpenCV name)
        return self.opened and not self.released

    def grab(self):
        FakeCapture.log.append(("grab", self.device))
        self._next = self.script.pop(0) if self.script else "ok"
        return self._next != "grab"

    def retrieve(self):
        FakeCapture.log.append(("retrieve", self.device))
        if self._next == "retrieve":
            return False, None
        self.n += 1
        w, h = self.size
        return True, np.full((h, w, 3), self.n % 256, np.uint8)

    def read(self):
        return self.retrieve() if self.grab() else (False, None)

    def get(self, prop):
        return self.props.get(prop, 0.0)

    def set(self, prop, value):
        return True  # a real device may ignore a requested size; get() reports what it does

    def release(self):
        self.released = True


def rig(n=2, size=(64, 48)):
    return CameraRig([Camera.look_at(f"cam{i}", (i * 0.5, -1.0, 1.0), (0, 0, 1.0), image_size=size,
                                     focal_px=60.0) for i in range(n)])


class Factory:
    """Hands out FakeCaptures; ``plan[device]`` is a list of kwargs for successive opens."""

    def __init__(self, plan=None):
        self.plan = plan or {}
        self.opened: list = []

    def __call__(self, device):
        kwargs = self.plan.get(device, [{}])
        kw = kwargs.pop(0) if len(kwargs) > 1 else kwargs[0]
        cap = FakeCapture(device, **kw)
        self.opened.append(cap)
        return cap


def make(plan=None, n=2, **kw):
    clock = FakeClock()
    slept = []

    def sleep(s):
        slept.append(s)
        clock.t += s
        return True

    factory = Factory(plan)
    src = CameraSource(list(range(n)), rig(n), capture_factory=factory, clock=clock, sleep=sleep, **kw)
    return src, factory, clock, slept


def test_grabs_every_device_before_retrieving():
    src, _, _, _ = make()
    FakeCapture.log = []
    tick = src.read()
    assert [a for a, _ in FakeCapture.log] == ["grab", "grab", "retrieve", "retrieve"]
    assert sorted(tick.images) == ["cam0", "cam1"] and tick.index == 0
    assert tick.images["cam0"].shape == (48, 64, 3)
    assert src.read().index == 1


def test_failed_read_reconnects_with_capped_backoff_and_keeps_the_others():
    # device 1 fails on its 2nd read, then its next three reopen attempts fail, then it recovers.
    plan = {1: [{"script": ["ok", "grab"]}, {"opened": False}, {"opened": False}, {"opened": False},
                {}]}
    src, factory, clock, _ = make(plan, backoff_min_s=0.5, backoff_max_s=2.0)
    assert len(src.read().images) == 2
    t = src.read()
    assert list(t.images) == ["cam0"], "the failed view is left out, the other is published"
    st = src.stats()
    assert st["read_failures"] == 1 and st["cameras_up"] == 1 and st["reconnects"] == 0
    retries = []
    for _ in range(40):
        clock.t += 0.25
        before = len(factory.opened)
        tick = src.read()
        if len(factory.opened) > before:
            retries.append(clock.t)
        if len(tick.images) == 2:
            break
    # reopen tried after 0.5 s, then the delay doubles 1.0, 2.0 and stays capped at 2.0
    assert len(retries) == 4 and retries[0] == pytest.approx(100.5)
    assert np.allclose(np.diff(retries), [1.0, 2.0, 2.0]), retries
    assert len(tick.images) == 2
    st = src.stats()
    assert st["reconnects"] == 1 and st["cameras_up"] == 2 and st["read_failures"] == 1
    assert st["failures_by_camera"] == {"cam0": 0, "cam1": 1}


def test_retrieve_failure_and_bad_image_count_as_failures():
    plan = {0: [{"script": ["retrieve"]}, {}]}
    src, _, clock, _ = make(plan)
    assert list(src.read().images) == ["cam1"]
    assert src.stats()["read_failures"] == 1
    clock.t += 1.0
    assert len(src.read().images) == 2 and src.stats()["reconnects"] == 1


def test_all_devices_down_waits_for_the_next_attempt_without_spinning():
    plan = {0: [{"script": ["grab"]}, {"opened": False}, {}], 1: [{"script": ["grab"]}, {"opened": False}, {}]}
    src, _, clock, slept = make(plan)
    tick = src.read()
    assert tick.images == {} and src.stats()["cameras_up"] == 0
    index_before = tick.index
    tick = src.read()               # nothing open: sleeps until the retry time
    assert tick.images == {} and slept and 0 < slept[-1] <= 0.5
    for _ in range(10):
        tick = src.read()
        if tick.images:
            break
    assert len(tick.images) == 2 and tick.index == index_before, "empty ticks consume no seq"


def test_device_that_cannot_open_at_start_names_it():
    with pytest.raises(SourceError, match=r"device 1.*cannot be opened"):
        make({1: [{"opened": False}]})


def test_size_mismatch_between_device_and_calibration():
    with pytest.raises(CalibrationError, match=r"cam0.*delivers 320x240.*64x48"):
        make({0: [{"size": (320, 240)}]})


def test_device_count_must_match_cameras():
    with pytest.raises(CalibrationError, match="2 camera.*3 device"):
        CameraSource([0, 1, 2], rig(2), capture_factory=Factory())


def test_parse_source_and_devices():
    assert parse_source("synthetic") == ("synthetic", "")
    assert parse_source("video:/tmp/x:y") == ("video", "/tmp/x:y")
    assert parse_devices("0, 1,/dev/video4,rtsp://h/s") == [0, 1, "/dev/video4", "rtsp://h/s"]
    for bad in ("", "camera:", "webcam:0", "video:"):
        with pytest.raises(ConfigError, match="expected one of"):
            parse_source(bad)
    with pytest.raises(ConfigError, match="empty device"):
        parse_devices("0,,1")


def test_open_source_camera_uses_cameras_option(tmp_path):
    path = tmp_path / "cams.yaml"
    rig(2).save(path)
    src = open_source("camera:0,1", {"cameras": str(path), "rate": 15.0}, rig=None,
                      capture_factory=Factory())
    assert src.live and src.rig.names == ["cam0", "cam1"] and src.fps == 15.0
    src.close()
    with pytest.raises(ConfigError, match="no camera calibration"):
        open_source("camera:0", {}, rig=None, capture_factory=Factory())


def test_real_videocapture_on_files_reconnects_at_their_end(tmp_path):
    """cv2.VideoCapture itself (the default factory) with video files standing in for devices: at
    the end of a file the grab fails, the device is reopened and delivers from its start again."""
    from kagami.capture.video import VideoFolderWriter

    r = rig(2)
    with VideoFolderWriter(tmp_path, r, fps=30.0) as w:
        for i in range(5):
            w.write({c.name: np.full((48, 64, 3), 40 * i, np.uint8) for c in r})
    src = CameraSource([str(tmp_path / "cam0.mp4"), str(tmp_path / "cam1.mp4")], r, backoff_min_s=0.0)
    ticks = [src.read() for _ in range(11)]   # 5 frames, the failed grab at the end, 5 again
    src.close()
    full = [t for t in ticks if len(t.images) == 2]
    assert len(full) == 10 and [t.index for t in full] == list(range(10))
    means = [int(t.images["cam1"].mean()) for t in full]
    assert means[:5] == pytest.approx([0, 40, 80, 120, 160], abs=3) and means[5] == pytest.approx(0, abs=3)
    st = src.stats()
    assert st["read_failures"] == 2 and st["reconnects"] == 2 and src.fps == pytest.approx(30.0)


def test_a_stream_without_a_size_is_checked_frame_by_frame():
    src, _, _, _ = make({0: [{"size": (0, 0)}]})   # the stream reports 0x0 and then delivers 0x0
    tick = src.read()
    assert list(tick.images) == ["cam1"] and src.stats()["failures_by_camera"]["cam0"] == 1
