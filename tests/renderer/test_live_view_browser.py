"""The live view in a real headless browser (Debian's chromium) while the pipeline runs on the
studio: the room picture changes, camera pictures carry overlays, the status panel lists the
services; a screenshot is saved (out/img/live_view.png, shown in the README as docs/img/live_view.png),
the capture-to-browser latency is printed, `kagami snapshot` saves the view and `--video` the run."""
from __future__ import annotations

import json
import os
import signal
import time
import urllib.request

import cv2
import numpy as np
import pytest

from kagami.runtime.paths import project_root
from kagami.runtime.testing import KagamiProcess, private_pipeline, run_kagami

from browser import Browser, chromium_path, free_port

pytestmark = pytest.mark.slow
SERVICES = ["capture", "blob-tracker", "triangulator", "pose-synthesiser", "renderer", "live-view"]
# the overlay colours of kagami.renderer.overlay (BGR there), as RGB
OVERLAY_RGB = [(255, 200, 60), (80, 220, 80), (60, 120, 255)]


def _wait(predicate, timeout: float, what: str, up: KagamiProcess):
    give_up = time.monotonic() + timeout
    while time.monotonic() < give_up:
        value = predicate()
        if value:
            return value
        if up.proc.poll() is not None:
            raise AssertionError(f"the pipeline stopped while waiting for {what}:\n{up.wait(5)[1]}")
        time.sleep(0.5)
    raise AssertionError(f"{what} did not happen within {timeout} s")


def _open_live_view(url: str, up: KagamiProcess) -> Browser:
    """Wait for the page, open it in chromium, wait for three room pictures there."""
    def page_up():
        try:
            return urllib.request.urlopen(url, timeout=1).status == 200
        except OSError:
            return False

    _wait(page_up, 90, "the live view's page", up)
    browser = Browser(url)
    _wait(lambda: (browser.evaluate("window.kagami ? kagami.room.frames : 0") or 0) >= 3, 90,
          "three room pictures in the browser", up)
    return browser


@pytest.mark.timeout(240)
def test_live_view_in_chromium_while_the_pipeline_runs(tmp_path):
    if chromium_path() is None:
        pytest.skip("chromium is not installed (apt-get install chromium; scripts/setup.sh does it as root)")
    pipeline = private_pipeline(tmp_path)
    web_port = free_port()
    video = tmp_path / "run.mp4"
    up = KagamiProcess("up", "--pipeline", str(pipeline), "--no-table", "--duration", "150", "--scenario", "tea",
                       "--set", f"live-view.web_port={web_port}", "--video", str(video),
                       "--only", ",".join(SERVICES), "--log-dir", str(tmp_path / "logs"))
    url = f"http://127.0.0.1:{web_port}/"
    browser = None
    try:
        browser = _open_live_view(url, up)
        _wait(lambda: all((browser.evaluate(f"(kagami.cameras.{c} || {{}}).blobs") or 0) >= 1
                          for c in ("cam0", "cam1")),
              60, "camera pictures with blobs", up)

        # a picture caught while the next one loads has no pixels yet (hash None): the hashes are of
        # loaded pictures (on a busy machine the room picture is loading much of the time)
        def room_hash():
            return browser.evaluate("kagami.hash('#room')")
        first = (_wait(room_hash, 30, "a loaded room picture", up), browser.evaluate("kagami.room.frames"))
        time.sleep(3.0)
        assert browser.evaluate("kagami.room.frames") > first[1], "new room pictures keep arriving"
        _wait(lambda: room_hash() not in (None, first[0]), 30,
              "a room picture unlike the first (the performer moves)", up)

        overlay_px = sum(browser.evaluate(f"kagami.countColour('#cam-cam0 img', {list(c)}, 40)") for c in OVERLAY_RGB)
        assert overlay_px > 40, f"cam0's picture shows no overlays ({overlay_px} px of the overlay colours)"
        caption = browser.evaluate("document.querySelector('#cam-cam0 figcaption').textContent")
        assert "blob" in caption

        _wait(lambda: set(SERVICES) <= set(browser.evaluate("kagami.services") or []), 30,
              "every service in the status panel", up)
        rows = browser.evaluate("[...document.querySelectorAll('#services tbody tr')].map(r => r.cells[0].textContent)")
        assert set(SERVICES) <= set(rows)
        assert "no scene" in " ".join(browser.evaluate("kagami.missing")), "the missing engine is said"

        time.sleep(4.0)   # latency samples: the page reports them every second
        stats = json.loads(urllib.request.urlopen(url + "stats.json", timeout=5).read())
        room = stats["latency"]["room"]
        print(f"\ncapture -> browser latency, room picture: p50 {room['p50_ms']:.1f} ms, p90 {room['p90_ms']:.1f} ms "
              f"over {room['n']} pictures (goal: p50 <= 100 ms)")
        for stream, figures in sorted(stats["latency"].items()):
            print(f"  {stream}: p50 {figures['p50_ms']:.1f} ms (n={figures['n']}); capture -> ready p50 "
                  f"{figures.get('at_ready_p50_ms', float('nan')):.1f} ms, -> sent by the server p50 "
                  f"{figures.get('at_send_p50_ms', float('nan')):.1f} ms")

        png = browser.screenshot()
        shot = project_root() / "out" / "img" / "live_view.png"
        shot.parent.mkdir(parents=True, exist_ok=True)
        shot.write_bytes(png)
        picture = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)
        assert picture is not None and picture.shape[1] >= 1000
        print(f"screenshot: {shot}")

        snap = tmp_path / "snap.png"
        code, out = run_kagami("snapshot", "-o", str(snap), "--pipeline", str(pipeline), timeout=30)
        assert code == 0, out
        assert cv2.imread(str(snap)).shape == (480, 640, 3)
    finally:
        try:
            if browser is not None:
                browser.close()
        finally:  # the pipeline stops even when the browser did not close cleanly
            if up.proc.poll() is None:
                os.killpg(up.proc.pid, signal.SIGINT)
            code, out = up.wait(30)
    assert code == 0, out
    assert "live view is at " + url in out
    cap = cv2.VideoCapture(str(video))
    assert cap.isOpened() and cap.get(cv2.CAP_PROP_FRAME_COUNT) > 10, "the run was written to the video"


@pytest.mark.timeout(240)
def test_live_view_latency_with_a_camera_like_source(tmp_path):
    """The same page fed by a Motion-JPEG video folder (what a USB camera delivers, decoded by
    capture) instead of the synthetic studio's drawing: the latency a user with real cameras sees is
    printed beside the studio's (a figure, not asserted: it depends on the machine's load)."""
    if chromium_path() is None:
        pytest.skip("chromium is not installed (apt-get install chromium; scripts/setup.sh does it as root)")
    clip = tmp_path / "clip"
    code, out = run_kagami("studio", "export", "--scenario", "tea", "--codec", "mjpg", "--seconds", "8",
                           "-o", str(clip), timeout=180)
    assert code == 0, out
    pipeline = private_pipeline(tmp_path)
    web_port = free_port()
    up = KagamiProcess("up", "--pipeline", str(pipeline), "--no-table", "--duration", "120",
                       "--source", f"video:{clip}", "--loop", "--set", f"live-view.web_port={web_port}",
                       "--only", ",".join(SERVICES), "--log-dir", str(tmp_path / "logs"))
    url = f"http://127.0.0.1:{web_port}/"
    browser = None
    try:
        browser = _open_live_view(url, up)
        time.sleep(8.0)   # latency samples: the page reports them every second
        stats = json.loads(urllib.request.urlopen(url + "stats.json", timeout=5).read())
        room = stats["latency"]["room"]
        assert room["n"] > 0 and room["p50_ms"] > 0, stats
        print(f"\nMotion-JPEG source: capture -> browser latency, room picture: p50 {room['p50_ms']:.1f} ms, "
              f"p90 {room['p90_ms']:.1f} ms over {room['n']} pictures (goal: p50 <= 100 ms)")
    finally:
        try:
            if browser is not None:
                browser.close()
        finally:
            if up.proc.poll() is None:
                os.killpg(up.proc.pid, signal.SIGINT)
            code, out = up.wait(30)
    assert code == 0, out
