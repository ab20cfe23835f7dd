"""The blob tracker's accuracy goals on the synthetic studio (a regression here fails the build).

Each scenario is run over a window holding its hardest scripted moments (hands crossing, a hand over
the face, a hand leaving the view), the tracker starting cold at the window's first frame (which is
also the "camera starts mid-run" case).  Goals (the issue's): label right in >= 99 % of the frames
where the part is visible, median centroid error <= 1.5 px, no swap longer than 3 frames inside the
``cross`` / ``hand_over_face`` phases.
"""
import pytest

from kagami.blob_tracker.evaluate import run_scenario
from kagami.runtime.cameras import CameraRig
from kagami.runtime.paths import config_dir

studio = pytest.importorskip("kagami.studio.studio")

WINDOWS = {               # scenario -> frames (scripted phases inside)
    "tea": range(440, 680),           # reach, cross, lift, hand_over_face, lower
    "handshake": range(400, 700),     # reach, cross, uncross, hand_over_face
    "door": range(0, 150),            # rest, reach, grasp, open_door
    "turntable": range(60, 180),      # raise, hold, turn_left (the panel in the hands)
}


@pytest.fixture(scope="module")
def rig():
    return CameraRig.load(config_dir() / "cameras" / "studio.yaml")


@pytest.mark.parametrize("scenario", sorted(WINDOWS))
def test_accuracy_goals_on_the_studio(rig, scenario):
    st = studio.Studio(rig, scenario, seed=0, fps=30.0)
    res = run_scenario(st, rig, scenario, frames=WINDOWS[scenario], time_baseline=False)
    report = {lab: (s.visible, round(100 * s.accuracy, 2), round(s.median(), 2), s.longest_swap)
              for lab, s in res.labels.items()}
    for lab, s in res.labels.items():
        assert s.visible > 0.3 * len(WINDOWS[scenario]), report
        assert s.accuracy >= 0.99, report
        assert s.median() <= 1.5, report
        assert s.longest_swap <= 3, report


def test_bench_prints_accuracy_and_speed_beside_the_baseline(capsys, tmp_path):
    from kagami.blob_tracker import bench
    assert bench.main(["--scenario", "door", "--frames", "20", "--shots", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "baseline" in out and "ratio" in out and "door       left_hand" in out
    assert list(tmp_path.glob("tracker_door_*.png"))
