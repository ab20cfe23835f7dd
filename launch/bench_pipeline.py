"""``kagami bench pipeline``: the whole pipeline measured end to end, as `kagami up` runs it.

For each configuration (cameras × frame rate × tracker processes) it starts ``kagami up`` on a
private copy of config/pipeline.yaml (its own ports), waits for the first skeleton, lets it warm up,
then measures for ``--duration`` seconds:

- capture → skeleton latency (p50, p90, p99 ms): the pose synthesiser's send time minus the capture
  stamp, from each skeleton's ``trace``; and per hop: the wait before a stage (transport + queue)
  and its work (receive → send), stage by stage;
- throughput (skeletons/s against the capture rate) and ticks that gave no skeleton;
- drops per stage (``dropped`` in the heartbeats: latest-wins inputs that were superseded);
- CPU per service (% of one core, from /proc/<pid>/stat of the pids the heartbeats name).

``--source video`` replaces the synthetic studio's drawing (about 17 ms of CPU a tick, which a real
camera does not cost) by a Motion-JPEG video folder of the same studio, exported once per rig and
looped at the configuration's rate: capture then decodes JPEG, as it would from a USB camera.

The baseline is the first configuration (2 × 30 fps, one tracker process): every other row gives
its p50 and p99 as a ratio to it, measured in the same run; the issue's goals are printed beside.
``--plot`` draws the latency histograms and the per-stage cost (:mod:`.bench_pipeline_plot`).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import yaml

from kagami.runtime.bus import Subscriber
from kagami.runtime.config import Graph, shift_ports
from kagami.runtime.errors import KagamiError, MessageError
from kagami.runtime.messages import decode
from kagami.runtime.options import known_keys
from kagami.runtime.paths import config_dir
from kagami.runtime.service_main import load_service_module

log = logging.getLogger("kagami.bench.pipeline")

# name -> (cameras file in config/cameras, capture rate fps, blob-tracker replicas)
CONFIGS = {
    "2x30": ("studio.yaml", 30.0, "single"), "2x30/pc": ("studio.yaml", 30.0, "per_camera"),
    "2x60": ("studio.yaml", 60.0, "single"), "2x60/pc": ("studio.yaml", 60.0, "per_camera"),
    "4x30": ("studio4.yaml", 30.0, "single"), "4x30/pc": ("studio4.yaml", 30.0, "per_camera"),
}
CV_SUFFIX = "/cv"           # e.g. 2x30/cv0: every service with that many OpenCV threads (0: OpenCV's pool)
SLOW_SUFFIX = "/slow"       # e.g. 2x30/slow5: a consumer of frames and skeletons reading 5 messages a second
GOALS = "goals (2 × 640×480 × 30 fps): p50 ≤ 15 ms, p99 ≤ 40 ms, no drop before the renderer; 2 × 60 fps sustained"
CLK_TCK = os.sysconf("SC_CLK_TCK")


@dataclasses.dataclass
class Result:
    config: str
    cameras: int
    fps: float
    tracker: str
    seconds: float
    latency_ms: list            # capture -> skeleton, one per skeleton
    hops: dict                  # stage -> {"wait_ms": [...], "work_ms": [...]}
    skeletons: int
    lost_ticks: int             # ticks in the window that gave no skeleton
    dropped: dict               # instance -> dropped in the window
    cpu_pct: dict               # instance -> % of one core
    load: float                 # the machine's 1-minute load average at the end
    slow_read: int = 0          # messages the slow consumer (/slowF) read, from its start to the end

    def pct(self, q: float) -> float:
        return float(np.percentile(self.latency_ms, q)) if self.latency_ms else float("nan")

    def drops_before_renderer(self) -> int:
        """Inputs dropped by the stages up to the skeleton (the renderer and the live view, which
        only show the newest, are left out)."""
        return int(sum(v for k, v in self.dropped.items() if not k.startswith(("renderer", "live-view"))))


@dataclasses.dataclass(frozen=True)
class RunConfig:
    """One measured configuration, from its name (:func:`parse_config`)."""
    cameras_file: str               # in config/cameras
    fps: float                      # capture rate
    replicas: str                   # the blob tracker's: single | per_camera
    opencv_threads: int | None      # every process's, None: the graph's opencv_threads
    slow_fps: float | None          # a consumer of frames and skeletons reading this many messages/s


def parse_config(name: str) -> RunConfig:
    """``2x30``, ``2x30/pc``, then optionally ``/cvN`` (N OpenCV threads per process, 0: OpenCV's
    pool) and ``/slowF`` (a consumer of frames and skeletons that reads F messages a second, e.g. a
    slow renderer or a tap over a bad link), e.g. ``2x30/pc/cv0``, ``2x30/slow5``."""
    parts = name.split("/")
    base = parts[0] + ("/pc" if "pc" in parts[1:] else "")
    threads = slow = None
    for part in parts[1:]:
        if part == "pc":
            continue
        count, rate = part.removeprefix(CV_SUFFIX[1:]), part.removeprefix(SLOW_SUFFIX[1:])
        if count != part and count.isdigit():
            threads = int(count)
        elif rate != part and _is_number(rate):
            slow = float(rate)
        else:
            raise KagamiError(f"--configs: {name!r}: unknown part {part!r}; after the rate give /pc, "
                              f"{CV_SUFFIX}N (N OpenCV threads per process) or {SLOW_SUFFIX}F (a consumer "
                              "reading F messages a second)")
    if base not in CONFIGS:
        raise KagamiError(f"--configs: unknown {name!r}; choose from {', '.join(CONFIGS)}, each optionally "
                          f"followed by {CV_SUFFIX}N and {SLOW_SUFFIX}F")
    return RunConfig(*CONFIGS[base], threads, slow)


def _is_number(text: str) -> bool:
    try:
        return float(text) > 0
    except ValueError:
        return False


def write_graph(folder: Path, cameras_file: str, replicas: str, port_offset: int,
                renderer_nice: int | None = None, opencv_threads: int | None = None) -> Path:
    """config/pipeline.yaml copied with its own ports, this rig, the tracker's replicas (and the
    renderer's niceness and the processes' OpenCV threads, when given)."""
    doc = yaml.safe_load((config_dir() / "pipeline.yaml").read_text())
    doc["cameras"] = str(config_dir() / "cameras" / cameras_file)
    shift_ports(doc, port_offset)
    for svc in doc["services"].values():
        try:
            if "web_port" in known_keys(load_service_module(svc["module"]).OPTIONS):
                svc.setdefault("options", {})["web_port"] = 0   # any free port: never clash
        except KagamiError:
            pass
    doc["services"]["blob-tracker"]["replicas"] = replicas
    if renderer_nice is not None and "renderer" in doc["services"]:
        doc["services"]["renderer"]["nice"] = renderer_nice
    if opencv_threads is not None:
        doc["opencv_threads"] = opencv_threads
    path = folder / "pipeline.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


class SlowTap:
    """A consumer of frames and skeletons that reads at most ``fps`` messages a second (a slow
    renderer, a tap over a bad link), in a background thread, connected before the pipeline starts
    so its queues are full throughout: what it costs the pipeline is the difference to the same
    configuration without it, measured from the same start (the same phase of the studio's script)."""

    def __init__(self, graph: Graph, cameras: list[str], fps: float):
        self.read, self.period = 0, 1.0 / fps
        self._stop = threading.Event()
        endpoints = graph.connect_endpoints("frames", cameras) + graph.connect_endpoints("skeleton", cameras)
        self._sub = Subscriber(endpoints, ["frames", "skeleton"], hwm=4)
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            if self._sub.wait(0.1) and self._sub.recv_frames_nowait() is not None:
                self.read += 1
                self._stop.wait(self.period)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._sub.close()


class Collector:
    """Every skeleton (monotonic receive s, seq, stamp_ns, trace) and the latest heartbeat of every
    instance, read in a background thread."""

    def __init__(self, graph: Graph, cameras: list[str]):
        self.skeletons: list = []
        self.beats: dict[str, dict] = {}
        self._stop = threading.Event()
        self._subs = (Subscriber(graph.connect_endpoints("skeleton", cameras), ["skeleton"], hwm=100000),
                      Subscriber(list(graph.status_endpoints(cameras).values()), ["status/"]))
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            got = False
            for sub in self._subs:
                while (frames := sub.recv_frames_nowait()) is not None:
                    got = True
                    try:
                        msg = decode(frames)
                    except MessageError:
                        continue
                    if msg.topic == "skeleton":
                        self.skeletons.append((time.monotonic(), msg.seq, msg.stamp_ns, msg.trace))
                    else:
                        self.beats[msg.body["instance"]] = msg.body
            self._subs[1].check_links()   # reads its link events too (libzmq stalls on a full queue)
            if not got:
                self._subs[0].wait(0.005)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5)
        for sub in self._subs:
            sub.close()


def _cpu_s(pid: int) -> float | None:
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return None
    return (int(fields[11]) + int(fields[12])) / CLK_TCK   # utime + stime


def _hops(rows: list) -> dict:
    hops: dict[str, dict] = {}
    for _, _, _, trace in rows:
        for prev, cur in zip(trace, trace[1:]):
            stage = cur[0].split(".", 1)[0]
            h = hops.setdefault(stage, {"wait_ms": [], "work_ms": []})
            h["wait_ms"].append((cur[1] - prev[2]) / 1e6)
            h["work_ms"].append((cur[2] - cur[1]) / 1e6)
    return hops


def export_video(folder: Path, cameras_file: str, seconds: float = 12.0) -> Path:
    """A Motion-JPEG video folder of the studio's tea scene seen by ``cameras_file``'s rig (made once)."""
    out = folder / f"video-{Path(cameras_file).stem}"
    if not (out / "cameras.yaml").is_file():
        log.info("exporting %.0f s of the studio through %s as Motion JPEG (once)", seconds, cameras_file)
        code = subprocess.call([sys.executable, "-m", "kagami.cli.main", "studio", "export", "-o", str(out),
                                "--cameras", str(config_dir() / "cameras" / cameras_file), "--codec", "mjpg",
                                "--seconds", f"{seconds:g}", "--force"], stdout=subprocess.DEVNULL)
        if code != 0:
            raise KagamiError(f"bench pipeline: the studio export into {out} failed (exit {code})")
    return out


def measure(config: str, duration_s: float, warmup_s: float, port_offset: int, without: str | None,
            folder: Path, source: str = "studio", renderer_nice: int | None = None) -> Result:
    run = parse_config(config)
    cameras_file, fps, replicas = run.cameras_file, run.fps, run.replicas
    path = write_graph(folder, cameras_file, replicas, port_offset, renderer_nice, run.opencv_threads)
    graph = Graph.load(path)
    from kagami.runtime.cameras import CameraRig

    cams = CameraRig.load(graph.resolve_path(graph.default_cameras)).names
    collector = Collector(graph, cams)
    tap = SlowTap(graph, cams, run.slow_fps) if run.slow_fps else None
    argv = [sys.executable, "-m", "kagami.cli.main", "up", "--pipeline", str(path), "--no-table",
            "--set", f"capture.rate={fps:g}", "--duration", str(warmup_s + duration_s + 120)]
    if without:
        argv += ["--without", without]
    if source == "video":
        argv += ["--source", f"video:{export_video(folder, cameras_file)}", "--loop"]
    logfile = open(folder / f"up-{config.replace('/', '-')}.log", "w")
    up = subprocess.Popen(argv, stdout=logfile, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while not collector.skeletons:
            if up.poll() is not None or time.monotonic() > deadline:
                raise KagamiError(f"bench pipeline {config}: no skeleton (kagami up exited {up.poll()}); "
                                  f"see {logfile.name}")
            time.sleep(0.2)
        time.sleep(warmup_s)
        before = {k: dict(v) for k, v in collector.beats.items()}
        cpu0 = {k: _cpu_s(v["pid"]) for k, v in before.items()}
        t0 = time.monotonic()
        time.sleep(duration_s)
        t1 = time.monotonic()
        after = {k: dict(v) for k, v in collector.beats.items()}
        cpu1 = {k: _cpu_s(v["pid"]) for k, v in after.items()}
        slow_read = tap.read if tap is not None else 0
    finally:
        if tap is not None:
            tap.close()
        if up.poll() is None:
            os.killpg(up.pid, signal.SIGTERM)
            try:
                up.wait(20)
            except subprocess.TimeoutExpired:
                os.killpg(up.pid, signal.SIGKILL)
        collector.close()
        logfile.close()
    rows = [r for r in collector.skeletons if t0 <= r[0] < t1]
    seqs = sorted({r[1] for r in rows})
    lost = (seqs[-1] - seqs[0] + 1 - len(seqs)) if seqs else 0
    same = [k for k in after if k in before and after[k]["pid"] == before[k]["pid"]]
    cpu = {k: round(100.0 * (cpu1[k] - cpu0[k]) / (t1 - t0), 1) for k in same
           if cpu0.get(k) is not None and cpu1.get(k) is not None}
    return Result(config=config, cameras=len(cams), fps=fps, tracker=replicas, seconds=t1 - t0,
                  latency_ms=[(tr[-1][2] - stamp) / 1e6 for _, _, stamp, tr in rows], hops=_hops(rows),
                  skeletons=len(rows), lost_ticks=lost,
                  dropped={k: after[k]["dropped"] - before[k]["dropped"] for k in same}, cpu_pct=cpu,
                  load=os.getloadavg()[0], slow_read=slow_read)


def report(results: list[Result]) -> str:
    base = results[0]
    lines = [f"{'config':12} {'cams':>4} {'fps':>4} {'tracker':10} {'skel/s':>7} {'p50':>6} {'p90':>6} {'p99':>6}"
             f" {'p50/base':>8} {'p99/base':>8} {'lost':>5} {'drops<rdr':>9} {'CPU%':>6} {'load':>5}"]
    for r in results:
        lines.append(f"{r.config:12} {r.cameras:4d} {r.fps:4.0f} {r.tracker:10} {r.skeletons / r.seconds:7.1f} "
                     f"{r.pct(50):6.1f} {r.pct(90):6.1f} {r.pct(99):6.1f} {r.pct(50) / base.pct(50):8.2f} "
                     f"{r.pct(99) / base.pct(99):8.2f} {r.lost_ticks:5d} {r.drops_before_renderer():9d} "
                     f"{sum(r.cpu_pct.values()):6.0f} {r.load:5.1f}")
    lines.append("latency: capture -> skeleton, ms; lost: ticks with no skeleton; drops<rdr: superseded inputs "
                 "before the renderer; CPU: % of one core, all services; load: 1-min load average")
    lines.append(GOALS)
    for r in results:
        hops = ", ".join(f"{s} wait {np.median(h['wait_ms']):.1f} + work {np.median(h['work_ms']):.1f}"
                         for s, h in r.hops.items())
        lines.append(f"{r.config} per hop (median ms): {hops}")
        rate = max(r.skeletons / r.seconds, 1e-9)
        lines.append(f"{r.config} CPU per process, % of a core (ms of CPU per skeleton): " + ", ".join(
            f"{k} {v:.0f} ({10 * v / rate:.1f})" for k, v in sorted(r.cpu_pct.items())))
        drops = {k: v for k, v in r.dropped.items() if v}
        lines.append(f"{r.config} drops per process: " + (", ".join(f"{k} {v}" for k, v in drops.items()) or "none"))
        if r.slow_read:
            lines.append(f"{r.config} slow consumer: read {r.slow_read} messages of frames and skeletons in all")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="kagami bench pipeline", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--configs", default=",".join(CONFIGS),
                   help=f"comma-separated, from {', '.join(CONFIGS)} (/pc: one tracker process per camera), "
                        f"each optionally with {CV_SUFFIX}N: N OpenCV threads per process instead of the graph's "
                        f"opencv_threads (0: OpenCV's own pool, one thread per core), and {SLOW_SUFFIX}F: a consumer "
                        "of frames and skeletons reading F messages a second (2x30,2x30/slow5: what a slow "
                        "consumer costs)")
    p.add_argument("--duration", type=float, default=20.0, help="measured seconds per configuration")
    p.add_argument("--warmup", type=float, default=6.0, help="seconds after the first skeleton before measuring")
    p.add_argument("--without", help="services not to run (passed to kagami up --without), e.g. renderer")
    p.add_argument("--source", choices=("studio", "video"), default="studio",
                   help="studio: the synthetic studio draws every frame; video: a Motion-JPEG export of it, "
                        "decoded as from a USB camera")
    p.add_argument("--renderer-nice", type=int, help="the renderer's CPU niceness 0-19 (default: the graph's "
                   "`nice:`): how much it yields the CPU to the stages before it")
    p.add_argument("--port-offset", type=int, default=12500, help="added to every port of the graph copy")
    p.add_argument("--plot", help="write the latency histograms and per-stage cost to this PNG")
    p.add_argument("--json", help="write every figure (and each skeleton's latency) to this JSON file")
    args = p.parse_args(argv)
    configs = [c.strip() for c in args.configs.split(",") if c.strip()]
    for config in configs:
        parse_config(config)          # refuse a bad name before the first run
    results = []
    with tempfile.TemporaryDirectory(prefix="kagami-bench-pipeline-") as tmp:
        for k, config in enumerate(configs):
            log.info("[%d/%d] %s: starting kagami up, then %.0f s warm-up and %.0f s measured",
                     k + 1, len(configs), config, args.warmup, args.duration)
            results.append(measure(config, args.duration, args.warmup, args.port_offset, args.without, Path(tmp),
                                   args.source, args.renderer_nice))
            r = results[-1]
            log.info("[%d/%d] %s: p50 %.1f ms, p99 %.1f ms, %.1f skeletons/s", k + 1, len(configs), config,
                     r.pct(50), r.pct(99), r.skeletons / r.seconds)
    print(report(results))
    if args.json:
        Path(args.json).write_text(json.dumps([dataclasses.asdict(r) for r in results]))
    if args.plot:
        from .bench_pipeline_plot import plot

        print(f"picture: {plot(results, Path(args.plot))}")
    return 0
