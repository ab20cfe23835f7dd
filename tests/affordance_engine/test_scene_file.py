"""Scene files: the four scenes load, the studio reads the same objects, bad files are refused
naming the file, the object and the field."""
from __future__ import annotations

import copy

import pytest
import yaml

from kagami.affordance_engine.engine import Engine
from kagami.affordance_engine.scene_file import available_scenes, load_scene_file, parse_scene
from kagami.runtime.errors import ConfigError
from kagami.studio.script import Script


def test_the_four_scenes_load_and_the_studio_scripts_against_the_same_objects():
    assert {"tea", "door", "handshake", "turntable"} <= set(available_scenes())
    for name in ("tea", "door", "handshake", "turntable"):
        scene = load_scene_file(name)
        engine = Engine(scene)
        assert set(engine.state.objects) == set(scene.objects)
        script = Script.load(name)
        for oid, obj in scene.objects.items():       # one definition: the studio's objects are the scene's
            assert script.objects[oid]["position"] == list(obj["position"])
    door = Script.load("door").objects["door"]
    hinged = load_scene_file("door").objects["door"]["affordances"]["hinged"]
    assert door["knob_radius"] == hinged["knob_radius"] and door["hinge"] == [0.45, -0.52, 0.93]


def test_a_new_scene_from_existing_types_needs_no_code(tmp_path):
    doc = yaml.safe_load(open(load_scene_file("tea").source))
    doc["name"] = "two_cups"
    doc["objects"]["mug"] = copy.deepcopy(doc["objects"]["cup"])
    doc["objects"]["mug"]["position"] = [0.10, -0.45, 0.72]
    doc["objects"]["teapot"]["affordances"]["pourable"]["into"] = ["cup", "mug"]
    path = tmp_path / "two_cups.yaml"
    path.write_text(yaml.safe_dump(doc))
    engine = Engine(load_scene_file(str(path)))
    assert engine.state.objects["mug"].values["fill"] == 0.0


def _doc():
    return yaml.safe_load(open(load_scene_file("tea").source))


@pytest.mark.parametrize("edit, match", [
    (lambda d: d["objects"]["teapot"]["affordances"]["graspable"].update(reach_radius=-1),
     r"object 'teapot', field affordances.graspable.reach_radius"),
    (lambda d: d["objects"]["cup"]["affordances"]["graspable"].update(reach_raduis=0.05),
     r"object 'cup', field affordances.graspable: .*reach_raduis"),
    (lambda d: d["objects"]["cup"].update(position=[0, 1]), r"object 'cup', field position"),
    (lambda d: d["objects"]["cup"]["affordances"].update(levitating={}),
     r"object 'cup', field affordances.*levitating"),
    (lambda d: d["objects"]["teapot"]["affordances"]["pourable"].update(into=["mug"]),
     r"object 'teapot', field affordances.pourable.into: 'mug' is not an object"),
    (lambda d: d["objects"]["teapot"]["affordances"]["pourable"].update(into=["shelf"]),
     r"'shelf' has no fillable"),
    (lambda d: d["objects"]["cup"]["affordances"]["graspable"].update(
        requires={"object": "door", "value": "angle_deg", "min": 60}), r"requires.object: 'door' is not an object"),
    (lambda d: d["objects"]["cup"]["affordances"]["graspable"].update(
        requires={"object": "teapot", "value": "angle_deg", "min": 60}), r"'teapot' has no value 'angle_deg'"),
    (lambda d: d["objects"]["cup"]["parts"].append(dict(d["objects"]["cup"]["parts"][0])),
     r"object 'cup', field parts: two parts are named 'wall'"),
    (lambda d: d["studio"]["keys"][2].update(right={"from": "moon", "at": [0, 0, 0]}), r"studio.keys\[2\].right.from"),
    (lambda d: d.pop("studio"), r"studio"),
])
def test_a_bad_scene_file_is_refused_naming_the_file_the_object_and_the_field(edit, match):
    doc = _doc()
    edit(doc)
    with pytest.raises(ConfigError, match=match) as err:
        parse_scene(doc, "config/scenes/broken.yaml")
    assert "config/scenes/broken.yaml" in str(err.value)


def test_bad_hinges_and_offers_are_refused():
    doc = yaml.safe_load(open(load_scene_file("door").source))
    doc["objects"]["door"]["affordances"]["hinged"]["opens_toward"] = [0.0, 0.7, 0.7]
    with pytest.raises(ConfigError, match="object 'door', field affordances.hinged: closed_dir and opens_toward"):
        parse_scene(doc, "door.yaml")
    doc = yaml.safe_load(open(load_scene_file("handshake").source))
    doc["objects"]["robot"]["affordances"]["handshake_agent"]["offer"] = "nowhere"
    with pytest.raises(ConfigError, match="offer: 'nowhere' is not a place"):
        parse_scene(doc, "handshake.yaml")


def test_missing_and_unreadable_files_are_named(tmp_path):
    with pytest.raises(ConfigError, match="no scene file for 'karaoke'.*tea"):
        load_scene_file("karaoke")
    bad = tmp_path / "bad.yaml"
    bad.write_text("objects: [unclosed")
    with pytest.raises(ConfigError, match="bad.yaml, line 1 column 19: the scene file is not valid YAML"):
        load_scene_file(str(bad))
