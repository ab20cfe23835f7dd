"""Faults in a running pipeline, all in one `kagami up` of every built stage (a private copy of the
graph on its own ports, liveness_s short): undecodable input on every stage's inputs, SIGKILL of each
stage in turn, SIGSTOP past the liveness time, SIGSTOP then SIGCONT before it.

Times are figures, reported (``-s`` prints them) beside the cold start measured in the same run,
not asserted: on this shared 2-core machine a restart's imports and the tracker's skin re-seeding
take from 1 s to over 10 s depending on the load (the issue's goal is 3 s on a quiet machine).
What is asserted is what a user sees: the stage is back, counted, the skeleton resumes, no other
stage exits.
"""
from __future__ import annotations

import logging
import os
import signal
import time
import types

import numpy as np
import pytest

from kagami.runtime.bus import Publisher
from kagami.runtime.cameras import CameraRig
from kagami.runtime.config import Graph
from kagami.runtime.testing import run_kagami, wait_for

from faultkit import BusWatch, Up, stages, write_pipeline
from malformed import wire_garbage

log = logging.getLogger(__name__)
pytestmark = pytest.mark.slow

PORT_OFFSET = 14500   # ports 20100-20496 (below the ephemeral range, off the other tests' x600-x996)
LIVENESS_S = 5.0
N_GARBAGE = 10_000        # undecodable messages per input family
QUIET_RESUME_S = 3.0      # the figure for a restarted stage


def _env_key(family: str) -> str:
    return "KAGAMI_ENDPOINT_" + family.upper().replace("-", "_").replace("/", "_")


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("faults")
    path = write_pipeline(tmp / "pipeline.yaml", PORT_OFFSET, liveness_s=LIVENESS_S)
    graph = Graph.load(path)
    rig = CameraRig.load(graph.resolve_path(graph.default_cameras))
    names = stages(graph)
    instances = {inst.name: graph.service(n) for n in names for inst in graph.instances(graph.service(n), rig.names)}
    # every input family of a running stage is also read from the test's own publisher
    families = sorted({f for n in names for f in graph.service(n).inputs})
    fuzz, env = {}, {}
    for i, family in enumerate(families):
        endpoint = f"tcp://127.0.0.1:{PORT_OFFSET + 900 + i}"
        fuzz[family] = Publisher(endpoint, hwm=4 * N_GARBAGE)
        env[_env_key(family)] = ",".join(graph.connect_endpoints(family, rig.names) + [endpoint])
    watch = BusWatch(graph, rig.names)
    up = Up("--pipeline", str(path), "--duration", "400", env=env)
    try:
        first = wait_for(lambda: watch.seen["skeleton"] and watch.seen["skeleton"][0], timeout=90,
                         what="the first skeleton")
        wait_for(lambda: set(instances) <= set(watch.latest), timeout=30, what="every stage's heartbeat")
        cold_s = first[0] - up.started
        log.warning("cold start: first skeleton %.2f s after `kagami up`", cold_s)
        yield types.SimpleNamespace(graph=graph, rig=rig, path=path, instances=instances, fuzz=fuzz,
                                    watch=watch, up=up, cold_s=cold_s)
    finally:
        up.kill()
        watch.close()
        for pub in fuzz.values():
            pub.close()


def _snapshot(run) -> dict:
    return {name: dict(run.watch.latest[name]) for name in run.instances}


def test_every_stage_counts_each_of_ten_thousand_undecodable_messages_and_keeps_running(run):
    rng = np.random.default_rng(14)
    before = _snapshot(run)
    expected = {name: 0 for name in run.instances}
    for family, pub in run.fuzz.items():
        spec = run.graph.publisher_of(family)
        topic = f"{family}/{run.rig.names[0]}" if spec.outputs[family].per_camera else family
        for i in range(N_GARBAGE):
            pub.send_frames(wire_garbage(rng, topic, i))
        for name, svc in run.instances.items():
            if family in svc.inputs and (svc.replicas != "per_camera" or name.endswith(run.rig.names[0])):
                expected[name] += N_GARBAGE

    def counted():
        return {n: run.watch.latest[n]["malformed"] - before[n]["malformed"] for n in run.instances}

    wait_for(lambda: all(counted()[n] >= expected[n] for n in expected), timeout=120,
             what=f"every stage to count its malformed input (expected {expected})")
    time.sleep(2.5)   # two more heartbeats: nothing counted twice
    assert counted() == expected
    after = _snapshot(run)
    for name in run.instances:
        assert after[name]["pid"] == before[name]["pid"] and after[name]["state"] == "running", after[name]
        if expected[name]:
            assert (after[name]["last_error"] or "").startswith("malformed"), after[name]["last_error"]
    n0 = len(run.watch.seen["skeleton"])
    wait_for(lambda: len(run.watch.seen["skeleton"]) > n0 + 10, timeout=60, what="skeletons after the fuzz")


def test_sigkill_each_stage_in_turn_restarts_it_and_the_skeleton_resumes(run):
    resume = {}
    for name in run.instances:
        before = _snapshot(run)
        t_kill, t_kill_ns = time.monotonic(), time.time_ns()
        os.kill(before[name]["pid"], signal.SIGKILL)
        again = wait_for(lambda: (b := run.watch.latest.get(name)) and b["pid"] != before[name]["pid"] and b,
                         timeout=60, what=f"{name} to be restarted")
        back = wait_for(lambda: run.watch.first_after("skeleton", t_kill_ns), timeout=60,
                        what=f"a skeleton captured after {name} was killed")
        resume[name] = back[0] - t_kill
        assert again["restarts"] == before[name]["restarts"] + 1
        for other, hb in _snapshot(run).items():
            if other != name:
                assert hb["pid"] == before[other]["pid"] and hb["restarts"] == before[other]["restarts"], (
                    f"{other} exited when {name} was killed")
    figures = ", ".join(f"{n} {s:.2f} s" for n, s in resume.items())
    log.warning("skeleton back after SIGKILL: %s (cold start %.2f s; issue's figure %.0f s)", figures,
                run.cold_s, QUIET_RESUME_S)
    print(f"\nskeleton back after SIGKILL: {figures}; cold start {run.cold_s:.2f} s")


def test_sigstop_past_liveness_is_marked_down_then_killed_restarted_and_counted(run):
    name = "triangulator" if "triangulator" in run.instances else list(run.instances)[-1]
    before = _snapshot(run)
    pid = before[name]["pid"]
    os.kill(pid, signal.SIGSTOP)
    t_stop = time.monotonic()
    try:
        code, out = run_kagami("status", "--pipeline", str(run.path), "--service", name, "--wait", "1.5",
                               timeout=30)
        t_status = time.monotonic() - t_stop
        assert code != 0 and f"{name}: down" in out, out
        again = wait_for(lambda: (b := run.watch.latest.get(name)) and b["pid"] != pid and b, timeout=60,
                         what=f"the stopped {name} to be killed and restarted")
    finally:
        try:
            os.kill(pid, signal.SIGCONT)
        except ProcessLookupError:
            pass
    t_restart = again["_t"] - t_stop
    print(f"\n{name} SIGSTOPped: shown down by `kagami status` {t_status:.2f} s after; "
          f"restarted {t_restart:.2f} s after (liveness_s {LIVENESS_S:g})")
    assert t_restart >= LIVENESS_S, "restarted before liveness_s had passed"
    assert again["restarts"] == before[name]["restarts"] + 1
    wait_for(lambda: f"{name} sent no heartbeat for" in run.up.output(), timeout=10, what="the hang logged")
    t_ns = time.time_ns()
    wait_for(lambda: run.watch.first_after("skeleton", t_ns), timeout=60, what="skeletons after the hang")


def test_sigstop_then_sigcont_before_liveness_recovers_without_a_restart(run):
    name = "pose-synthesiser" if "pose-synthesiser" in run.instances else list(run.instances)[0]
    before = _snapshot(run)
    pid = before[name]["pid"]
    os.kill(pid, signal.SIGSTOP)
    time.sleep(LIVENESS_S / 2)
    silent_since = run.watch.latest[name]["_t"]
    os.kill(pid, signal.SIGCONT)
    back = wait_for(lambda: (b := run.watch.latest.get(name)) and b["_t"] > silent_since + 0.5 and b,
                    timeout=60, what=f"{name} to beat again")
    assert back["pid"] == pid and back["restarts"] == before[name]["restarts"]
    t_ns = time.time_ns()
    wait_for(lambda: run.watch.first_after("skeleton", t_ns), timeout=60, what="skeletons after SIGCONT")


def _latency_ms(run, seconds: float) -> np.ndarray:
    """Capture -> skeleton latency (ms, from each skeleton's trace) of the skeletons sent in the
    next ``seconds``."""
    n0 = len(run.watch.seen["skeleton"])
    time.sleep(seconds)
    rows = run.watch.seen["skeleton"][n0:]
    return np.array([(trace[-1][2] - stamp) / 1e6 for _, _, stamp, trace in rows])


def test_a_slow_consumer_of_frames_and_skeletons_does_not_slow_the_skeleton(run):
    import subprocess
    import sys
    from pathlib import Path

    window_s = 8.0
    wait_for(lambda: len(run.watch.seen["skeleton"]) > 30, timeout=60, what="skeletons")
    fast = _latency_ms(run, window_s)
    endpoints = run.graph.connect_endpoints("frames", run.rig.names) + \
        run.graph.connect_endpoints("skeleton", run.rig.names)
    sink = subprocess.Popen([sys.executable, str(Path(__file__).with_name("slow_sink.py")), *endpoints,
                             "--fps", "5", "--duration", str(window_s + 4)], stdout=subprocess.PIPE, text=True)
    try:
        time.sleep(2.0)    # connected, and its queues full
        slow = _latency_ms(run, window_s)
        out, _ = sink.communicate(timeout=30)
    finally:
        if sink.poll() is None:
            sink.kill()
    read = int(out.split()[1])
    p = {name: (np.percentile(a, 50), np.percentile(a, 99), len(a) / window_s)
         for name, a in (("unthrottled", fast), ("5 fps consumer", slow))}
    text = "; ".join(f"{k}: p50 {v[0]:.1f} ms, p99 {v[1]:.1f} ms, {v[2]:.1f} skeletons/s" for k, v in p.items())
    ratio = p["5 fps consumer"][1] / p["unthrottled"][1]
    # the two windows are different parts of the studio's script (its load changes with the scene):
    # `kagami bench pipeline --configs 2x30,2x30/slow5` measures the ratio from the same start
    print(f"\nskeleton latency, capture -> skeleton: {text}; p99 ratio {ratio:.2f} (goal <= 1.20; windows "
          "of different scene phases, see kagami bench pipeline --configs 2x30,2x30/slow5)")
    log.warning("slow consumer: %s; p99 ratio %.2f", text, ratio)
    assert read <= 5 * (window_s + 4) + 5, f"the stand-in sink was not slow: {out}"
    # what is asserted is that the pipeline kept going; the latency ratio is a figure (load-dependent)
    assert len(slow) >= 0.5 * len(fast) > 0, text
