"""Stages started as separate processes in any order (as docker-compose starts them): a stage
after the triangulator that starts once the first tick has passed it still gets every tick of a
replay, because the re-sent first tick is answered again (kagami.triangulator.shell.FirstGroupEcho)."""
from __future__ import annotations

import json
import time

import pytest

from kagami.runtime.bus import Subscriber
from kagami.runtime.messages import decode
from kagami.runtime.testing import run_kagami

pytestmark = pytest.mark.slow

FRAMES = 30
EARLY = ("blob-tracker", "triangulator")
LATE = ("affordance-engine", "pose-synthesiser")


def _collect(sub: Subscriber, seqs: list, until: float) -> None:
    while time.monotonic() < until and sub.wait(0.05):
        while (frames := sub.recv_frames_nowait()) is not None:
            seqs.append(decode([bytes(f) for f in frames]).seq)


@pytest.mark.timeout(240)
def test_stages_that_start_after_the_first_tick_passed_still_get_every_tick(kagami, tmp_path):
    clip = tmp_path / "clip"
    code, out = run_kagami("studio", "export", "--scenario", "tea", "--frames", str(FRAMES),
                           "--codec", "mjpg", "-o", str(clip), timeout=120)
    assert code == 0, out
    cams = str(clip / "cameras.yaml")
    running = ",".join(("capture", *EARLY, *LATE))
    service = lambda name, *extra: kagami("run-service", name, "--cameras", cams,  # noqa: E731
                                          "--running", running, *extra)
    effectors = Subscriber(["tcp://127.0.0.1:5620"], ["effectors"])
    skeleton = Subscriber(["tcp://127.0.0.1:5640"], ["skeleton"])
    try:
        early = [service(name) for name in EARLY]
        capture = service("capture", "--options", json.dumps(
            {"source": f"video:{clip}", "rate": "max", "start_wait_s": 30}))
        first: list[int] = []
        deadline = time.monotonic() + 90
        while not first and time.monotonic() < deadline:
            _collect(effectors, first, time.monotonic() + 0.5)
        assert first[:1] == [0], "the first tick never passed the triangulator"
        late = [service(name) for name in LATE]   # they missed tick 0's first pass
        seqs: list[int] = []
        deadline = time.monotonic() + 150
        while capture.proc.poll() is None and time.monotonic() < deadline:
            _collect(skeleton, seqs, time.monotonic() + 0.5)
        _collect(skeleton, seqs, time.monotonic() + 1.0)
        code, log = capture.wait(10)
        assert code == 0, log
        assert "reported nothing within" not in log, log   # the handshake did not give up: tick 0 got through
        # rate max, window 1: each tick went out only once the previous one reached the end of the
        # pipeline (the late stages' scene or skeleton); a lost tick would have stalled the source
        assert "took nothing for" not in log and f"done, {FRAMES} tick(s) published" in log, log
        # this test's own subscriber joined the late pose synthesiser's socket as late as any client
        # (ZeroMQ reconnects every 100 ms): the first skeletons may pass before it is connected, but
        # from its first one on it got every tick to the last
        got = sorted(set(seqs))
        assert got and got == list(range(got[0], FRAMES)), seqs
        assert all(p.proc.poll() is None for p in early + late)
    finally:
        effectors.close()
        skeleton.close()
