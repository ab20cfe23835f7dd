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


def test_equally_settled_cameras_decide_nothing():
    cams, trackers = _setup()
    agree = HandAgreement()
    for tick in range(6):
        agree.check("cam0", tick, _blobs(cams["cam0"]), trackers)
        assert not agree.check("cam2", tick, _blobs(cams["cam2"], swap=True), trackers)
