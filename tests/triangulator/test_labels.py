"""Three views or more: a view whose hand labels are swapped relative to the others is corrected, so
adding a camera never makes the 3D result worse (issue 9)."""
import numpy as np
import pytest

from kagami.runtime.cameras import CameraRig
from kagami.runtime.paths import config_dir
from kagami.triangulator.core import EffectorsCore

TRUTH = np.array([[0.0, -0.19, 1.17], [0.2, -0.40, 0.77], [-0.2, -0.40, 0.77]])   # face, left, right


def _run(rig, swapped: str | None, agree: bool, frames: int = 30, seed: int = 0, finite: bool = True):
    """(rms (3,) metres, relabelled views) over ``frames`` random poses near a seated user, with
    0.5 px of centroid noise, the hands of camera ``swapped`` exchanged."""
    rng = np.random.default_rng(seed)
    core = EffectorsCore(rig, agree_labels=agree)
    errs = []
    for _ in range(frames):
        t = TRUTH + rng.normal(0.0, 0.05, TRUTH.shape)
        blobs = {}
        for cam in rig:
            px = cam.project(t) + rng.normal(0.0, 0.5, (3, 2))
            if cam.name == swapped:
                px = px[[0, 2, 1]]
            blobs[cam.name] = (px, np.full(3, 0.9))
        errs.append(np.linalg.norm(core.points(blobs).points - t, axis=1))
    e = np.array(errs)
    assert np.isfinite(e).all() or not finite
    return np.sqrt(np.mean(e ** 2, axis=0)), core.relabelled_views


@pytest.mark.parametrize("rig_name", ["studio3", "room3"])
@pytest.mark.parametrize("bad", ["cam0", "cam1", "cam2"])
def test_a_view_with_swapped_hands_is_corrected(rig_name, bad):
    rig = CameraRig.load(config_dir() / "cameras" / f"{rig_name}.yaml")
    clean, _ = _run(rig, None, agree=True)
    fixed, relabelled = _run(rig, bad, agree=True)
    assert relabelled >= 20          # that one view, in (nearly) every frame: where both labellings
    #                                  reproject within 3 px the swap does no harm and is left alone
    assert (fixed <= clean + 0.002).all()                # as good as with correct labels
    assert fixed.max() < 0.01


def test_without_the_check_the_swapped_view_is_combined():
    """What the check prevents (the issue's 18 cm): cam0's swapped hands agree with cam1's under the
    wrong label along the stereo pair's epipolar lines."""
    rig = CameraRig.load(config_dir() / "cameras" / "studio3.yaml")
    worse, relabelled = _run(rig, "cam0", agree=False)
    assert relabelled == 0 and worse[1:].max() > 0.05


def test_two_views_have_no_majority():
    rig = CameraRig.load(config_dir() / "cameras" / "studio.yaml")
    _, relabelled = _run(rig, "cam1", agree=True, frames=5, finite=False)
    assert relabelled == 0


def test_three_views_two_cameras_plus_one_adding_a_camera_never_hurts():
    rig3 = CameraRig.load(config_dir() / "cameras" / "studio3.yaml")
    rig2 = CameraRig(rig3.cameras[:2], "first two")
    two, _ = _run(rig2, None, agree=True)
    three, _ = _run(rig3, "cam2", agree=True)
    assert (three <= two + 0.001).all()
