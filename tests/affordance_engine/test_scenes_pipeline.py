"""The four scenes through the whole pipeline as real processes (studio -> tracker -> triangulator
-> affordance engine -> pose synthesiser), one pass of each script at `--rate max` on a private
copy of the graph (ports moved), tapped: the issue's "Done when" figures."""
from __future__ import annotations

import json

import pytest

from kagami.affordance_engine.bench import run_scene
from kagami.affordance_engine.figures import analyse, cross_events
from kagami.runtime.schemas import validate_message

pytestmark = [pytest.mark.slow, pytest.mark.timeout(400)]


def _run(scene: str, offset: int, tmp_path) -> tuple[dict, list]:
    rows = run_scene(scene, offset=offset, folder=tmp_path)
    raw = [json.loads(line) for line in (tmp_path / f"{scene}.jsonl").read_text().splitlines() if line.startswith("{")]
    checked = [r for r in raw if r["topic"] in ("events", "scene")][::10] + [r for r in raw if r["topic"] == "events"]
    for r in checked:      # what travelled matches schemas/scene.schema.json and event.schema.json
        wire = {"schema": {"name": r["schema"], "version": r["version"]}, "seq": r["seq"],
                "stamp_ns": r["stamp_ns"], "trace": r["trace"], **r["body"]}
        assert validate_message(wire) == [], (r["topic"], validate_message(wire)[:3])
    fig = analyse(scene, rows)
    # no other scene's objects would have fired on this script's hands (no false grasps)
    assert cross_events(scene, rows) == {k: [] for k in ("tea", "door", "handshake", "turntable") if k != scene}
    return fig, rows


def test_tea_grasp_pour_put_back_drink_in_order(tmp_path):
    fig, _ = _run("tea", 1300, tmp_path)
    assert fig["events"] == ["grasp(teapot)", "pour_start(teapot)", "pour_stop(teapot)", "release(teapot)",
                             "grasp(cup)", "drink(cup)", "release(cup)"], fig
    assert fig["fill_rose_then_fell"], fig
    assert max(fig["home_error_cm"].values()) <= 2.0 and fig["ended_idle"], fig


def test_door_hand_on_the_knobs_arc_angle_in_range_parcel_after_opening(tmp_path):
    fig, _ = _run("door", 1400, tmp_path)
    assert fig["events"][:3] == ["door_engage(door)", "door_open(door)", "door_release(door)"], fig
    assert fig["engaged_ticks"] > 150 and fig["hand_off_arc_mm_max"] <= 1.0, fig
    assert fig["in_range"] and fig["user_hand_max_deg"] > 95.0, fig          # the user's hand overshot the stop
    assert fig["parcel_taken_after_open"], fig


def test_handshake_robot_meets_the_hand_shakes_and_retreats(tmp_path):
    fig, _ = _run("handshake", 1500, tmp_path)
    assert fig["events"] == ["handshake_start(robot)", "handshake_end(robot)"], fig
    assert fig["shake_ticks"] > 30 and fig["gap_cm_max"] <= 3.0, fig
    assert fig["states"] == ["rest", "reach", "shake", "retreat", "rest"] and fig["shakes"] >= 3, fig


def test_turntable_disk_follows_the_panel(tmp_path):
    fig, _ = _run("turntable", 1600, tmp_path)
    assert fig["ticks"] > 600 and fig["error_deg_median"] <= 3.0, fig
    assert fig["events"] == ["turntable_engage(turntable)"], fig
