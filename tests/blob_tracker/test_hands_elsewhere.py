"""Where two cameras that agree put the hands, a third does not start a hand track far from both.

The CMU clip in three room cameras (issue 9): the climber walked out of cam2's view and back in
face first, right under it; the right-hand track took the head (its side-of-body test meaningless
that close), the left-hand track then the right hand, and cam2 reported rotated labels for 110
frames while cam0 and cam1 held both hands (right hand 95.9 % in 3 cameras against 98.0 % in 2).
"""
import numpy as np

from kagami.blob_tracker.agreement import HandAgreement
from kagami.blob_tracker.core import CameraTracker
from kagami.blob_tracker.tracker import LabelTracker
from kagami.runtime.cameras import CameraRig
from kagami.runtime.paths import config_dir

from bt_scene import round_blobs

HANDS = np.array([[0.2, -0.40, 0.77], [-0.2, -0.35, 0.95]])     # left, right (world, m)


def _reports(cam, hands=HANDS):
    rep = {h: {"centroid": p.tolist(), "source": "blob", "confidence": 0.9}
           for h, p in zip(("left_hand", "right_hand"), cam.project(hands))}
    return {"face": None, **rep}


def _three():
    rig = CameraRig.load(config_dir() / "cameras" / "studio3.yaml")
    return rig, {n: CameraTracker(rig[n], {"markers": False}) for n in ("cam0", "cam1", "cam2")}


def test_two_agreeing_cameras_place_both_hands_in_the_third():
    rig, trackers = _three()
    agree = HandAgreement()
    agree.check("cam0", 7, _reports(rig["cam0"]), trackers)
    agree.check("cam1", 7, _reports(rig["cam1"]), trackers)
    assert agree.place_hands(7, trackers) == 1
    placed = trackers["cam2"].tracker.hands_elsewhere
    truth = rig["cam2"].project(HANDS)
    assert placed is not None and all(np.linalg.norm(uv - t) < 1.0 for (uv, _), t in zip(placed, truth))
    assert all(10 < r < 200 for _, r in placed)          # 15 cm at a metre or two, in pixels
    assert trackers["cam0"].tracker.hands_elsewhere is None    # a camera of the pair is not told


def test_cameras_whose_hands_do_not_meet_place_nothing():
    rig, trackers = _three()
    agree = HandAgreement()
    agree.check("cam0", 7, _reports(rig["cam0"]), trackers)
    agree.check("cam1", 7, _reports(rig["cam1"], HANDS[::-1]), trackers)     # cam1's labels swapped
    assert agree.place_hands(7, trackers) == 0
    agree.check("cam1", 8, _reports(rig["cam1"]), trackers)      # cam0 said nothing on tick 8
    assert agree.place_hands(8, trackers) == 0
    assert trackers["cam2"].tracker.hands_elsewhere is None


def _all_lost():
    """A view that lost the user: no face, no hands; its face prior far from where they come back."""
    return LabelTracker((640, 480), prior=(np.array([560.0, 80.0]), 700.0))


def test_a_head_entering_far_from_both_placed_hands_starts_no_hand_track():
    head = round_blobs([(12.0, 170.0, 16.0)])                # at the left border, head-sized
    alone = _all_lost().step(head, gated=False)
    assert alone["left_hand"] is not None or alone["right_hand"] is not None   # what went wrong
    tracker = _all_lost()
    tracker.hands_elsewhere = [(np.array([300.0, 330.0]), 40.0), (np.array([420.0, 330.0]), 40.0)]
    out = tracker.step(head, gated=False)
    assert out["left_hand"] is None and out["right_hand"] is None


def test_a_hand_where_the_other_views_put_one_is_still_taken():
    tracker = _all_lost()
    tracker.hands_elsewhere = [(np.array([300.0, 330.0]), 40.0), (np.array([420.0, 330.0]), 40.0)]
    out = tracker.step(round_blobs([(12.0, 170.0, 16.0), (305.0, 326.0, 7.0)]), gated=False)
    taken = [out[h]["centroid"] for h in ("left_hand", "right_hand") if out[h] is not None]
    assert len(taken) == 1 and abs(taken[0][0] - 305.0) < 2


def test_the_placement_counts_for_one_frame_only():
    rig, trackers = _three()
    state = trackers["cam2"]
    state.tracker.hands_elsewhere = [(np.array([300.0, 330.0]), 40.0), (np.array([420.0, 330.0]), 40.0)]
    w, h = rig["cam2"].image_size
    state.step(np.full((h, w, 3), 128, np.uint8))
    assert state.tracker.hands_elsewhere is None
