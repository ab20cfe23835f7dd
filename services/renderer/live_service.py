"""The live view service shell (``live-view`` in config/pipeline.yaml): the web page of the running
pipeline at http://127.0.0.1:8080/ by default (printed by ``kagami up``).

It reads the renderer's ``view`` (kept JPEG-encoded: passed to the browsers as it came), each
camera's ``frames``, ``blobs`` and ``markers``, ``events``, ``scene`` and every service's
``status``; :class:`~kagami.renderer.live.LiveView` turns them into pictures and a status document,
:class:`~kagami.renderer.web.LiveServer` serves them.  A process of its own, so the page stays up
with the renderer down and a browser never shares a core's interpreter with a render.  Its
``role: viewer`` keeps it out of the pipeline's end: ``rate: max`` still follows ``view``.
"""
from __future__ import annotations

import logging
import time

from kagami.runtime.errors import ConfigError

from .hub import LiveHub
from .live import LiveView
from .options import LiveOptions
from .status_watch import StatusWatch

log = logging.getLogger(__name__)

OPTIONS = LiveOptions
KEEP_JPEG = True          # the room's JPEG goes to the browsers as the renderer encoded it


def run(node, ctx) -> None:
    opts: LiveOptions = ctx.options
    hub = LiveHub()
    watch = StatusWatch(ctx.graph, ctx.rig.names, ctx.running) if ctx.graph is not None else None
    stage = LiveView(opts, ctx.rig, hub, node.report_error, node.count,
                     expected=watch.instances if watch else [ctx.instance], absent=watch.absent if watch else [])
    from .web import LiveServer

    server = LiveServer(hub, opts.web_host, opts.web_port, opts.camera_fps)
    try:
        log.info("live view: %s", server.start())
        node.gauge("live_view", server.url)
    except ConfigError as exc:   # the port is taken: said in the status; the pipeline runs on without a page
        node.report_error("web", str(exc))
        server = None
    heartbeat_s, next_status = getattr(ctx.graph, "heartbeat_s", 1.0), 0.0
    try:
        for msg in node.messages(timeout_s=0.1):
            for body in watch.poll() if watch is not None else []:
                stage.on_status(body)
            if msg is not None:
                stage.take(msg)
            if time.monotonic() >= next_status:
                next_status = time.monotonic() + 0.25
                hub.put_status(stage.status_doc(heartbeat_s))
                for stream, figures in hub.latency().items():
                    node.gauge(f"browser_latency_ms_p50.{stream.replace('/', '_')}", figures["p50_ms"])
                node.gauge("browsers", hub.clients)
    finally:
        if server is not None:
            server.stop()
        if watch is not None:
            watch.close()
