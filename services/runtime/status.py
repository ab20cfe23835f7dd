"""A service's health counters and its heartbeat body (the ``status`` message, docs/design.md §3)."""
from __future__ import annotations

import collections
import os
import socket
import time

import numpy as np


class StatusCounters:
    """Counters, gauges and timing windows of one service instance.

    Processing times are seconds in, milliseconds out; latency is capture-to-receive (stamp_ns to
    this process's receive time), milliseconds.
    """

    WINDOW = 512

    def __init__(self, service: str, instance: str, restarts: int = 0):
        self.service, self.instance, self.restarts = service, instance, restarts
        self.started = time.monotonic()
        self.received = self.published = self.dropped = self.malformed = self.errors = 0
        self.counters: dict[str, float] = collections.defaultdict(float)
        self.gauges: dict[str, object] = {}
        self.topics_in: dict[str, int] = collections.Counter()
        self.topics_out: dict[str, int] = collections.Counter()
        self.proc_s = collections.deque(maxlen=self.WINDOW)
        self.latency_ms = collections.deque(maxlen=self.WINDOW)
        self.last_error: str | None = None
        self.state = "running"
        self._last_rate_t = self.started
        self._last_rate_in = self._last_rate_out = 0
        self.rate_in_hz = self.rate_out_hz = 0.0

    def on_receive(self, topic: str, stamp_ns: int, recv_ns: int) -> None:
        self.received += 1
        self.topics_in[topic] += 1
        if stamp_ns > 0:
            self.latency_ms.append((recv_ns - stamp_ns) / 1e6)

    def on_publish(self, topic: str) -> None:
        self.published += 1
        self.topics_out[topic] += 1

    def on_processing(self, seconds: float) -> None:
        self.proc_s.append(seconds)

    def _update_rates(self) -> None:
        now = time.monotonic()
        dt = now - self._last_rate_t
        if dt >= 0.2:
            self.rate_in_hz = (self.received - self._last_rate_in) / dt
            self.rate_out_hz = (self.published - self._last_rate_out) / dt
            self._last_rate_t, self._last_rate_in, self._last_rate_out = now, self.received, self.published

    def snapshot(self) -> dict:
        """The body of a ``status`` message (plain types)."""
        self._update_rates()
        proc = np.asarray(self.proc_s, dtype=np.float64) * 1e3
        lat = np.asarray(self.latency_ms, dtype=np.float64)

        def pct(a, q):
            return round(float(np.percentile(a, q)), 3) if a.size else None

        return {
            "service": self.service,
            "instance": self.instance,
            "host": socket.gethostname(),
            "pid": os.getpid(),
            "state": self.state,
            "uptime_s": round(time.monotonic() - self.started, 3),
            "restarts": self.restarts,
            "received": self.received,
            "published": self.published,
            "dropped": self.dropped,
            "malformed": self.malformed,
            "errors": self.errors,
            "rate_in_hz": round(self.rate_in_hz, 2),
            "rate_out_hz": round(self.rate_out_hz, 2),
            "proc_ms_p50": pct(proc, 50),
            "proc_ms_p99": pct(proc, 99),
            "latency_ms_p50": pct(lat, 50),
            "latency_ms_p99": pct(lat, 99),
            "topics_in": dict(self.topics_in),
            "topics_out": dict(self.topics_out),
            "counters": {k: v for k, v in self.counters.items()},
            "gauges": dict(self.gauges),
            "last_error": self.last_error,
        }
