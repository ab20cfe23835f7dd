"""The recording file: what the recorder core writes, read back with the official mcap reader;
cut-short files, recovery, full disks, and files that are not recordings."""
from __future__ import annotations

import json
import time

import jsonschema
import numpy as np
import pytest
from mcap.reader import NonSeekingReader, make_reader

from kagami.recorder.errors import RecordingError, RecordingReadError
from kagami.recorder.ledger import Ledger
from kagami.recorder.reader import Recording, recover
from kagami.recorder.recorder import Options, Recorder, topic_filter
from kagami.runtime.errors import ConfigError
from kagami.runtime.messages import Message, decode, encode
from kagami.runtime.recording import pack_frames, unpack_frames

FAMILIES = ["frames", "truth", "blobs", "markers", "effectors", "skeleton"]


def received(topic: str, schema: str, body: dict, seq: int, stamp_ns: int) -> Message:
    """A message as the runtime hands it to the recorder: encoded, then decoded from the frames."""
    msg = Message(topic, schema, 1, seq, stamp_ns, [["capture", stamp_ns, stamp_ns + 5]], body)
    return decode([bytes(memoryview(f)) for f in encode(msg)], recv_ns=stamp_ns + 1_000_000)


def frame(seq: int, cam: str = "cam0") -> Message:
    rng = np.random.default_rng(seq)
    image = rng.integers(0, 255, (48, 64, 3), dtype=np.uint8)
    return received(f"frames/{cam}", "frame", {"camera": cam, "image": image, "frame_index": seq},
                    seq, 1_700_000_000_000_000_000 + seq * 33_000_000)


def record(path, messages, **options) -> Recorder:
    rec = Recorder(Options(output=str(path), **options), FAMILIES)
    for m in messages:
        rec.offer(m)
    rec.close()
    return rec


def test_record_encoding_keeps_the_bytes_as_received():
    msg = frame(3)
    data = pack_frames(msg.frames)
    again = unpack_frames(msg.topic, data)
    assert [bytes(memoryview(f)) for f in msg.frames] == again


def test_channels_carry_msgpack_messages_with_their_json_schema(tmp_path):
    path = tmp_path / "r.mcap"
    msgs = [frame(i, cam) for i in range(5) for cam in ("cam0", "cam1")]
    record(path, msgs)
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert {c.topic for c in summary.channels.values()} == {"frames/cam0", "frames/cam1"}
        assert all(c.message_encoding == "msgpack" for c in summary.channels.values())
        schema = summary.schemas[next(iter(summary.channels.values())).schema_id]
        assert (schema.name, schema.encoding) == ("frame", "jsonschema")
        validator = jsonschema.Draft202012Validator(json.loads(schema.data))  # stands alone
        got = list(reader.iter_messages())
    assert len(got) == 10 and summary.chunk_indexes and summary.chunk_indexes[0].compression == "zstd"
    by_key = {(m.topic, m.seq): m for m in msgs}
    for _, channel, rec in got:
        original = by_key[(channel.topic, rec.sequence)]
        assert rec.publish_time == original.stamp_ns and rec.log_time == original.recv_ns
        back = decode(unpack_frames(channel.topic, rec.data))
        assert np.array_equal(back.body["image"], original.body["image"])  # the image buffer kept
        assert back.trace == original.trace
        assert not list(validator.iter_errors(back.wire))
    bad = dict(back.wire, frame_index="seven")
    assert list(validator.iter_errors(bad)), "the attached schema must catch a wrong field"


def test_a_cut_short_file_reads_up_to_its_last_chunk_and_recovers(tmp_path):
    path = tmp_path / "r.mcap"
    record(path, [frame(i) for i in range(40)], chunk_mb=0.03)  # a chunk every few frames
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    n_official = 0
    with open(cut, "rb") as f:  # the official reader, front to back, stops at the cut
        try:
            for _ in NonSeekingReader(f).iter_messages(log_time_order=False):
                n_official += 1
        except Exception:  # noqa: BLE001 - the cut record raises; what came before counts
            pass
    partial = Recording(cut)
    assert not partial.complete and partial.truncated_at
    assert 10 < partial.messages < 40 and partial.messages == n_official
    seqs = [r.sequence for r in partial.records()]
    assert seqs == list(range(len(seqs)))  # every message before the cut, in order
    out, n = recover(cut)
    assert n == partial.messages
    fixed = Recording(out)
    assert fixed.complete and fixed.counts == {"frames/cam0": n}
    with open(out, "rb") as f:
        assert make_reader(f).get_summary().statistics.message_count == n


def test_a_full_disk_is_a_clear_error_and_what_came_before_stays_readable(tmp_path):
    path = tmp_path / "r.mcap"
    rec = Recorder(Options(output=str(path), chunk_mb=0.03, max_mb=0.15), FAMILIES)
    with pytest.raises(RecordingError, match="disk is full.*kagami record --recover"):
        for i in range(200):
            rec.offer(frame(i))
    rec.close()
    assert path.stat().st_size <= 150_000
    kept = Recording(path)
    assert kept.messages > 5 and not kept.complete


def test_not_mcap_and_missing_topics_are_named(tmp_path):
    junk = tmp_path / "notes.mcap"
    junk.write_text("these are not the droids")
    with pytest.raises(RecordingReadError, match="is not an MCAP file"):
        Recording(junk)
    with pytest.raises(RecordingReadError, match="no such recording"):
        Recording(tmp_path / "absent.mcap")
    path = tmp_path / "r.mcap"
    record(path, [frame(0)])
    with pytest.raises(RecordingReadError, match="no topic 'skeleton'.*frames/cam0"):
        Recording(path).require(["skeleton"])


def test_unknown_topics_are_refused_before_recording():
    with pytest.raises(ConfigError, match="unknown topic bananas.*effectors"):
        topic_filter(["effectors", "bananas"], FAMILIES)
    wanted = topic_filter(["frames/cam1", "skeleton"], FAMILIES)
    assert wanted("frames/cam1") and wanted("skeleton") and not wanted("frames/cam0")


def test_only_the_chosen_topics_are_recorded(tmp_path):
    path = tmp_path / "r.mcap"
    rec = record(path, [frame(0, "cam0"), frame(0, "cam1")], topics=["frames/cam1"])
    assert rec.skipped == 1 and Recording(path).counts == {"frames/cam1": 1}


def test_ledger_counts_what_the_publishers_said_against_what_came():
    t0 = time.time_ns()
    ledger = Ledger(t0)
    # a publisher that started after the recorder: all it published should be here
    for _ in range(9):
        ledger.on_record("effectors")
    ledger.on_heartbeat({"instance": "triangulator", "uptime_s": 1.0, "topics_out": {"effectors": 10}},
                        t0 + 2_000_000_000)
    # one already running when recording began: its past is "before", not lost
    ledger.on_heartbeat({"instance": "capture", "uptime_s": 100.0, "topics_out": {"truth": 500}},
                        t0 + 1_000_000)
    for _ in range(20):
        ledger.on_record("truth")
    ledger.on_heartbeat({"instance": "capture", "uptime_s": 101.0, "topics_out": {"truth": 520}},
                        t0 + 1_001_000_000)
    rows = {r.topic: r for r in ledger.rows()}
    assert rows["effectors"].lost == 1 and rows["truth"].lost == 0 and rows["truth"].before == 500
    assert ledger.lost() == 1
