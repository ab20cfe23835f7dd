"""``kagami bench bus``: one hop of kagami's wire beside raw pyzmq PUB/SUB, in the same run.

For a ~200-byte message and a 640x480x3 uint8 image, over ipc and tcp loopback: one-hop latency
(p50, p99; a paced stream, sender and receiver in separate processes, CLOCK_MONOTONIC shared by
both) and throughput (a burst, first to last receipt).  kagami's path is the real one (Message ->
encode -> PUB ... SUB -> decode with array views); the baseline sends the same bytes as plain
multipart frames.  Rounds alternate between the two so machine noise hits both alike; the figure
per cell is the median over rounds, and the ratio is kagami / raw.

``--curve``: the same kagami messages over CurveZMQ-encrypted sockets beside plain ones (TCP): the
cost of encryption per hop (the handshake happens once per connection, before the figures).
"""
from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import statistics
import tempfile
import time

import numpy as np
import zmq

from .messages import Message, decode, encode

SMALL_PAD = 120  # bytes of body padding that make the whole small message ~200 bytes on the wire


def _payload(size: str) -> np.ndarray:
    if size == "image":
        return np.random.default_rng(0).integers(0, 255, (480, 640, 3), dtype=np.uint8)
    return np.zeros(0, np.uint8)


def _kagami_frames(i: int, t_ns: int, image: np.ndarray, size: str) -> list:
    body = {"t_ns": t_ns, "pad": b"x" * SMALL_PAD} if size == "small" else {"t_ns": t_ns, "image": image}
    return encode(Message("bench", "bench", 1, i, time.time_ns(), [["bench", 0, 0]], body))


def _raw_frames(i: int, t_ns: int, image: np.ndarray, size: str) -> list:
    head = i.to_bytes(8, "little") + t_ns.to_bytes(8, "little")
    if size == "small":
        return [b"bench", head + b"x" * (200 - 16 - 5)]
    return [b"bench", head, image]


def _receiver(endpoint: str, mode: str, n: int, ready, results, keys=None) -> None:
    ctx = zmq.Context()
    sub = ctx.socket(zmq.SUB)
    sub.setsockopt(zmq.RCVHWM, 0)
    if mode == "curve":  # a CURVE client: its own pair and the server's public key
        sub.curve_publickey, sub.curve_secretkey, sub.curve_serverkey = keys[2], keys[3], keys[0]
    sub.setsockopt(zmq.SUBSCRIBE, b"bench")
    sub.connect(endpoint)
    ready.put(True)
    lat, first, last, got = [], None, None, 0
    poller = zmq.Poller()
    poller.register(sub, zmq.POLLIN)
    while got < n:
        if not poller.poll(5000):
            break
        frames = sub.recv_multipart(copy=False)
        now = time.monotonic_ns()
        if mode in ("kagami", "curve"):
            msg = decode(frames)
            seq, t_ns = msg.seq, msg.body["t_ns"]
            if "image" in msg.body:
                _ = msg.body["image"][0, 0, 0]  # touch the array view
        else:
            head = frames[1].bytes[:16]
            seq, t_ns = int.from_bytes(head[:8], "little"), int.from_bytes(head[8:16], "little")
            if len(frames) > 2:
                _ = np.frombuffer(frames[2].buffer, np.uint8)[0]
        if seq < 0:
            continue
        first = now if first is None else first
        last = now
        lat.append((now - t_ns) / 1e3)
        got += 1
    results.put({"lat_us": lat, "span_s": ((last or 0) - (first or 0)) / 1e9, "got": got})
    sub.close(0)
    ctx.term()


def _one_run(endpoint: str, mode: str, size: str, n: int, interval_s: float) -> dict:
    """Send ``n`` messages (paced by ``interval_s``; 0 = a burst) to a receiver process."""
    mpc = mp.get_context("spawn")
    ready, results = mpc.Queue(), mpc.Queue()
    ctx = zmq.Context()
    pub = ctx.socket(zmq.PUB)
    pub.setsockopt(zmq.SNDHWM, 0)
    pub.setsockopt(zmq.LINGER, 2000)
    keys = (*zmq.curve_keypair(), *zmq.curve_keypair()) if mode == "curve" else None  # server, client
    if mode == "curve":
        pub.curve_publickey, pub.curve_secretkey, pub.curve_server = keys[0], keys[1], True
    pub.bind(endpoint)
    warm = 20
    proc = mpc.Process(target=_receiver, args=(endpoint, mode, n + warm, ready, results, keys))
    proc.start()
    ready.get(timeout=30)
    time.sleep(0.3)  # ZeroMQ's slow joiner: let the subscription arrive
    image = _payload(size)
    make = _raw_frames if mode == "raw" else _kagami_frames
    t_next = time.monotonic()
    for i in range(n + warm):
        pub.send_multipart(make(i, time.monotonic_ns(), image, size), copy=False)
        if interval_s:
            t_next += interval_s
            time.sleep(max(0.0, t_next - time.monotonic()))
    res = results.get(timeout=60)
    proc.join(10)
    pub.close()
    ctx.term()
    res["lat_us"] = res["lat_us"][warm:]
    return res


def _endpoint(transport: str, tmpdir: str, k: int) -> str:
    if transport == "ipc":
        return f"ipc://{tmpdir}/bench-{k}.sock"
    return f"tcp://127.0.0.1:{47000 + k}"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="kagami bench bus", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--rounds", type=int, default=3, help="alternating rounds per cell (median reported)")
    p.add_argument("--quick", action="store_true", help="fewer messages (a smoke run)")
    p.add_argument("--transports", default="ipc,tcp")
    p.add_argument("--plot", metavar="PNG", help="also draw the latencies as a bar chart")
    p.add_argument("--curve", action="store_true",
                   help="kagami over CurveZMQ beside kagami over plain sockets (default transport: tcp)")
    args = p.parse_args(argv)
    test_mode, base_mode = ("curve", "kagami") if args.curve else ("kagami", "raw")
    if args.curve and args.transports == p.get_default("transports"):
        args.transports = "tcp"
    counts = {"small": (300, 5000), "image": (100, 300)} if not args.quick else {"small": (100, 500), "image": (20, 40)}
    interval = {"small": 0.002, "image": 0.010}
    if args.curve:  # encrypting an image takes longer than 10 ms here: pace it slower than that, so the
        interval["image"] = 0.05  # figure is the hop's latency, not a queue building up
    rows = []
    k = 0
    with tempfile.TemporaryDirectory() as tmp:
        for transport in args.transports.split(","):
            for size in ("small", "image"):
                cell = {m: {"p50": [], "p99": [], "rate": [], "mbs": []} for m in (test_mode, base_mode)}
                for r in range(args.rounds):
                    for mode in ((test_mode, base_mode) if r % 2 == 0 else (base_mode, test_mode)):
                        n_lat, n_burst = counts[size]
                        k += 1
                        lat = _one_run(_endpoint(transport, tmp, k), mode, size, n_lat, interval[size])
                        k += 1
                        burst = _one_run(_endpoint(transport, tmp, k), mode, size, n_burst, 0)
                        us = np.asarray(lat["lat_us"])
                        cell[mode]["p50"].append(float(np.percentile(us, 50)))
                        cell[mode]["p99"].append(float(np.percentile(us, 99)))
                        rate = burst["got"] / burst["span_s"] if burst["span_s"] > 0 else float("nan")
                        cell[mode]["rate"].append(rate)
                        nbytes = 200 if size == "small" else 640 * 480 * 3
                        cell[mode]["mbs"].append(rate * nbytes / 1e6)
                med = {m: {q: statistics.median(v) for q, v in d.items()} for m, d in cell.items()}
                rows.append((transport, size, med))
                print(f"measured {transport} {size}", flush=True)
    print()
    print(f"kagami bench bus: one hop, separate processes, median of {args.rounds} alternating rounds "
          f"(pid {os.getpid()}, {os.cpu_count()} cores)")
    test_name, base_name = ("curve", "plain") if args.curve else ("kagami", "raw")
    hdr = (f"{'transport':<9} {'message':<14} {test_name + ' p50/p99 us':>19} {base_name + ' p50/p99 us':>16} "
           f"{'ratio p50':>9} {'ratio p99':>9} {test_name + ' msg/s':>13} {base_name + ' msg/s':>11} {'ratio':>6}")
    print(hdr)
    print("-" * len(hdr))
    for transport, size, med in rows:
        kg, raw = med[test_mode], med[base_mode]
        label = "200 B" if size == "small" else "640x480x3 u8"
        print(f"{transport:<9} {label:<14} {kg['p50']:>9.1f}/{kg['p99']:<9.1f} {raw['p50']:>7.1f}/{raw['p99']:<8.1f} "
              f"{kg['p50'] / raw['p50']:>9.2f} {kg['p99'] / raw['p99']:>9.2f} {kg['rate']:>13.0f} {raw['rate']:>11.0f} "
              f"{raw['rate'] / kg['rate']:>6.2f}")
    if args.curve:
        print("\nratio p50/p99: kagami over CurveZMQ / kagami over plain sockets (the cost of encryption per hop); "
              "ratio (throughput): plain / curve.")
    else:
        print("\nratio p50/p99: kagami latency / raw pyzmq latency (goal <= 1.3); ratio (throughput): raw / kagami.")
    if args.plot:
        print(f"latency chart: {plot_latency(rows, args.plot, (test_mode, base_mode))}")
    return 0


def plot_latency(rows: list, path: str, modes: tuple = ("kagami", "raw")) -> str:
    """Bars of p50 (solid) and p99 (outline) one-hop latency, kagami beside raw, per cell (PNG)."""
    import cv2

    w, h, margin = 900, 420, 60
    img = np.full((h, w, 3), 255, np.uint8)
    top = max(max(med[m]["p99"] for m in med) for _, _, med in rows) * 1.1
    scale = (h - 2 * margin) / top
    group = (w - 2 * margin) / len(rows)
    colours = dict(zip(modes, ((180, 90, 30), (60, 160, 60))))
    for g, (transport, size, med) in enumerate(rows):
        x0 = int(margin + g * group + group * 0.15)
        bar = int(group * 0.3)
        for k, mode in enumerate(modes):
            x = x0 + k * (bar + 6)
            y50 = int(h - margin - med[mode]["p50"] * scale)
            y99 = int(h - margin - med[mode]["p99"] * scale)
            cv2.rectangle(img, (x, y50), (x + bar, h - margin), colours[mode], -1)
            cv2.rectangle(img, (x, y99), (x + bar, h - margin), colours[mode], 1)
            cv2.putText(img, f"{med[mode]['p50']:.0f}", (x, y50 - 4), cv2.FONT_HERSHEY_SIMPLEX, 0.38, (0, 0, 0), 1)
        label = f"{transport} {'200 B' if size == 'small' else 'image'}"
        cv2.putText(img, label, (x0, h - margin + 18), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1)
    cv2.line(img, (margin, h - margin), (w - margin, h - margin), (0, 0, 0), 1)
    names = {"kagami": "kagami", "raw": "raw pyzmq", "curve": "kagami over CurveZMQ"}
    base = "kagami, plain" if modes[1] == "kagami" else names[modes[1]]
    cv2.putText(img, f"one-hop latency, us: p50 (filled), p99 (outline); blue {names[modes[0]]}, green {base}",
                (margin, 30), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1)
    from pathlib import Path

    Path(path).parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), img)
    return str(path)
