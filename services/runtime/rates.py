"""The one rate meter: events per second over a sliding window of event times (monotonic seconds).

Used by the capture sources (frames per second), ``kagami tap --hz`` (per-topic rates as
``ros2 topic hz`` prints them) and anything else that shows a rate.
"""
from __future__ import annotations

import collections
import math


class RateMeter:
    """Rate over the last ``window`` events.

    ``tick(now_s)`` records an event; ``rate()`` is events per second over the window (0.0 until two
    events were seen); ``intervals()`` gives the window's gaps (seconds) for min/max/std figures.
    """

    def __init__(self, window: int = 30):
        self._times: collections.deque[float] = collections.deque(maxlen=window + 1)

    def tick(self, now_s: float) -> None:
        self._times.append(float(now_s))

    def __len__(self) -> int:
        return len(self._times)

    def intervals(self) -> list[float]:
        t = list(self._times)
        return [b - a for a, b in zip(t, t[1:])]

    def rate(self) -> float:
        if len(self._times) < 2:
            return 0.0
        span = self._times[-1] - self._times[0]
        return (len(self._times) - 1) / span if span > 0 else 0.0

    def summary(self) -> str:
        """``average rate: … Hz  min: …s max: …s std dev: …s window: N`` (as ``ros2 topic hz``)."""
        dts = self.intervals()
        if not dts:
            return "waiting for a second message"
        mean = sum(dts) / len(dts)
        std = math.sqrt(sum((d - mean) ** 2 for d in dts) / len(dts))
        return (f"average rate: {self.rate():.3f} Hz  min: {min(dts):.3f}s max: {max(dts):.3f}s "
                f"std dev: {std:.5f}s window: {len(dts)}")
