"""A user who turns away for seconds and turns back (issue 9, the CMU clip 1.25 m off the origin and
at -1.0,1.0): the face is found again where it shows, and the hands keep their labels.

Before: a face track missing for 300 frames was sought only around where it was last seen, 290 px
from where the face came back (next to the face prior): the face stayed unreported for 12 frames
while in plain view, and a hand track took its blob.  And each time the face was found again
elsewhere, the side-of-body test re-judged the hands; it assumes a user facing the way the world
frame expects, so the hands of a user who had turned round were dropped and taken for each other
(the -1.0,1.0 placement: labels 68 % right for the rest of the clip)."""
import numpy as np

from kagami.blob_tracker.core import CameraTracker
from kagami.blob_tracker.tracker import LEFT, RIGHT, LabelTracker

from bt_scene import hold, round_blobs, scene_camera


def _turned_away(last_seen=(634.0, 133.0)):
    """A tracker whose face track was last seen at ``last_seen`` 300 frames ago (the user turned
    away), both hands tracked, the face prior at (340, 150)."""
    tracker = LabelTracker((640, 480), prior=(np.array([340.0, 150.0]), 170.0))
    face, left, right = tracker.tracks
    hold(tracker, face, last_seen, 318.0, 20.0)
    face.missing = 300
    hold(tracker, left, (300.0, 300.0), 110.0, 12.0)
    hold(tracker, right, (420.0, 300.0), 110.0, 12.0)
    return tracker


def test_a_face_turning_back_near_its_prior_is_found_though_last_seen_far_away():
    tracker = _turned_away()
    found = []
    for frame in range(4):      # the face turns back in at the prior, small at first (its side)
        out = tracker.step(round_blobs([(300.0, 300.0, 6.0), (420.0, 300.0, 6.0), (346.0, 157.0, 5.5 + 0.3 * frame)]),
                           gated=False)
        found.append(out["face"] is not None)
        assert out["left_hand"]["centroid"][0] < 310 and out["right_hand"]["centroid"][0] > 410
    assert found[0] and all(found), found


def test_a_face_turning_back_where_it_was_last_seen_is_still_found():
    tracker = _turned_away(last_seen=(520.0, 140.0))
    out = tracker.step(round_blobs([(300.0, 300.0, 6.0), (420.0, 300.0, 6.0), (522.0, 141.0, 9.0)]), gated=False)
    assert out["face"] is not None and abs(out["face"]["centroid"][0] - 522.0) < 2


def _camera_tracker_with_hands(face_x: float, left_x: float, right_x: float):
    """A camera tracker (the seated-user camera at y = -1.3 m) holding both hands, followed apart for
    a second, at world x ``left_x`` / ``right_x`` (y = -0.3, z = 1.0 m); the user's face at ``face_x``."""
    cam = scene_camera("cam0")
    ct = CameraTracker(cam, {"markers": False})
    for t, x in ((LEFT, left_x), (RIGHT, right_x)):
        track = ct.tracker.tracks[t]
        track.pos = cam.project(np.array([[x, -0.3, 1.0]]))[0]
        track.area, track.missing, track.settled, track.frames_tracked = 300.0, 0, 30, 30
        track.track_id = ct.tracker.new_track_id()
    return ct, np.array([face_x, -0.19, 1.2])


def test_hands_followed_apart_keep_their_labels_when_the_face_is_found_again_elsewhere():
    """The user has turned round (left hand at -X of the face) and walked 0.4 m: re-centring the side
    test on the face does not drop the hands it would now judge to be on the wrong sides."""
    ct, face = _camera_tracker_with_hands(0.3, left_x=0.5, right_x=0.1)
    ct.centre_body(face)                                   # found first at x = 0.3: facing the cameras
    ct.tracker.tracks[LEFT].pos = ct.camera.project(np.array([[-0.25, -0.3, 1.0]]))[0]
    ct.tracker.tracks[RIGHT].pos = ct.camera.project(np.array([[0.05, -0.3, 1.0]]))[0]
    before = [ct.tracker.tracks[t].pos.copy() for t in (LEFT, RIGHT)]
    ct.centre_body(face + np.array([-0.4, 0.0, 0.0]))      # turned round, walked to x = -0.1
    for t, pos in zip((LEFT, RIGHT), before):
        assert ct.tracker.tracks[t].pos is not None and np.allclose(ct.tracker.tracks[t].pos, pos)


def test_the_first_face_found_off_the_default_midline_judges_the_hands_again():
    """A user who walked in 0.6 m to the side: hands acquired under the default midline (x = 0) are
    dropped where the midline through their face puts them on the wrong side, to be found again."""
    ct, face = _camera_tracker_with_hands(0.6, left_x=0.45, right_x=0.75)   # labelled by x = 0
    ct.centre_body(face)
    assert ct.tracker.tracks[LEFT].pos is None and ct.tracker.tracks[RIGHT].pos is None
