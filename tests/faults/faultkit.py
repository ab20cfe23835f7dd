"""What the fault tests share: a private copy of the graph (own ports, short liveness) and a bus
watcher (heartbeats of every instance, every skeleton) running in a background thread.

Ports: other people run ``kagami up`` on this machine with config/pipeline.yaml's ports, so each
fault test module shifts every port of its copy by its own offset.
"""
from __future__ import annotations

import threading
import time
from pathlib import Path

import yaml

from kagami.runtime.bus import Subscriber
from kagami.runtime.config import Graph, shift_ports
from kagami.runtime.errors import MessageError
from kagami.runtime.messages import decode
from kagami.runtime.options import known_keys
from kagami.runtime.paths import config_dir
from kagami.runtime.service_main import load_service_module
from kagami.runtime.testing import KagamiProcess, stop_process_group

ROOT = config_dir().parent


def write_pipeline(path: Path, port_offset: int, liveness_s: float | None = None,
                   cameras: str | None = None, edit=None) -> Path:
    """config/pipeline.yaml copied to ``path`` with every port shifted by ``port_offset``, the
    camera file absolute, the live view on any free port, and ``edit(doc)`` applied."""
    doc = yaml.safe_load((config_dir() / "pipeline.yaml").read_text())
    doc["cameras"] = str(Path(cameras) if cameras else (config_dir() / doc["cameras"]).resolve())
    if liveness_s is not None:
        doc["liveness_s"] = liveness_s
    shift_ports(doc, port_offset)
    for svc in doc["services"].values():
        try:
            keys = known_keys(load_service_module(svc["module"]).OPTIONS)
        except Exception:  # noqa: BLE001 - a stage not built yet is skipped by `up` anyway
            continue
        if "web_port" in keys:
            svc.setdefault("options", {})["web_port"] = 0
    if edit is not None:
        edit(doc)
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def stages(graph: Graph) -> list[str]:
    """The services `kagami up` runs by default: built, and not observers."""
    return [n for n, s in graph.services.items() if s.built and not s.observer]


class BusWatch:
    """Heartbeats (``latest[instance]``, with ``_t`` = monotonic receive time) and every message of
    ``topics`` (``seen[topic]``: list of (monotonic receive s, seq, stamp_ns, trace))."""

    def __init__(self, graph: Graph, cameras: list[str], topics: tuple[str, ...] = ("skeleton",)):
        self.graph, self.cameras, self.topics = graph, cameras, topics
        self.latest: dict[str, dict] = {}
        self.seen: dict[str, list] = {t: [] for t in topics}
        self._stop = threading.Event()
        self._ready = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()
        self._ready.wait(5)

    def _run(self) -> None:
        status = Subscriber(list(self.graph.status_endpoints(self.cameras).values()), ["status/"])
        data = Subscriber([e for t in self.topics for e in self.graph.connect_endpoints(t, self.cameras)],
                          list(self.topics), hwm=10000)
        self._ready.set()
        try:
            while not self._stop.is_set():
                got = False
                for sub in (status, data):
                    while (frames := sub.recv_frames_nowait()) is not None:
                        got = True
                        self._take(frames)
                status.check_links()   # reads its link events too (libzmq stalls on a full queue)
                if not got:
                    data.wait(0.01)
        finally:
            status.close()
            data.close()

    def _take(self, frames) -> None:
        try:
            msg = decode(frames)
        except MessageError:
            return
        now = time.monotonic()
        if msg.topic.startswith("status/"):
            msg.body["_t"] = now
            self.latest[msg.body["instance"]] = msg.body
        elif msg.topic in self.seen:
            self.seen[msg.topic].append((now, msg.seq, msg.stamp_ns, msg.trace))

    def first_after(self, topic: str, stamp_ns: int):
        """The first message of ``topic`` captured after ``stamp_ns`` (wall ns), or None."""
        return next((m for m in list(self.seen[topic]) if m[2] > stamp_ns), None)

    def close(self) -> None:
        self._stop.set()
        self.thread.join(5)


class Up(KagamiProcess):
    """``kagami up --no-table ARGS`` as a child process (its output to a file, read by ``output()``:
    see :class:`KagamiProcess`); ``kill()`` stops it as Ctrl-C would, then for good after 10 s."""

    def __init__(self, *args: str, env: dict | None = None):
        super().__init__("up", "--no-table", *args, env=env)

    def kill(self) -> None:
        stop_process_group(self.proc, grace_s=10.0)
