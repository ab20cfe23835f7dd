"""What the publishers say they sent against what the recorder got: the recorder's loss count.

Every service's heartbeat (``status/<instance>``) carries ``topics_out``: messages published per
topic since it started.  A publisher that started after the recorder should have reached it with
every one of them; for one already running when the recording began, what it had published by its
first heartbeat, less what had already arrived, is counted as ``before`` (published before the
recording), not as lost::

    lost = published - before - recorded       (per topic; 0 for a lossless recording)

Right after a heartbeat a message or two may still be in flight, so a live ``lost`` can read 1 for
a moment; after the publishers have stopped (their last heartbeat) it is exact.
"""
from __future__ import annotations

import collections
import dataclasses


@dataclasses.dataclass
class TopicCount:
    topic: str
    published: int
    before: int
    recorded: int

    @property
    def lost(self) -> int:
        return self.published - self.before - self.recorded


class Ledger:
    """Counts per topic.

    Args:
        started_ns: when the recorder started listening (wall clock, ns since the epoch).
        wanted: predicate telling whether a topic is recorded (others are not accounted).
    """

    def __init__(self, started_ns: int, wanted=lambda topic: True):
        self.started_ns = started_ns
        self.wanted = wanted
        self.recorded: dict[str, int] = collections.Counter()
        self.before: dict[str, int] = collections.Counter()
        self._out: dict[str, dict[str, int]] = {}  # instance -> topic -> published

    def on_record(self, topic: str) -> None:
        self.recorded[topic] += 1

    def on_heartbeat(self, body: dict, stamp_ns: int) -> None:
        """A ``status`` body (``instance``, ``uptime_s``, ``topics_out``) sent at ``stamp_ns``."""
        instance = body.get("instance")
        out = body.get("topics_out")
        if not isinstance(instance, str) or not isinstance(out, dict):
            return
        out = {t: int(n) for t, n in out.items() if isinstance(n, int) and self.wanted(t)}
        if instance not in self._out:
            started_ns = stamp_ns - int(float(body.get("uptime_s") or 0.0) * 1e9)
            if started_ns < self.started_ns:  # it was publishing before we listened
                for t, n in out.items():
                    self.before[t] += max(0, n - self.recorded[t])
        self._out[instance] = out

    def published(self, topic: str) -> int:
        return sum(out.get(topic, 0) for out in self._out.values())

    def rows(self) -> list[TopicCount]:
        topics = sorted(set(self.recorded) | {t for out in self._out.values() for t in out})
        return [TopicCount(t, self.published(t), self.before[t], self.recorded[t]) for t in topics]

    def lost(self) -> int:
        """Messages published while recording that were not recorded (never negative)."""
        return sum(max(0, r.lost) for r in self.rows())

    def as_metadata(self) -> dict[str, str]:
        """``topic -> "published before recorded lost"`` for the file's ``kagami.accounting`` record."""
        return {r.topic: f"{r.published} {r.before} {r.recorded} {r.lost}" for r in self.rows()}
