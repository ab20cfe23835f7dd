"""A far camera's hand seen edge-on is 2-3 px wide: the segmentation's opening (there against
specks of noise) erased it whole for 8 frames on the CMU clip where it puts the climber (room rig,
issue 9).  Where a track held a blob a frame ago, a blob the opening erased whole is kept; specks
elsewhere, and ones that would only fatten a blob that survived, are not."""
import numpy as np

from kagami.blob_tracker.background import BackgroundModel
from kagami.blob_tracker.segment import Segmenter, restore_held
from kagami.blob_tracker.skin import SkinModel

SKIN_BGR = (110, 140, 200)
W, H = 160, 120


def _segmenter():
    bg = BackgroundModel()
    grey = np.full((H, W, 3), 90, np.uint8)
    for _ in range(12):
        bg.update(grey)
    assert bg.ready
    return Segmenter(SkinModel(), bg, scale=1.0, min_area_px=8.0)


def _frame(*streaks):
    img = np.full((H, W, 3), 90, np.uint8)
    for x, y in streaks:                       # a 2 px wide, 9 px tall hand edge-on
        img[y:y + 9, x:x + 2] = SKIN_BGR
    return img


def _hold(x, y, r=6):
    hold = np.zeros((H, W), np.uint8)
    hold[max(0, y - r):y + 9 + r, max(0, x - r):x + 2 + r] = 255
    return hold


def test_a_two_pixel_hand_where_a_track_was_is_kept_and_one_elsewhere_is_not():
    seg = _segmenter()
    img = _frame((40, 50), (110, 50))
    assert seg.segment(img, gate=True).candidates == [], "the opening erases both without a track"
    out = seg.segment(img, gate=True, hold=_hold(40, 50))
    assert len(out.candidates) == 1
    c = out.candidates[0]
    assert abs(c.centroid[0] - 40.5) < 1.0 and abs(c.centroid[1] - 54.0) < 1.0


def test_only_blobs_erased_whole_and_apart_from_what_survived_are_put_back():
    raw = np.zeros((40, 40), np.uint8)
    raw[5:20, 5:20] = 255                      # a blob that survives the opening
    raw[5:14, 21:23] = 255                     # a thin strip touching its rim (would fatten it)
    raw[25:34, 30:32] = 255                    # a thin strip on its own
    raw[36, 5] = 255                           # a single pixel
    opened = np.zeros_like(raw)
    opened[6:19, 6:19] = 255
    hold = np.full_like(raw, 255)
    out = restore_held(raw, opened, hold)
    assert out[25:34, 30:32].all(), "the strip on its own is a hand"
    assert not out[5:14, 21:23].any(), "the strip at the rim would move the surviving blob's centroid"
    assert not out[36, 5], "a speck is noise"
    assert (out[6:19, 6:19] == 255).all()
    nohold = np.zeros_like(raw)
    assert (restore_held(raw, opened, nohold) == opened).all()
