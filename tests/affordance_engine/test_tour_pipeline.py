"""The issue's "Done when": the whole pipeline as real processes (studio -> tracker -> triangulator ->
affordance engine -> pose synthesiser -> renderer) plays the studio's quick tour at `--rate max` on a
private copy of the graph: tea -> door -> handshake -> turntable switched by the gesture alone, the
switch events as planned, each scene's own events after its switch, the object held at the first
switch let go, and every new scene on screen (a `view` drawn from it)."""
from __future__ import annotations

import pytest

from kagami.affordance_engine.tour_bench import analyse, run_tour
from kagami.runtime.schemas import validate_message
from kagami.studio.tour import tour_plan

pytestmark = [pytest.mark.slow, pytest.mark.timeout(900)]


def test_the_studio_tours_every_scene_by_gesture_through_the_whole_pipeline(tmp_path):
    rows = run_tour("quick", offset=1700, folder=tmp_path, timeout_s=840,
                    extra=("--set", "renderer.width=160", "--set", "renderer.height=120"))
    events = [r for r in rows if r["topic"] == "events"]
    for r in events:          # what travelled matches schemas/event.schema.json
        wire = {"schema": {"name": r["schema"], "version": r["version"]}, "seq": r["seq"],
                "stamp_ns": r["stamp_ns"], "trace": r["trace"], **r["body"]}
        assert validate_message(wire) == [], validate_message(wire)[:3]
    fig = analyse(rows)
    hands = [s.hand for s in tour_plan("quick")[1] if s.kind == "gesture"]
    assert [(s["from"], s["to"], s["hand"]) for s in fig["switches"]] == [
        ("tea", "door", hands[0]), ("door", "handshake", hands[1]), ("handshake", "turntable", hands[2])], fig
    assert fig["selector_opens"] == 3, fig
    own = fig["events"]
    assert own["tea"][0] == "grasp(teapot)", own
    assert own["door"][:2] == ["door_engage(door)", "door_open(door)"], own
    assert own["handshake"][0] == "handshake_start(robot)", own
    assert own["turntable"][0] == "turntable_engage(turntable)", own
    released = [r["body"] for r in events if r["body"]["type"] == "release"
                and r["body"]["detail"].get("reason") == "scene_switch"]
    assert [(b["object"], b["scene"]) for b in released] == [("teapot", "tea")], released
    for s in fig["switches"]:          # the new scene reached the screen
        assert s["decision_to_screen_ms"] is not None and s["decision_to_screen_ms"] > 0, s
        assert 1.5 < s["gesture_to_decision_s"] < 5.0, s
