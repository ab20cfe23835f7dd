"""Replay without sockets: what goes out is what was recorded (bytes, seq, stamp, trace), bound where
the graph's publisher binds, following the stages downstream."""
from __future__ import annotations

import numpy as np
import pytest

from kagami.recorder.reader import Recording
from kagami.recorder.recorder import Options, Recorder
from kagami.recorder.replay import Plan, downstream, play, plan
from kagami.runtime.config import Graph
from kagami.runtime.errors import ConfigError
from kagami.runtime.messages import Message, decode, encode
from kagami.runtime.paths import config_dir
from kagami.runtime.testing import FakeNode

T0 = 1_700_000_000_000_000_000


def _offer(rec: Recorder, msg: Message, recv_ns: int) -> None:
    rec.offer(decode([bytes(memoryview(f)) for f in encode(msg)], recv_ns=recv_ns))


def _frame(seq: int, cam: str, stamp_ns: int) -> Message:
    return Message(f"frames/{cam}", "frame", 1, seq, stamp_ns, [["capture", 1, 2]],
                   {"camera": cam, "image": np.full((8, 8, 3), seq % 256, np.uint8), "frame_index": seq})


def _recording(tmp_path) -> Recording:
    rec = Recorder(Options(output=str(tmp_path / "r.mcap")), ["frames", "effectors", "skeleton", "truth"],
                   cameras_path=config_dir() / "cameras" / "studio.yaml")
    for seq in range(6):
        for cam in ("cam0", "cam1"):
            _offer(rec, _frame(seq, cam, T0 + seq * 10_000_000), T0 + seq * 10_000_000 + 7)
    rec.close()
    return Recording(tmp_path / "r.mcap")


def _interleaved_recording(tmp_path) -> Recording:
    """Ticks 0-19 as a recorder logs them from two connections: each tick's small truth message
    arrives before the previous tick's second (big) frame; then the source restarts at seq 0."""
    rec = Recorder(Options(output=str(tmp_path / "i.mcap")), ["frames", "truth"],
                   cameras_path=config_dir() / "cameras" / "studio.yaml")
    log_ns = T0
    for run, seqs in enumerate((range(20), range(3))):
        for seq in seqs:
            stamp = T0 + (run * 100 + seq) * 10_000_000
            truth = Message("truth", "truth", 1, seq, stamp, [["capture", 1, 2]], {"frame_index": seq})
            for msg in (_frame(seq, "cam0", stamp), truth) if seq == 0 else (truth, _frame(seq - 1, "cam1", stamp),
                                                                           _frame(seq, "cam0", stamp)):
                log_ns += 1000
                _offer(rec, msg, log_ns)
        log_ns += 1000
        _offer(rec, _frame(seqs[-1], "cam1", stamp), log_ns)
    rec.close()
    return Recording(tmp_path / "i.mcap")


def test_a_tick_interleaved_with_the_next_in_the_recording_is_gathered_whole(tmp_path):
    # the recorder logged truth of tick k+1 between tick k's two frames: read tick by tick, every
    # tick has its three records (a replay at rate max waiting on tick k+1 while tick k lacks a
    # camera stalled the pipeline and dropped a tick); the restarted source is not merged into it
    recording = _interleaved_recording(tmp_path)
    ticks = [[(r.topic, r.sequence) for r in tick] for tick in recording.ticks()]
    assert [t[0][1] for t in ticks] == list(range(20)) + [0, 1, 2]
    assert all(sorted(t) == sorted([("frames/cam0", t[0][1]), ("frames/cam1", t[0][1]), ("truth", t[0][1])])
               for t in ticks)
    node = FakeNode()
    the_plan = Plan(recording.topics, {"frames": "tcp://x:1", "truth": "tcp://x:3"}, "tcp://x:2", ["capture"],
                    sinks=["skeleton"])
    play(node, recording, the_plan, "max")
    order = [m.seq for m in node.published]
    assert order == [seq for seq in list(range(20)) + [0, 1, 2] for _ in range(3)]

    from kagami.capture.sources import open_source
    source = open_source(f"mcap:{recording.path}", {})
    read = list(iter(source.read, None))
    assert [t.index for t in read] == list(range(20)) + [0, 1, 2]
    assert all(set(t.images) == {"cam0", "cam1"} and t.truth == {"frame_index": t.index} for t in read)


def test_play_sends_the_recorded_messages_unchanged(tmp_path):
    recording = _recording(tmp_path)
    node = FakeNode()
    the_plan = Plan(recording.topics, {"frames": "tcp://x:1"}, "tcp://x:2", ["capture"], sinks=["skeleton"])
    sent = play(node, recording, the_plan, "max")
    assert sent == {"frames/cam0": 6, "frames/cam1": 6}
    originals = [r.message() for r in recording.records()]
    assert [(m.topic, m.seq, m.stamp_ns, m.trace) for m in node.published] == \
        [(m.topic, m.seq, m.stamp_ns, m.trace) for m in originals]
    assert all(np.array_equal(a.body["image"], b.body["image"]) for a, b in zip(node.published, originals))
    paced = FakeNode()
    assert play(paced, recording, the_plan, 1000.0) == sent  # 1000x the recorded pace
    with pytest.raises(ConfigError, match="--loop replays at a paced rate"):
        play(FakeNode(), recording, the_plan, "max", loop=True)


def test_the_plan_binds_where_the_publisher_would_and_follows_downstream(tmp_path):
    recording = _recording(tmp_path)
    graph = Graph.load()
    p = plan(graph, recording, ["frames"], ["cam0", "cam1"], running=["blob-tracker", "triangulator",
                                                                     "pose-synthesiser", "recorder"])
    capture = graph.service("capture")
    assert p.outputs == {"frames": f"tcp://127.0.0.1:{capture.outputs['frames'].port}"}
    assert p.status_endpoint.endswith(f":{capture.status_port}") and p.replaced == ["capture"]
    assert p.sinks == ["skeleton"]  # the recorder reads everything but is not the end
    assert downstream(graph, ["effectors"], ["pose-synthesiser", "blob-tracker"]) == ["pose-synthesiser"]
    with pytest.raises(ConfigError, match="capture is running.*--without capture"):
        plan(graph, recording, ["frames"], ["cam0", "cam1"], running=["capture", "blob-tracker"])
    with pytest.raises(Exception, match="no topic 'effectors'"):
        plan(graph, recording, ["effectors"], ["cam0", "cam1"], running=[])


def test_mcap_source_gives_the_recorded_ticks(tmp_path):
    from kagami.capture.mcap_source import McapSource
    from kagami.capture.sources import open_source

    _recording(tmp_path)
    source = open_source(f"mcap:{tmp_path / 'r.mcap'}", {"loop": True})
    assert isinstance(source, McapSource) and source.rig.names == ["cam0", "cam1"] and not source.live
    ticks = [source.read() for _ in range(9)]
    assert [t.index for t in ticks] == [0, 1, 2, 3, 4, 5, 6, 7, 8]  # looping: seqs keep increasing
    assert [t.frame_index for t in ticks] == [0, 1, 2, 3, 4, 5, 0, 1, 2]
    assert ticks[4].stamp_ns == T0 + 4 * 10_000_000 and set(ticks[4].images) == {"cam0", "cam1"}
    assert int(ticks[7].images["cam1"][0, 0, 0]) == 1  # the recorded pixels of seq 1
    once = open_source(f"mcap:{tmp_path / 'r.mcap'}", {})
    assert sum(1 for _ in iter(once.read, None)) == 6
