"""``kagami up``: every service of the graph as its own supervised OS process.

A crashed service (killed, or exited non-zero other than 2) is restarted with capped exponential
backoff and its restart counted; exit code 2 means a KagamiError that a restart cannot fix (bad
config, missing camera file) and stops the pipeline with that error.  A source that finishes (a
video folder at its end) ends the pipeline with exit code 0.  SIGINT/SIGTERM stop everything within
5 s: SIGTERM to every child, then SIGKILL to what is left; children also get SIGTERM from the kernel
if this process dies (PR_SET_PDEATHSIG), so no orphan survives.

Liveness (the zguide's pattern): a running service whose heartbeat has been silent for the graph's
``liveness_s`` (SIGSTOPped, deadlocked, stuck in a call) is shown as ``stalled`` after three
heartbeat periods and, past ``liveness_s``, killed and restarted like a crashed one (counted in its
restarts and in ``hangs``). A service that comes back by itself before then (SIGCONT) just
recovers. A service that has not yet sent its first heartbeat gets ``STARTUP_GRACE_S`` more.
"""
from __future__ import annotations

import ctypes
import dataclasses
import json
import logging
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

from kagami.runtime.bus import Subscriber
from kagami.runtime.config import Graph, Instance
from kagami.runtime.context import resolve_options
from kagami.runtime.errors import ConfigError
from kagami.runtime.messages import decode
from kagami.runtime.service_main import load_service_module, resolve_rig

from .table import render_table

log = logging.getLogger("kagami.up")

BACKOFF_START_S = 0.2
BACKOFF_MAX_S = 5.0
STABLE_AFTER_S = 10.0
TERM_GRACE_S = 3.0
STARTUP_GRACE_S = 20.0  # importing OpenCV/pyrender on a busy machine can take this long
FATAL_EXIT = 2
OBSERVER_WAIT_S = 30.0  # how long the stages wait for an observer's (the recorder's) first heartbeat:
#   a busy machine takes seconds to import it, and what the stages send before it listens is lost
STAGES_WAIT_S = 60.0  # how long the sources wait for the stages' first heartbeats (a stage that
#   misses the first frames can stall a rate-max run: see Supervisor._start_all)


try:  # loaded here, once: nothing may dlopen in the child between fork and exec
    _LIBC = ctypes.CDLL("libc.so.6", use_errno=True)
except OSError:
    _LIBC = None


def _die_with_parent() -> None:  # runs in the child between fork and exec
    if _LIBC is not None:
        _LIBC.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG: the kernel stops us if `up` dies


def _check_ports_free(graph: Graph, instances: list[Instance]) -> None:
    """Raise ConfigError naming the file, the service and the port when something on this machine
    already listens where an instance would bind (another `kagami up`, a replay)."""
    for inst in instances:
        for family in ["status", *inst.service.outputs]:
            endpoint = graph.bind_endpoint(inst, family)
            host, port = endpoint.rsplit("/", 1)[-1].rsplit(":", 1)
            with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
                probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as ZeroMQ binds
                try:
                    probe.bind(("0.0.0.0" if host == "*" else host, int(port)))
                except OSError as exc:
                    raise ConfigError(
                        f"{graph.source}: {inst.name} {family} port {port} is already in use on {host} "
                        f"({exc.strerror}); stop what runs there (another `kagami up`?) or change the "
                        "port in that file") from None


@dataclasses.dataclass
class Child:
    instance: Instance
    argv: list
    proc: subprocess.Popen | None = None
    restarts: int = 0
    backoff_s: float = BACKOFF_START_S
    next_start: float = 0.0
    started_at: float = 0.0
    state: str = "starting"
    exit_code: int | None = None
    log_path: Path | None = None
    hangs: int = 0

    @property
    def name(self) -> str:
        return self.instance.name

    @property
    def is_source(self) -> bool:
        return not self.instance.service.inputs


class Supervisor:
    """Start, watch, restart and stop the processes of a pipeline."""

    def __init__(self, graph: Graph, services: list[str], cameras_path: str | None = None,
                 overrides: dict[str, dict] | None = None, duration_s: float | None = None,
                 table: bool | None = None, log_dir: Path | None = None, pipeline_path: str | None = None,
                 title: str = "kagami up"):
        self.graph = graph
        self.overrides = overrides or {}
        self.duration_s = duration_s
        self.table = sys.stdout.isatty() if table is None else table
        self.log_dir = log_dir
        self.title = title
        rig, rig_path = resolve_rig(graph, cameras_path)
        graph.check_for_cameras(rig.names)
        self.cameras = rig.names
        self.rig_path = rig_path
        self.services = services
        self.children: list[Child] = []
        for name in services:
            spec = graph.service(name)
            module = load_service_module(spec.module)  # fail fast on a missing module...
            resolve_options(name, module.OPTIONS, spec.options, self.overrides.get(name, {}),
                            where=graph.source)  # ...or a bad key, naming the file
            for inst in graph.instances(spec, rig.names):
                argv = [sys.executable, "-m", "kagami.runtime.service_main", name,
                        "--replica", str(inst.index), "--cameras", str(rig_path),
                        "--running", ",".join(services)]
                if pipeline_path:
                    argv += ["--pipeline", str(pipeline_path)]
                if self.overrides.get(name):
                    argv += ["--options", json.dumps(self.overrides[name])]
                self.children.append(Child(inst, argv))
        _check_ports_free(graph, [c.instance for c in self.children])  # before any process starts
        self._stop_requested = False
        self.heartbeats: dict[str, dict] = {}
        self.heartbeat_at: dict[str, float] = {}
        self.exit_code = 0
        self.reason = ""

    # --- processes --------------------------------------------------------------------------
    def _start(self, child: Child) -> None:
        env = dict(os.environ, KAGAMI_RESTARTS=str(child.restarts))
        stderr = None
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
            child.log_path = self.log_dir / f"{child.name}.log"
            stderr = open(child.log_path, "ab")
        child.proc = subprocess.Popen(child.argv, env=env, stdin=subprocess.DEVNULL, stdout=stderr,
                                      stderr=stderr, start_new_session=True, preexec_fn=_die_with_parent)
        if stderr is not None:
            stderr.close()
        child.started_at = time.monotonic()
        child.state = "running"
        child.exit_code = None
        log.info("started %s (pid %d)%s", child.name, child.proc.pid,
                 f", restart {child.restarts}" if child.restarts else "")

    def _tail(self, child: Child, n: int = 5) -> str:
        if child.log_path and child.log_path.exists():
            return "\n".join(child.log_path.read_text(errors="replace").splitlines()[-n:])
        return ""

    def _reap(self, child: Child) -> None:
        code = child.proc.poll()
        if code is None or child.state != "running":
            return
        child.exit_code = code
        now = time.monotonic()
        if code == 0:
            child.state = "finished"
            log.info("%s finished", child.name)
            if child.is_source:
                self._finish(0, f"{child.name} reached the end of its source")
            return
        if code == FATAL_EXIT:
            child.state = "failed"
            tail = self._tail(child)
            self._finish(FATAL_EXIT, f"{child.name} stopped with an error it cannot recover from"
                         + (f":\n{tail}" if tail else " (see its log above)"))
            return
        if now - child.started_at > STABLE_AFTER_S:
            child.backoff_s = BACKOFF_START_S
        child.state = "restarting"
        child.next_start = now + child.backoff_s
        log.warning("%s died (%s); restarting in %.1f s", child.name,
                    f"signal {-code}" if code < 0 else f"exit {code}", child.backoff_s)
        child.backoff_s = min(child.backoff_s * 2, BACKOFF_MAX_S)

    def _finish(self, code: int, reason: str) -> None:
        if not self._stop_requested:
            self.exit_code, self.reason = code, reason
            self._stop_requested = True

    def stop_all(self) -> None:
        """SIGTERM every child's process group, then SIGKILL what is left after the grace time.
        Observers (the recorder) are stopped last, so they keep what the stages sent last."""
        alive = [c for c in self.children if c.proc is not None and c.proc.poll() is None]
        stages = [c for c in alive if not c.instance.service.observer]
        self._terminate(stages)
        self._terminate([c for c in alive if c not in stages])
        for c in self.children:
            if c.state in ("running", "restarting", "starting"):
                c.state = "stopped"

    def _kill_hung(self, now: float) -> None:
        """SIGKILL a running child silent for ``liveness_s``; ``_reap`` then restarts it."""
        for c in self.children:
            if c.state != "running" or c.proc is None or c.proc.poll() is not None:
                continue
            last = self.heartbeat_at.get(c.name)
            if last is None or last < c.started_at:  # nothing from this run of it yet
                silent, limit = now - c.started_at, self.graph.liveness_s + STARTUP_GRACE_S
            else:
                silent, limit = now - last, self.graph.liveness_s
            if silent < limit:
                continue
            c.hangs += 1
            log.warning("%s sent no heartbeat for %.1f s (liveness_s %.1f): it is hung (stopped or "
                        "deadlocked); killing and restarting it", c.name, silent, self.graph.liveness_s)
            try:
                os.killpg(c.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            try:
                c.proc.wait(timeout=2)
            except subprocess.TimeoutExpired:
                log.error("%s (pid %d) could not be killed", c.name, c.proc.pid)

    def _terminate(self, alive: list[Child]) -> None:
        for c in alive:
            try:
                os.killpg(c.proc.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + TERM_GRACE_S
        for c in alive:
            try:
                c.proc.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                log.warning("%s did not stop in %.0f s; killing it", c.name, TERM_GRACE_S)
                try:
                    os.killpg(c.proc.pid, signal.SIGKILL)
                    c.proc.wait(timeout=2)
                except (ProcessLookupError, subprocess.TimeoutExpired):
                    log.error("%s (pid %d) could not be killed", c.name, c.proc.pid)

    def _start_all(self, sub: Subscriber) -> None:
        """Start every child in three waves, each once the one before beats: observers (the
        recorder), so that they hear everything the stages publish; the stages, so that every
        subscription is in place before the first frame; then the sources (capture).  ZeroMQ drops
        what a publisher sends before a subscriber has connected (the slow joiner), and a stage
        that misses the first tick can leave the source's first-tick handshake waiting for a
        seq that will never come again.  Each wait is at most its limit, then it warns and goes on."""
        observers = [c for c in self.children if c.instance.service.observer]
        sources = [c for c in self.children if c.is_source and c not in observers]
        stages = [c for c in self.children if c not in observers and c not in sources]
        for wave, limit, lost in ((observers, OBSERVER_WAIT_S, "what the stages send before it listens "
                                   "is not recorded"),
                                  (stages, STAGES_WAIT_S, "the first frames may be lost on the way"),
                                  (sources, None, "")):
            if self._stop_requested:
                return
            for c in wave:
                self._start(c)
            if limit is not None:
                self._wait_beating(sub, wave, limit, lost)

    def _wait_beating(self, sub: Subscriber, children: list[Child], limit_s: float, lost: str) -> None:
        """Wait until every one of ``children`` still running has sent a heartbeat (at most
        ``limit_s``); one that died meanwhile is not waited for (the main loop restarts it)."""
        deadline = time.monotonic() + limit_s

        def waiting() -> list[Child]:
            return [c for c in children if c.state == "running" and c.name not in self.heartbeats]

        while waiting() and time.monotonic() < deadline and not self._stop_requested:
            if sub.wait(0.05):
                self._read_heartbeats(sub)
            for c in children:
                self._reap(c)  # one that cannot start (bad path, full disk) stops the run here
        silent = [c.name for c in waiting()]
        if silent and not self._stop_requested:
            log.warning("%s sent no heartbeat within %.0f s; going on anyway, so %s", ", ".join(silent),
                        limit_s, lost)

    # --- heartbeats -------------------------------------------------------------------------
    def _read_heartbeats(self, sub: Subscriber) -> None:
        while True:
            frames = sub.recv_frames_nowait()
            if frames is None:
                return
            try:
                msg = decode(frames)
            except Exception:  # noqa: BLE001 - a bad heartbeat must never stop the supervisor
                continue
            name = msg.body.get("instance", msg.topic.split("/", 1)[-1])
            self.heartbeats[name] = msg.body
            self.heartbeat_at[name] = time.monotonic()

    def rows(self) -> list[dict]:
        now = time.monotonic()
        out = []
        for c in self.children:
            hb = self.heartbeats.get(c.name, {})
            age = now - self.heartbeat_at.get(c.name, -1e9)
            state = c.state
            if state == "running" and age > 3 * self.graph.heartbeat_s:
                state = "starting" if now - c.started_at < 5 else "stalled"
            if state == "restarting":
                state = f"restart in {max(0.0, c.next_start - now):.1f}s"
            out.append({"service": c.name, "state": state, "pid": c.proc.pid if c.proc else None,
                        "restarts": c.restarts, "hangs": c.hangs, **{k: hb.get(k) for k in (
                            "rate_in_hz", "rate_out_hz", "dropped", "malformed", "proc_ms_p50",
                            "latency_ms_p50", "counters", "last_error")}})
        return out

    # --- main loop --------------------------------------------------------------------------
    def run(self) -> int:
        def on_signal(signum, _frame):
            self._finish(0, f"stopped by {signal.Signals(signum).name}")

        old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        sub = Subscriber(list(self.graph.status_endpoints(self.cameras, self.services).values()), ["status/"])
        t0 = self._t0 = time.monotonic()
        next_draw = 0.0
        if self.log_dir is not None:
            log.info("service logs: %s/<service>.log", self.log_dir)
        try:
            self._start_all(sub)
            while not self._stop_requested:
                now = time.monotonic()
                for c in self.children:
                    if c.state == "running":
                        self._reap(c)
                    elif c.state == "restarting" and now >= c.next_start and not self._stop_requested:
                        c.restarts += 1
                        self._start(c)
                if sub.wait(0.1):
                    self._read_heartbeats(sub)
                self._kill_hung(time.monotonic())
                if self.duration_s is not None and now - t0 >= self.duration_s:
                    self._finish(0, f"--duration {self.duration_s:g} s reached")
                if now >= next_draw:
                    next_draw = now + (1.0 if self.table else 5.0)
                    self._draw()
        finally:
            self.stop_all()
            sub.close()
            for s, h in old.items():
                signal.signal(s, h)
        self._draw(final=True)
        (log.info if self.exit_code == 0 else log.error)("pipeline stopped: %s", self.reason)
        return self.exit_code

    def _draw(self, final: bool = False) -> None:
        text = render_table(self.rows())
        if self.table:
            elapsed = time.monotonic() - getattr(self, "_t0", time.monotonic())
            head = (f"{self.title}  {elapsed:.0f} s" + (f" of {self.duration_s:g}" if self.duration_s else "")
                    + ("" if final else "  (Ctrl-C stops; LAT = capture to receive, p50)")
                    + (f"\nlogs: {self.log_dir}/<service>.log" if self.log_dir else ""))
            sys.stdout.write(("" if final else "\x1b[H\x1b[2J") + head + "\n" + text + "\n")
            sys.stdout.flush()
        else:
            log.info("status\n%s", text)
