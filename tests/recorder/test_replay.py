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


def _recording(tmp_path) -> Recording:
    rec = Recorder(Options(output=str(tmp_path / "r.mcap")), ["frames", "effectors", "skeleton", "truth"],
                   cameras_path=config_dir() / "cameras" / "studio.yaml")
    for seq in range(6):
        for cam in ("cam0", "cam1"):
            image = np.full((8, 8, 3), seq, np.uint8)
            msg = Message(f"frames/{cam}", "frame", 1, seq, T0 + seq * 10_000_000, [["capture", 1, 2]],
                          {"camera": cam, "image": image, "frame_index": seq})
            rec.offer(decode([bytes(memoryview(f)) for f in encode(msg)], recv_ns=T0 + seq * 10_000_000 + 7))
    rec.close()
    return Recording(tmp_path / "r.mcap")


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
