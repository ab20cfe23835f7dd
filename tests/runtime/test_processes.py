"""The runtime over real sockets between real processes: `kagami up`, `tap`, `status`, restarts."""
from __future__ import annotations

import json
import os
import signal
import threading
import time

import msgpack
import numpy as np
import pytest
import zmq

from pathlib import Path

from kagami.runtime.testing import run_kagami, wait_for

from kagami.runtime.messages import Message, decode, encode

TOY_PIPELINE = Path(__file__).resolve().parent / "toy_pipeline.yaml"
TOY = ("--pipeline", str(TOY_PIPELINE))
TICKS = "tcp://127.0.0.1:15600"
STATUS = {"ticker": "tcp://127.0.0.1:15690", "echo": "tcp://127.0.0.1:15691"}


class Heartbeats:
    """Collects status heartbeats in a background thread (the test's own SUB socket)."""

    def __init__(self, *endpoints):
        self.ctx = zmq.Context()
        self.sub = self.ctx.socket(zmq.SUB)
        self.sub.setsockopt(zmq.SUBSCRIBE, b"status/")
        for e in endpoints:
            self.sub.connect(e)
        self.latest: dict[str, dict] = {}
        self.all: list[dict] = []
        self._stop = False
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        while not self._stop:
            if self.sub.poll(50):
                body = decode(self.sub.recv_multipart()).body
                body["_t"] = time.monotonic()
                self.latest[body["instance"]] = body
                self.all.append(body)

    def close(self):
        self._stop = True
        self.thread.join(2)
        self.sub.close(0)
        self.ctx.term()


@pytest.fixture
def beats():
    hb = Heartbeats(*STATUS.values())
    yield hb
    hb.close()


def _pid_alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_two_processes_exchange_messages_and_tap_decodes_them(kagami):
    up = kagami("up", *TOY, "--duration", "120", "--no-table")
    code, out = run_kagami("tap", "echoes", *TOY, "--count", "5", "--json", "--timeout", "60", timeout=90)
    assert code == 0, out
    rows = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
    assert len(rows) == 5
    ns = [r["body"]["n"] for r in rows]
    assert ns == sorted(ns) and ns[-1] - ns[0] == 4  # consecutive: nothing lost on the way
    assert [hop[0] for hop in rows[0]["trace"]] == ["ticker", "echo"]
    assert rows[0]["schema"] == "tick" and rows[0]["seq"] == rows[0]["body"]["n"]
    up.proc.send_signal(signal.SIGINT)
    code, out = up.wait(10)
    assert code == 0, out


def test_tap_latency_and_hz(kagami):
    kagami("up", *TOY, "--duration", "120", "--no-table")
    code, out = run_kagami("tap", "echoes", *TOY, "--latency", "--count", "20", "--timeout", "60", timeout=90)
    assert code == 0, out
    assert "ticker->echo" in out and "end-to-end" in out
    code, out = run_kagami("tap", "ticks", *TOY, "--hz", "--duration", "2.5", timeout=30)
    rate = float(out.strip().splitlines()[-1].split("average rate:")[1].split()[0])
    assert 35 < rate < 65  # the ticker runs at 50 Hz


def _publisher(stop, bodies):
    """Bind the ticks port and keep sending `bodies` (round robin) until `stop` is set."""
    ctx = zmq.Context()
    pub = ctx.socket(zmq.PUB)
    pub.bind(TICKS)
    i = 0
    while not stop.is_set():
        frames = bodies[i % len(bodies)](i)
        pub.send_multipart(frames)
        i += 1
        time.sleep(0.02)
    pub.close(0)
    ctx.term()


def _tick(i, n=None):
    return encode(Message("ticks", "tick", 1, i, time.time_ns(), [["test", 0, 0]],
                          {"n": i if n is None else n, "payload": np.zeros(4, np.uint8)}))


def test_validate_reports_messages_that_break_their_schema():
    stop = threading.Event()
    t = threading.Thread(target=_publisher, args=(stop, [lambda i: _tick(i), lambda i: _tick(i, n="not a number")]))
    t.start()
    try:
        code, out = run_kagami("tap", "ticks", *TOY, "--validate", "--count", "10", "--timeout", "10", timeout=30)
    finally:
        stop.set()
        t.join()
    assert code == 1, out
    assert "INVALID ticks" in out and "n: 'not a number' is not of type 'integer'" in out
    assert "ok ticks" in out
    assert "10 messages checked, 5 invalid" in out


def _garbage(i):
    good = _tick(i)
    kind = i % 6
    if kind == 0:
        return [b"ticks" + os.urandom(37)]  # one frame of random bytes (after the topic prefix)
    if kind == 5:
        return [b"ticks", os.urandom(64)]  # random bytes where the map should be
    if kind == 1:
        return [b"ticks", b"\xc1\xc1\xc1 not msgpack"]
    if kind == 2:
        return [b"ticks", msgpack.packb({"n": 1})]  # no envelope
    if kind == 3:
        return [good[0], good[1], b"\x00" * 3]  # buffer of the wrong size
    return good


def test_malformed_input_is_counted_and_logged_and_never_crashes_the_receiver(kagami, beats):
    up = kagami("up", *TOY, "--only", "echo", "--duration", "120", "--no-table")
    stop = threading.Event()
    t = threading.Thread(target=_publisher, args=(stop, [_garbage]))
    t.start()
    try:
        hb = wait_for(lambda: (b := beats.latest.get("echo")) and b["malformed"] >= 12 and b["published"] >= 3 and b,
                      timeout=60, what="echo to count malformed input and keep echoing")
    finally:
        stop.set()
        t.join()
    assert hb["restarts"] == 0 and hb["state"] == "running"
    assert hb["last_error"].startswith("malformed")
    up.proc.send_signal(signal.SIGTERM)
    code, out = up.wait(10)
    assert code == 0
    for fragment in ("not valid msgpack", "missing envelope fields", "holds 3 bytes", "at least 2 frames"):
        assert fragment in out, f"{fragment!r} not logged:\n{out[-3000:]}"


def test_a_killed_service_is_restarted_after_a_short_backoff_and_counted(kagami, beats):
    up = kagami("up", *TOY, "--duration", "150", "--no-table")
    first = wait_for(lambda: beats.latest.get("ticker"), timeout=60, what="ticker heartbeat")
    os.kill(first["pid"], signal.SIGKILL)
    again = wait_for(lambda: (b := beats.latest.get("ticker")) and b["pid"] != first["pid"] and b, timeout=60,
                     what="ticker to come back")
    assert again["restarts"] == 1
    # the first restart waits the shortest backoff, not the 5 s cap (how long the new process then
    # takes to import is the machine's: figures like that belong in benchmarks, not here)
    assert "ticker died (signal 9); restarting in 0.2 s" in up.output(), up.output()[-3000:]
    # and the pipeline flows again through it
    wait_for(lambda: beats.latest["echo"]["received"] > 0 and beats.latest["ticker"]["published"] > 5, timeout=30,
             what="ticks to flow again")


def test_a_service_stopped_from_outside_is_restarted_not_taken_as_finished(kagami, beats):
    kagami("up", *TOY, "--duration", "150", "--no-table")
    first = wait_for(lambda: beats.latest.get("echo"), timeout=60, what="echo heartbeat")
    os.kill(first["pid"], signal.SIGTERM)
    again = wait_for(lambda: (b := beats.latest.get("echo")) and b["pid"] != first["pid"] and b, timeout=60,
                     what="echo to be restarted")
    assert again["restarts"] == 1


def test_every_verb_has_help():
    for verb in (["up"], ["tap"], ["status"], ["graph"], ["accuracy"], ["bench"], ["bench", "bus"],
                 ["calibrate", "cameras"], ["calibrate", "skin"], ["studio", "export"], ["run-service"]):
        code, out = run_kagami(*verb, "--help", timeout=30)
        assert code == 0 and "usage" in out.lower(), (verb, out[-500:])


def test_sigterm_to_up_leaves_no_child_after_5s(kagami, beats):
    up = kagami("up", *TOY, "--duration", "60", "--no-table")
    wait_for(lambda: {"ticker", "echo"} <= set(beats.latest), timeout=60, what="both heartbeats")
    pids = [beats.latest[n]["pid"] for n in ("ticker", "echo")]
    t0 = time.monotonic()
    up.proc.send_signal(signal.SIGTERM)
    up.wait(5)
    wait_for(lambda: not any(_pid_alive(p) for p in pids), timeout=max(0.1, 5 - (time.monotonic() - t0)),
             what="children to exit")


def test_a_wrong_option_stops_up_with_a_clear_error():
    code, out = run_kagami("up", *TOY, "--set", "ticker.rat_hz=3", "--duration", "5", timeout=30)
    assert code == 2
    assert "unknown option 'rat_hz'" in out and "known options: crash_after, max_ticks, payload_bytes, rate_hz" in out


def test_a_source_that_finishes_ends_the_pipeline_with_exit_0():
    code, out = run_kagami("up", *TOY, "--set", "ticker.max_ticks=20", "--duration", "30", "--no-table", timeout=40)
    assert code == 0, out
    assert "ticker reached the end of its source" in out


def test_status_shows_running_services_and_down_ones(kagami, beats):
    kagami("up", *TOY, "--only", "ticker", "--duration", "120", "--no-table")
    wait_for(lambda: beats.latest.get("ticker"), timeout=60, what="ticker heartbeat")
    code, out = run_kagami("status", *TOY, "--wait", "1.5", timeout=20)
    assert code == 0, out
    lines = {line.split()[0]: line for line in out.splitlines()[1:]}
    assert " running " in lines["ticker"] and " down" in lines["echo"]


def test_graph_lists_services_topics_and_endpoints():
    code, out = run_kagami("graph", *TOY, timeout=20)
    assert code == 0
    assert "ticker" in out and "bind tcp://127.0.0.1:15600" in out and "from ticker @ tcp://127.0.0.1:15600" in out


def _pipeline_with_liveness(tmp_path, liveness_s: float) -> tuple[str, str]:
    """The toy graph with a short liveness time (its camera path made absolute for the copy)."""
    text = TOY_PIPELINE.read_text().replace(
        "cameras: ../../config/cameras/studio.yaml",
        f"cameras: {TOY_PIPELINE.parents[2] / 'config' / 'cameras' / 'studio.yaml'}")
    path = tmp_path / "pipeline.yaml"
    path.write_text(text + f"liveness_s: {liveness_s}\n")
    return "--pipeline", str(path)


@pytest.mark.slow
def test_a_hung_service_is_shown_stalled_then_killed_and_restarted(kagami, beats, tmp_path):
    up = kagami("up", *_pipeline_with_liveness(tmp_path, 3.0), "--duration", "200", "--no-table")
    first = wait_for(lambda: beats.latest.get("echo"), timeout=60, what="echo heartbeat")
    os.kill(first["pid"], signal.SIGSTOP)
    t_stop = time.monotonic()
    try:
        code, out = run_kagami("status", *_pipeline_with_liveness(tmp_path, 3.0), "--wait", "1.5", timeout=20)
        echo_line = next(line for line in out.splitlines() if line.startswith("echo"))
        assert " down" in echo_line or "stalled" in echo_line, out
        again = wait_for(lambda: (b := beats.latest.get("echo")) and b["pid"] != first["pid"] and b,
                         timeout=90, what="the hung echo to be killed and restarted")
    finally:
        try:
            os.kill(first["pid"], signal.SIGCONT)
        except ProcessLookupError:
            pass
    assert again["restarts"] == 1
    assert again["_t"] - t_stop >= 3.0, "restarted before liveness_s had passed"
    assert not _pid_alive(first["pid"])
    wait_for(lambda: beats.latest["echo"]["received"] > 0, timeout=60, what="ticks to reach the new echo")
    up.proc.send_signal(signal.SIGTERM)
    code, out = up.wait(15)
    assert "echo sent no heartbeat for" in out and "hung" in out, out[-2000:]


@pytest.mark.slow
def test_a_service_continued_before_liveness_recovers_by_itself(kagami, beats, tmp_path):
    kagami("up", *_pipeline_with_liveness(tmp_path, 20.0), "--duration", "150", "--no-table")
    first = wait_for(lambda: beats.latest.get("echo"), timeout=60, what="echo heartbeat")
    os.kill(first["pid"], signal.SIGSTOP)
    time.sleep(2.0)
    silent_since = beats.latest["echo"]["_t"]
    os.kill(first["pid"], signal.SIGCONT)
    back = wait_for(lambda: (b := beats.latest.get("echo")) and b["_t"] > silent_since + 0.5 and b,
                    timeout=60, what="echo to beat again")
    assert back["pid"] == first["pid"] and back["restarts"] == 0


def _niceness(pid: int) -> int:
    """The niceness of a process (field 19 of /proc/<pid>/stat)."""
    stat = Path(f"/proc/{pid}/stat").read_text()
    return int(stat.rsplit(")", 1)[1].split()[16])


def test_a_service_runs_at_the_niceness_the_graph_gives_it(kagami, beats, tmp_path):
    """`nice:` in the graph: that service yields the CPU (the renderer does, so a busy machine slows
    the picture, not the pipeline); the others keep the normal priority."""
    flag, path = _pipeline_with_liveness(tmp_path, 10.0)
    text = Path(path).read_text().replace("    module: toy_echo\n", "    module: toy_echo\n    nice: 7\n")
    Path(path).write_text(text)
    up = kagami("up", flag, path, "--duration", "120", "--no-table")
    echo = wait_for(lambda: beats.latest.get("echo"), timeout=60, what="echo heartbeat")
    ticker = wait_for(lambda: beats.latest.get("ticker"), timeout=60, what="ticker heartbeat")
    assert _niceness(echo["pid"]) == max(7, os.nice(0))
    assert _niceness(ticker["pid"]) == os.nice(0)
    up.proc.send_signal(signal.SIGTERM)
    up.wait(15)


def test_the_sources_start_once_the_stages_beat(kagami, beats, tmp_path):
    """A stage that takes 3 s to start still hears a short source from its first ticks: `up` starts
    the sources only once every stage sends heartbeats (ZeroMQ drops what is published before a
    subscriber has connected; before, the ticker's 100 ticks were over before the echo listened)."""
    flag, path = _pipeline_with_liveness(tmp_path, 10.0)
    Path(path).write_text(Path(path).read_text().replace("module: toy_echo", "module: toy_slow_echo"))
    code, out = run_kagami("up", flag, path, "--set", "ticker.max_ticks=100", "--duration", "60",
                           "--no-table", timeout=90)
    assert code == 0, out[-3000:]
    assert "reached the end of its source" in out
    echoed = max((b["published"] for b in beats.all if b["instance"] == "echo"), default=0)
    assert echoed >= 90, f"the echo published {echoed} of the ticker's 100 ticks"


def test_a_stage_that_dies_at_start_does_not_hold_the_sources_back(kagami, tmp_path):
    """The sources wait for the stages' heartbeats, but not for a stage that has died: it is
    restarted (and reported) while the pipeline runs, instead of the sources waiting out 60 s."""
    flag, path = _pipeline_with_liveness(tmp_path, 10.0)
    Path(path).write_text(Path(path).read_text().replace("module: toy_echo", "module: toy_broken_echo"))
    code, out = run_kagami("up", flag, path, "--set", "ticker.max_ticks=20", "--duration", "120",
                           "--no-table", timeout=150)
    assert "reached the end of its source" in out, out[-3000:]
    assert "sent no heartbeat" not in out
    assert "echo died" in out


def test_a_stage_whose_module_cannot_be_imported_is_named_before_anything_starts(tmp_path):
    flag, path = _pipeline_with_liveness(tmp_path, 10.0)
    Path(path).write_text(Path(path).read_text().replace("module: toy_echo", "module: toy_unimportable"))
    code, out = run_kagami("up", flag, path, "--duration", "30", "--no-table", timeout=60)
    assert code == 2, out[-3000:]
    assert "'toy_unimportable' fails to import: ImportError: libGL.so.1" in out
    assert "Traceback" not in out and "started ticker" not in out
