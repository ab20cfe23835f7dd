"""The scene selector in the renderer and the live view: the shelf's buttons and the growing dwell
ring are drawn from the `scene` parts alone, and the status panel says what the selector is doing
(a bar filling as the switch comes)."""
from __future__ import annotations

import numpy as np
import pytest

from kagami.affordance_engine.scene_file import load_scene_file
from kagami.affordance_engine.selector import load_selector
from kagami.affordance_engine.switching import SceneSwitcher
from kagami.renderer import service
from kagami.renderer.hub import LiveHub
from kagami.renderer.live import LiveView
from kagami.renderer.options import LiveOptions
from kagami.renderer.stage import RenderStage
from kagami.renderer.page import PAGE
from kagami.renderer.selector_view import selector_summary
from kagami.runtime import body
from kagami.runtime.cameras import CameraRig
from kagami.runtime.paths import config_dir
from kagami.runtime.testing import make_message

FACE = np.array([0.0, -0.20, 1.20])
REST = {"left_hand": [0.20, -0.40, 0.765], "right_hand": [-0.20, -0.40, 0.765]}
UP = {"left_hand": FACE + [0.20, -0.05, 0.13], "right_hand": FACE + [-0.20, -0.05, 0.13]}


def _scenes() -> dict:
    """Scene bodies of the tea scene at: rest, summoning, open, pressing the door button half-way."""
    spec = load_selector()
    sw = SceneSwitcher(load_scene_file("tea"), spec)
    door = FACE + spec.button_offsets()["door"]
    plan = [("rest", REST)] * 5 + [("summoning", UP)] * 15 + [("open", UP)] * 25 \
        + [("pressing", {"left_hand": door, "right_hand": REST["right_hand"]})] * 15
    out = {}
    for i, (name, hands) in enumerate(plan):
        pts = {"face": {"position": FACE.tolist()}, **{h: {"position": list(map(float, p))} for h, p in hands.items()}}
        out[name] = sw.step({"points": pts, "panel": None}, i / 30, i).scene
    return out


@pytest.fixture(scope="module")
def scenes():
    return _scenes()


def test_the_summary_says_what_the_selector_does_and_how_far_the_switch_is(scenes):
    assert selector_summary(scenes["rest"])["state"] == "hidden"
    assert "raise both hands" in selector_summary(scenes["rest"])["text"]
    summoning = selector_summary(scenes["summoning"])
    assert summoning["state"] == "summoning" and 0.3 < summoning["summon_progress"] < 1.0
    opened = selector_summary(scenes["open"])
    assert opened["buttons"] == ["tea", "door", "handshake", "turntable"] and "choose a scene" in opened["text"]
    pressing = selector_summary(scenes["pressing"])
    assert pressing["choice"] == "door" and 0.3 < pressing["progress"] < 1.0
    assert pressing["text"].startswith("switching to door")
    assert selector_summary({"name": "x", "objects": {"selector": {"kind": "selector", "values": "bad"}}})["state"] \
        == "hidden"
    assert selector_summary({"objects": {"selector": "nonsense"}}) is None and selector_summary(None) is None


def test_the_renderer_draws_the_shelf_and_ring_and_the_live_view_reports_the_selector(scenes):
    rig = CameraRig.load(config_dir() / "cameras" / "studio.yaml")
    stage = RenderStage(service.OPTIONS(width=320, height=240), rig, body.load(), lambda *a: None, lambda *a: None)
    live = LiveView(LiveOptions(), rig, LiveHub(), lambda *a: None, lambda *a: None)
    try:
        for seq, name in enumerate(["rest", "pressing"]):
            msg = make_message("scene", "scene", scenes[name], seq=seq)
            stage.take(msg)
            live.take(msg)
            if name == "rest":
                before = stage.room.render().astype(int)
                assert live.status_doc()["selector"]["state"] == "hidden"
        after = stage.room.render().astype(int)
        doc = live.status_doc()
        assert doc["selector"]["choice"] == "door" and doc["selector"]["state"] == "pressing"
        shown = {k.split("/", 1)[1] for k in stage.room.parts.shown if k.startswith("selector/")}
        assert shown == {"button:tea", "button:door", "button:handshake", "button:turntable", "ring:left_hand"}
        changed = np.abs(after - before).sum(axis=2) > 40
        assert changed.sum() > 300, changed.sum()       # the shelf is on screen
        ring_yellow = (after[:, :, 0] > 220) & (after[:, :, 1] > 215) & (after[:, :, 0] - after[:, :, 2] > 60)
        assert ring_yellow.sum() > 10, ring_yellow.sum()
    finally:
        stage.close()
    assert 'id="selector"' in PAGE and "K.selector" in PAGE
