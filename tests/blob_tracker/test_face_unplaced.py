"""A face track that a merge cannot place is not kept alive by the hands' blobs: on the CMU clip a
far camera that saw the back of the head kept a face track the size of a hand, which shared the
right hand's blob every few frames and took the hand's report down to a prediction (confidence
0.15, which the triangulator does not use) while the hand was in plain view (issue 9)."""
import numpy as np

from kagami.blob_tracker.tracker import FACE_UNPLACED_FRAMES, LabelTracker

from bt_scene import hold, round_blobs


def _tracker():
    """Face, left and right tracks as a far camera has them a moment after the user turned away:
    a face track of a hand's size just above the right hand."""
    tracker = LabelTracker((640, 480), prior=(np.array([320.0, 120.0]), 60.0))
    for track, uv in zip(tracker.tracks, ((300.0, 152.0), (400.0, 300.0), (300.0, 175.0))):
        hold(tracker, track, uv, 50.0, 8.0)
    return tracker


def test_a_face_track_no_merge_places_is_dropped_and_the_hand_it_shared_is_reported_as_seen():
    tracker = _tracker()
    sources = []
    for frame in range(12):                    # no face blob; the right hand in plain view, still
        out = tracker.step(round_blobs([(400.0, 300.0, 4.0), (300.0, 175.0 + 0.3 * frame, 4.0)]), gated=False)
        assert out["face"] is None
        sources.append(out["right_hand"]["source"] if out["right_hand"] else None)
    assert tracker.tracks[0].lost(tracker.lost_after), "the face track is dropped, to be found afresh"
    assert sources[FACE_UNPLACED_FRAMES:] == ["blob"] * (12 - FACE_UNPLACED_FRAMES), sources
    assert all(s in ("blob", "predicted") for s in sources[:FACE_UNPLACED_FRAMES])


def test_a_face_under_a_hand_that_the_merge_places_is_kept():
    """The face behind a hand is larger than the hand: the merge places it on the shared blob's
    local centroid, and the face track lives on."""
    tracker = _tracker()
    tracker.tracks[0].area, tracker.tracks[0].size = 400.0, np.array([22.0, 22.0])
    for frame in range(12):                    # one blob: the hand over the face
        out = tracker.step(round_blobs([(400.0, 300.0, 4.0), (300.0, 160.0, 14.0)]), gated=False)
    assert not tracker.tracks[0].lost(tracker.lost_after)
    assert out["face"] is not None and out["face"]["merged_with"] == ["right_hand"]
