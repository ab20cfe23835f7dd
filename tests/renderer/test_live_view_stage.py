"""The live view's stage (the live-view service without sockets): the room is the renderer's `view`
passed on as it came, each camera's picture carries its tick's overlays (bare with the tracker
down), bad input is counted, and the status panel says what is missing."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from kagami.renderer import live_service
from kagami.renderer.hub import LiveHub
from kagami.renderer.live import LiveView
from kagami.renderer.options import LiveOptions
from kagami.runtime.cameras import CameraRig
from kagami.runtime.errors import ConfigError
from kagami.runtime.messages import EncodedImage, decode, encode
from kagami.runtime.paths import config_dir
from kagami.runtime.testing import make_message

RIG = CameraRig.load(config_dir() / "cameras" / "studio.yaml")
W, H = RIG["cam0"].image_size


def stage(hub, **kw):
    return LiveView(LiveOptions(), RIG, hub, kw.pop("report", lambda *a: None), lambda *a: None, **kw)


def blobs(cam, seq):
    return make_message(f"blobs/{cam}", "blobs", {
        "camera": cam, "image_size": [W, H], "missing": ["right_hand"], "candidates": 2, "skin_model": "final",
        "processing_ms": 1.0, "blobs": {
            "face": {"centroid": [300.0, 120.0], "area": 800, "bbox": [280, 100, 40, 40], "orientation_rad": 0.0,
                     "confidence": 0.9, "track_id": 1, "merged_with": [], "source": "blob"},
            "left_hand": {"centroid": [500.0, 300.0], "area": 400, "bbox": [480, 280, 40, 40],
                          "orientation_rad": 0.0, "confidence": 0.8, "track_id": 2, "merged_with": [],
                          "source": "blob"},
            "right_hand": None}}, seq=seq)


def frame(cam, seq, value=60):
    return make_message(f"frames/{cam}", "frame", {"camera": cam, "image": np.full((H, W, 3), value, np.uint8),
                                                   "frame_index": seq}, seq=seq)


def view(seq, note="", value=120):
    picture = np.full((48, 64, 3), value, np.uint8)
    jpeg = cv2.imencode(".jpg", picture)[1].tobytes()
    body = {"image": EncodedImage(jpeg, picture.shape), "viewpoint": "view", "width": 64, "height": 48,
            "render_ms": 3.0, "skeleton_seq": seq, "scene_seq": -1, "avatar": True, "parts": 0, "note": note}
    return make_message("view", "view", body, seq=seq), jpeg


def test_the_room_is_the_renderers_jpeg_as_it_came_over_the_wire():
    hub = LiveHub()
    live = stage(hub)
    msg, jpeg = view(4)
    received = decode(encode(msg), keep_jpeg=True)      # what the service's node hands over
    assert isinstance(received.body["image"], EncodedImage) and live_service.KEEP_JPEG
    live.take(received)
    version, sent, meta = hub.image("room")
    assert sent == jpeg, "the bytes the renderer encoded, not decoded and encoded again"
    assert meta["seq"] == 4 and meta["stamp_ns"] == msg.stamp_ns and meta["render_ms"] == 3.0
    with pytest.raises(Exception, match="jpeg must be"):
        wire = encode(msg)
        wire[1] = wire[1].replace(b"\x93\x30\x40\x03", b"\x92\x30\x40")  # shape (48, 64): not a picture
        decode(wire, keep_jpeg=True)


def test_the_status_panel_says_what_is_missing():
    hub = LiveHub()
    live = stage(hub, expected=["capture", "renderer"], absent=["affordance-engine"])
    live.started -= 10.0                      # past the start-up grace
    live.take(frame("cam0", 0))
    live.take(blobs("cam0", 0))
    live.take(view(0, note="no skeleton: the room without the avatar")[0])
    live.on_status({"instance": "renderer", "state": "running", "rate_in_hz": 30.0})
    doc = live.status_doc()
    missing = " | ".join(doc["missing"])
    assert "camera cam1: no image yet" in missing and "cam0" not in missing
    assert "capture: no heartbeat yet" in missing and "affordance-engine: not running" in missing
    assert "no scene" in missing and "no room picture" not in missing
    assert "no skeleton: the room without the avatar (is the pose synthesiser running?)" in missing
    assert [r["service"] for r in doc["services"]] == ["capture", "renderer"]
    assert doc["services"][1]["state"] == "running" and doc["services"][0]["state"] == "down"
    version, jpeg, meta = hub.image("camera/cam0")
    assert meta["blobs"] == 2 and meta["seq"] == 0
    picture = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
    assert picture.shape == (360, 480, 3), "scaled to camera_width"
    assert np.abs(picture.astype(int) - 60).max() > 80, "overlays drawn"


def test_with_the_renderer_down_it_is_said_and_the_cameras_still_shown():
    hub = LiveHub()
    live = stage(hub)
    live.started -= 10.0
    live.take(frame("cam0", 0))
    live.take(blobs("cam0", 0))
    assert "no room picture (is the renderer running?)" in live.status_doc()["missing"]
    assert hub.image("room") is None and hub.image("camera/cam0") is not None


def test_with_the_tracker_down_cameras_are_shown_bare_and_it_is_said():
    hub = LiveHub()
    live = stage(hub)
    live.started -= 10.0
    for seq in range(2):
        live.take(frame("cam0", seq, value=90))
        live.take(frame("cam1", seq, value=90))
    version, jpeg, meta = hub.image("camera/cam1")
    assert meta["note"] == "no tracker output" and meta["blobs"] == 0 and meta["seq"] == 1
    picture = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
    assert picture.shape == (360, 480, 3)
    missing = live.status_doc()["missing"]
    assert "camera cam0: no blobs (is the blob tracker running?)" in missing
    assert not any("no image" in m for m in missing)


def test_bad_input_is_reported_once_each_and_changes_nothing_shown():
    reports = []
    hub = LiveHub()
    live = stage(hub, report=lambda kind, text: reports.append(text))
    bad = [make_message("frames/cam7", "frame", {"camera": "cam7", "image": np.zeros((H, W, 3), np.uint8),
                                                 "frame_index": 0}, seq=1),
           make_message("frames/cam0", "frame", {"camera": "cam0", "image": np.zeros(5), "frame_index": 0}, seq=2),
           make_message("frames/cam0", "frame", {"camera": "cam1", "image": np.zeros((H, W, 3), np.uint8),
                                                 "frame_index": 0}, seq=2),
           make_message("frames/cam0", "frame", {"camera": "cam0", "image": np.zeros((48, 64, 3), np.uint8),
                                                 "frame_index": 0}, seq=2),
           make_message("blobs/cam0", "blobs", {"camera": "cam0", "blobs": [1, 2]}, seq=2),
           make_message("blobs/cam0", "blobs", {"camera": "cam0", "blobs": {"face": {"centroid": "middle"}}}, seq=2),
           make_message("markers/cam0", "markers", {"camera": "cam0", "markers": "none"}, seq=2),
           make_message("markers/cam1", "markers", {"camera": "cam1", "markers": [{"id": 3, "corners": [[0, 0]]}]},
                        seq=2),
           make_message("view", "view", {"image": "not a picture"}, seq=3),
           make_message("scene", "scene", {"name": "tea", "objects": {"cup": "a cup"}}, seq=3)]
    for msg in bad:
        live.take(msg)
    assert len(reports) == len(bad), reports
    assert "cam7" in reports[0] and "uint8" in reports[1] and "body says camera 'cam1'" in reports[2]
    assert "calibration says 640x480" in reports[3] and "JPEG" in reports[8] and "'cup'" in reports[9]
    assert hub.versions() == {}, "nothing shown from bad input"


def test_bad_options_are_refused_with_the_fix():
    with pytest.raises(ConfigError, match="web_port"):
        LiveOptions(web_port=70000)
    with pytest.raises(ConfigError, match="jpeg_quality"):
        LiveOptions(jpeg_quality=0)
