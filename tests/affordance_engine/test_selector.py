"""The scene selector and the switch, stepped with scripted hands (no cameras): the gesture opens the
shelf only when held, a still hand on a button switches, a passing one does not; a switch lets every
object go, publishes the new scene at once and says what happened."""
from __future__ import annotations

import copy

import numpy as np
import pytest
import yaml

from aff_helpers import FACE, REST, Driver
from kagami.affordance_engine import service
from kagami.affordance_engine.scene_file import load_scene_file
from kagami.affordance_engine.selector import load_selector, selector_path
from kagami.affordance_engine.switching import SceneSwitcher, start_scene
from kagami.runtime.context import ServiceContext
from kagami.runtime.errors import ConfigError
from kagami.runtime.messages import encode
from kagami.runtime.schemas import validate_message
from kagami.runtime.testing import FakeNode, make_message

SPEC = load_selector()
UP = {"left_hand": FACE + [0.20, -0.05, 0.13], "right_hand": FACE + [-0.20, -0.05, 0.13]}
TEAPOT_HANDLE = [-0.62, -0.19, 1.00]


def _button(scene: str, face=FACE) -> np.ndarray:
    return face + SPEC.button_offsets()[scene]


def _switcher(scene: str = "tea", loader=load_scene_file) -> Driver:
    return Driver(SceneSwitcher(load_scene_file(scene), SPEC, loader=loader))


def _raise_both(d: Driver, hold_s: float) -> None:
    d.move("left_hand", UP["left_hand"], 0.4)
    d.move("right_hand", UP["right_hand"], 0.4)
    d.hold(hold_s)


def _types(d: Driver) -> list[str]:
    return [e["type"] for e in d.events]


def test_both_hands_up_for_the_hold_opens_the_shelf_not_before_and_not_with_one_hand():
    d = _switcher()
    d.move("left_hand", UP["left_hand"], 0.4)
    d.hold(3.0)                                           # one hand up: never
    assert "selector_open" not in _types(d)
    assert d.steps[-1].scene["objects"]["selector"]["state"] == "hidden"
    d.move("right_hand", UP["right_hand"], 0.4)
    d.hold(SPEC.hold_s - 0.3)                             # both, not yet long enough
    sel = d.steps[-1].scene["objects"]["selector"]
    assert "selector_open" not in _types(d) and sel["state"] == "summoning"
    assert 0.3 < sel["values"]["summon_progress"] < 1.0 and [p["name"] for p in sel["parts"]] == ["summon"]
    d.hold(0.4)
    assert _types(d).count("selector_open") == 1
    sel = d.steps[-1].scene["objects"]["selector"]
    assert sel["state"] == "open"
    assert sorted(p["name"] for p in sel["parts"]) == sorted(f"button:{s}" for s in SPEC.scenes)
    greyed = next(p for p in sel["parts"] if p["name"] == "button:tea")["colour"]
    assert greyed[3] < 1.0                                # the scene we are in is not offered


def test_a_hand_lost_for_a_frame_or_two_does_not_break_the_hold_but_a_longer_loss_does():
    d = _switcher()
    _raise_both(d, 0.4)
    d.hold(0.1, lost=("left_hand",))                      # 3 ticks unseen: the hold goes on
    d.hold(SPEC.hold_s - 0.4)
    assert _types(d).count("selector_open") == 1
    d = _switcher()
    _raise_both(d, 0.4)
    selector = d.eng.selector                             # the face gone as well for a tick: no harm
    assert selector.step(d.t, {"left_hand": None, "right_hand": None}, None, "tea") == ([], None)
    assert selector.state == "summoning" and np.isfinite(selector.origin).all()
    d = _switcher()
    _raise_both(d, 0.4)
    d.hold(0.5, lost=("left_hand",))                      # half a second unseen: start again
    d.hold(SPEC.hold_s - 0.3)
    assert "selector_open" not in _types(d)
    d.hold(0.4)
    assert _types(d).count("selector_open") == 1


def test_a_still_hand_on_a_button_switches_with_the_ring_filling_a_passing_hand_does_not():
    d = _switcher()
    _raise_both(d, SPEC.hold_s + 0.1)
    d.move("right_hand", REST["right_hand"], 0.5)
    # the left hand sweeps across the handshake button and away: no press
    d.move("left_hand", _button("handshake") + [0.15, 0, 0], 0.4)
    d.move("left_hand", _button("handshake") - [0.15, 0, 0], 0.4)
    assert "scene_switch" not in _types(d)
    d.move("left_hand", _button("door"), 0.5)
    progress, radii = [], []
    for _ in range(int(SPEC.dwell_s * 30) + 2):
        step = d.tick()
        if d.eng.name != "tea":
            break
        sel = step.scene["objects"]["selector"]
        progress.append(sel["values"]["progress"])
        radii += [p["size"][0] for p in sel["parts"] if p["name"].startswith("ring:")]
    assert d.eng.name == "door", _types(d)
    assert progress[0] < 0.1 and progress[-1] > 0.9 and np.all(np.diff(progress) >= 0), progress
    assert radii[-1] > 3 * radii[0]                       # the dwell ring grows as the press comes
    switch = next(e for e in d.events if e["type"] == "scene_switch")
    assert switch["hand"] == "left_hand" and switch["scene"] == "door"
    assert switch["detail"]["from"] == "tea" and switch["detail"]["to"] == "door"
    assert switch["detail"]["gesture"] == "both_hands_up+dwell"
    # gesture start -> switch: the hold, the reach down and the dwell
    assert SPEC.hold_s + SPEC.dwell_s < switch["detail"]["took_s"] < SPEC.hold_s + SPEC.dwell_s + 2.5
    # the tick of the press already publishes the new scene, selector closed
    scene = step.scene
    assert scene["name"] == "door" and {"door", "cabinet", "parcel", "selector"} <= set(scene["objects"])
    assert scene["objects"]["selector"]["state"] == "hidden" and scene["objects"]["selector"]["parts"] == []
    assert _types(d)[-3:] == ["selector_press", "selector_close", "scene_switch"]


def test_the_current_scenes_button_does_nothing_and_the_shelf_times_out_then_needs_hands_down():
    d = _switcher()
    _raise_both(d, SPEC.hold_s + 0.1)
    d.move("right_hand", _button("tea"), 0.5)
    d.hold(SPEC.dwell_s + 0.5)
    assert "scene_switch" not in _types(d) and d.eng.name == "tea"
    d.move("right_hand", UP["right_hand"], 0.4)           # hands back up while the shelf is open
    d.hold(SPEC.open_s)
    closes = [e for e in d.events if e["type"] == "selector_close"]
    assert [c["detail"]["reason"] for c in closes] == ["timeout"]
    d.hold(2 * SPEC.hold_s)                               # still up: no re-opening by itself
    assert _types(d).count("selector_open") == 1
    d.move("right_hand", REST["right_hand"], 0.4)
    d.move("right_hand", UP["right_hand"], 0.4)
    d.hold(SPEC.hold_s + 0.1)
    assert _types(d).count("selector_open") == 2


def test_a_switch_lets_go_of_a_held_object_and_no_hand_stays_claimed():
    d = _switcher()
    d.move("right_hand", TEAPOT_HANDLE, 0.6)
    d.hold(0.6)
    assert ("grasp", "teapot") in d.types()
    _raise_both(d, SPEC.hold_s + 0.1)                     # summoned with the teapot in hand
    d.move("right_hand", _button("door"), 0.5)
    d.hold(SPEC.dwell_s + 0.2)
    assert d.eng.name == "door"
    release = next(e for e in d.events if e["type"] == "release" and e["detail"].get("reason") == "scene_switch")
    assert release["object"] == "teapot" and release["hand"] == "right_hand" and release["scene"] == "tea"
    switch = next(e for e in d.events if e["type"] == "scene_switch")
    assert switch["detail"]["released"] == ["teapot"]
    d.move("right_hand", REST["right_hand"], 0.6)
    d.hold(0.5)
    last = d.steps[-1]
    assert all(o["held_by"] is None for o in last.scene["objects"].values())
    assert last.targets["postures"] == {"left_hand": "relaxed", "right_hand": "relaxed"}
    assert not any(p and p["constrained"] for p in last.targets["points"].values())
    assert last.scene["t_s"] == pytest.approx(d.t - 1 / 30)   # one clock through the switch


def test_the_pressing_hand_is_not_offered_to_the_new_scene_until_it_leaves_the_button():
    d = _switcher("door")
    robot_offer = load_scene_file("handshake").places["robot_hand"]
    button = _button("handshake")
    assert np.linalg.norm(button - robot_offer) < 0.2     # the offer zone of the robot reaches the button
    _raise_both(d, SPEC.hold_s + 0.1)
    d.move("left_hand", REST["left_hand"], 0.4)
    d.move("right_hand", button, 0.5)
    d.hold(SPEC.dwell_s + 0.6)
    assert d.eng.name == "handshake"
    assert d.steps[-1].scene["objects"]["robot"]["state"] == "rest"   # not reaching for the presser
    through = button + [0.0, 0.0, 0.16]                   # past the button's reach, in the offer zone
    assert np.linalg.norm(through - robot_offer) < 0.2
    start = len(d.steps)
    d.move("right_hand", through, 0.3)                    # back to the desk through the offer zone:
    d.move("right_hand", REST["right_hand"], 0.5)         #   the robot does not reach for it
    states = {s.scene["objects"]["robot"]["state"] for s in d.steps[start:]}
    assert states == {"rest"}, states
    d.hold(0.5)                                           # come to rest: the hand is the scene's
    d.move("right_hand", robot_offer, 1.0)                # offered on purpose: the robot reaches for it
    d.hold(1.0)
    assert d.steps[-1].scene["objects"]["robot"]["state"] in ("reach", "shake")


def test_a_scene_that_fails_to_load_at_the_switch_keeps_the_old_one_and_is_reported():
    def loader(name):
        if name == "door":
            raise ConfigError("config/scenes/door.yaml: bad scene file: object 'door', field position")
        return load_scene_file(name)

    d = _switcher(loader=loader)
    _raise_both(d, SPEC.hold_s + 0.1)
    d.move("left_hand", _button("door"), 0.5)
    d.hold(SPEC.dwell_s + 0.2)
    assert d.eng.name == "tea" and "scene_switch" not in _types(d)
    assert "cannot switch to 'door'" in d.eng.problems[0] and "field position" in d.eng.problems[0]


def _effectors(seq, left, right, face=FACE):
    body = {"points": {"face": {"position": list(map(float, face))},
                       "left_hand": {"position": list(map(float, left))},
                       "right_hand": {"position": list(map(float, right))}}, "panel": None}
    return make_message("effectors", "effectors", body, seq=seq, stamp_ns=10 ** 18 + seq * 33_333_333)


def test_the_service_publishes_the_switch_and_the_new_scene_valid_and_counted():
    path = [(REST["left_hand"], REST["right_hand"])] * 5 + [(UP["left_hand"], UP["right_hand"])] * 36
    path += [(_button("door"), REST["right_hand"])] * 40
    node = FakeNode(inputs=[_effectors(i, l, r) for i, (l, r) in enumerate(path)])
    service.run(node, ServiceContext.for_test(options={"scene": "tour", "clock": "seq"}, defaults=service.OPTIONS))
    types = [m.body["type"] for m in node.on("events")]
    assert types == ["selector_open", "selector_press", "selector_close", "scene_switch"], types
    switch = node.on("events")[-1]
    scenes = node.on("scene")
    assert scenes[0].body["name"] == "tea" and scenes[-1].body["name"] == "door"
    assert next(s for s in scenes if s.body["name"] == "door").seq == switch.seq   # at once
    assert node.status.counters["scene_switches"] == 1
    for msg in node.published:
        assert validate_message(_wire(msg)) == [], (msg.topic, validate_message(_wire(msg))[:2])


def _wire(msg):
    import msgpack

    return msgpack.unpackb(bytes(memoryview(encode(msg)[1])), raw=False)


def test_tours_start_in_their_first_scene_and_a_bad_selector_file_names_the_field(tmp_path):
    assert start_scene("tour") == "tea" and start_scene("door") == "door"
    doc = yaml.safe_load(selector_path().read_text())
    bad = copy.deepcopy(doc)
    bad["press"]["dwell_s"] = -1
    (tmp_path / "a.yaml").write_text(yaml.safe_dump(bad))
    with pytest.raises(ConfigError, match=r"a.yaml: bad selector file: press/dwell_s"):
        load_selector(tmp_path / "a.yaml")
    bad = copy.deepcopy(doc)
    bad["scenes"].append("kitchen")
    (tmp_path / "b.yaml").write_text(yaml.safe_dump(bad))
    with pytest.raises(ConfigError, match=r"kitchen have no file in config/scenes/"):
        load_selector(tmp_path / "b.yaml")
