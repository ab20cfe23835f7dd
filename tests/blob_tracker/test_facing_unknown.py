"""While no camera tracks the face, the side-of-body test is not believed (issue 9).

The CMU clip where the clip itself puts the climber (no ``--place``), room rig, 2 cameras: the
climber turned their back to the cameras for seconds, the hands went out of sight for half a second
and came back mirrored in the side test (it assumes a user facing the cameras), so both views
re-acquired them swapped and agreed with each other: hand labels 76 / 70 %.  With the facing
unknown, a re-acquired hand goes back to the track it was last seen on: 100 / 99.8 %.
"""
import numpy as np

from kagami.blob_tracker.core import CameraTracker
from kagami.blob_tracker.crossview import CrossView
from kagami.blob_tracker.tracker import LEFT, RIGHT, LabelTracker
from kagami.runtime.cameras import CameraRig
from kagami.runtime.paths import config_dir

from bt_scene import hold, round_blobs


def _back_turned(facing_unknown: bool):
    """The user's back to the camera (side +1: a facing user's left hand is on image right), face
    lost; the left hand was last seen on image left at u = 250, the right at u = 400, both lost."""
    tracker = LabelTracker((640, 480), side=1.0, prior=(np.array([320.0, 150.0]), 330.0))
    tracker.facing_unknown = facing_unknown
    for track, u in ((tracker.tracks[LEFT], 250.0), (tracker.tracks[RIGHT], 400.0)):
        hold(tracker, track, (u, 300.0), 110.0, 12.0)
        track.missing = 12                                  # hidden for 0.4 s: lost
    return tracker


def test_hands_coming_back_with_the_facing_unknown_keep_the_tracks_they_left():
    back = round_blobs([(255.0, 302.0, 6.0), (396.0, 298.0, 6.0)])
    believed = _back_turned(False).step(back, gated=False)
    assert believed["left_hand"]["centroid"][0] > 390        # what went wrong: mirrored by the side test
    out = _back_turned(True).step(back, gated=False)
    assert out["left_hand"]["centroid"][0] < 260 and out["right_hand"]["centroid"][0] > 390


def test_a_lost_hand_does_not_take_the_blob_the_other_hand_follows_out_of_view():
    tracker = _back_turned(True)
    right = tracker.tracks[RIGHT]
    hold(tracker, right, (400.0, 470.0), 110.0, 12.0)         # followed, at the bottom border
    right.vel, right.border = np.array([0.0, 4.0]), True
    out = tracker.step(round_blobs([(400.0, 474.0, 5.0)]), gated=False)
    assert out["left_hand"] is None


def test_the_facing_is_unknown_exactly_while_no_camera_tracks_the_face():
    rig = CameraRig.load(config_dir() / "cameras" / "studio3.yaml")
    states = {n: CameraTracker(rig[n], {"markers": False}) for n in rig.names}
    cross = CrossView(rig, next(iter(states.values())).o)
    none = {"face": None, "left_hand": None, "right_hand": None}
    cross.after_step("cam0", 0, dict(none), states)
    assert all(s.tracker.facing_unknown for s in states.values())
    hold(states["cam2"].tracker, states["cam2"].tracker.tracks[0], (320.0, 150.0), 900.0, 30.0)
    cross.after_step("cam0", 1, dict(none), states)
    assert not any(s.tracker.facing_unknown for s in states.values())


def test_a_hand_just_missed_does_not_take_the_blob_the_other_hand_follows_out_of_view():
    """The same, with the left-hand track missing for a frame instead of lost (seen 1.25 m off on the
    CMU clip, the climber's back turned, with another change tried there: it took the right hand
    leaving at the border, and both views then held the hands swapped for 300 frames). With no side
    cue, the blob is the one of the track that continues on it."""
    tracker = _back_turned(True)
    tracker.tracks[LEFT].missing = 1
    right = tracker.tracks[RIGHT]
    hold(tracker, right, (400.0, 470.0), 110.0, 12.0)
    right.vel, right.border = np.array([0.0, 4.0]), True
    out = tracker.step(round_blobs([(400.0, 474.0, 5.0)]), gated=False)
    assert out["left_hand"] is None
    assert out["right_hand"] is not None and out["right_hand"]["centroid"][1] > 470
