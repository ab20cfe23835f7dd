"""The triangulator shell under FakeNode: joined groups become schema-valid effectors messages."""
import numpy as np
import pytest

from kagami.runtime.context import ServiceContext
from kagami.runtime.errors import ConfigError
from kagami.runtime.schemas import validate_message
from kagami.runtime.testing import FakeNode, make_message
from kagami.triangulator import service
from kagami.triangulator.core import PARTS
from kagami.triangulator.panel import PanelModel
from kagami.runtime.paths import config_dir

from test_panel import panel_rotation

TRUTH = {"face": [0.0, -0.08, 1.21], "left_hand": [0.22, -0.35, 0.85], "right_hand": [-0.2, -0.3, 0.8]}


def blobs_msg(cam, seq, shift=(0.0, 0.0), drop=(), stamp_ns=None):
    body = {"camera": cam.name, "image_size": list(cam.image_size), "blobs": {}, "missing": [],
            "candidates": 3}
    for i, part in enumerate(PARTS):
        if part in drop:
            body["blobs"][part] = None
            body["missing"].append(part)
            continue
        u, v = cam.project(np.array([TRUTH[part]]))[0] + np.asarray(shift)
        body["blobs"][part] = {"centroid": [float(u), float(v)], "area": 900.0, "bbox": [0, 0, 30, 30],
                               "orientation_rad": 0.0, "confidence": 0.9, "track_id": i}
    return make_message(f"blobs/{cam.name}", "blobs", body, seq=seq,
                        stamp_ns=stamp_ns if stamp_ns is not None else 1_000_000_000 + seq * 33_000_000)


def markers_msg(cam, seq, R, p):
    model = PanelModel.load(config_dir() / "panel.yaml")
    markers = [{"id": mid, "corners": cam.project(c @ R.T + p).tolist()} for mid, c in model.corners.items()]
    return make_message(f"markers/{cam.name}", "markers", {"camera": cam.name, "markers": markers},
                        seq=seq, stamp_ns=1_000_000_000 + seq * 33_000_000)


def run(inputs, rig, **options):
    node = FakeNode(inputs=inputs, service="triangulator")
    ctx = ServiceContext.for_test(options=options, rig=rig, defaults=service.OPTIONS, service="triangulator")
    service.run(node, ctx)
    return node


def test_groups_become_effectors(rig2):
    cams = list(rig2)
    R, p = panel_rotation(30, 20), np.array([0.05, -0.45, 0.8])
    inputs = []
    for seq in range(3):
        inputs += [blobs_msg(cams[0], seq), markers_msg(cams[0], seq, R, p),
                   blobs_msg(cams[1], seq), markers_msg(cams[1], seq, R, p)]
    node = run(inputs, rig2)
    out = node.on("effectors")
    assert [m.seq for m in out] == [0, 1, 2]
    for m in out:
        assert validate_message(m.wire) == []
        assert m.stamp_ns == 1_000_000_000 + m.seq * 33_000_000
        for part in PARTS:
            pt = m.body["points"][part]
            assert np.linalg.norm(np.subtract(pt["position"], TRUTH[part])) < 1e-3
            assert pt["views"] == ["cam0", "cam1"] and 0.5 < pt["confidence"] <= 1
        assert m.body["panel"]["angle_deg"] == pytest.approx(30, abs=0.2)
        assert m.body["views_joined"] == ["cam0", "cam1"] and m.body["late_views"] == []


def test_wrong_camera_rejected_and_missing_point_is_null(rig4):
    cams = list(rig4)
    inputs = [blobs_msg(cams[0], 7), blobs_msg(cams[1], 7, drop=("face",)),
              blobs_msg(cams[2], 7, shift=(0, 40)), blobs_msg(cams[3], 7, drop=("face",))]
    node = run(inputs, rig4)
    (m,) = node.on("effectors")
    assert validate_message(m.wire) == []
    pts = m.body["points"]
    assert pts["left_hand"]["views"] == ["cam0", "cam1", "cam3"]
    assert np.linalg.norm(np.subtract(pts["left_hand"]["position"], TRUTH["left_hand"])) < 1e-3
    assert pts["face"] is None      # cam0 and the wrong cam2: two views that disagree
    assert m.body["panel"] is None
    assert node.status.counters["rejected_views"] >= 2


def test_malformed_input_is_counted_and_skipped(rig2):
    cams = list(rig2)
    bad_cam = blobs_msg(cams[0], 0)
    bad_cam.body["camera"] = "cam9"
    bad_centroid = blobs_msg(cams[1], 0)
    bad_centroid.body["blobs"]["face"]["centroid"] = ["x", 1]
    node = run([bad_cam, bad_centroid, blobs_msg(cams[0], 1), blobs_msg(cams[1], 1)], rig2)
    assert node.status.malformed == 2
    assert [m.seq for m in node.on("effectors")] == [1]


def test_a_late_view_leaves_at_the_deadline(rig2):
    cams = list(rig2)
    import time
    node = FakeNode(inputs=[blobs_msg(cams[0], 0)], service="triangulator")
    ctx = ServiceContext.for_test(options={"deadline_ms": 1.0}, rig=rig2, defaults=service.OPTIONS)
    # a timeout (None) after the deadline makes the shell emit the group with what arrived
    node.feed(None)
    orig = node.messages

    def slow_messages(timeout_s=None):
        for msg in orig(timeout_s):
            if msg is None:
                time.sleep(0.005)
            yield msg
    node.messages = slow_messages
    node.feed(blobs_msg(cams[1], 0))
    service.run(node, ctx)
    (m,) = node.on("effectors")
    assert m.body["views_joined"] == ["cam0"] and m.body["late_views"] == ["cam1"]
    assert all(p is None for p in m.body["points"].values())


def test_stamp_join_and_smoothing_options(rig2):
    cams = list(rig2)
    inputs = []
    for k in range(5):
        inputs += [blobs_msg(cams[0], k, stamp_ns=10**9 + k * 33 * 10**6),
                   blobs_msg(cams[1], 100 + k, stamp_ns=10**9 + k * 33 * 10**6 + 4 * 10**6)]
    node = run(inputs, rig2, join="stamp", smoothing={"min_cutoff": 2.0})
    out = node.on("effectors")
    assert len(out) == 5 and all(m.body["points"]["face"] is not None for m in out)


def test_bad_options_are_refused(rig2):
    with pytest.raises(ConfigError, match="smoothing"):
        run([], rig2, smoothing={"cutoff": 1})
    with pytest.raises(ConfigError, match="at least two cameras"):
        run([], None)
    with pytest.raises(ConfigError, match="join"):
        run([], rig2, join="nearest")
    with pytest.raises(ConfigError, match="robust.*face, hands"):
        run([], rig2, robust={"hand": 0.5})


def test_a_predicted_blob_only_fills_a_hand_where_it_meets_the_measured_ray(rig2):
    """The tracker reports a hidden hand's prediction at confidence 0.15: not a measurement, so it
    is never combined with measured blobs it does not meet; where it meets one (within
    ``guess_max_px``) it fills the hand, counted as ``points_from_guesses``."""
    cams = list(rig2)
    met, off = blobs_msg(cams[1], 0), blobs_msg(cams[1], 1)
    met.body["blobs"]["left_hand"]["confidence"] = 0.15
    off.body["blobs"]["left_hand"]["confidence"] = 0.15
    off.body["blobs"]["left_hand"]["centroid"][1] += 12.0         # across the epipolar lines
    node = run([blobs_msg(cams[0], 0), met, blobs_msg(cams[0], 1), off], rig2)
    first, second = (m.body["points"] for m in node.on("effectors"))
    assert np.linalg.norm(np.subtract(first["left_hand"]["position"], TRUTH["left_hand"])) < 0.005
    assert second["left_hand"] is None and second["face"] is not None
    assert node.status.counters["points_from_guesses"] == 1


def test_the_first_tick_sent_again_is_answered_again_later_repeats_are_not(rig2):
    # the first-tick handshake: the source re-sends tick 0 until the last stages report it; a
    # stage after the triangulator that started late gets it only if the triangulator answers
    cams = list(rig2)
    tick = lambda seq: [blobs_msg(cams[0], seq), blobs_msg(cams[1], seq)]  # noqa: E731
    node = run(tick(0) + tick(0) + tick(0) + tick(1) + tick(1) + tick(0), rig2)
    out = node.on("effectors")
    assert [m.seq for m in out] == [0, 0, 0, 1]  # once per copy of tick 0; never after tick 1
    assert out[1].body == out[0].body and out[1].stamp_ns == out[0].stamp_ns
    assert node.status.counters["first_group_resent"] == 2
