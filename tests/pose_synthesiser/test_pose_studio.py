"""Accuracy on the synthetic studio: the relaxation's elbows and shoulders against the truth."""
import numpy as np
import pytest

from kagami.pose_synthesiser import bench


@pytest.fixture(scope="module")
def results():
    out = {}
    for sc in bench.SCENARIOS:
        frames = bench.studio_frames(sc, fps=30.0, seed=0)[::4]          # the whole script, 7.5 fps
        out[sc] = bench.evaluate(frames, {"height_m": 1.7}, noise_m=0.005, seed=0)
    return out


@pytest.mark.parametrize("scenario", bench.SCENARIOS)
def test_elbows_and_shoulders_near_the_truth(results, scenario):
    runs = results[scenario]
    relax = runs["relax warm"]
    elbow = np.ravel(relax.elbow)
    assert np.median(elbow) < 0.04, "the brief's aim is 6 cm; the studio gives ~1.5 cm"
    assert np.percentile(elbow, 90) < 0.07
    assert np.median(np.ravel(relax.shoulder)) < 0.04
    assert relax.link_err <= 1e-3 and runs["relax cold"].link_err <= 1e-3
    assert np.median(elbow) < np.median(np.ravel(runs["fabrik warm"].elbow))


def test_bench_main_prints_the_table(capsys, tmp_path):
    code = bench.main(["--scenario", "turntable", "--frames", "20", "--plot", str(tmp_path / "e.png"),
                       "--draw", str(tmp_path / "p.png")])
    out = capsys.readouterr().out
    assert code == 0
    assert "relax warm" in out and "fabrik cold" in out and "us/frame" in out
    assert (tmp_path / "e.png").stat().st_size > 1000 and (tmp_path / "p.png").stat().st_size > 1000
