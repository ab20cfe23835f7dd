"""A far camera (the room rig, 4-5 m from the user): hands of 30-60 px are still found (issue 9).

The working resolution and the smallest blob follow from the calibration (the face at the seat in
working pixels), not from one rig's pixels: the desk rig keeps its half-resolution segmentation."""
from pathlib import Path

import pytest

from kagami.blob_tracker.core import CameraTracker
from kagami.runtime.cameras import CameraRig
from kagami.runtime.paths import config_dir

CLIPS = Path(__file__).resolve().parents[1] / "mocap" / "clips"
CMU = f"{CLIPS / 'cmu_playground.asf'}:{CLIPS / 'cmu_playground_excerpt.amc'}"


def _rig(name):
    return CameraRig.load(config_dir() / "cameras" / f"{name}.yaml")


def test_the_desk_rig_keeps_half_resolution_and_the_room_rig_works_at_full():
    desk = CameraTracker(_rig("studio")["cam0"], {"markers": False})
    room = CameraTracker(_rig("room3")["cam0"], {"markers": False})
    assert (desk.scale, desk.min_area_px) == (0.5, 120.0)
    assert room.scale == 1.0 and room.min_area_px < 30          # a hand edge-on there: 30-40 px
    fixed = CameraTracker(_rig("room3")["cam0"], {"markers": False, "min_face_px": 0})
    assert (fixed.scale, fixed.min_area_px) == (0.5, 120.0)     # the rule can be switched off


@pytest.mark.slow
def test_captured_motion_in_the_room_rig_has_its_hands_found():
    """3 s of the CMU playground clip (arms in every direction, the performer turned away: no face
    to learn the skin from) in the room rig's first two cameras: with the desk rig's sizes no hand
    was reported (0 %); measured 58 % and 74 % now, never mislabelled.  The face, off the face
    prior, is found by the whole-image search on the young background's motion: reported 4 frames
    after it is visible (17 while the search waited for a settled background; face 6 % -> 72 %)."""
    studio = pytest.importorskip("kagami.studio.studio")
    from kagami.blob_tracker.evaluate3d import run_chain
    from kagami.studio.captured import Placement
    rig = CameraRig(_rig("room3").cameras[:2], "room3 (first 2)")
    st = studio.Studio(rig, "tea", motion=CMU, place=Placement.parse("0,0.8"))
    res = run_chain(st, rig)
    assert res.face_delay is not None and res.face_delay <= 6, res.face_delay
    assert res.share("face") >= 0.6 and res.label_acc("face") >= 0.99
    for lab in ("left_hand", "right_hand"):
        assert res.visible2[lab] > 30, lab
        assert res.share(lab) >= 0.3, (lab, res.share(lab))
        assert res.label_acc(lab) >= 0.95, (lab, res.label_acc(lab))
        assert res.rms_cm(lab) < 1.5, lab


@pytest.mark.slow
def test_a_third_camera_is_compared_on_the_frames_two_cameras_count():
    """With three cameras the chain's figures are also kept over the frames the first two cameras
    both see, the frames a run with only those two counts: there the third camera reports the hands
    at least as often, never mislabelled."""
    studio = pytest.importorskip("kagami.studio.studio")
    from kagami.blob_tracker.evaluate3d import run_chain
    from kagami.studio.captured import Placement
    room = _rig("room3")
    runs = {}
    for n in (2, 3):
        rig = CameraRig(room.cameras[:n], f"room3 (first {n})")
        runs[n] = run_chain(studio.Studio(rig, "tea", motion=CMU, place=Placement.parse("0,0.8")), rig)
    two, three = runs[2], runs[3]
    assert two.pair is None and three.pair is not None
    for lab in ("face", "left_hand", "right_hand"):
        assert three.pair.visible2[lab] == two.visible2[lab] <= three.visible2[lab], lab
        assert three.pair.share(lab) >= two.share(lab), (lab, three.pair.share(lab), two.share(lab))
        assert three.pair.label_acc(lab) >= 0.99, lab
