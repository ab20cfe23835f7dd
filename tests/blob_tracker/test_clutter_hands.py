"""A hand track that followed clutter before the skin model was learned is dropped then (issue 9).

The CMU clip where the clip puts the climber, room rig: before cam1 had learned the skin's colour,
its left-hand track followed a still 340 px patch of furniture for 10 frames (no motion gate yet at
start-up); the learned model no longer saw it, but the track lived on with that size, took the
17 px hand on its priors 7 frames later, and its remembered size then refused the hand every other
frame (left hand 92.8 % reported with 2 cameras; 3 cameras 2.43 cm RMS).  Now the switch to the
learned model drops a hand track whose blob is mostly not skin under it; one on skin is kept.
"""
import numpy as np

from kagami.blob_tracker.core import CameraTracker
from kagami.blob_tracker.skin import SkinModel
from kagami.blob_tracker.tracker import FACE, LEFT, RIGHT

from bt_scene import SKIN, WALL, WOOD, hold, round_blobs, scene_camera


def _adopting_camera():
    """A camera whose face was confirmed this frame, its left-hand track on a skin blob and its
    right-hand track on a wooden shelf, about to adopt the model another camera learned."""
    seg = round_blobs([(320.0, 150.0, 40.0), (430.0, 330.0, 14.0), (70.0, 130.0, 30.0)])
    seg.small[:] = WALL
    for k, colour in ((1, SKIN), (2, SKIN), (3, WOOD)):       # face, left hand, shelf
        seg.small[seg.labels == k] = colour
    donor = SkinModel()
    face = np.where(seg.labels == 1, 255, 0).astype(np.uint8)
    donor.seed(seg.small, face, 255 - face)
    cam = CameraTracker(scene_camera(), {"markers": False})
    cam.last_seg, cam.face_confirmed = seg, cam.frames
    tracks = cam.tracker.tracks
    for t, k in ((FACE, 0), (LEFT, 1), (RIGHT, 2)):
        hold(cam.tracker, tracks[t], seg.candidates[k].centroid, seg.candidates[k].area, 20.0)
    cam.tracker.assigned = [0, 1, 2]
    return cam, donor


def test_a_hand_track_on_clutter_is_dropped_when_the_learned_model_comes():
    cam, donor = _adopting_camera()
    left_id = cam.tracker.tracks[LEFT].track_id
    cam.adopt(donor, "cam0")
    tracks = cam.tracker.tracks
    assert tracks[RIGHT].pos is None                        # the shelf: forgotten, re-acquired afresh
    assert tracks[LEFT].pos is not None and tracks[LEFT].track_id == left_id     # the hand: kept
    assert tracks[FACE].pos is not None
