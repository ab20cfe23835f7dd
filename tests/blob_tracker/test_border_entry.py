"""A hand that comes into view across the image border is followed in (issue 9)."""
import dataclasses
import warnings

import numpy as np

from kagami.blob_tracker.tracker import LabelTracker

from bt_scene import hold, round_blobs


def test_a_hand_first_seen_cut_by_the_border_is_followed_in_without_a_division_by_zero():
    """The CMU clip, 3 cameras: a hand track started on a blob cut by the image border had no size
    (a cut blob keeps the whole one's, unknown yet), so the next frame's size cost divided by 0
    and the track could not be continued."""
    tracker = LabelTracker((640, 480), prior=(np.array([340.0, 150.0]), 300.0))
    hold(tracker, tracker.tracks[0], (340.0, 150.0), 300.0, 20.0)      # the face, both hands out of view
    ids = []
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for frame, u in enumerate((636.0, 628.0, 620.0, 612.0)):
            seg = round_blobs([(340.0, 150.0, 10.0), (u, 300.0, 3.0 + 1.5 * frame)])
            seg.candidates[1] = dataclasses.replace(seg.candidates[1], border=frame == 0)
            tracker.step(seg, gated=False)
            ids.append(tracker.tracks[tracker.assigned.index(1)].track_id if 1 in tracker.assigned else None)
    assert ids[0] is not None and len(set(ids)) == 1          # one track followed it in
    assert all(h.area > 0 for h in tracker.tracks[1:] if h.pos is not None)
