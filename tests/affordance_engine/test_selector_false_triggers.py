"""False triggers: the selector never opens (let alone switches) over the four scenes' scripts nor the
captured CMU clip, played by the studio's performer (its measured points, with 5 mm of seeded noise);
and the studio's tour switches tea -> door -> handshake -> turntable by the gesture alone, each scene's
own events happening after its switch.  The whole pipeline's version: test_tour_pipeline.py."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kagami.affordance_engine.scene_file import load_scene_file
from kagami.affordance_engine.selector import load_selector
from kagami.affordance_engine.switching import SceneSwitcher
from kagami.runtime.cameras import CameraRig
from kagami.runtime.paths import config_dir
from kagami.studio.studio import Studio
from kagami.studio.tour import tour_plan

CLIPS = Path(__file__).resolve().parents[1] / "mocap" / "clips"
CMU = f"{CLIPS / 'cmu_playground.asf'}:{CLIPS / 'cmu_playground_excerpt.amc'}"
SPEC = load_selector()
FPS = 30.0


def _play(studio: Studio, start: str, noise_m: float = 0.005, seed: int = 0, passes: int = 1):
    """Feed the performer's face, hands and panel to a SceneSwitcher: (events, closest summon margin
    in metres: the most the lower hand ever rose above the face, minus the threshold)."""
    rng = np.random.default_rng(seed)
    sw = SceneSwitcher(load_scene_file(start), SPEC)
    events, closest = [], -np.inf
    for i in range(studio.n_frames * passes):
        t = i / FPS
        pose = studio._placed(studio.performer.pose_at(studio.t_of(i)), studio.t_of(i))
        pts = {k: {"position": (pose.points[k] + rng.normal(0, noise_m, 3)).tolist()}
               for k in ("face", "left_hand", "right_hand")}
        panel = None if pose.panel is None else {"position": pose.panel["position"].tolist(),
                                                 "angle_deg": float(pose.panel["angle_deg"])}
        step = sw.step({"points": pts, "panel": panel}, t, i)
        events += [(sw.name, e) for e in step.events]
        lower = min(pose.points["left_hand"][2], pose.points["right_hand"][2]) - pose.points["face"][2]
        closest = max(closest, lower - SPEC.above_face_m)
    return events, closest


@pytest.fixture(scope="module")
def rig():
    return CameraRig.load(config_dir() / "cameras" / "studio.yaml")


@pytest.mark.parametrize("scene", ["tea", "door", "handshake", "turntable"])
def test_the_selector_never_opens_during_a_scenes_own_script(rig, scene):
    events, closest = _play(Studio(rig, scene, noise=False), scene)
    fired = [e["type"] for _, e in events if e["type"].startswith(("selector", "scene_switch"))]
    assert fired == [], fired
    assert closest < -0.25, closest        # the lower hand stays > 25 cm short of the summon height
    assert any(e["scene"] == scene for _, e in events)   # the scene itself did happen


def test_the_selector_never_opens_on_captured_motion(rig):
    studio = Studio(rig, "tea", noise=False, motion=CMU)
    events, closest = _play(studio, "tea", passes=3)
    assert [e["type"] for _, e in events if e["type"].startswith(("selector", "scene_switch"))] == []
    assert closest < -0.25, closest


def test_the_tour_switches_every_scene_by_gesture_and_each_scene_then_happens(rig):
    _, segments = tour_plan("tour")
    events, _ = _play(Studio(rig, "tour", noise=False), "tea")
    switches = [(e["detail"]["from"], e["detail"]["to"], e["hand"]) for _, e in events if e["type"] == "scene_switch"]
    gestures = [s for s in segments if s.kind == "gesture"]
    assert switches == [("tea", "door", gestures[0].hand), ("door", "handshake", gestures[1].hand),
                        ("handshake", "turntable", gestures[2].hand)]
    opens = [e["t_s"] for _, e in events if e["type"] == "selector_open"]
    assert len(opens) == 3 and all(any(g.start_s < t < g.end_s for g in gestures) for t in opens), opens
    own = {}
    for scene, e in events:
        if not e["type"].startswith(("selector", "scene_switch")):
            own.setdefault(scene, []).append(f"{e['type']}({e['object']})")
    assert own["tea"] == ["grasp(teapot)", "pour_start(teapot)", "pour_stop(teapot)", "release(teapot)",
                          "grasp(cup)", "drink(cup)", "release(cup)"], own
    assert own["door"][:3] == ["door_engage(door)", "door_open(door)", "door_release(door)"], own
    assert "grasp(parcel)" in own["door"]
    assert own["handshake"] == ["handshake_start(robot)", "handshake_end(robot)"], own
    assert own["turntable"] == ["turntable_engage(turntable)"], own
