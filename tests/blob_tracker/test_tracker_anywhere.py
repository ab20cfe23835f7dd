"""The user anywhere in view (issue 9): off the calibrated seat, entering late, and a camera without a
face reported, never silent.  The studio runs are process-free but whole-chain (tracker + the
triangulator's core), so they are marked slow."""
import numpy as np
import pytest

from kagami.blob_tracker import service
from kagami.runtime.cameras import CameraRig
from kagami.runtime.context import ServiceContext
from kagami.runtime.paths import config_dir
from kagami.runtime.testing import FakeNode, make_message

from bt_scene import scene_camera

studio = pytest.importorskip("kagami.studio.studio")


def test_no_face_for_two_seconds_is_reported_naming_the_camera():
    rig = CameraRig([scene_camera("cam0"), scene_camera("cam1")])
    w, h = rig["cam0"].image_size
    empty = np.full((h, w, 3), 90, np.uint8)                   # an empty grey room: nobody there
    msgs = [make_message("frames/cam0", "frame", {"camera": "cam0", "image": empty, "frame_index": i},
                         seq=i, stamp_ns=int(i * 1e9 / 30)) for i in range(75)]
    node = FakeNode(inputs=msgs)
    service.run(node, ServiceContext.for_test(options={"markers": False}, rig=rig, defaults=service.OPTIONS))
    assert node.status.counters["error.no_face"] == 1          # once at 2 s, not every frame
    assert "cam0: no face found for 2.0 s" in node.status.last_error
    assert "searched the whole image" in node.status.last_error


def _chain(rig_name, place=None, enter=0.0, frames=150):
    from kagami.blob_tracker.evaluate3d import run_chain
    from kagami.studio.captured import Placement
    rig = CameraRig.load(config_dir() / "cameras" / f"{rig_name}.yaml")
    st = studio.Studio(rig, "tea", place=Placement.parse(place, enter))
    return run_chain(st, rig, frames=range(frames))


@pytest.mark.slow
def test_a_performer_1_25_m_from_where_the_world_frame_expects_is_found():
    """Seated 1.25 m from the origin (0.75, -1.0) in the room rig, where the calibrated rest-pose face
    position shows skin-coloured furniture: the face is found by the whole-image search, not the
    furniture."""
    st = _chain("room3", place="0.75,-1.0")
    assert st.face_delay is not None and st.face_delay <= 15
    assert st.share("face") >= 0.85 and st.label_acc("face") >= 0.99
    assert st.rms_cm("face") < 1.5


@pytest.mark.slow
def test_a_performer_entering_2_s_after_the_start_is_tracked():
    st = _chain("studio", enter=2.0, frames=180)
    assert st.first_face_visible is not None and st.first_face_visible >= 45     # not there before
    assert st.face_delay is not None and st.face_delay <= 15
    for lab in ("face", "left_hand", "right_hand"):
        assert st.label_acc(lab) >= 0.99, lab
        assert st.rms_cm(lab) < 1.5, lab
    # the 1 s slide-in itself counts: measured 0.91 (0.77 while the whole-image search waited for
    # a settled background, 11 frames, and the cameras' face tracks for its confirmation)
    assert st.share("face") >= 0.85
