"""The pipeline split over two "hosts": two network namespaces joined by a veth pair (addresses in
a private range, inside namespaces this test creates and removes), one half of the graph in each,
configured only by the environment docs/deploy.md describes."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

from kagami.runtime.testing import kagami_cmd

A_ADDR, B_ADDR = "10.213.77.1", "10.213.77.2"   # a /30 that exists only between the two namespaces
UPSTREAM = "capture,blob-tracker"               # on host A
DOWNSTREAM = "triangulator,pose-synthesiser"    # on host B


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, timeout=20)


@pytest.fixture
def two_hosts():
    if os.geteuid() != 0 or shutil.which("ip") is None:
        pytest.skip("network namespaces need root and iproute2 (ip)")
    tag = str(os.getpid() % 100000)
    a, b = f"kgm-a{tag}", f"kgm-b{tag}"
    try:
        _ip("netns", "add", a)
        _ip("netns", "add", b)
    except subprocess.CalledProcessError as exc:
        subprocess.run(["ip", "netns", "del", a], capture_output=True)
        pytest.skip(f"cannot create network namespaces here: {exc.stderr.decode().strip()}")
    try:
        _ip("link", "add", f"kva{tag}", "netns", a, "type", "veth", "peer", "name", f"kvb{tag}", "netns", b)
        for ns, dev, addr in ((a, f"kva{tag}", A_ADDR), (b, f"kvb{tag}", B_ADDR)):
            _ip("-n", ns, "addr", "add", f"{addr}/30", "dev", dev)
            _ip("-n", ns, "link", "set", dev, "up")
            _ip("-n", ns, "link", "set", "lo", "up")
        yield a, b
    finally:
        for ns in (a, b):  # deleting a namespace deletes its end of the veth pair, and so the pair
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=20)


def _in(ns: str, *args: str, env: dict) -> subprocess.Popen:
    return subprocess.Popen(["ip", "netns", "exec", ns, *kagami_cmd(*args)], env={**os.environ, **env},
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)


@pytest.mark.slow
def test_skeletons_cross_between_two_hosts(two_hosts):
    a, b = two_hosts
    hosts = {"KAGAMI_HOST_CAPTURE": A_ADDR, "KAGAMI_HOST_BLOB_TRACKER": A_ADDR,
             "KAGAMI_HOST_TRIANGULATOR": B_ADDR, "KAGAMI_HOST_POSE_SYNTHESISER": B_ADDR}
    procs = [
        _in(a, "up", "--only", UPSTREAM, "--no-table", "--duration", "90", env={**hosts, "KAGAMI_BIND_HOST": A_ADDR}),
        _in(b, "up", "--only", DOWNSTREAM, "--no-table", "--duration", "90", env={**hosts, "KAGAMI_BIND_HOST": B_ADDR}),
    ]
    try:
        # tapped on host A: frames went A -> B (blobs), skeletons came back B -> A
        tap = _in(a, "tap", "skeleton", "--json", "--latency", "--count", "10", "--timeout", "60", env=hosts)
        out, _ = tap.communicate(timeout=90)
        assert tap.returncode == 0, out + "".join(_stop(p) for p in procs)
        hops = [json.loads(line)["hops_ms"] for line in out.splitlines() if line.startswith("{")]
        assert len(hops) == 10
        for h in hops:  # every stage on both hosts, and the two hops that cross the boundary
            assert {"capture", "blob-tracker", "triangulator", "pose-synthesiser"} <= set(h)
            assert "blob-tracker->triangulator" in h and "pose-synthesiser->tap" in h
            assert h["blob-tracker->triangulator"] >= 0  # one clock on this machine: no skew
    finally:
        for p in procs:
            _stop(p)


def _stop(proc: subprocess.Popen) -> str:
    if proc.poll() is None:
        os.killpg(proc.pid, 15)
        try:
            proc.wait(15)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, 9)
    out = proc.stdout.read() if proc.stdout else ""
    return out[-3000:]


def test_tap_latency_names_a_hop_that_clock_skew_made_negative(tmp_path):
    """Host B's clock 40 ms behind host A's: the A->B hop comes out negative, and tap says why."""
    import threading
    import time

    import yaml
    import zmq

    from kagami.cli.inspect import clock_skew, hop_latencies
    from kagami.runtime.messages import Message, encode

    now = time.time_ns()
    ms = 1_000_000
    trace = [["capture", now, now + 1 * ms], ["blob-tracker", now + 2 * ms, now + 5 * ms],
             ["triangulator", now + 5 * ms - 40 * ms, now + 6 * ms - 40 * ms]]  # on host B, 40 ms behind
    msg = Message("effectors", "effectors", 1, 7, now, trace, {}, recv_ns=now + 8 * ms)
    assert [label for label, _ in clock_skew(hop_latencies(msg))] == ["blob-tracker->triangulator"]

    pipeline = tmp_path / "pipeline.yaml"
    cameras = str(Path(__file__).resolve().parents[2] / "config" / "cameras" / "studio.yaml")
    pipeline.write_text(yaml.safe_dump({"cameras": cameras, "services": {"triangulator": {
        "module": "toy_ticker", "status_port": 17691, "outputs": {"effectors": {"port": 17650}}}}}))
    ctx = zmq.Context()
    pub = ctx.socket(zmq.PUB)
    pub.bind("tcp://127.0.0.1:17650")
    stop = threading.Event()

    def send():
        while not stop.is_set():
            t = time.time_ns()
            hops = [["capture", t - 9 * ms, t - 8 * ms], ["blob-tracker", t - 7 * ms, t - 5 * ms],
                    ["triangulator", t - 45 * ms, t - 44 * ms]]
            pub.send_multipart(encode(Message("effectors", "effectors", 1, 1, t - 9 * ms, hops, {})))
            time.sleep(0.02)

    sender = threading.Thread(target=send)
    sender.start()
    try:
        done = subprocess.run(kagami_cmd("tap", "effectors", "--pipeline", str(pipeline), "--latency",
                                         "--count", "5", "--timeout", "20"),
                              capture_output=True, text=True, timeout=60)
    finally:
        stop.set()
        sender.join(5)
        pub.close(0)
        ctx.term()
    assert done.returncode == 0, done.stdout + done.stderr
    assert "hop blob-tracker->triangulator took -40.0 ms" in done.stderr and "chrony" in done.stderr
