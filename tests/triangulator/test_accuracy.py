"""The 1 cm goal at unit level: studio truth projected with tracker-like noise, through the core.

Per scenario of the synthetic studio (every frame: the gate works at the capture rate), face and
hands are projected into every
view where they lie in the image, with 1 px of seeded centroid noise and 2 % wild blobs; the
effectors core (triangulation, rejection, motion gate) must bring each point within 1.0 cm RMS.
With four cameras and one camera's blobs 40 px off, the wrong view must be rejected.
(End to end through the real blob tracker: ``kagami bench triangulator --accuracy``.)
"""
import numpy as np
import pytest

from kagami.studio.studio import SCENARIOS, Studio
from kagami.triangulator.bench import _projected_views
from kagami.triangulator.core import PARTS, EffectorsCore
from kagami.triangulator.service import GATE_DEFAULTS


def run(rig, scenario, wrong=None, stride=1, seed=0):
    studio = Studio(rig, scenario, seed=seed)
    core = EffectorsCore(rig, motion_gate=GATE_DEFAULTS)
    rng = np.random.default_rng(seed)
    errs = {p: [] for p in PARTS}
    wrong_used = 0
    for i in range(0, studio.n_frames, stride):
        pose = studio.pose_at(studio.t_of(i))
        truth = np.array([pose[p] for p in PARTS])
        views = _projected_views(rig, truth, rng, 1.0, 0.02)
        if wrong:
            px, conf = views[wrong]
            views[wrong] = (px + [40.0, 0.0], conf)
        body = core.step(views, {}, int(i * 1e9 / studio.fps), list(views), [])
        for k, p in enumerate(PARTS):
            got = body["points"][p]
            if got is not None:
                errs[p].append(100 * np.linalg.norm(np.subtract(got["position"], truth[k])))
                wrong_used += wrong in got["views"]
    rms = {p: float(np.sqrt(np.mean(np.square(e)))) for p, e in errs.items()}
    share = {p: len(e) / len(range(0, studio.n_frames, stride)) for p, e in errs.items()}
    return rms, share, wrong_used


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_two_cameras_within_a_centimetre(rig2, scenario):
    rms, share, _ = run(rig2, scenario)
    print(f"{scenario}: 2 cameras, 3D RMS cm " + ", ".join(f"{p} {v:.2f} ({share[p]:.0%})" for p, v in rms.items()))
    assert max(rms.values()) <= 1.0
    assert min(share.values()) > 0.75


def test_four_cameras_with_one_wrong_camera(rig4):
    rms, share, wrong_used = run(rig4, "tea", wrong="cam2")
    print("tea: 4 cameras, cam2 40 px off, 3D RMS cm " + ", ".join(f"{p} {v:.2f}" for p, v in rms.items()))
    assert max(rms.values()) <= 1.0
    assert min(share.values()) > 0.9
    n_points = sum(int(s * 960) for s in share.values())
    assert wrong_used < 0.02 * n_points  # the wrong view is (nearly) never used
