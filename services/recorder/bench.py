"""``kagami bench record``: record the full pipeline and count what was lost.

Starts ``kagami up --record`` (synthetic studio: 2 cameras, 640x480, 30 fps), waits for the
recorder's first message, records ``--duration`` seconds, stops the pipeline with SIGINT, then
prints per topic the messages published (the publishers' last heartbeats, received by this bench
on its own) against the messages in the file (read with the official mcap reader) and the CPU
share of every process over the recording (from /proc), the recorder beside the stages as the
baseline.
"""
from __future__ import annotations

import argparse
import logging
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from kagami.runtime.config import Graph
from kagami.runtime.errors import KagamiError
from kagami.runtime.recording import StatusWatch
from kagami.runtime.service_main import resolve_rig

from .reader import Recording

log = logging.getLogger(__name__)
_TICK = os.sysconf("SC_CLK_TCK")


def _cpu_s(pid: int) -> float | None:
    """User + system CPU seconds of a process and its children so far (None if gone)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / _TICK


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="kagami bench record", description=__doc__.split("\n\n")[0])
    p.add_argument("--duration", type=float, default=60.0, help="seconds to record (default 60)")
    p.add_argument("-o", "--output", default="out/bench_record.mcap",
                   help="the recording (default out/bench_record.mcap)")
    p.add_argument("--keep", action="store_true", help="keep the recording (it is large: about 1 GB a minute)")
    p.add_argument("--compression", default="zstd", choices=["zstd", "lz4", "none"])
    p.add_argument("--pipeline", help="pipeline.yaml (default: config/pipeline.yaml)")
    p.add_argument("--scenario", default="tea")
    p.add_argument("--without", help="comma-separated services not to run (default: the full pipeline)")
    args = p.parse_args(argv)
    graph = Graph.load(args.pipeline)
    out = Path(args.output).resolve()
    out.unlink(missing_ok=True)
    cmd = [sys.executable, "-m", "kagami.cli.main", "up", "--record", str(out), "--no-table",
           "--scenario", args.scenario, "--set", f"recorder.compression={args.compression}",
           "--log-dir", str(out.parent / "bench_record_logs")]
    cmd += ["--pipeline", args.pipeline] if args.pipeline else []
    cmd += ["--without", args.without] if args.without else []
    up = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    cameras = resolve_rig(graph, None)[0].names
    watch = StatusWatch(graph.status_endpoints(cameras).values())
    beats: dict[str, dict] = {}
    try:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and beats.get("recorder", {}).get("counters", {}).get("recorded", 0) == 0:
            for b in watch.poll():
                beats[b.body["instance"]] = b.body
            if up.poll() is not None:
                raise KagamiError(f"kagami up stopped early (exit {up.returncode}); see {out.parent}/bench_record_logs")
            time.sleep(0.1)
        if "recorder" not in beats:
            raise KagamiError("the recorder never reported a recorded message within 90 s")
        pids = {name: b["pid"] for name, b in beats.items()}
        cpu0 = {name: _cpu_s(pid) for name, pid in pids.items()}
        t0 = time.monotonic()
        print(f"recording {args.duration:.0f} s of the pipeline into {out} ...", file=sys.stderr)
        while time.monotonic() - t0 < args.duration:
            for b in watch.poll():
                beats[b.body["instance"]] = b.body
            time.sleep(0.2)
        wall = time.monotonic() - t0
        cpu1 = {name: _cpu_s(pid) for name, pid in pids.items()}
        up.send_signal(signal.SIGINT)
        end = time.monotonic() + 20
        while time.monotonic() < end:
            for b in watch.poll():
                beats[b.body["instance"]] = b.body
            if up.poll() is not None and time.monotonic() > end - 18:
                break
            time.sleep(0.1)
    finally:
        watch.close()
        if up.poll() is None:
            os.killpg(up.pid, signal.SIGTERM)
            up.wait(10)
    rec = Recording(out)
    published: dict[str, int] = {}
    for name, b in beats.items():
        if name == "recorder":
            continue
        for topic, n in (b.get("topics_out") or {}).items():
            published[topic] = published.get(topic, 0) + int(n)
    print(f"kagami bench record: {rec.duration_s:.1f} s recorded, {rec.size / 1e6:.0f} MB "
          f"({rec.size / 1e6 / max(rec.duration_s, 1e-9):.1f} MB/s, {args.compression}), file complete: {rec.complete}")
    print(f"{'topic':<16}{'published':>10}{'recorded':>10}{'lost':>7}")
    lost = 0
    for topic in sorted(set(published) | set(rec.counts)):
        n_pub, n_rec = published.get(topic, 0), rec.counts.get(topic, 0)
        lost += max(0, n_pub - n_rec)
        print(f"{topic:<16}{n_pub:>10}{n_rec:>10}{n_pub - n_rec:>7}")
    print(f"lost: {lost} of {sum(published.values())}")
    ticks = rec.counts.get(f"frames/{cameras[0]}", 0) if cameras else 0
    print(f"capture reached {ticks / max(rec.duration_s, 1e-9):.1f} ticks/s of the asked 30 "
          f"({len(cameras)} cameras; a busy machine lowers it)")
    print(f"CPU over {wall:.0f} s (% of one core):")
    used = {n: cpu1[n] - cpu0[n] for n in pids if cpu0.get(n) is not None and cpu1.get(n) is not None}
    if "recorder" in used and sum(used.values()) > 0:
        print(f"  the recorder's share of the pipeline's CPU: {100 * used['recorder'] / sum(used.values()):.1f} %")
    for name in sorted(pids):
        if cpu0.get(name) is not None and cpu1.get(name) is not None:
            print(f"  {name:<18}{100 * (cpu1[name] - cpu0[name]) / wall:6.1f} %")
        else:
            print(f"  {name:<18}     - (pid {pids[name]} not readable)")
    if not args.keep:
        out.unlink(missing_ok=True)
    return 0 if lost == 0 else 1
