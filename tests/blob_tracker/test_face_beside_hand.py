"""A face blob with a hand at its side, before any hand track shares it, is placed by the face
(issue 9)."""
import dataclasses

import numpy as np

from kagami.blob_tracker.tracker import LabelTracker

from bt_scene import hold, round_blobs


def test_a_face_blob_with_a_hand_at_its_side_is_placed_by_the_face():
    """The CMU clip centred, 3 cameras, frames 1-8 (issue 9): the left hand held beside the face
    from the start made one blob with it in cam0, before any hand track existed to share it; the
    blob's centroid lay 3.3 px toward the hand and the face came out 6 cm off.  The face is the
    blob's tallest part."""
    tracker = LabelTracker((640, 480), prior=(np.array([340.0, 150.0]), 600.0))
    hold(tracker, tracker.tracks[0], (344.0, 150.0), 700.0, 30.0)
    seg = round_blobs([(340.0, 150.0, 14.0)])
    yy, xx = np.mgrid[0:240, 0:320]
    hand = (xx - 364.0 / 2) ** 2 + (yy - 150.0 / 2) ** 2 <= (9.0 / 2) ** 2       # touching, at the side
    seg.labels[hand] = 1
    ys, xs = np.nonzero(seg.labels == 1)
    cx, cy = xs.mean() * 2 + 0.5, ys.mean() * 2 + 0.5
    seg.candidates[0] = dataclasses.replace(seg.candidates[0], centroid=np.array([cx, cy]),
                                            area=float(len(xs) * 4), bbox=(326, 136, 47, 28))
    assert cx - 340.0 > 2.0, "the blob's centroid lies toward the hand"
    out = tracker.step(seg, gated=False)
    assert abs(out["face"]["centroid"][0] - 340.0) < 1.0
    # a face blob alone, as tall as wide, keeps its centroid
    alone = round_blobs([(340.0, 150.0, 14.0)])
    out = tracker.step(alone, gated=False)
    assert np.allclose(out["face"]["centroid"], alone.candidates[0].centroid)
