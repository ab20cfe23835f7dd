"""The renderer service shell: newest ``skeleton`` + ``scene`` in, the room on ``view`` out, and
the live view in the browser (docs/contracts.md).

Each capture tick gives one picture (see :mod:`kagami.renderer.live` for what triggers it), published
as ``view`` (a JPEG, with the tick's seq and stamp: the pipeline's end for ``rate: max``), shown in
the live view (http://127.0.0.1:8080/ by default, printed by ``kagami up``) and written to
``video`` when set.  Frames, blobs and markers feed the live view's camera pictures, ``status/*``
its status panel, ``events`` its event list.  Bad input is counted and reported, never fatal.
"""
from __future__ import annotations

import logging
import time

from kagami.runtime.body import load as load_skeleton_model
from kagami.runtime.errors import ConfigError

from .hub import LiveHub
from .live import LiveView
from .options import Options
from .status_watch import StatusWatch

log = logging.getLogger(__name__)

OPTIONS = Options


def run(node, ctx) -> None:
    opts: Options = ctx.options
    hub = LiveHub() if opts.web else None
    watch = StatusWatch(ctx.graph, ctx.rig.names, ctx.running) if ctx.graph is not None else None
    stage = LiveView(opts, ctx.rig, load_skeleton_model(), hub, node.report_error, node.count,
                     expected=watch.instances if watch else [ctx.instance], absent=watch.absent if watch else [])
    server = None
    if hub is not None:
        from .web import LiveServer

        server = LiveServer(hub, opts.web_host, opts.web_port, opts.camera_fps)
        try:
            log.info("live view: %s", server.start())
            node.gauge("live_view", server.url)
        except ConfigError as exc:
            node.report_error("web", str(exc))
            server = None
    heartbeat_s, next_status = getattr(ctx.graph, "heartbeat_s", 1.0), 0.0
    last_view = None
    try:
        for msg in node.messages(timeout_s=0.1):
            for body in watch.poll() if watch is not None else []:
                stage.on_status(body)
            if msg is not None and stage.take(msg):
                out = stage.render(msg)
                if out is not None:
                    last_view = node.publish("view", "view", out[1], parent=msg)
                    node.gauge("render_ms", out[1]["render_ms"])
            elif msg is not None and stage.first_again and last_view is not None:
                node.republish(last_view)   # the source's handshake has not seen it: once more
                node.count("first_view_resent")
            if hub is not None and time.monotonic() >= next_status:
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
        stage.close()
