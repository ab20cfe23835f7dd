"""The capture service shell: read a source, publish ``frames/<camera>`` and ``truth`` per tick.

When each tick goes out is the runtime's :class:`~kagami.runtime.pacing.TickGate` (live cameras
pace themselves; other sources follow ``rate`` ticks/s, or with ``rate: max`` the last stages'
progress, without dropping; the first tick is re-sent until the sinks have it).  A finite source
(a video folder, the studio without ``loop``) ends after its last tick; the shell then waits (up to
``end_wait_s``) for it to reach the sinks and returns: the launcher's "pipeline finished".
"""
from __future__ import annotations

import logging
import time

from kagami.runtime.pacing import TickGate
from kagami.runtime.rates import RateMeter

from .options import Options
from .sources import FrameSource, Tick, open_source

log = logging.getLogger(__name__)

OPTIONS = Options
SOURCE_COUNTERS = ("read_failures", "reconnects")  # the source's cumulative counters, shown in status


def publish_tick(node, tick: Tick, stamp_ns: int) -> None:
    """One ``frame`` message per image (all with ``seq = tick.index``), then ``truth`` if known."""
    for cam, image in tick.images.items():
        node.publish(f"frames/{cam}", "frame", {"camera": cam, "image": image,
                                                "frame_index": tick.frame_index},
                     seq=tick.index, stamp_ns=stamp_ns)
    if tick.truth is not None:
        node.publish("truth", "truth", tick.truth, seq=tick.index, stamp_ns=stamp_ns)


def _forward_stats(node, stats: dict, seen: dict) -> None:
    """Forward increases of the source's cumulative counters to ``node.count``."""
    for name in SOURCE_COUNTERS:
        value = int(stats.get(name, 0))
        node.count(name, max(0, value - seen[name]))
        seen[name] = max(seen[name], value)
    if "cameras_up" in stats:
        node.gauge("cameras_up", stats["cameras_up"])


def run(node, ctx, **factories) -> None:
    """Publish the source's ticks until it ends, ``max_frames`` is reached or the node stops
    (``factories``: tests only, for :func:`open_source`). Raises the source's KagamiError."""
    opts: Options = ctx.options
    factories.setdefault("sleep", lambda s: node.sleep_until(time.monotonic() + s))
    source: FrameSource = open_source(opts.source, opts, rig=ctx.rig, **factories)
    gate = TickGate(node, ctx.sink_families, opts.rate, source.fps, source.live, opts.flow)
    log.info("capture: %s, %d camera(s) %s, %s", opts.source, len(source.rig),
             ", ".join(source.rig.names), gate.describe())
    seen = {name: node.count(name, 0) or 0 for name in SOURCE_COUNTERS}  # shown in status from the start
    meter, last_seq, published = RateMeter(), -1, 0
    try:
        while node.running and (opts.max_frames is None or published < opts.max_frames):
            tick = source.read()
            _forward_stats(node, source.stats(), seen)
            if tick is None:
                break
            if not tick.images:
                continue
            if not gate.wait_turn(tick.index):
                break
            stamp = tick.stamp_ns if source.live or source.keeps_stamps else time.time_ns()
            publish_tick(node, tick, stamp)
            last_seq, published = tick.index, published + 1
            if not gate.published(tick.index, resend=lambda: publish_tick(node, tick, stamp)):
                break
            meter.tick(time.monotonic())
            node.gauge("fps", round(meter.rate(), 2))
        gate.finish(last_seq)
        log.info("capture: done, %d tick(s) published (last seq %d)", published, last_seq)
    finally:
        source.close()
