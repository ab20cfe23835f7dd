"""The capture shell under FakeNode: topics, seq, pacing, flow control, end of source, errors."""
from __future__ import annotations

import dataclasses
import time

import numpy as np
import pytest

from kagami.capture import service
from kagami.capture.service import OPTIONS
from kagami.runtime import pacing
from kagami.runtime.pacing import Pacer, parse_rate
from kagami.capture.video import VideoFolderWriter
from kagami.runtime.cameras import Camera, CameraRig
from kagami.runtime.context import ServiceContext
from kagami.runtime.errors import CalibrationError, ConfigError, SourceError
from kagami.runtime.schemas import validate_message
from kagami.runtime.testing import FakeNode

W, H = 96, 72


def small_rig(n=2):
    return CameraRig([Camera.look_at(f"cam{i}", (i * 0.5 - 0.25, -1.2, 1.1), (0, 0, 1.0), image_size=(W, H),
                                     focal_px=90.0) for i in range(n)])


@dataclasses.dataclass
class _Frame:
    images: dict
    truth: dict


class FakeStudio:
    """The Studio API (rig, scenario, seed, fps; n_frames, duration_s, frame(i))."""

    def __init__(self, rig, scenario="tea", seed=0, fps=30.0, n_frames=6):
        self.rig, self.scenario, self.fps, self.n_frames = rig, scenario, fps, n_frames
        self.duration_s = n_frames / fps

    def frame(self, i):
        images = {c.name: np.full((H, W, 3), (i * 10 + k) % 256, np.uint8) for k, c in enumerate(self.rig)}
        return _Frame(images, {"scenario": self.scenario, "t_s": i / self.fps, "phase": "reach",
                               "joints": {}, "points": {"face": [0.0, 0.0, 1.2], "left_hand": None,
                                                        "right_hand": None},
                               "panel": None, "visible": {}})


def ctx(rig=None, **options):
    options.setdefault("loop", False)  # the studio loops by default; these tests want one pass
    return ServiceContext.for_test(options=options, rig=rig or small_rig(), defaults=OPTIONS,
                                   service="capture")


def test_synthetic_publishes_every_camera_then_truth_sharing_seq():
    node = FakeNode(service="capture")
    service.run(node, ctx(loop=False), studio_factory=FakeStudio)
    assert node.running, "a finite source ends run() by itself"
    topics = node.topics()
    assert topics[:3] == ["frames/cam0", "frames/cam1", "truth"] and len(topics) == 18
    for seq in range(6):
        msgs = [m for m in node.published if m.seq == seq]
        assert [m.topic for m in msgs] == ["frames/cam0", "frames/cam1", "truth"]
        assert len({m.stamp_ns for m in msgs}) == 1
        frame = msgs[1].body
        assert frame["camera"] == "cam1" and frame["frame_index"] == seq
        assert frame["image"].shape == (H, W, 3) and frame["image"][0, 0, 0] == (seq * 10 + 1) % 256
    for m in node.published:
        if m.schema == "frame":
            assert validate_message(m.wire) == [], m.topic
    assert node.status.gauges["fps"] >= 0


def test_max_frames_and_loop():
    node = FakeNode()
    service.run(node, ctx(loop=True, max_frames=15), studio_factory=FakeStudio)
    frames = node.on("frames/cam0")
    assert [m.seq for m in frames] == list(range(15))
    assert [m.body["frame_index"] for m in frames] == [i % 6 for i in range(15)]


def test_stops_when_the_node_stops():
    node = FakeNode(max_ticks=4)
    service.run(node, ctx(loop=True), studio_factory=FakeStudio)
    assert not node.running and 2 <= len(node.on("frames/cam0")) <= 4


def test_pacing_is_drift_free_and_skips_ahead_when_late():
    p = Pacer(0.1, start_s=10.0)
    assert [p.deadline(10.0), p.deadline(10.05), p.deadline(10.15)] == pytest.approx([10.0, 10.1, 10.2])
    assert p.late_ticks == 0
    # 0.35 s late: published at once (deadline in the past), schedule jumps onto the grid, no burst
    d = p.deadline(10.65)
    assert d == pytest.approx(10.6) and p.late_ticks == 1
    assert p.deadline(10.66) == pytest.approx(10.7)


def test_real_time_pacing_with_a_real_clock():
    class SleepyNode(FakeNode):
        def sleep_until(self, deadline):
            time.sleep(max(0.0, deadline - time.monotonic()))
            return super().sleep_until(deadline)

    node = SleepyNode()
    t0 = time.monotonic()
    service.run(node, ctx(rate=50, loop=False), studio_factory=FakeStudio)
    elapsed = time.monotonic() - t0
    stamps = [m.stamp_ns for m in node.on("frames/cam0")]
    assert elapsed >= 0.09, "6 ticks at 50/s take 5 periods"   # at least: a busy machine takes longer
    assert np.all(np.diff(stamps) > 0) and (stamps[-1] - stamps[0]) / 1e9 >= 0.09


class LaggingNode(FakeNode):
    """A pipeline whose sinks finish a tick only ``lag`` sleeps after it was published."""

    def __init__(self, lag=3, stall_after=None, **kw):
        super().__init__(**kw)
        self.lag, self.stall_after, self.done = lag, stall_after, -1
        self.max_in_flight = 0

    def sleep_until(self, deadline):
        top = max((m.seq for m in self.published), default=-1)
        if self.stall_after is None or self.done < self.stall_after:
            self.done = min(top, self.done + 1) if self.ticks % self.lag == 0 else self.done
        return super().sleep_until(deadline)

    def flow_done_seq(self):
        return self.done

    def _emit(self, msg):
        super()._emit(msg)
        self.max_in_flight = max(self.max_in_flight, msg.seq - self.done)


def test_rate_max_waits_for_the_sinks_without_dropping():
    node = LaggingNode(lag=3)
    c = ServiceContext.for_test(options={"loop": False, "rate": "max", "flow_window": 2}, rig=small_rig(),
                                defaults=OPTIONS, sink_families=["skeleton"])
    service.run(node, c, studio_factory=FakeStudio)
    assert [m.seq for m in node.on("frames/cam0")] == list(range(6)), "nothing dropped"
    assert node.max_in_flight <= 2 + 1
    assert node.done == 5, "run() returned only after the last seq reached the sinks"
    assert node.status.counters["flow_stalls"] == 0


def test_rate_max_gives_up_on_a_stalled_pipeline(monkeypatch):
    monkeypatch.setattr(pacing, "POLL_S", 0.0)
    node = LaggingNode(lag=1, stall_after=0)
    c = ServiceContext.for_test(options={"loop": False, "rate": "max", "flow_window": 1, "flow_timeout_s": 0.05,
                                         "end_wait_s": 0.05}, rig=small_rig(), defaults=OPTIONS,
                                sink_families=["skeleton"])
    service.run(node, c, studio_factory=FakeStudio)
    assert len(node.on("frames/cam0")) == 6
    assert node.status.counters["flow_stalls"] >= 3


def test_video_folder_replay_through_the_shell(tmp_path):
    rig = small_rig()
    with VideoFolderWriter(tmp_path / "v", rig, fps=30.0) as w:
        for i in range(5):
            w.write({c.name: np.full((H, W, 3), 40 * i, np.uint8) for c in rig}, {"scenario": "x", "i": i})
    node = FakeNode()
    service.run(node, ctx(source=f"video:{tmp_path / 'v'}", rate="max"))
    assert [m.seq for m in node.on("frames/cam1")] == list(range(5))
    assert [m.body["i"] for m in node.on("truth")] == list(range(5))
    assert [int(m.body["image"].mean()) for m in node.on("frames/cam0")] == pytest.approx(
        [0, 40, 80, 120, 160], abs=3)


def test_errors_opening_the_source_are_raised_with_the_fix(tmp_path):
    with pytest.raises(SourceError, match="video folder not found"):
        service.run(FakeNode(), ctx(source=f"video:{tmp_path / 'none'}"))
    with pytest.raises(ConfigError, match="expected one of"):
        service.run(FakeNode(), ctx(source="webcam"))
    with pytest.raises(ConfigError, match="rate="):
        service.run(FakeNode(), ctx(rate="fast"))
    with pytest.raises(CalibrationError, match="not found"):
        service.run(FakeNode(), ctx(source="camera:0", cameras=str(tmp_path / "c.yaml")))


def test_camera_source_counters_reach_status():
    from test_sources_camera import Factory  # the stand-in VideoCapture

    node = FakeNode()
    size = {"size": (W, H)}
    factory = Factory({0: [size], 1: [{**size, "script": ["ok", "grab"]}, size]})
    service.run(node, ctx(source="camera:0,1", max_frames=4, reconnect_min_s=0.0), capture_factory=factory)
    assert node.status.counters["read_failures"] == 1
    assert node.status.counters["reconnects"] == 1
    assert len(node.on("frames/cam0")) == 4 and len(node.on("frames/cam1")) == 3
    assert [m.seq for m in node.on("frames/cam0")] == [0, 1, 2, 3]


def test_parse_rate():
    assert parse_rate(None) is None and parse_rate("auto") is None
    assert parse_rate("max") == "max" and parse_rate("12.5") == 12.5 and parse_rate(30) == 30.0
    for bad in (0, -1, "nan", "inf", "quick"):
        with pytest.raises(ConfigError):
            parse_rate(bad)


def test_unknown_option_is_refused():
    with pytest.raises(ConfigError, match="unknown option 'speed'"):
        ctx(speed=2)


class LateJoinerNode(FakeNode):
    """The sinks connect only after ``join_after`` messages were published: those are lost."""

    def __init__(self, join_after=3, **kw):
        super().__init__(**kw)
        self.join_after = join_after

    def flow_done_seq(self):
        return max((m.seq for m in self.published[self.join_after:]), default=-1)


@pytest.mark.parametrize("rate", ["max", None])
def test_first_tick_is_resent_until_the_sinks_have_it(rate):
    node = LateJoinerNode(join_after=6)   # the first tick (2 frames + truth) and one re-send are lost
    c = ServiceContext.for_test(options={"loop": False, "rate": rate, "resend_s": 0.0}, rig=small_rig(),
                                defaults=OPTIONS,
                                sink_families=["skeleton"])
    service.run(node, c, studio_factory=FakeStudio)
    seqs = [m.seq for m in node.on("frames/cam0")]
    assert seqs[:3] == [0, 0, 0] and seqs[3:] == [1, 2, 3, 4, 5]
    assert node.status.counters["first_tick_resends"] == 2


def test_real_studio_messages_match_their_schemas():
    studio = pytest.importorskip("kagami.studio.studio")
    from kagami.runtime.paths import config_dir

    rig = CameraRig.load(config_dir() / "cameras" / "studio.yaml")
    node = FakeNode()
    service.run(node, ctx(rig=rig, scenario=studio.SCENARIOS[-1], max_frames=2))
    assert node.topics() == ["frames/cam0", "frames/cam1", "truth"] * 2
    for m in node.published:
        assert validate_message(m.wire) == [], m.topic
    assert "read_failures" in node.status.counters   # late ticks depend on the machine's load


def test_sinks_that_never_report_turn_flow_control_off(monkeypatch):
    monkeypatch.setattr(pacing, "POLL_S", 0.0)
    node = LaggingNode(lag=1, stall_after=-1)   # the sinks never report anything
    c = ServiceContext.for_test(options={"loop": False, "rate": "max", "start_wait_s": 0.05, "resend_s": 0.01},
                                rig=small_rig(), defaults=OPTIONS, sink_families=["events"])
    service.run(node, c, studio_factory=FakeStudio)   # one wait at the start, none per tick: one stall
    assert [m.seq for m in node.on("frames/cam0")][-5:] == [1, 2, 3, 4, 5]
    assert node.status.counters["flow_stalls"] == 1 and node.status.counters["first_tick_resends"] >= 1


from hypothesis import given, strategies as st  # noqa: E402


@given(st.lists(st.floats(0.0, 0.35), min_size=1, max_size=60), st.floats(0.005, 0.1))
def test_pacer_stays_on_its_grid_and_never_bursts(work_s, period):
    """Whatever each tick's work takes: deadlines sit on start + k*period, at least one slot apart,
    and never more than one period in the past (a late tick skips ahead instead of bursting)."""
    p = Pacer(period, start_s=5.0)
    now, last = 5.0, None
    for w in work_s:
        now += w
        d = p.deadline(now)
        k = (d - 5.0) / period
        assert abs(k - round(k)) < 1e-6
        if last is not None:
            assert d >= last + period - 1e-9
        assert now - d <= period + 1e-9, "never more than one period behind: no catch-up burst"
        now = max(now, d)   # sleep_until(d)
        last = d
