"""A video folder whose file ends before its announced frame count, found mid-run (``verify:
false``): the run stops with exit code 2 and an error naming the file and the frame, every process
ends, and the recording made meanwhile is complete and readable."""
from __future__ import annotations

import pytest

from kagami.runtime.testing import run_kagami

from faultkit import Up, write_pipeline

pytestmark = pytest.mark.slow

PORT_OFFSET = 18500   # ports 24100-24496


def test_a_video_truncated_mid_run_ends_the_run_clearly_and_leaves_a_valid_recording(tmp_path):
    from kagami.recorder.reader import Recording

    folder = tmp_path / "video"
    code, out = run_kagami("studio", "export", "--scenario", "tea", "-o", str(folder), "--seconds", "4",
                           "--codec", "mjpg", timeout=120)
    assert code == 0, out
    data = (folder / "cam1.avi").read_bytes()
    (folder / "cam1.avi").write_bytes(data[: len(data) // 2])   # about frame 60 of 120
    path = write_pipeline(tmp_path / "pipeline.yaml", PORT_OFFSET)
    up = Up("--pipeline", str(path), "--source", f"video:{folder}", "--set",
            "capture.verify=false", "--record", str(tmp_path / "run.mcap"), "--duration", "90")
    try:
        code, _ = up.wait(timeout=120)
    finally:
        up.kill()
    out = up.output()
    assert code == 2, out[-3000:]
    assert f"{folder / 'cam1.avi'}: truncated or corrupt: frame" in out, out[-3000:]
    assert "pipeline stopped: capture stopped with an error it cannot recover from" in out, out[-3000:]
    assert "could not be killed" not in out and "did not stop" not in out, out[-3000:]
    rec = Recording(tmp_path / "run.mcap")
    assert rec.complete, "the recording has no summary: it was not finished"
    families = {t.split("/", 1)[0] for t in rec.topics}
    assert {"frames", "skeleton"} <= families, rec.counts
    assert sum(n for t, n in rec.counts.items() if t.startswith("frames/")) > 0
