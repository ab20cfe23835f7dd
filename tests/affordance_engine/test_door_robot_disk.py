"""Hinged door (paper eq. 3), handshake agent, turntable: driven by scripted hands and panel."""
from __future__ import annotations

import numpy as np
import pytest

from aff_helpers import Driver, engine

from kagami.affordance_engine.hinged import Hinged


def _door(d: Driver) -> Hinged:
    return d.eng.state.affordance("door", "hinged")


def test_the_nearest_knob_angle_is_the_argmin_over_the_range():
    door = _door(Driver(engine("door")))
    grid = np.linspace(door.lo, door.hi, 9001)
    arc = np.stack([door.grip_point(g) for g in grid])
    rng = np.random.default_rng(1)
    for _ in range(300):
        hand = door.hinge + rng.uniform([-0.5, -0.5, -0.2], [0.5, 0.5, 0.2])
        q = door.nearest_angle(hand)
        best = np.linalg.norm(arc - hand, axis=1).min()
        assert np.linalg.norm(door.grip_point(q) - hand) <= best + 1e-6
        assert door.lo <= q <= door.hi


def test_the_avatars_hand_stays_on_the_knobs_arc_past_the_doors_stop():
    d = Driver(engine("door"), noise_m=0.003)
    door = _door(d)
    d.move("left_hand", door.grip_point(0.0), 1.0)
    for _ in range(15):
        step = d.tick()
        if d.types():                                    # from the engaging tick on: on the knob
            angle = step.scene["objects"]["door"]["values"]["angle_deg"]
            assert np.allclose(step.targets["points"]["left_hand"]["position"], door.grip_point(angle))
    assert d.types() == [("door_engage", "door")]
    # the user's hand sweeps along the arc to 105 degrees: 15 past the stop at 90 (6.6 cm)
    off = []
    for q in np.linspace(0, 105, 90):
        d.hands["left_hand"] = door.grip_point(q)
        step = d.tick()
        target = np.asarray(step.targets["points"]["left_hand"]["position"])
        angle = step.scene["objects"]["door"]["values"]["angle_deg"]
        assert 0.0 <= angle <= 90.0
        assert step.targets["points"]["left_hand"]["constrained"] and step.targets["postures"]["left_hand"] == "grasp"
        off.append(np.linalg.norm(target - door.grip_point(angle)))
    assert max(off) < 1e-9 and angle == 90.0
    assert ("door_open", "door") in d.types()
    # the hand leaves: released, the door stays open
    d.move("left_hand", [0.30, -0.60, 0.84], 1.0)
    assert d.types()[-1] == ("door_release", "door") and _door(d).obj.values["angle_deg"] > 85
    assert d.steps[-1].targets["points"]["left_hand"]["constrained"] is False


def test_the_parcel_can_only_be_taken_once_the_door_is_open():
    d = Driver(engine("door"))
    d.move("left_hand", [0.30, -0.60, 0.84], 1.0)      # through the closed door
    d.hold(1.0)
    assert d.types() == []
    d.eng.state.affordance("door", "hinged").set_angle(80.0)
    d.hold(0.5)
    assert d.types() == [("door_open", "door"), ("grasp", "parcel")]


def test_a_lost_hand_keeps_the_door_then_lets_go():
    d = Driver(engine("door"))
    door = _door(d)
    d.move("left_hand", door.grip_point(0.0), 1.0)
    d.hold(0.5)
    for q in np.linspace(0, 40, 30):
        d.hands["left_hand"] = door.grip_point(q)
        d.tick()
    step = d.hold(0.5, lost=("left_hand",))               # under lost_s (1 s): still engaged, on the knob
    assert step.scene["objects"]["door"]["state"] == "engaged"
    assert np.allclose(step.targets["points"]["left_hand"]["position"], door.grip_point(40.0))
    d.hold(1.0, lost=("left_hand",))
    assert d.events[-1]["type"] == "door_release" and d.events[-1]["detail"]["reason"] == "hand_lost"


def test_the_robot_reaches_shakes_and_retreats():
    d = Driver(engine("handshake"), noise_m=0.002)
    robot = d.eng.state.objects["robot"]
    agent = d.eng.state.affordance("robot", "handshake_agent")
    meet = np.array([-0.12, -0.58, 0.98])
    d.move("right_hand", meet, 1.5)
    states, gaps = [], []
    for k in range(60):                                   # shake: 7 cm up and down
        d.hands["right_hand"] = meet + [0, 0, 0.035 * np.sin(2 * np.pi * k / 20)]
        step = d.tick()
        states.append(robot.state)
        if robot.state == "shake":
            hand = next(p for p in step.scene["objects"]["robot"]["parts"] if p["name"] == "hand")
            gaps.append(np.linalg.norm(np.subtract(hand["position"], d.hands["right_hand"])))
            assert step.targets["postures"]["right_hand"] == "handshake"
    assert ("handshake_start", "robot") in d.types() and max(gaps) < 0.01
    d.move("right_hand", [-0.20, -0.40, 0.765], 1.5)
    assert d.types()[-1] == ("handshake_end", "robot") and d.events[-1]["detail"]["shakes"] >= 4
    d.hold(3.0)
    assert robot.state == "rest" and np.linalg.norm(agent.hand - agent.rest) < 1e-6
    # reach speed: never faster than reach_speed / retreat_speed
    hands = [np.asarray(next(p for p in s.scene["objects"]["robot"]["parts"] if p["name"] == "hand")["position"])
             for s in d.steps]
    speeds = [np.linalg.norm(b - a) * 30 for a, b, s in zip(hands, hands[1:], d.steps[1:])
              if s.scene["objects"]["robot"]["state"] in ("reach", "retreat")]
    assert max(speeds) <= 0.35 + 1e-6
    # the links keep their lengths
    upper = next(p for p in d.steps[-1].scene["objects"]["robot"]["parts"] if p["name"] == "upper_arm")
    assert upper["size"][2] == pytest.approx(0.24, abs=1e-6)


def test_the_robot_does_not_offer_to_a_hand_far_away():
    d = Driver(engine("handshake"))
    d.move("right_hand", [-0.10, -0.31, 0.90], 1.0)
    d.hold(2.0)
    assert d.eng.state.objects["robot"].state == "rest" and d.types() == []


def test_the_disk_follows_the_panel_from_its_start_offset_and_holds_when_it_is_lost():
    d = Driver(engine("turntable"))
    disk = d.eng.state.objects["turntable"]
    d.panel = {"position": [0.0, -0.40, 0.93], "angle_deg": 25.0}
    d.tick()
    assert disk.values["angle_deg"] == 0.0                 # the offset at start
    for a in np.linspace(25, 25 + 400, 200):               # more than a full turn, through +-180
        d.panel["angle_deg"] = (a + 180) % 360 - 180
        d.tick()
    assert disk.values["angle_deg"] == pytest.approx(400.0, abs=1e-6)
    d.panel = None
    d.hold(1.0)
    assert disk.values["angle_deg"] == pytest.approx(400.0) and disk.state == "idle"
    assert [t for t, _ in d.types()] == ["turntable_engage", "turntable_release"]


def test_an_unseen_hand_stays_clasped_in_the_robots_while_shaking():
    d = Driver(engine("handshake"))
    d.move("right_hand", [-0.12, -0.58, 0.98], 1.5)
    d.hold(0.5)
    robot = d.eng.state.objects["robot"]
    assert robot.state == "shake"
    step = d.hold(0.5, lost=("right_hand",))
    agent = d.eng.state.affordance("robot", "handshake_agent")
    assert step.targets["points"]["right_hand"]["constrained"]
    np.testing.assert_allclose(step.targets["points"]["right_hand"]["position"], agent.hand)
    d.hold(1.0, lost=("right_hand",))
    assert robot.state == "retreat" and d.events[-1]["detail"]["reason"] == "hand_lost"
