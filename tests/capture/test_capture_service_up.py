"""`kagami up` with a video folder, over real sockets: the run ends by itself (exit 0) once the last
frame has gone through, rate max drops nothing, and a broken folder fails with the file's name."""
from __future__ import annotations

import os
import random
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from kagami.capture.video import VideoFolderWriter
from kagami.runtime.cameras import Camera, CameraRig

HERE = Path(__file__).resolve().parent
N = 30


def pipeline(tmp_path: Path, delay_s: float) -> Path:
    """capture -> a slow stand-in sink, on free-ish ports (other runs may use the default ones)."""
    base = random.Random(os.getpid()).randrange(20000, 32000, 10)  # under the ephemeral range (32768+)
    doc = {
        "cameras": str(HERE.parents[1] / "config" / "cameras" / "studio.yaml"), "bind_host": "127.0.0.1",
        "heartbeat_s": 0.5,
        "services": {
            "capture": {"module": "kagami.capture.service", "host": "127.0.0.1", "status_port": base,
                        "outputs": {"frames": {"port": base + 1, "per_camera": True, "hwm": 8},
                                    "truth": {"port": base + 2}},
                        "options": {"source": "synthetic"}},
            "sink": {"module": "capture_test_sink", "host": "127.0.0.1", "status_port": base + 3,
                     "inputs": {"frames": {"policy": "latest"}},
                     "outputs": {"acks": {"port": base + 4}},
                     "options": {"delay_s": delay_s, "out_path": str(tmp_path / "seen.txt")}},
        },
    }
    path = tmp_path / "pipeline.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


@pytest.fixture
def clip(tmp_path):
    rig = CameraRig([Camera.look_at(f"cam{i}", (i * 0.5 - 0.25, -1.2, 1.1), (0, 0, 1.0), image_size=(96, 72),
                                    focal_px=90.0) for i in range(2)])
    with VideoFolderWriter(tmp_path / "clip", rig, fps=30.0) as w:
        for i in range(N):
            w.write({c.name: np.full((72, 96, 3), 5 * i, np.uint8) for c in rig}, {"scenario": "x", "i": i})
    return tmp_path / "clip"


def up(tmp_path, *args, delay_s=0.0, timeout=60):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")])}
    return subprocess.run([sys.executable, "-m", "kagami.cli.main", "up", "--no-table",
                           "--pipeline", str(pipeline(tmp_path, delay_s)), *args],
                          capture_output=True, text=True, timeout=timeout, env=env)


def test_rate_max_replays_every_frame_and_ends_cleanly(tmp_path, clip):
    proc = up(tmp_path, "--source", f"video:{clip}", "--rate", "max", delay_s=0.02)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "capture reached the end of its source" in proc.stderr
    seen = [int(s) for s in (tmp_path / "seen.txt").read_text().split()]
    assert seen[-1] == N - 1, "the run ended only after the last frame reached the sink"
    assert seen == list(range(N)), "rate max: every frame, in order, none lost to a late subscriber"


def test_paced_replay_keeps_the_video_rate(tmp_path, clip):
    proc = up(tmp_path, "--source", f"video:{clip}", "--rate", "60")
    assert proc.returncode == 0, proc.stderr[-3000:]
    seen = [int(s) for s in (tmp_path / "seen.txt").read_text().split()]
    assert seen[0] == 0 and seen[-1] == N - 1, "first tick re-sent until the sink had it; ends after the last"
    assert len(seen) >= N - 3, "a fast sink at 60 fps sees (nearly) every frame"


def test_a_missing_video_fails_the_run_naming_the_file(tmp_path, clip):
    (clip / "cam1.mp4").unlink()
    proc = up(tmp_path, "--source", f"video:{clip}", "--only", "capture")
    assert proc.returncode != 0
    assert "cam1.mp4: no video for camera 'cam1'" in proc.stderr
