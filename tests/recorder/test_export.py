"""`kagami export`: CSV and JSONL rows, BVH read back by bvhio, a Foxglove MCAP of json messages."""
from __future__ import annotations

import base64
import csv
import json

import cv2
import jsonschema
import numpy as np
import pytest
from mcap.reader import make_reader

from kagami.recorder.errors import RecordingReadError
from kagami.recorder.export import export
from kagami.recorder.recorder import Options, Recorder
from kagami.runtime.body import load as load_skeleton
from kagami.runtime.messages import Message, decode, encode
from kagami.runtime.testing import FakeNode
from kagami.runtime.context import ServiceContext
from kagami.runtime.paths import config_dir

FAMILIES = ["frames", "truth", "blobs", "markers", "effectors", "skeleton"]
T0 = 1_700_000_000_000_000_000


def _wire(topic, schema, body, seq):
    msg = Message(topic, schema, 1, seq, T0 + seq * 33_333_333, [["x", 0, 0]], body)
    return decode([bytes(memoryview(f)) for f in encode(msg)], recv_ns=T0 + seq * 33_333_333 + 1000)


def _pose(sk, k: int) -> np.ndarray:
    """The rest pose with the left forearm swung by k * 5 degrees about the elbow (links kept)."""
    pose = sk.rest.copy()
    ix = sk.index
    elbow, hand = pose[ix["left_elbow"]], pose[ix["left_hand"]]
    a = np.radians(5.0 * k)
    r = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    pose[ix["left_hand"]] = elbow + r @ (hand - elbow)
    return pose


@pytest.fixture
def recording(tmp_path):
    sk = load_skeleton().scaled(1.70)
    rec = Recorder(Options(output=str(tmp_path / "run.mcap")), FAMILIES,
                   cameras_path=config_dir() / "cameras" / "studio.yaml")
    image = np.full((480, 640, 3), 90, np.uint8)
    for seq in range(12):
        pose = _pose(sk, seq)
        rec.offer(_wire("frames/cam0", "frame", {"camera": "cam0", "image": image, "frame_index": seq}, seq))
        hand = None if seq % 4 == 3 else {"position": pose[sk.index["left_hand"]].tolist(), "residual_px": 0.1,
                                          "views": ["cam0", "cam1"], "confidence": 0.9}
        rec.offer(_wire("effectors", "effectors", {"points": {"face": None, "left_hand": hand, "right_hand": None},
                                                    "panel": None, "views_joined": ["cam0"], "late_views": []}, seq))
        links = {f"{a}-{b}": {"from": a, "to": b, "position": ((pose[sk.index[a]] + pose[sk.index[b]]) / 2).tolist(),
                              "rotation": [1.0, 0.0, 0.0, 0.0], "length": 0.3}
                 for a, b in (link.split("-") for link in sk.links)}
        rec.offer(_wire("skeleton", "skeleton", {"joints": sk.pose_dict(pose), "links": links, "height_m": 1.70,
                                                  "iterations": 4, "residual_m": 0.0, "converged": True}, seq))
    rec.close()
    return tmp_path / "run.mcap", sk


def test_csv_and_jsonl_have_a_row_a_message(recording, tmp_path):
    path, sk = recording
    lines = export(path, "csv", tmp_path / "out.csv", progress=False)
    assert any("24 rows" in line for line in lines) and any("3 topics" in line for line in lines)
    rows = list(csv.DictReader(open(tmp_path / "out.csv")))
    assert len(rows) == 24 and {r["topic"] for r in rows} == {"effectors", "skeleton"}
    skel = [r for r in rows if r["topic"] == "skeleton"]
    assert [int(r["seq"]) for r in skel] == list(range(12))
    assert float(skel[5]["joints.left_hand.2"]) == pytest.approx(_pose(sk, 5)[sk.index["left_hand"], 2])
    eff = [r for r in rows if r["topic"] == "effectors"]
    assert eff[3]["points.left_hand.position.0"] == "" and eff[2]["points.left_hand.position.0"] != ""
    export(path, "jsonl", tmp_path / "out.jsonl", topics=["effectors"], progress=False)
    docs = [json.loads(line) for line in open(tmp_path / "out.jsonl")]
    assert len(docs) == 12 and docs[3]["points"]["left_hand"] is None and docs[0]["stamp_ns"] == T0


def test_bvh_is_y_up_and_reads_back_with_bvhio(recording, tmp_path):
    bvhio = pytest.importorskip("bvhio")
    path, sk = recording
    export(path, "bvh", tmp_path / "avatar.bvh", progress=False)
    container = bvhio.readAsBvh(str(tmp_path / "avatar.bvh"))
    assert container.FrameCount == 12 and container.FrameTime == pytest.approx(1 / 30, rel=1e-3)
    root = bvhio.readAsHierarchy(str(tmp_path / "avatar.bvh"))
    for frame in (0, 7, 11):
        root.loadPose(frame)
        got = {j.Name: np.array(j.PositionWorld) / 100.0 for j, *_ in root.layout()}
        for name in sk.names:
            x, y, z = _pose(sk, frame)[sk.index[name]]
            assert got[name] == pytest.approx([x, z, -y], abs=1e-5), (frame, name)
    assert got["head"][1] > got["pelvis"][1]  # Y is up


def test_foxglove_export_is_json_with_jsonschema(recording, tmp_path):
    path, _ = recording
    export(path, "foxglove", tmp_path / "fox.mcap", progress=False)
    with open(tmp_path / "fox.mcap", "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        topics = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        assert topics == {"/room": "foxglove.SceneUpdate", "/cam0/image": "foxglove.CompressedImage",
                          "/avatar": "foxglove.SceneUpdate", "/effectors": "foxglove.SceneUpdate"}
        for schema, channel, msg in reader.iter_messages():
            assert channel.message_encoding == "json" and schema.encoding == "jsonschema"
            doc = json.loads(msg.data)
            jsonschema.validate(doc, json.loads(schema.data))
            if channel.topic == "/cam0/image":
                image = cv2.imdecode(np.frombuffer(base64.b64decode(doc["data"]), np.uint8), cv2.IMREAD_COLOR)
                assert image.shape == (480, 640, 3) and doc["format"] == "jpeg"
            if channel.topic == "/avatar":
                entity = doc["entities"][0]
                assert entity["frame_id"] == "world" and len(entity["spheres"]) == 10
                assert len(entity["lines"][0]["points"]) == 18  # 9 links, two ends each


def test_a_recording_without_the_needed_topics_is_named(tmp_path):
    rec = Recorder(Options(output=str(tmp_path / "frames.mcap")), FAMILIES)
    rec.offer(_wire("frames/cam0", "frame", {"camera": "cam0", "image": np.zeros((4, 4, 3), np.uint8),
                                             "frame_index": 0}, 0))
    rec.close()
    with pytest.raises(RecordingReadError, match="no topic 'skeleton'.*frames/cam0"):
        export(tmp_path / "frames.mcap", "bvh", tmp_path / "x.bvh", progress=False)
    with pytest.raises(RecordingReadError, match="no topic 'effectors'"):
        export(tmp_path / "frames.mcap", "csv", tmp_path / "x.csv", progress=False)


def test_the_service_shell_records_what_the_runtime_hands_it(tmp_path):
    from kagami.recorder import service

    msgs = [_wire("effectors", "effectors", {"points": {}, "panel": None, "views_joined": [], "late_views": []}, s)
            for s in range(5)]
    node = FakeNode(inputs=msgs, max_ticks=3)
    ctx = ServiceContext.for_test(options={"output": str(tmp_path / "s.mcap"), "drain_s": 0.0},
                                  defaults=service.OPTIONS, service="recorder")
    service.run(node, ctx)
    from kagami.recorder.reader import Recording

    assert Recording(tmp_path / "s.mcap").counts == {"effectors": 5}
    assert node.status.counters["recorded"] == 5 and node.status.counters["lost"] == 0


def test_sheet_draws_the_skeleton_into_the_recorded_frames(recording, tmp_path):
    path, _ = recording
    lines = export(path, "sheet", tmp_path / "sheet.jpg", progress=False)
    assert any("3 moments" in line for line in lines)
    sheet = cv2.imread(str(tmp_path / "sheet.jpg"))
    assert sheet.shape == (3 * 240, 320, 3)  # three moments of the one recorded camera, 320 px wide
    red = (sheet[:, :, 2] > 150) & (sheet[:, :, 0] < 100) & (sheet[:, :, 1] < 100)
    assert red.sum() > 200  # the links are drawn over the grey frames
