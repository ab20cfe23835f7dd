"""A hidden hand's prediction (the tracker's report at confidence 0.15, under the triangulator's
``min_blob_confidence``) fills a point the measured blobs leave missing, but only where it meets a
measured ray: the CMU clip's far cameras see a hand as a few pixels that a hidden other hand's track
takes for a merge, and the hand seen in both views was then lost in 3D (issue 9)."""
import numpy as np

from kagami.runtime.cameras import CameraRig
from kagami.runtime.paths import config_dir
from kagami.triangulator.core import EffectorsCore
from kagami.triangulator.options import Options

TRUTH = np.array([[0.0, -0.19, 1.17], [0.2, -0.40, 0.77], [-0.2, -0.40, 0.77]])   # face, left, right
RIG = CameraRig.load(config_dir() / "cameras" / "studio.yaml")


def _blobs(offset_px: float, guess_conf: float = 0.15):
    """cam0 sees all three; cam1 reports its left hand as a prediction ``offset_px`` off the truth."""
    blobs = {}
    for cam in RIG:
        px, conf = cam.project(TRUTH), np.full(3, 0.9)
        if cam.name == "cam1":
            px[1] += [0.0, offset_px]           # across the studio pair's (horizontal) epipolar lines
            conf[1] = guess_conf
        blobs[cam.name] = (px, conf)
    return blobs


def test_a_prediction_that_meets_the_measured_ray_fills_the_hand_and_is_counted():
    core = EffectorsCore(RIG)
    tri = core.points(_blobs(0.3))
    assert np.linalg.norm(tri.points[1] - TRUTH[1]) < 0.01
    assert tri.used[1].all() and core.points_from_guesses == 1
    assert np.linalg.norm(tri.points[2] - TRUTH[2]) < 0.001, "the measured points are untouched"


def test_a_prediction_off_the_measured_ray_leaves_the_hand_missing():
    core = EffectorsCore(RIG)
    tri = core.points(_blobs(8.0))
    assert not np.isfinite(tri.points[1]).any() and core.points_from_guesses == 0


def test_guesses_can_be_switched_off_and_a_zero_confidence_is_no_guess():
    assert not np.isfinite(EffectorsCore(RIG, guess_max_px=0).points(_blobs(0.3)).points[1]).any()
    assert not np.isfinite(EffectorsCore(RIG).points(_blobs(0.3, guess_conf=0.0)).points[1]).any()
    assert Options().guess_max_px == 1.0


def test_a_prediction_further_off_fills_the_hand_only_where_the_motion_gate_says_it_continues():
    """A far camera loses a fast hand's blob every third frame and its prediction drifts a few
    pixels: with a motion gate the hand is filled from it as far off as a measured ray may be (3 px),
    where the point continues the hand's motion; without a gate, or where it jumps, it stays missing."""
    for gate, jump, filled in (({}, 0.0, True), (None, 0.0, False), ({}, 0.3, False)):
        core = EffectorsCore(RIG, motion_gate=gate)
        for k in range(5):                                  # the hand seen, still, by both views
            core.step(_blobs(0.0, guess_conf=0.9), {}, k * 33_000_000, RIG.names, [])
        assert core.points_from_guesses == 0
        blobs = _blobs(3.0)
        if jump:                                            # both views' left hand 30 cm to the side
            moved = TRUTH.copy()
            moved[1, 0] += jump
            for cam in RIG:
                px = cam.project(moved)[1] + ([0.0, 3.0] if cam.name == "cam1" else 0.0)
                blobs[cam.name][0][1] = px
        body = core.step(blobs, {}, 5 * 33_000_000, RIG.names, [])
        point = body["points"]["left_hand"]
        assert (point is not None) == filled and core.points_from_guesses == int(filled), (gate, jump)
        if filled:
            assert np.linalg.norm(np.subtract(point["position"], TRUTH[1])) < 0.02
            assert 1.0 < point["residual_px"] <= 3.0
