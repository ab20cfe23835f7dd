"""The whole pipeline as a user starts it: `kagami up` on the synthetic studio, every stage that
exists as its own process over real sockets, looked at with `tap` and `status`."""
from __future__ import annotations

import json
import signal

from conftest import run_kagami

STAGES = ["capture", "blob-tracker", "triangulator", "pose-synthesiser"]


def test_up_runs_the_synthetic_studio_through_every_stage(kagami):
    up = kagami("up", "--duration", "90", "--no-table", "--scenario", "tea")

    # the skeleton arrives, having passed through every stage in order
    code, out = run_kagami("tap", "skeleton", "--count", "10", "--json", "--timeout", "40", timeout=60)
    assert code == 0, out
    rows = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
    assert len(rows) == 10
    assert [hop[0] for hop in rows[-1]["trace"]] == STAGES
    assert set(rows[-1]["body"]["joints"]) >= {"head", "neck", "left_shoulder", "right_elbow", "left_hand"}

    # every stream of the running graph matches its schema
    code, out = run_kagami("tap", "frames", "truth", "blobs", "markers", "effectors", "skeleton", "status",
                           "--validate", "--quiet", "--count", "120", "--timeout", "20", timeout=60)
    assert code == 0, out
    assert "120 messages checked, 0 invalid, 0 malformed" in out

    # every stage is up, beating, and has seen no malformed input
    code, out = run_kagami("status", "--json", "--wait", "3", timeout=30)
    status = {row["service"]: row for row in json.loads(out)}
    for stage in STAGES:
        assert status[stage]["state"] == "running", status[stage]
        assert status[stage]["malformed"] == 0 and status[stage]["published"] > 0, status[stage]
    assert status["renderer"]["state"] == "down"  # not built yet: skipped, shown as down

    up.proc.send_signal(signal.SIGINT)
    code, out = up.wait(15)
    assert code == 0, out[-3000:]
    assert "pipeline stopped: stopped by SIGINT" in out
