"""The service shell with a fake node: what it publishes each tick, against the schemas; bad input
is counted, never fatal."""
from __future__ import annotations

import msgpack
import pytest

from kagami.affordance_engine import service
from kagami.runtime.context import ServiceContext
from kagami.runtime.errors import ConfigError
from kagami.runtime.messages import encode
from kagami.runtime.schemas import validate_message
from kagami.runtime.testing import FakeNode, make_message

HANDLE = [-0.62, -0.19, 1.00]


def _effectors(seq, right=HANDLE, face=(0.0, -0.2, 1.2)):
    body = {"points": {"face": {"position": list(face), "views": ["cam0", "cam1"], "confidence": 0.9,
                                "residual_px": 0.4},
                       "left_hand": {"position": [0.2, -0.4, 0.765]},
                       "right_hand": None if right is None else {"position": list(right)}},
            "panel": None, "views_joined": ["cam0", "cam1"], "late_views": []}
    return make_message("effectors", "effectors", body, seq=seq, stamp_ns=10 ** 18 + seq * 33_333_333)


def _wire(msg):
    return msgpack.unpackb(bytes(memoryview(encode(msg)[1])), raw=False)


def test_targets_and_scene_every_tick_events_on_transitions_all_valid():
    node = FakeNode(inputs=[_effectors(i) for i in range(20)])
    service.run(node, ServiceContext.for_test(options={"scene": "tea"}, defaults=service.OPTIONS))
    assert len(node.on("targets")) == 20 and len(node.on("scene")) == 20
    events = node.on("events")
    assert [(e.body["type"], e.body["object"], e.body["hand"]) for e in events] == [("grasp", "teapot", "right_hand")]
    assert events[0].seq == 8      # the first tick whose history covers the dwell (0.8 of 0.3 s at 30 fps)
    for msg in node.published:
        assert validate_message(_wire(msg)) == [], msg.topic
    last = node.on("targets")[-1].body
    assert last["postures"] == {"left_hand": "relaxed", "right_hand": "grasp"}
    assert last["points"]["face"]["views"] == ["cam0", "cam1"] and last["points"]["face"]["constrained"] is False
    scene = node.on("scene")[-1].body
    assert scene["name"] == "tea" and scene["objects"]["teapot"]["held_by"] == "right_hand"
    assert {p["name"] for p in scene["objects"]["cup"]["parts"]} == {"wall", "tea"}
    assert node.status.counters["events"] == 1


def test_bad_input_is_counted_and_the_service_carries_on():
    bad_point = _effectors(1)
    bad_point.body["points"]["right_hand"] = {"position": [0.1, "x", float("nan")]}
    node = FakeNode(inputs=[_effectors(0), make_message("effectors", "effectors", {"hello": 1}, seq=1),
                            bad_point, _effectors(3, right=[float("inf"), 0, 0]), _effectors(4)])
    service.run(node, ServiceContext.for_test(options={"scene": "door"}, defaults=service.OPTIONS))
    assert node.status.malformed == 3
    assert len(node.on("scene")) == 4                 # the body without points is skipped, the rest are stepped
    assert node.on("targets")[1].body["points"]["right_hand"] is None


def test_a_bad_scene_option_is_refused_at_start():
    with pytest.raises(ConfigError, match="no scene file for 'karaoke'"):
        service.run(FakeNode(), ServiceContext.for_test(options={"scene": "karaoke"}, defaults=service.OPTIONS))
    with pytest.raises(ConfigError, match="clock"):
        ServiceContext.for_test(options={"clock": "sundial"}, defaults=service.OPTIONS)


def test_the_scene_defaults_to_the_capture_scenario():
    class Capture:
        options = {"scenario": "door"}

    class Graph:
        services = {"capture": Capture()}

    assert service.scene_name(service.Options(), Graph()) == "door"
    assert service.scene_name(service.Options(scene="tea"), Graph()) == "tea"


def test_kagami_up_refuses_a_bad_scene_file_before_anything_starts(tmp_path):
    import yaml

    from kagami.affordance_engine.scene_file import load_scene_file
    from kagami.runtime.testing import run_kagami

    doc = yaml.safe_load(open(load_scene_file("door").source))
    doc["objects"]["door"]["affordances"]["hinged"]["range_deg"] = [0, "ninety"]
    bad = tmp_path / "door.yaml"
    bad.write_text(yaml.safe_dump(doc))
    code, out = run_kagami("up", "--no-table", "--duration", "5", "--set", f"affordance-engine.scene={bad}",
                           timeout=60)
    assert code != 0 and "started" not in out
    assert f"{bad}: bad scene file: object 'door', field affordances.hinged.range_deg" in out, out


def test_with_the_seq_clock_dwell_times_are_the_scripts_whatever_the_pace():
    msgs = [_effectors(i) for i in range(20)]
    for m in msgs:                                   # a replay at --rate max: stamps 1 ms apart
        m.stamp_ns = 10 ** 18 + m.seq * 1_000_000
    node = FakeNode(inputs=list(msgs))
    service.run(node, ServiceContext.for_test(options={"scene": "tea", "clock": "seq"}, defaults=service.OPTIONS))
    assert [e.seq for e in node.on("events")] == [8]
    node = FakeNode(inputs=list(msgs))
    service.run(node, ServiceContext.for_test(options={"scene": "tea"}, defaults=service.OPTIONS))
    assert node.on("events") == []                   # by the stamps only 19 ms passed: no dwell yet
