"""`kagami bench pipeline`'s arithmetic: per-hop wait and work from a trace, lost ticks, drops before
the renderer, the table's ratios to the baseline, and the picture (the runs themselves are the
bench's: `kagami bench pipeline --configs 2x30 --duration 5`)."""
from __future__ import annotations

import cv2
import pytest

from kagami.launch.bench_pipeline import Result, RunConfig, _hops, parse_config, report
from kagami.launch.bench_pipeline_plot import plot
from kagami.runtime.errors import KagamiError

MS = 1_000_000


def _trace(t0):
    return [["capture", t0, t0 + 1 * MS], ["blob-tracker.cam0", t0 + 2 * MS, t0 + 12 * MS],
            ["triangulator", t0 + 13 * MS, t0 + 14 * MS], ["pose-synthesiser", t0 + 15 * MS, t0 + 16 * MS]]


def _result(config, latency, dropped):
    rows = [(0.0, k, k * 33 * MS, _trace(k * 33 * MS)) for k in range(5)]
    return Result(config=config, cameras=2, fps=30.0, tracker="single", seconds=1.0, latency_ms=latency,
                  hops=_hops(rows), skeletons=len(latency), lost_ticks=1, dropped=dropped,
                  cpu_pct={"capture": 10.0, "blob-tracker": 30.0}, load=1.0)


def test_hops_split_each_stage_into_wait_and_work():
    hops = _hops([(0.0, 0, 0, _trace(0))])
    assert hops["blob-tracker"] == {"wait_ms": [1.0], "work_ms": [10.0]}
    assert list(hops) == ["blob-tracker", "triangulator", "pose-synthesiser"]


def test_report_gives_ratios_to_the_first_configuration_and_counts_drops_before_the_renderer(tmp_path):
    base = _result("2x30", [10.0] * 99 + [20.0], {"blob-tracker": 0, "renderer": 7, "live-view": 4})
    other = _result("2x60", [20.0] * 99 + [40.0], {"blob-tracker": 3, "renderer": 9})
    assert base.drops_before_renderer() == 0 and other.drops_before_renderer() == 3
    text = report([base, other])
    row = next(line for line in text.splitlines() if line.startswith("2x60 "))
    assert "    2.00 " in row                       # p50 twice the baseline's
    assert "blob-tracker wait 1.0 + work 10.0" in text
    assert "blob-tracker 30 (3.0)" in text     # 30 % of a core at 100 skeletons/s: 3 ms each
    img = cv2.imread(str(plot([base, other], tmp_path / "p.png")))
    assert img is not None and img.shape[1] == 1100 and (img < 250).any()


def test_configuration_names_give_rig_rate_replicas_opencv_threads_and_a_slow_consumer():
    assert parse_config("2x30") == RunConfig("studio.yaml", 30.0, "single", None, None)
    assert parse_config("4x30/pc/cv0") == RunConfig("studio4.yaml", 30.0, "per_camera", 0, None)
    assert parse_config("2x60/cv2/slow5") == RunConfig("studio.yaml", 60.0, "single", 2, 5.0)
    assert parse_config("2x30/slow2.5/pc").replicas == "per_camera"
    with pytest.raises(KagamiError, match="unknown '3x30'"):
        parse_config("3x30")
    with pytest.raises(KagamiError, match="unknown part 'cvx'"):
        parse_config("2x30/cvx")
    with pytest.raises(KagamiError, match="unknown part 'slow0'"):
        parse_config("2x30/slow0")
