"""SyntheticSource over the studio API, and the rate meter."""
from __future__ import annotations

import numpy as np
import pytest

from kagami.capture.sources import SyntheticSource, open_source
from kagami.runtime.rates import RateMeter
from kagami.runtime.errors import SourceError

from test_capture_service import FakeStudio, small_rig


def test_the_studio_loops_by_default():
    src = open_source("synthetic", {"scenario": "door"}, rig=small_rig(), studio_factory=FakeStudio)
    ticks = [src.read() for _ in range(8)]
    assert [t.index for t in ticks] == list(range(8)) and [t.frame_index for t in ticks][-2:] == [0, 1]


def test_finite_script_then_end():
    src = open_source("synthetic", {"scenario": "door", "seed": 4, "fps": 10.0, "loop": False}, rig=small_rig(),
                      studio_factory=FakeStudio)
    assert isinstance(src, SyntheticSource) and not src.live and src.fps == 10.0
    ticks = [src.read() for _ in range(6)]
    assert src.read() is None and src.read() is None
    assert [t.index for t in ticks] == list(range(6)) == [t.frame_index for t in ticks]
    assert ticks[2].truth["scenario"] == "door" and ticks[2].truth["t_s"] == pytest.approx(0.2)
    assert sorted(ticks[0].images) == ["cam0", "cam1"]
    assert src.stats()["frames_read"] == 6


def test_loop_restarts_the_script():
    src = SyntheticSource(small_rig(), loop=True, studio_factory=FakeStudio)
    ticks = [src.read() for _ in range(14)]
    assert [t.frame_index for t in ticks] == [i % 6 for i in range(14)]
    assert ticks[-1].index == 13


def test_empty_script_is_an_error():
    with pytest.raises(SourceError, match="no frames"):
        SyntheticSource(small_rig(), studio_factory=lambda rig, **kw: FakeStudio(rig, n_frames=0, **kw))


def test_rate_meter():
    m = RateMeter(window=5)
    assert m.rate() == 0.0
    for k in range(10):
        m.tick(k * 0.04)
    assert m.rate() == pytest.approx(25.0)


def test_performer_height_and_clean_images_reach_the_studio():
    from kagami.runtime.cameras import CameraRig
    from kagami.runtime.paths import config_dir

    rig = CameraRig.load(config_dir() / "cameras" / "studio.yaml")
    tall = open_source("synthetic", {"scenario": "tea", "performer_height_m": 1.90, "noise": False}, rig=rig).read()
    ref = open_source("synthetic", {"scenario": "tea", "noise": False}, rig=rig).read()
    assert tall.truth["joints"]["head"][2] > ref.truth["joints"]["head"][2] + 0.05
    noisy = open_source("synthetic", {"scenario": "tea"}, rig=rig).read()
    diff = np.abs(noisy.images["cam0"].astype(int) - ref.images["cam0"].astype(int))
    assert diff.mean() > 1.0, "the default images carry sensor noise; noise=False ones do not"
