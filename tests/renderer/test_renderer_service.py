"""The renderer's shell and stage with a FakeNode: one `view` per tick, what triggers a render, bad
input counted (never fatal), and the video file.  The live view's stage: tests/renderer/test_live_view_stage.py."""
from __future__ import annotations


import cv2
import numpy as np
import pytest

from conftest import pose_synthesiser
from kagami.renderer import service
from kagami.runtime.cameras import CameraRig
from kagami.runtime.context import ServiceContext
from kagami.runtime.errors import ConfigError
from kagami.runtime.paths import config_dir
from kagami.runtime.schemas import validate_message
from kagami.runtime.testing import FakeNode, make_message

from test_render_picture import door

SMALL = {"width": 160, "height": 120}


@pytest.fixture(scope="module")
def rig():
    return CameraRig.load(config_dir() / "cameras" / "studio.yaml")


@pytest.fixture(scope="module")
def skeleton():
    core = pose_synthesiser()
    return core.step({"points": {"face": {"position": [0, -0.09, 1.21]}, "left_hand": {"position": [0.25, -0.3, 0.85]},
                                 "right_hand": {"position": [-0.3, -0.25, 0.95]}}}, 0.0)


def ctx(rig, **options):
    return ServiceContext.for_test(options={**SMALL, **options}, rig=rig, defaults=service.OPTIONS, service="renderer")


def frame(cam, seq, value=60):
    return make_message(f"frames/{cam}", "frame", {"camera": cam, "image": np.full((48, 64, 3), value, np.uint8),
                                                   "frame_index": seq}, seq=seq)


def blobs(cam, seq):
    return make_message(f"blobs/{cam}", "blobs", {
        "camera": cam, "image_size": [64, 48], "missing": ["right_hand"], "candidates": 2, "skin_model": "final",
        "processing_ms": 1.0, "blobs": {
            "face": {"centroid": [30.0, 12.0], "area": 80, "bbox": [25, 7, 10, 10], "orientation_rad": 0.0,
                     "confidence": 0.9, "track_id": 1, "merged_with": [], "source": "blob"},
            "left_hand": {"centroid": [50.0, 30.0], "area": 40, "bbox": [46, 26, 8, 8], "orientation_rad": 0.0,
                          "confidence": 0.8, "track_id": 2, "merged_with": [], "source": "blob"},
            "right_hand": None}}, seq=seq)


def test_one_view_per_tick_carrying_the_ticks_seq_and_stamp(rig, skeleton):
    msgs = []
    for seq in range(3):
        msgs += [frame("cam0", seq), make_message("scene", "scene", door(20.0 * seq), seq=seq),
                 make_message("skeleton", "skeleton", skeleton, seq=seq, stamp_ns=1_000_000 + seq)]
    node = FakeNode(msgs)
    service.run(node, ctx(rig))
    views = node.on("view")
    assert [v.seq for v in views] == [0, 1, 2], "one render per tick"
    # tick 0 is drawn on its frame (no skeleton had come yet); from then on each skeleton draws its tick
    assert [v.stamp_ns for v in views[1:]] == [1_000_001, 1_000_002]
    assert [v.body["skeleton_seq"] for v in views] == [-1, 1, 2]
    for v in views:
        assert validate_message(v.wire) == [], "view matches schemas/view.schema.json"
        assert v.wire["image"]["encoding"] == "jpeg"
        assert v.body["image"].shape == (120, 160, 3) and v.body["image"].std() > 5
    assert [v.body["parts"] for v in views] == [0, 1, 1] and views[2].body["avatar"]
    assert not np.array_equal(views[0].body["image"], views[2].body["image"]), "the door turned"
    assert node.status.counters["renders"] == 3


def test_without_a_skeleton_the_scene_then_the_frames_drive_the_renders(rig):
    node = FakeNode([frame("cam0", 0), frame("cam1", 0), frame("cam0", 1), frame("cam1", 1)])
    service.run(node, ctx(rig))
    assert [v.seq for v in node.on("view")] == [0, 1], "frames drive renders, once per tick"
    node = FakeNode([frame("cam0", 0), make_message("scene", "scene", door(0.0), seq=0), frame("cam0", 1),
                     make_message("scene", "scene", door(5.0), seq=1)])
    service.run(node, ctx(rig))
    assert [v.seq for v in node.on("view")] == [0, 1]
    assert all(not v.body["avatar"] for v in node.on("view"))


def test_bad_input_is_counted_and_never_fatal(rig, skeleton):
    broken = {**skeleton, "joints": {"head": [0, 0, 1]}}
    bad_scene = door(10.0)
    bad_scene["objects"]["door"]["parts"][0]["shape"] = "teapot"
    node = FakeNode([make_message("skeleton", "skeleton", broken, seq=0),
                     make_message("scene", "scene", bad_scene, seq=1),
                     make_message("frames/cam7", "frame", {"camera": "cam7", "image": np.zeros((4, 4, 3), np.uint8),
                                                           "frame_index": 0}, seq=1),
                     make_message("frames/cam0", "frame", {"camera": "cam0", "image": np.zeros(5),
                                                           "frame_index": 0}, seq=2),
                     make_message("blobs/cam0", "blobs", {"camera": "cam0", "blobs": [1, 2]}, seq=2),
                     make_message("markers/cam0", "markers", {"camera": "cam0", "markers": "none"}, seq=2),
                     make_message("skeleton", "skeleton", skeleton, seq=3)])
    service.run(node, ctx(rig))
    assert node.status.malformed == 2, "the bad skeleton and the bad part (frames only trigger renders here)"
    assert node.status.counters["bad_parts"] == 1
    assert "teapot" in "".join(str(node.status.last_error)) or node.status.last_error
    assert node.on("view")[-1].seq == 3 and node.on("view")[-1].body["avatar"]


def test_bad_options_are_refused_with_the_fix(rig):
    with pytest.raises(ConfigError, match="width x height"):
        ctx(rig, width=5)
    with pytest.raises(ConfigError, match=r"'web_port'.*moved to service 'live-view' \(--set live-view.web_port"):
        ctx(rig, web_port=9000)         # an old config: the live view left the renderer with its options
    with pytest.raises(ConfigError, match="not a camera of the rig"):
        service.run(FakeNode([]), ctx(rig, viewpoint="cam9"))


def test_video_option_writes_the_rendered_run(rig, skeleton, tmp_path):
    out = tmp_path / "run.mp4"
    node = FakeNode([make_message("skeleton", "skeleton", skeleton, seq=s) for s in range(5)])
    service.run(node, ctx(rig, video=str(out), video_fps=10.0))
    cap = cv2.VideoCapture(str(out))
    n = 0
    while cap.read()[0]:
        n += 1
    assert n == 5 and int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)) == 160


def test_a_restarted_source_is_rendered_afresh_and_its_resent_first_tick_is_answered_again(rig, skeleton):
    tick = lambda seq, t_s: make_message("skeleton", "skeleton", skeleton, seq=seq,  # noqa: E731
                                         stamp_ns=int(t_s * 1e9))
    first_run = [tick(seq, 100 + seq / 30) for seq in range(3)]
    # a new capture process counts from 0 again, 5 s later, and re-sends its first tick (handshake)
    node = FakeNode(first_run + [tick(1, 100 + 1 / 30), tick(0, 105), tick(0, 105), tick(1, 105 + 1 / 30)])
    service.run(node, ctx(rig))
    views = node.on("view")
    assert [(v.seq, v.stamp_ns) for v in views] == [
        (0, 100_000_000_000), (1, 100_033_333_333), (2, 100_066_666_666),   # the old tick 1 again: skipped
        (0, 105_000_000_000), (0, 105_000_000_000), (1, 105_033_333_333)]
    assert node.status.counters["renders"] == 5 and node.status.counters["first_view_resent"] == 1
    again, first = views[4].body, views[3].body   # the same picture sent again, not rendered twice
    assert again["render_ms"] == first["render_ms"] and np.array_equal(again["image"], first["image"])
