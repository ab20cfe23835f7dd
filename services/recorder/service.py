"""The recorder service shell: every family in (queued, lossless), an MCAP file out.

Its place in the graph is ``role: observer`` (config/pipeline.yaml): it reads every family with
its own queue, is not counted among the last stages (``Graph.sink_families``), and ``kagami up``
runs it only with ``--record``.  It also listens to the running services' heartbeats and counts
what they published against what it recorded (status counters ``recorded``, ``lost``, ``file_mb``;
the table is stored in the file as ``kagami.accounting``).  SIGINT/SIGTERM: it drains what is
still queued, then finishes the file.  A full disk stops it with a RecordingError (exit 2).
"""
from __future__ import annotations

import logging
import time

from kagami.runtime.recording import StatusWatch

from .errors import RecordingError
from .recorder import Options, Recorder

log = logging.getLogger(__name__)

OPTIONS = Options


def _publishers(ctx) -> list[str]:
    return [s for s in ctx.running if s in ctx.graph.services and not ctx.graph.service(s).observer]


def _show(node, rec: Recorder, shown: dict) -> None:
    """``recorded``, ``lost``, ``file_mb`` as status counters (the status table shows counters)."""
    for name, value in rec.gauges().items():
        node.count(name, value - shown.get(name, 0))
        shown[name] = value


def run(node, ctx) -> None:
    graph = ctx.graph
    started_ns = time.time_ns() - int((time.monotonic() - node.status.started) * 1e9)
    rec = Recorder(ctx.options, graph.families if graph else [], started_ns, ctx.cameras_path,
                   graph.source if graph else "")
    cameras = ctx.rig.names if ctx.rig else []
    watch = StatusWatch(graph.status_endpoints(cameras, _publishers(ctx)).values()) if graph else None
    log.info("recording %s to %s", ", ".join(ctx.options.topics or ["every family"]), ctx.options.output)
    shown: dict[str, float] = {}
    try:
        quiet_until = give_up = None
        while True:
            if not node.running:  # stopping: keep what is still queued until it is quiet
                quiet_until = quiet_until or time.monotonic() + ctx.options.drain_s
                give_up = give_up or time.monotonic() + ctx.options.drain_max_s  # a source still going
                if time.monotonic() >= min(quiet_until, give_up):
                    break
            batch = node.pending()  # the whole queue, every message of it recorded even after STOP
            for i, msg in enumerate(batch):
                with node.processing():
                    if not rec.offer(msg):
                        node.count("not_recorded")
                if i % 50 == 49:
                    node.sleep_until(0)  # beat during a long backlog
            for beat in watch.poll() if watch else []:
                rec.heartbeat(beat)
            _show(node, rec, shown)
            if batch:
                quiet_until = None if node.running else time.monotonic() + ctx.options.drain_s
            else:
                rec.idle()
                if node.running:
                    node.sleep_until(time.monotonic() + 0.005)
                else:
                    time.sleep(0.02)
    except RecordingError as exc:
        node.report_error("recording", str(exc))
        raise
    finally:
        if watch:
            watch.close()
        rec.close()
        _show(node, rec, shown)
