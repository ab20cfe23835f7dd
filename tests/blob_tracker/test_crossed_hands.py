"""The crossed-hands safety net of the label tracker: hands held on each other's sides of the body
for longer than a crossing lasts (2.5 s) are a swap the tracking missed, and the labels are swapped
back, while the view sees the face.  Not while the face is lost in this view: the side test assumes
a user facing the cameras, and a user who has turned away from them holds each hand on the other's
side (the CMU climber turns round for seconds; issue 9)."""
import numpy as np

from kagami.blob_tracker.tracker import FACE, LEFT, RIGHT, LabelTracker
from kagami.blob_tracker.views import lateral_fn

from bt_scene import hold, round_blobs, scene_camera

FACE_POINT = np.array([0.0, -0.19, 1.17])


def _hands_on_the_wrong_sides(face_seen: bool, frames: int = 100):
    """The left-hand label held on a hand at x = -0.25 m (the person's right), the right-hand label
    at +0.25 m, still, for ``frames`` frames; the face in view or not.  Returns the last report and
    the tracker."""
    cam = scene_camera("cam0")
    tracker = LabelTracker(cam.image_size, prior=(cam.project(FACE_POINT[None])[0], 600.0),
                           lateral=lateral_fn(cam))
    hands = {LEFT: cam.project(np.array([[-0.25, -0.3, 1.0]]))[0],
             RIGHT: cam.project(np.array([[0.25, -0.3, 1.0]]))[0]}
    for t, uv in hands.items():
        hold(tracker, tracker.tracks[t], uv, 116.0, 12.0)
    face_uv = cam.project(FACE_POINT[None])[0]
    if face_seen:
        hold(tracker, tracker.tracks[FACE], face_uv, 616.0, 28.0)
    blobs = [(*hands[LEFT], 6.0), (*hands[RIGHT], 6.0)] + ([(*face_uv, 14.0)] if face_seen else [])
    for _ in range(frames):
        out = tracker.step(round_blobs(blobs, cam.image_size), gated=False)
    return out, hands


def test_hands_held_on_each_others_sides_are_swapped_back_where_the_face_is_seen():
    out, hands = _hands_on_the_wrong_sides(face_seen=True)
    assert np.linalg.norm(np.array(out["left_hand"]["centroid"]) - hands[RIGHT]) < 1.0
    assert np.linalg.norm(np.array(out["right_hand"]["centroid"]) - hands[LEFT]) < 1.0


def test_a_view_that_has_lost_the_face_keeps_the_hand_labels_it_follows():
    out, hands = _hands_on_the_wrong_sides(face_seen=False)
    assert out["face"] is None
    assert np.linalg.norm(np.array(out["left_hand"]["centroid"]) - hands[LEFT]) < 1.0
    assert np.linalg.norm(np.array(out["right_hand"]["centroid"]) - hands[RIGHT]) < 1.0
