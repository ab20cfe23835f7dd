"""Over real sockets: the renderer's `view` is the end of the graph (the live view, which reads it,
is a viewer and ends nothing), so `--rate max` replays a video folder at the renderer's pace without
losing a tick, and the run ends by itself; `--video` holds one rendered picture per tick."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from kagami.capture.video import VideoFolderWriter
from kagami.runtime.cameras import CameraRig
from kagami.runtime.config import Graph
from kagami.runtime.paths import config_dir
from kagami.runtime.testing import private_pipeline, run_kagami


N = 24


def test_the_renderer_is_the_sink_families_end(tmp_path):
    graph = Graph.load(private_pipeline(tmp_path))
    running = ["capture", "blob-tracker", "triangulator", "pose-synthesiser", "renderer"]
    assert graph.sink_families(running) == ["view"]
    assert graph.sink_families(["capture", "renderer"]) == ["view"]
    assert graph.sink_families([*running, "live-view"]) == ["view"], "the live view reads view but ends nothing"


@pytest.mark.slow
@pytest.mark.timeout(180)
def test_rate_max_follows_the_renderer_and_loses_no_tick(tmp_path):
    rig = CameraRig.load(config_dir() / "cameras" / "studio.yaml")
    rng = np.random.default_rng(0)
    with VideoFolderWriter(tmp_path / "clip", rig, fps=30.0) as writer:
        for i in range(N):
            writer.write({c.name: rng.integers(0, 255, (480, 640, 3), dtype=np.uint8) for c in rig}, None)
    video = tmp_path / "run.avi"
    code, out = run_kagami("up", "--no-table", "--pipeline", str(private_pipeline(tmp_path)),
                           "--source", f"video:{tmp_path / 'clip'}", "--rate", "max",
                           "--only", "capture,renderer,live-view", "--set", "live-view.web_port=0",
                           "--set", "renderer.width=320", "--set", "renderer.height=240",
                           "--video", str(video), timeout=150)
    assert code == 0, out[-3000:]
    assert "capture reached the end of its source" in out
    cap = cv2.VideoCapture(str(video))
    frames = 0
    while cap.read()[0]:
        frames += 1
    assert frames == N, f"{frames} pictures for {N} ticks: rate max must wait for the renderer"
