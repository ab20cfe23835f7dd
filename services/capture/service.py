"""The capture service shell: read a source, pace it, publish ``frames/<camera>`` and ``truth``.

Pacing: live cameras pace themselves; synthetic and video sources are published on a monotonic
schedule at ``rate`` ticks/s (None: the source's own fps), or with ``rate: max`` as fast as the
pipeline takes them, without dropping: tick ``i`` waits until the last stages
(``ctx.sink_families``) have seen ``seq >= i - flow_window``.  A finite source (a video folder, the
synthetic script) ends after its last tick unless ``loop``; the shell then waits (up to
``end_wait_s``) for the last seq to reach the sinks and returns, which the launcher takes as
"pipeline finished".
"""
from __future__ import annotations

import logging
import math
import time

from kagami.runtime.errors import ConfigError

from .sources import FrameSource, RateMeter, Tick, open_source

log = logging.getLogger(__name__)

OPTIONS = {
    "source": "synthetic",      # synthetic | camera:<ids> | video:<dir>
    "scenario": "tea",          # synthetic studio scenario
    "rate": None,               # None (source fps) | ticks per second | "max"
    "loop": None,               # restart a finite source at its end (None: the synthetic studio
                                #   loops its script, a video folder ends)
    "seed": 0,                  # synthetic studio randomness
    "fps": 30.0,                # synthetic studio frame rate
    "performer_height_m": None, # synthetic studio: the performer's height (None: 1.70 m reference)
    "noise": True,              # synthetic studio: sensor noise, blur and light drift
    "cameras": None,            # cameras.yaml overriding ctx.rig (required for camera:<ids>)
    "max_frames": None,         # stop after this many ticks
    "flow_window": 1,           # rate max: ticks in flight ahead of the sinks (1 = lossless
                                #   through `latest` inputs; more only if every input is `queue`)
    "flow_timeout_s": 2.0,      # rate max: give up waiting for the sinks after this, count a stall
    "start_wait_s": 10.0,       # with sinks: re-send the first tick until they report it, this long
    "resend_s": 0.5,            #   ... every this many seconds (late subscribers miss what came before)
    "end_wait_s": 5.0,          # at the end: wait this long for the last seq to reach the sinks
    "verify": True,             # video: decode every file at open to find truncation early
    "reconnect_min_s": 0.5,     # camera: first reconnect delay
    "reconnect_max_s": 8.0,     # camera: reconnect delay cap
}

_POLL_S = 0.002


def parse_rate(value) -> float | str | None:
    """``None``/``"auto"`` -> None, ``"max"`` -> ``"max"``, a positive number (or its text) -> float."""
    if value is None or (isinstance(value, str) and value.strip().lower() in ("", "none", "auto")):
        return None
    if isinstance(value, str) and value.strip().lower() == "max":
        return "max"
    try:
        rate = float(value)
    except (TypeError, ValueError):
        rate = float("nan")
    if not math.isfinite(rate) or rate <= 0:
        raise ConfigError(f"capture option rate={value!r}: give a positive number of frames per "
                          "second, 'max', or leave it unset to use the source's own rate")
    return rate


class Pacer:
    """A drift-free schedule ``start + k * period`` (monotonic seconds) that never bursts.

    ``deadline(now)`` gives the time to publish the next tick at.  A tick more than one period
    late is published at once and the schedule skips ahead to the current slot (no catch-up burst);
    such ticks are counted in ``late_ticks``.
    """

    def __init__(self, period_s: float, start_s: float):
        self.period = float(period_s)
        self._next = float(start_s)
        self.late_ticks = 0

    def deadline(self, now_s: float) -> float:
        due = self._next
        behind = now_s - due
        if behind > self.period:
            due += math.floor(behind / self.period) * self.period
            self.late_ticks += 1
        self._next = due + self.period
        return due


class _Counters:
    """Forward increases of the source's cumulative counters to ``node.count``."""

    NAMES = ("read_failures", "reconnects")

    def __init__(self, node):
        self.node = node
        self.seen = {n: 0 for n in self.NAMES}

    def update(self, stats: dict) -> None:
        for name in self.NAMES:
            value = int(stats.get(name, 0))
            if value > self.seen[name]:
                self.node.count(name, value - self.seen[name])
                self.seen[name] = value
        if "cameras_up" in stats:
            self.node.gauge("cameras_up", stats["cameras_up"])


def _node_sleep(node):
    """A ``seconds -> bool`` sleep that keeps the node's heartbeat going (False when stopping)."""
    return lambda s: node.sleep_until(time.monotonic() + s)


def _flow(node, ctx):
    families = list(getattr(ctx, "sink_families", None) or [])
    if not families:
        return None
    return node.flow(families)


def _wait_for(node, flow, seq: int, timeout_s: float) -> bool:
    """Wait until the sinks have seen ``seq`` (True), or timeout/stop (False)."""
    give_up = time.monotonic() + timeout_s
    while flow.done_seq() < seq:
        now = time.monotonic()
        if now >= give_up or not node.running:
            return False
        if not node.sleep_until(min(give_up, now + _POLL_S)):
            return False
    return True


def _handshake(node, flow, tick: Tick, stamp_ns: int, timeout_s: float, resend_s: float) -> bool:
    """Re-send the first tick until the sinks report it (True), or timeout/stop (False).

    ZeroMQ subscribers that connect after a message was sent never see it ("slow joiner"), and
    stages start at different speeds: without this the first ticks of a replay would be lost.
    A stage may see the first tick twice when it is merely slow to start.
    """
    now = time.monotonic()
    give_up, resend_at = now + timeout_s, now + resend_s
    while flow.done_seq() < tick.index:
        now = time.monotonic()
        if now >= give_up or not node.running:
            return False
        if now >= resend_at:
            publish_tick(node, tick, stamp_ns)
            node.count("first_tick_resends")
            resend_at = now + resend_s
        if not node.sleep_until(min(give_up, resend_at, now + _POLL_S)):
            return False
    return True


def publish_tick(node, tick: Tick, stamp_ns: int) -> None:
    """One ``frame`` message per image (all with ``seq = tick.index``), then ``truth`` if known."""
    for cam, image in tick.images.items():
        node.publish(f"frames/{cam}", "frame", {"camera": cam, "image": image,
                                                "frame_index": tick.frame_index},
                     seq=tick.index, stamp_ns=stamp_ns)
    if tick.truth is not None:
        node.publish("truth", "truth", tick.truth, seq=tick.index, stamp_ns=stamp_ns)


def run(node, ctx, **factories) -> None:
    """Publish the source's ticks until it ends, ``max_frames`` is reached or the node stops.

    ``factories`` (tests only) are passed to :func:`open_source`.
    Raises the source's KagamiError when it cannot be opened or breaks while reading.
    """
    opts = {**OPTIONS, **(ctx.options or {})}
    rate = parse_rate(opts["rate"])
    max_frames = None if opts["max_frames"] is None else int(opts["max_frames"])
    window = int(opts["flow_window"])
    factories.setdefault("sleep", _node_sleep(node))
    source: FrameSource = open_source(opts["source"], opts, rig=getattr(ctx, "rig", None), **factories)
    flow = _flow(node, ctx)
    counters = _Counters(node)
    meter = RateMeter()
    paced = not source.live and rate != "max"
    pacer = Pacer(1.0 / (rate or source.fps), time.monotonic()) if paced else None
    log.info("capture: %s, %d camera(s) %s, %s", opts["source"], len(source.rig),
             ", ".join(source.rig.names), "rate max" if rate == "max" else
             f"{(rate or source.fps):.2f} fps")
    for name in ("read_failures", "reconnects", "late_ticks", "flow_stalls", "first_tick_resends"):
        node.count(name, 0)  # shown in status from the start
    last_seq, published = -1, 0
    try:
        while node.running and (max_frames is None or published < max_frames):
            tick = source.read()
            counters.update(source.stats())
            if tick is None:
                break
            if not tick.images:
                continue
            if pacer is not None:
                if not node.sleep_until(pacer.deadline(time.monotonic())):
                    break
                if pacer.late_ticks:
                    node.count("late_ticks", pacer.late_ticks)
                    pacer.late_ticks = 0
            elif rate == "max" and flow is not None:
                if not _wait_for(node, flow, tick.index - window, float(opts["flow_timeout_s"])):
                    if not node.running:
                        break
                    node.count("flow_stalls")
                    log.warning("capture: the pipeline took nothing for %.1f s (seq %d); going on",
                                float(opts["flow_timeout_s"]), tick.index)
            stamp = tick.stamp_ns if source.live else time.time_ns()
            publish_tick(node, tick, stamp)
            last_seq, published = tick.index, published + 1
            if published == 1 and flow is not None and not source.live:
                if not _handshake(node, flow, tick, stamp, float(opts["start_wait_s"]),
                                  float(opts["resend_s"])):
                    if not node.running:
                        break
                    log.warning("capture: the last stages (%s) reported nothing within %.1f s of "
                                "the first tick; going on without flow control",
                                ", ".join(ctx.sink_families), float(opts["start_wait_s"]))
                    node.count("flow_stalls")
                    flow = None
                if paced:  # the schedule starts once the pipeline is listening
                    pacer = Pacer(pacer.period, time.monotonic() + pacer.period)
            meter.tick(time.monotonic())
            node.gauge("fps", round(meter.rate(), 2))
        if flow is not None and last_seq >= 0 and node.running:
            if not _wait_for(node, flow, last_seq, float(opts["end_wait_s"])):
                log.warning("capture: the last seq %d did not reach the sinks within %.1f s",
                            last_seq, float(opts["end_wait_s"]))
        log.info("capture: done, %d tick(s) published (last seq %d)", published, last_seq)
    finally:
        source.close()
