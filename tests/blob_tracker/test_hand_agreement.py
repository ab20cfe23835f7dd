"""Hand labels checked across the cameras of one process (the crossing check on lossy video)."""
import numpy as np

from kagami.blob_tracker.agreement import HandAgreement, ray_gap
from kagami.blob_tracker.core import CameraTracker
from kagami.runtime.cameras import CameraRig
from kagami.runtime.paths import config_dir

HANDS = np.array([[0.2, -0.40, 0.77], [-0.2, -0.35, 0.95]])     # left, right (world, m)


def _setup():
    rig = CameraRig.load(config_dir() / "cameras" / "studio3.yaml")
    cams = {n: rig[n] for n in ("cam0", "cam2")}
    trackers = {n: CameraTracker(c, {"markers": False}) for n, c in cams.items()}
    return cams, trackers


def _blobs(cam, swap=False):
    px = cam.project(HANDS)
    if swap:
        px = px[::-1]
    rep = {h: {"centroid": p.tolist(), "source": "blob", "confidence": 0.9}
           for h, p in zip(("left_hand", "right_hand"), px)}
    return {"face": None, **rep}


def test_ray_gap_is_small_for_one_point_and_large_for_two():
    cams, _ = _setup()
    a, b = cams["cam0"], cams["cam2"]
    same = ray_gap(a, a.project(HANDS), b, b.project(HANDS))
    crossed = ray_gap(a, a.project(HANDS), b, b.project(HANDS[::-1]))
    assert same.max() < 1e-3 and crossed.min() > 0.02


def test_the_less_settled_camera_is_swapped_after_three_ticks():
    cams, trackers = _setup()
    for t in trackers["cam0"].tracker.tracks[1:]:
        t.settled = 200                     # cam0 has held its hands apart for long
    agree = HandAgreement()
    swapped, sent = [], []
    for tick in range(3):
        agree.check("cam0", tick, _blobs(cams["cam0"]), trackers)
        sent.append(_blobs(cams["cam2"], swap=True))   # cam2 just came out of a merge, labels swapped
        swapped.append(agree.check("cam2", tick, sent[-1], trackers))
    assert swapped == [False, False, True]
    assert sent[-1]["left_hand"]["centroid"] == cams["cam2"].project(HANDS)[0].tolist()   # fixed in place
    assert trackers["cam2"].tracker.tracks[1].label == "left_hand"
    assert agree.swaps == 1


def test_of_two_cameras_the_one_that_cannot_see_the_face_is_swapped_however_settled():
    """CMU clip held out: the user turned from the view of cam2, which re-acquired the hands by the
    side-of-body prior, mirrored; cam0 saw the face and had them right but had tracked its hands a
    few frames less.  The faceless view is the one corrected, and only after three ticks."""
    cams, trackers = _setup()
    for t in trackers["cam2"].tracker.tracks[1:]:
        t.settled = 200                     # the wrong view is the more settled one
    agree = HandAgreement()
    face = {"centroid": cams["cam0"].project(np.array([[0.0, -0.12, 1.19]]))[0].tolist(),
            "source": "blob", "confidence": 0.9, "area": trackers["cam0"].tracker.prior_area}
    swapped = []
    for tick in range(3):
        agree.check("cam0", tick, {**_blobs(cams["cam0"]), "face": face}, trackers)
        swapped.append(agree.check("cam2", tick, _blobs(cams["cam2"], swap=True), trackers))
    assert swapped == [False, False, True]      # cam2 swapped (its settled count starts again)
    assert agree.swaps == 1 and all(t.settled == 0 for t in trackers["cam2"].tracker.tracks[1:])
    # a "face" a fifth the size a face has there (a hand the face track took) decides nothing
    cams, trackers = _setup()
    for t in trackers["cam2"].tracker.tracks[1:]:
        t.settled = 200
    agree = HandAgreement()
    sliver = dict(face, area=0.2 * trackers["cam0"].tracker.prior_area)
    for tick in range(3):
        agree.check("cam0", tick, {**_blobs(cams["cam0"]), "face": sliver}, trackers)
        agree.check("cam2", tick, _blobs(cams["cam2"], swap=True), trackers)
    assert agree.swaps == 1 and all(t.settled == 200 for t in trackers["cam2"].tracker.tracks[1:]), \
        "without a face-sized face, the less settled view (cam0) is swapped, as before"


def test_equally_settled_cameras_decide_nothing():
    cams, trackers = _setup()
    agree = HandAgreement()
    for tick in range(6):
        agree.check("cam0", tick, _blobs(cams["cam0"]), trackers)
        assert not agree.check("cam2", tick, _blobs(cams["cam2"], swap=True), trackers)


def test_a_view_whose_hands_are_not_both_hands_swaps_nobody():
    """The CMU clip in three room cameras (issue 9): one view had its right-hand label on the face
    and its left-hand label on the right hand; swapped, its pairing with a correct view came 5 cm
    short of meeting (0.8 m as labelled), and the correct view was swapped for it.  Rays of one hand
    meet within millimetres: a pairing that misses by centimetres is not the other view's hands."""
    cams, trackers = _setup()
    a, b = cams["cam0"], cams["cam2"]
    wrong = np.array([HANDS[1], HANDS[0] + [0.0, 0.0, 0.12]])     # the right hand, something else
    straight = ray_gap(a, a.project(HANDS), b, b.project(wrong)).sum()
    crossed = ray_gap(a, a.project(HANDS), b, b.project(wrong[::-1])).sum()
    assert 0.03 < crossed < 0.35 * straight          # what the ratio alone took for a swap
    for t in trackers["cam2"].tracker.tracks[1:]:
        t.settled = 200                              # the wrong view is the settled one
    agree = HandAgreement()
    left_track = trackers["cam0"].tracker.tracks[1]
    sent = _blobs(a)
    for tick in range(6):
        assert not agree.check("cam0", tick, sent, trackers)
        rep = {h: {"centroid": p.tolist(), "source": "blob", "confidence": 0.9}
               for h, p in zip(("left_hand", "right_hand"), b.project(wrong))}
        agree.check("cam2", tick, {"face": None, **rep}, trackers)
    assert agree.swaps == 0 and trackers["cam0"].tracker.tracks[1] is left_track


def test_with_three_cameras_the_view_the_others_side_against_is_swapped():
    """The CMU clip in three room cameras (issue 9): one view kept its hands swapped and had held
    them apart longest, so each correct view it disagreed with was swapped in turn (labels 78 %).
    A third camera that agrees with one of the two decides, whatever their settledness."""
    rig = CameraRig.load(config_dir() / "cameras" / "studio3.yaml")
    trackers = {n: CameraTracker(rig[n], {"markers": False}) for n in ("cam0", "cam1", "cam2")}
    for t in trackers["cam2"].tracker.tracks[1:]:
        t.settled = 200                              # the swapped view is the settled one
    for t in trackers["cam1"].tracker.tracks[1:]:
        t.settled = 100
    agree = HandAgreement()
    left_tracks = {n: tr.tracker.tracks[1] for n, tr in trackers.items()}
    for tick in range(3):
        assert not agree.check("cam0", tick, _blobs(rig["cam0"]), trackers)
        assert not agree.check("cam1", tick, _blobs(rig["cam1"]), trackers)
        fixed = agree.check("cam2", tick, _blobs(rig["cam2"], swap=True), trackers)
    assert fixed and agree.swaps == 1
    kept = [trackers[n].tracker.tracks[1] is left_tracks[n] for n in trackers]
    assert kept == [True, True, False]               # cam2's tracks exchanged, the others untouched
