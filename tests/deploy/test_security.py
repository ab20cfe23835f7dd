"""Who may connect (CurveZMQ), and the largest message, over real sockets between real processes."""
from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
import zmq

from kagami.runtime import bus
from kagami.runtime.messages import Message, encode
from kagami.runtime.node import Node
from kagami.runtime.security import KeyPair, Security, load_pair, load_public
from kagami.runtime.testing import run_kagami, wait_for

ROOT = Path(__file__).resolve().parents[2]
TICKS = "tcp://127.0.0.1:17600"


def _curve_pipeline(tmp_path: Path) -> Path:
    doc = {
        "cameras": str(ROOT / "config" / "cameras" / "studio.yaml"),
        "heartbeat_s": 0.25,
        "security": {"curve": True, "keys": "keys", "clients": ["tap"]},
        "services": {
            "ticker": {"module": "toy_ticker", "status_port": 17690, "outputs": {"ticks": {"port": 17600}},
                       "options": {"rate_hz": 50}},
            "echo": {"module": "toy_echo", "status_port": 17691, "inputs": {"ticks": {"policy": "queue"}},
                     "outputs": {"echoes": {"port": 17610}}},
        },
    }
    path = tmp_path / "pipeline.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def _count_plain_sub(endpoint: str, seconds: float, curve: KeyPair | None = None,
                     server_key: bytes | None = None) -> int:
    """Messages a raw SUB (optionally a CURVE client with ``curve``) gets from ``endpoint``."""
    ctx = zmq.Context()
    sub = ctx.socket(zmq.SUB)
    sub.setsockopt(zmq.LINGER, 0)
    if curve is not None:
        sub.curve_publickey, sub.curve_secretkey, sub.curve_serverkey = curve.public, curve.secret, server_key
    sub.setsockopt(zmq.SUBSCRIBE, b"")
    sub.connect(endpoint)
    n, deadline = 0, time.monotonic() + seconds
    while time.monotonic() < deadline:
        if sub.poll(100):
            sub.recv_multipart()
            n += 1
    sub.close(0)
    ctx.term()
    return n


def _listening(ports: set[int]) -> dict[int, str]:
    """Port -> the IPv4 address a socket of this machine listens on (from /proc/net/tcp)."""
    out = {}
    for line in Path("/proc/net/tcp").read_text().splitlines()[1:]:
        local, state = line.split()[1], line.split()[3]
        addr, port = local.split(":")
        if state == "0A" and int(port, 16) in ports:  # 0A: LISTEN
            out[int(port, 16)] = ".".join(str(int(addr[i:i + 2], 16)) for i in (6, 4, 2, 0))
    return out


@pytest.fixture
def plain_bus():
    """This process's sockets: plain, 1 MB frames at most; restored afterwards."""
    bus.use_security(Security(max_message_bytes=1_000_000))
    yield
    bus.use_security(None)


@pytest.mark.slow
def test_with_curve_only_keyed_peers_get_messages(kagami, tmp_path):
    pipeline = _curve_pipeline(tmp_path)
    code, out = run_kagami("keys", "--pipeline", str(pipeline), timeout=30)
    assert code == 0 and "tap" in out and (tmp_path / "keys" / "public_keys" / "ticker.key").is_file(), out
    keys = tmp_path / "keys"
    up = kagami("up", "--pipeline", str(pipeline), "--duration", "60", "--no-table")
    # the keyed tap (client key `tap`) gets ticks, and echo (its own key) got them from the ticker
    code, out = run_kagami("tap", "echoes", "--pipeline", str(pipeline), "--count", "5", "--timeout", "30", timeout=45)
    assert code == 0 and out.count("echoes seq=") == 5, out
    results = {}
    stranger = KeyPair("stranger", *zmq.curve_keypair())
    threads = [
        threading.Thread(target=lambda: results.__setitem__("keyless", _count_plain_sub(TICKS, 5.0))),
        threading.Thread(target=lambda: results.__setitem__("stranger", _count_plain_sub(
            TICKS, 5.0, curve=stranger, server_key=load_public(keys, "ticker")))),
        threading.Thread(target=lambda: results.__setitem__("tap", run_kagami(
            "tap", "ticks", "--pipeline", str(pipeline), "--duration", "5", timeout=30))),
    ]
    for t in threads:
        t.start()
    for t in threads:
        t.join(40)
    code, out = results["tap"]
    assert code == 0 and out.count("ticks seq=") > 50, out  # 50 Hz for 5 s, minus the start
    assert results["keyless"] == 0, "a subscriber without a key received messages"
    assert results["stranger"] == 0, "a key missing from public_keys/ received messages"
    # nothing configured: every port the graph binds listens on 127.0.0.1 only
    ports = {17600, 17610, 17690, 17691}
    assert _listening(ports) == {p: "127.0.0.1" for p in ports}
    code, out = run_kagami("status", "--pipeline", str(pipeline), "--json", timeout=30)
    assert code == 0 and out.count('"state": "running"') == 2, out
    # without the keys a tool says what to do instead of hanging
    code, out = run_kagami("tap", "ticks", "--pipeline", str(pipeline), "--count", "1", timeout=30,
                           env={"KAGAMI_KEYS_DIR": str(tmp_path / "nowhere")})
    assert code == 2 and "kagami keys" in out, out
    up.kill()


def test_a_publisher_without_the_service_key_cannot_inject(tmp_path):
    """A subscriber expects the ticker's server key: a plain or wrongly keyed publisher on that
    port delivers nothing."""
    from kagami.runtime.security import make_keys

    make_keys(tmp_path, ["ticker", "echo", "rogue"])
    me = load_pair(tmp_path, "echo")
    security = Security(identity=me, server_keys={"ticker": load_public(tmp_path, "ticker")},
                        service_at_port={17620: "ticker", 17621: "ticker"}, public_dir=tmp_path / "public_keys")
    ctx = zmq.Context()
    plain = ctx.socket(zmq.PUB)
    plain.bind("tcp://127.0.0.1:17620")
    rogue = ctx.socket(zmq.PUB)  # a CURVE server, but with its own key, not the ticker's
    pair = load_pair(tmp_path, "rogue")
    rogue.curve_secretkey, rogue.curve_publickey, rogue.curve_server = pair.secret, pair.public, True
    rogue.bind("tcp://127.0.0.1:17621")
    sub = bus.Subscriber(["tcp://127.0.0.1:17620", "tcp://127.0.0.1:17621"], [""], security=security)
    msg = encode(Message("ticks", "tick", 1, 0, time.time_ns(), [], {"i": 1}))
    got = 0
    deadline = time.monotonic() + 3.0
    while time.monotonic() < deadline:
        plain.send_multipart(msg)
        rogue.send_multipart(msg)
        if sub.wait(0.02):
            got += sub.recv_frames_nowait() is not None
    sub.close()
    plain.close(0)
    rogue.close(0)
    ctx.term()
    assert got == 0


def _node(status_port: int, **kw) -> Node:
    """A node of its own status port per test: a closed socket's port can stay bound for a moment
    (ZeroMQ closes it in its I/O thread), so the next test binding the same port may find it taken."""
    return Node(service="t", instance="t", status_endpoint=f"tcp://127.0.0.1:{status_port}", heartbeat_s=0.2,
                install_signals=False, **kw)


def test_an_oversized_message_is_not_sent_and_counted(plain_bus):
    node = _node(17692, outputs={"big": ("tcp://127.0.0.1:17630", 100)}, inputs={})
    sub = bus.Subscriber(["tcp://127.0.0.1:17630"], ["big"])
    try:
        time.sleep(0.3)  # slow joiner
        node.publish("big", "bench", {"image": np.zeros(2_000_000, np.uint8)}, seq=0, stamp_ns=1)
        node.publish("big", "bench", {"image": np.zeros(1000, np.uint8)}, seq=1, stamp_ns=1)
        wait_for(lambda: sub.wait(0.1), 5, what="the small message")
        frames = sub.recv_frames_nowait()
        assert len(frames[2].bytes) == 1000  # the small one came; the big one never left
        assert node.status.counters["oversize_dropped"] == 1
        assert node.status.counters["error.oversize"] == 1 and "max_message_bytes" in node.status.last_error
    finally:
        sub.close()
        node.close()


def test_a_foreign_oversized_message_is_refused_counted_and_the_stream_resumes(plain_bus):
    """libzmq drops the connection on a frame over ZMQ_MAXMSGSIZE and never reconnects by itself:
    the node counts the drop, reconnects, and the publisher's later messages arrive again."""
    ctx = zmq.Context()
    pub = ctx.socket(zmq.PUB)
    pub.bind("tcp://127.0.0.1:17640")
    node = _node(17693, outputs={}, inputs={"ticks": (["tcp://127.0.0.1:17640"], "queue")})
    stop = threading.Event()

    def send():
        i = 0
        while not stop.is_set():
            if i == 20:
                pub.send_multipart([b"ticks", b"x" * 2_000_000])
            pub.send_multipart(encode(Message("ticks", "tick", 1, i, time.time_ns(), [], {"i": i})))
            i += 1
            time.sleep(0.01)

    sender = threading.Thread(target=send)
    seqs = []
    try:
        time.sleep(0.3)
        sender.start()
        deadline = time.monotonic() + 10
        for msg in node.messages(timeout_s=0.1):
            if msg is not None:
                seqs.append(msg.seq)
            if time.monotonic() > deadline or (node.status.counters["connections_dropped"] and seqs[-1] > 200):
                break
    finally:
        stop.set()
        sender.join(5)
        node.close()
        pub.close(0)
        ctx.term()
    assert node.status.counters["connections_dropped"] == 1
    assert "max_message_bytes" in node.status.last_error
    assert max(seqs) > 200, "the stream did not resume after the refused message"
    lost = [s for s in range(20, max(seqs)) if s not in seqs]
    assert 0 < len(lost) < 150  # what was sent during the reconnect (~0.5-1 s at 100/s) is lost
