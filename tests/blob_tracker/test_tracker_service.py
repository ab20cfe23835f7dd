"""The blob-tracker shell over FakeNode: messages out match the schemas; bad frames are counted."""
import numpy as np
import pytest

from kagami.blob_tracker import service
from kagami.runtime.cameras import CameraRig
from kagami.runtime.context import ServiceContext
from kagami.runtime.messages import encode
from kagami.runtime.schemas import validate_message
from kagami.runtime.testing import FakeNode, make_message

from bt_scene import MiniScene, scene_camera


def _rig():
    return CameraRig([scene_camera("cam0"), scene_camera("cam1")])


def _frame(cam, img, seq):
    return make_message(f"frames/{cam}", "frame", {"camera": cam, "image": img, "frame_index": seq}, seq=seq)


def _wire(msg):
    """The msgpack map as it travels (array descriptors in place of arrays)."""
    from kagami.runtime.messages import decode
    return decode([bytes(memoryview(f)) for f in encode(msg)]).wire


def test_service_publishes_valid_blobs_and_markers():
    sc = MiniScene(n=12)
    inputs = [_frame("cam0", sc.frame(i)[0], i) for i in range(12)]
    node = FakeNode(inputs=inputs)
    service.run(node, ServiceContext.for_test(options={}, rig=_rig(), defaults=service.OPTIONS))
    blobs = node.on("blobs/cam0")
    assert len(blobs) == 12 and len(node.on("markers/cam0")) == 12
    for m in blobs + node.on("markers/cam0"):
        assert validate_message(_wire(m)) == [], validate_message(_wire(m))
    last = blobs[-1].body
    assert last["missing"] == [] and last["blobs"]["face"]["track_id"] >= 0
    assert blobs[-1].seq == 11


def test_bad_frames_are_counted_not_fatal():
    sc = MiniScene(n=4)
    good = sc.frame(0)[0]
    bad = [
        _frame("cam0", good[:100], 0),                              # wrong size
        _frame("cam0", good.astype(np.float32), 1),                 # wrong dtype
        _frame("cam0", good[..., 0].copy(), 2),                     # not 3 channels
        _frame("cam0", np.zeros((0, 0, 3), np.uint8), 3),           # empty
        _frame("cam9", good, 4),                                    # not in the rig
        make_message("frames/cam0", "frame", {"camera": "cam0", "frame_index": 5}, seq=5),  # no image
    ]
    node = FakeNode(inputs=bad + [_frame("cam0", good, 6), _frame("cam1", good, 7)])
    service.run(node, ServiceContext.for_test(options={}, rig=_rig(), defaults=service.OPTIONS))
    assert node.status.malformed == 6
    assert [m.topic for m in node.published if m.topic.startswith("blobs")] == ["blobs/cam0", "blobs/cam1"]
    assert node.status.counters["cameras_started"] == 2     # cam1 started mid-run: fresh state


def test_cameras_option_restricts_and_markers_can_be_off():
    sc = MiniScene(n=2)
    img = sc.frame(0)[0]
    node = FakeNode(inputs=[_frame("cam0", img, 0), _frame("cam1", img, 0)])
    ctx = ServiceContext.for_test(options={"cameras": ["cam1"], "markers": False}, rig=_rig(),
                                  defaults=service.OPTIONS)
    service.run(node, ctx)
    assert node.topics() == ["blobs/cam1"]


def test_unknown_option_is_refused():
    from kagami.runtime.errors import ConfigError
    with pytest.raises(ConfigError):
        ServiceContext.for_test(options={"scal": 0.5}, defaults=service.OPTIONS)


def test_calibrate_skin_then_the_service_uses_the_model(tmp_path):
    studio = pytest.importorskip("kagami.studio.studio")
    from kagami.blob_tracker import calibrate_skin
    from kagami.runtime.paths import config_dir
    out = tmp_path / "skin.yaml"
    assert calibrate_skin.main(["--synthetic", "--frames", "12", "-o", str(out)]) == 0
    rig = CameraRig.load(config_dir() / "cameras" / "studio.yaml")
    st = studio.Studio(rig, "door")
    frames = [_frame(cam, img, i) for i in range(3) for cam, img in st.frame(i).images.items()]
    node = FakeNode(inputs=frames)
    service.run(node, ServiceContext.for_test(options={"skin_model": str(out), "markers": False}, rig=rig,
                                              defaults=service.OPTIONS))
    first = node.on("blobs/cam0")[0].body
    assert first["skin_model"] == "final" and first["blobs"]["face"] is not None   # no start-up needed
    truth = rig["cam0"].project(np.array([st.frame(0).truth["points"]["face"]]))[0]
    assert np.linalg.norm(np.array(first["blobs"]["face"]["centroid"]) - truth) < 2.0


def test_a_missing_skin_model_file_is_a_clear_config_error(tmp_path):
    from kagami.runtime.errors import ConfigError
    with pytest.raises(ConfigError, match="calibrate skin"):
        service.run(FakeNode(), ServiceContext.for_test(options={"skin_model": str(tmp_path / "no.yaml")},
                                                        rig=_rig(), defaults=service.OPTIONS))


def test_calibrate_skin_says_what_is_wrong(tmp_path):
    from kagami.blob_tracker import calibrate_skin
    assert calibrate_skin.main(["--images", str(tmp_path / "*.png"), "-o", str(tmp_path / "s.yaml")]) == 1
