"""Pacing and flow control for a source: when may tick ``i`` be published?

A source (capture today; a recorder's replay tomorrow) publishes one tick at a time.  Three
disciplines, chosen by ``rate``:

- a **live** source paces itself (a camera delivers frames when it has them): no waiting here;
- a number: a drift-free monotonic schedule at ``rate`` ticks/s (:class:`Pacer`), never bursting;
- ``"max"``: as fast as the end of the pipeline takes them, without dropping: tick ``i`` waits
  until the last stages (``ctx.sink_families``, see ``Graph.sink_families``) report
  ``seq >= i - window``.

With sinks to follow, a non-live source also does the **first-tick handshake**: ZeroMQ
subscribers that connect after a message was sent never see it (the "slow joiner"), so the first
tick is re-sent until the sinks report it, and a paced schedule starts only then.  At the end of a
finite source, :meth:`TickGate.finish` waits for the last seq to reach the sinks, so the launcher's
"source finished" means "pipeline finished".

    gate = TickGate(node, ctx.sink_families, rate=..., fps=source.fps, live=source.live)
    while node.running:
        tick = source.read()
        if not gate.wait_turn(tick.index): break
        publish(tick)
        if not gate.published(tick.index, resend=lambda: publish(tick)): break
    gate.finish(last_seq)

Counted in status: ``late_ticks`` (a paced tick more than one period late), ``flow_stalls`` (the
sinks took nothing for ``flow_timeout_s``, or never answered the handshake), ``first_tick_resends``.
"""
from __future__ import annotations

import dataclasses
import logging
import math
import time
from typing import Callable

from .errors import ConfigError

log = logging.getLogger(__name__)

POLL_S = 0.002  # how often a waiting source looks at the sinks' progress (seconds)
HANDSHAKE_REMIND_S = 10.0  # how often a source still waiting for the first tick says so (seconds)


def parse_rate(value) -> float | str | None:
    """``None``/``"auto"`` -> None, ``"max"`` -> ``"max"``, a positive number (or its text) -> float.

    Raises:
        ConfigError naming the value and what to give instead.
    """
    if value is None or (isinstance(value, str) and value.strip().lower() in ("", "none", "auto")):
        return None
    if isinstance(value, str) and value.strip().lower() == "max":
        return "max"
    try:
        rate = float(value)
    except (TypeError, ValueError):
        rate = float("nan")
    if not math.isfinite(rate) or rate <= 0:
        raise ConfigError(f"rate={value!r}: give a positive number of ticks per second, 'max', or "
                          "leave it unset to use the source's own rate")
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


@dataclasses.dataclass(frozen=True)
class FlowSettings:
    """How a source waits for the end of the pipeline (the fields a source's Options carry)."""

    window: int = 1              # rate max: ticks in flight ahead of the sinks (1 = lossless through
                                 #   `latest` inputs; more only if every input is `queue`)
    timeout_s: float = 5.0       # rate max: give up waiting for the sinks after this (seconds), count a stall
    start_wait_s: float = 60.0   # re-send the first tick until the sinks report it, this long (seconds):
                                 #   stages start together, and a busy machine takes many seconds to
                                 #   import them; giving up early drops ticks at a lossless rate max
    resend_s: float = 0.5        #   ... every this many seconds
    end_wait_s: float = 5.0      # at the end: wait this long for the last seq to reach the sinks (seconds)


class TickGate:
    """Decides when a source publishes each tick (see the module doc).

    Args:
        node: the source's node (``running``, ``sleep_until``, ``flow``, ``count``).
        sink_families: the families whose progress is the pipeline's (``ctx.sink_families``);
            empty: no flow control, no handshake.
        rate: ``None`` (the source's own ``fps``), ticks per second, or ``"max"``.
        fps: the source's own rate (ticks per second), used when ``rate`` is None.
        live: a live source paces itself and has no handshake (its ticks cannot be re-sent).
        settings: windows and time-outs.
    """

    def __init__(self, node, sink_families: list[str], rate: float | str | None, fps: float,
                 live: bool = False, settings: FlowSettings = FlowSettings()):
        self.node = node
        self.rate = rate
        self.live = live
        self.settings = settings
        self.families = list(sink_families or [])
        self.flow = node.flow(self.families) if self.families else None
        self.paced = not live and rate != "max"
        self.period = 1.0 / (rate or fps) if self.paced else None
        self.pacer = Pacer(self.period, time.monotonic()) if self.paced else None
        self._handshake_done = live
        for name in ("late_ticks", "flow_stalls", "first_tick_resends"):
            node.count(name, 0)  # shown in status from the start

    def describe(self) -> str:
        return "live" if self.live else "rate max" if self.rate == "max" else f"{1.0 / self.period:.2f} fps"

    def wait_turn(self, seq: int) -> bool:
        """Wait until tick ``seq`` may be published; False when the node is stopping."""
        if self.pacer is not None:
            if not self.node.sleep_until(self.pacer.deadline(time.monotonic())):
                return False
            if self.pacer.late_ticks:
                self.node.count("late_ticks", self.pacer.late_ticks)
                self.pacer.late_ticks = 0
        elif self.rate == "max" and self.flow is not None and not self.live:
            if not self._wait_for(seq - self.settings.window, self.settings.timeout_s):
                if not self.node.running:
                    return False
                self.node.count("flow_stalls")
                log.warning("the pipeline took nothing for %.1f s (seq %d); going on",
                            self.settings.timeout_s, seq)
        return self.node.running

    def published(self, seq: int, resend: Callable[[], None]) -> bool:
        """After tick ``seq`` went out: the first time, re-send it (``resend()``) until the sinks
        report it.  False when the node is stopping."""
        if self._handshake_done:
            return self.node.running
        self._handshake_done = True
        if self.flow is not None and not self._handshake(seq, resend):
            if not self.node.running:
                return False
            log.warning("the last stages (%s) reported nothing within %.1f s of the first tick; going on "
                        "without flow control", ", ".join(self.families), self.settings.start_wait_s)
            self.node.count("flow_stalls")
            self.flow = None
        if self.pacer is not None:  # the schedule starts once the pipeline is listening
            self.pacer = Pacer(self.period, time.monotonic() + self.period)
        return self.node.running

    def finish(self, last_seq: int) -> bool:
        """At the end of a finite source: wait for ``last_seq`` to reach the sinks (True when it did
        or there is nothing to wait for)."""
        if self.flow is None or last_seq < 0 or not self.node.running:
            return True
        if self._wait_for(last_seq, self.settings.end_wait_s):
            return True
        log.warning("the last seq %d did not reach the sinks (%s) within %.1f s", last_seq,
                    ", ".join(self.families), self.settings.end_wait_s)
        return False

    # --- waiting ----------------------------------------------------------------------------
    def _wait_for(self, seq: int, timeout_s: float) -> bool:
        """Wait until the sinks have seen ``seq`` (True), or timeout/stop (False)."""
        give_up = time.monotonic() + timeout_s
        while self.flow.done_seq() < seq:
            now = time.monotonic()
            if now >= give_up or not self.node.running:
                return False
            if not self.node.sleep_until(min(give_up, now + POLL_S)):
                return False
        return True

    def _handshake(self, seq: int, resend: Callable[[], None]) -> bool:
        """Re-send the first tick until the sinks report it (True), or timeout/stop (False).
        A stage may see the first tick twice when it is merely slow to start."""
        start = now = time.monotonic()
        give_up, resend_at = now + self.settings.start_wait_s, now + self.settings.resend_s
        remind_at = now + HANDSHAKE_REMIND_S
        while self.flow.done_seq() < seq:
            now = time.monotonic()
            if now >= give_up or not self.node.running:
                return False
            if now >= remind_at:
                log.info("waiting for the last stages (%s) to report the first tick: %.0f s of %.0f s",
                         ", ".join(self.families), now - start, self.settings.start_wait_s)
                remind_at = now + HANDSHAKE_REMIND_S
            if now >= resend_at:
                resend()
                self.node.count("first_tick_resends")
                resend_at = now + self.settings.resend_s
            if not self.node.sleep_until(min(give_up, resend_at, now + POLL_S)):
                return False
        return True
