"""Joining the views of one capture tick (docs/design.md §2): pure, clocked by an explicit ``now``.

Shared by every stage that needs the cameras of a tick side by side (the triangulator; the live
view).

Every camera's blob tracker publishes its views (``blobs/<cam>``, ``markers/<cam>``) on its own;
the triangulator needs them side by side.  A :class:`ViewJoiner` collects :class:`View`\\ s into
groups and emits a :class:`Group` when

- it is complete: every expected stream (camera × kind) has delivered (``reason="complete"``),
- its deadline passed: ``deadline_ms`` after its first view arrived, it goes out with what came
  (``reason="deadline"``; the missing cameras are its ``late_views``), or
- a newer group was emitted first: older groups go out before it, as they are
  (``reason="superseded"``), so groups always leave in capture order.

Keys: ``join="seq"`` groups by ``seq`` (cameras that share capture ticks: capture gives all views of
a tick one seq); ``join="stamp"`` groups views whose ``stamp_ns`` lie within ``stamp_tolerance_ms``
of the group's first view (unsynchronised cameras).  A view for a group that already left is not
joined: it is counted in ``late_dropped``.

Which streams are expected is learned: a (camera, kind) stream is expected while it delivered to one
of the last ``expect_window`` emitted groups (``cameras``×``kinds`` start out expected), so a camera
that stops sending stops delaying every group after a few deadlines, and one that comes back is
waited for again.  Times are monotonic nanoseconds supplied by the caller (``now_ns``).
"""
from __future__ import annotations

import dataclasses
import logging
from typing import Any, Iterable

from .ticks import TickOrder

log = logging.getLogger(__name__)


@dataclasses.dataclass
class View:
    """One camera's message: ``kind`` is the stream ("blobs" or "markers"), ``payload`` opaque."""

    camera: str
    kind: str
    seq: int
    stamp_ns: int
    payload: Any = None


@dataclasses.dataclass
class Group:
    """The views of one capture tick.

    Attributes:
        key: the seq (join="seq") or the first view's stamp_ns (join="stamp").
        views: {camera: {kind: View}}.
        first_arrival_ns: ``now_ns`` when the first view arrived.
        latest: the view that arrived last (the parent of what is made from the group).
        reason: "complete", "deadline", "superseded" or "flush".
        late_views: expected cameras whose ``primary`` stream had not arrived when it left.
        late_streams: every expected (camera, kind) that had not arrived.
    """

    key: int
    views: dict[str, dict[str, View]]
    first_arrival_ns: int
    latest: View
    reason: str = ""
    late_views: list[str] = dataclasses.field(default_factory=list)
    late_streams: list[tuple[str, str]] = dataclasses.field(default_factory=list)

    @property
    def cameras(self) -> list[str]:
        return list(self.views)

    def get(self, kind: str) -> dict[str, View]:
        """{camera: View} of one stream kind."""
        return {cam: ks[kind] for cam, ks in self.views.items() if kind in ks}


class ViewJoiner:
    """Collects views into groups (see the module docstring).

    Args:
        join: "seq" or "stamp".
        deadline_ms: how long after its first view a group waits for the rest.
        stamp_tolerance_ms: join="stamp": the widest stamp difference within one group.
        cameras: cameras expected from the start (with ``kinds``); others are learned as they appear.
        kinds: the stream kinds expected from ``cameras`` from the start.
        expect_window: a learned stream stays expected while it delivered to one of this many of
            the latest emitted groups.
        max_pending: most groups held at once (the oldest leaves early, as superseded).
        restart_gap: join="seq": a view this many ticks behind the last group that left means the
            source restarted (counted in ``source_restarts``); the joiner starts afresh.
        primary: the stream kind whose absence makes a camera a late view (``late_views``).
    """

    def __init__(self, join: str = "seq", deadline_ms: float = 40.0, stamp_tolerance_ms: float = 15.0,
                 cameras: Iterable[str] | None = None, kinds: Iterable[str] = ("blobs",),
                 expect_window: int = 5, max_pending: int = 16, primary: str = "blobs",
                 restart_gap: int = 30):
        if join not in ("seq", "stamp"):
            raise ValueError(f"join must be 'seq' or 'stamp', got {join!r}")
        self.join = join
        self.deadline_ns = int(deadline_ms * 1e6)
        self.tolerance_ns = int(stamp_tolerance_ms * 1e6)
        self.expect_window = int(expect_window)
        self.max_pending = int(max_pending)
        self.primary = primary
        self.pending: list[Group] = []           # in key order
        # stream -> index of the last group it fed (the given cameras count as just seen)
        self._last_seen: dict[tuple[str, str], int] = {(c, k): 0 for c in (cameras or ()) for k in kinds}
        self._emitted = 0
        self._last_key: int | None = None
        self._ticks = TickOrder(restart_gap=int(restart_gap))   # join="seq": the source's ticks
        self.counters = {"groups": 0, "complete": 0, "deadline": 0, "superseded": 0,
                         "flush": 0,
                         "late_dropped": 0, "duplicates": 0, "late_streams": 0, "source_restarts": 0}

    # --- what is expected ---------------------------------------------------------------------
    def expected(self) -> set[tuple[str, str]]:
        """The (camera, kind) streams a group waits for."""
        return {s for s, i in self._last_seen.items() if self._emitted - i < self.expect_window}

    def _late(self, group: Group) -> list[tuple[str, str]]:
        return sorted((c, k) for c, k in self.expected() if k not in group.views.get(c, {}))

    def _complete(self, group: Group) -> bool:
        return all(k in group.views.get(c, {}) for c, k in self.expected())

    # --- feeding -------------------------------------------------------------------------------
    def _find(self, view: View) -> Group | None:
        if self.join == "seq":
            for g in self.pending:
                if g.key == view.seq:
                    return g
            return None
        best, best_d = None, None
        for g in self.pending:
            d = abs(view.stamp_ns - g.key)
            if d <= self.tolerance_ns and view.kind not in g.views.get(view.camera, {}):
                if best is None or d < best_d:
                    best, best_d = g, d
        return best

    def _is_late(self, view: View) -> bool:
        if self._last_key is None:
            return False
        if self.join == "seq":
            return view.seq <= self._last_key
        return view.stamp_ns <= self._last_key + self.tolerance_ns

    def _source_restarted(self, view: View) -> bool:
        """join="seq": a view of a seq not newer than the last group's but stamped later, or more
        than ``restart_gap`` ticks behind it, means the source restarted (a new capture process
        counts from 0; :mod:`kagami.runtime.ticks`): start afresh instead of dropping every view as
        late until the new count passes the old one."""
        if self.join != "seq" or self._ticks.classify(view.seq, view.stamp_ns) != "restart":
            return False
        log.info("seq %d after %d: the source restarted; joining afresh", view.seq, self._last_key)
        self.counters["source_restarts"] += 1
        self.pending, self._last_key = [], None
        self._ticks.restart()
        return True

    def is_first_group(self, group: Group) -> bool:
        """join="seq": ``group`` (which left) is the first since the source (re)started."""
        return self.join == "seq" and self._ticks.first == (group.key, group.latest.stamp_ns)

    def repeats_the_first_group(self, view: View) -> bool:
        """True for a second view (same seq and stamp) of a stream of the first group since the
        source (re)started, while that group is the only one that left and nothing newer came (a
        view that missed it is merely late; join="seq"): the source re-sending its first tick
        because a stage after this one started after that group passed (the first-tick handshake,
        :mod:`kagami.runtime.pacing`).  The joiner drops it as late all the same; the caller may
        send that group's result again."""
        return (self.join == "seq" and not self.pending
                and self._ticks.classify(view.seq, view.stamp_ns, (view.camera, view.kind)) == "first_again")

    def add(self, view: View, now_ns: int) -> list[Group]:
        """Add one view; returns the groups that left because of it (in capture order)."""
        self._source_restarted(view)
        if self._is_late(view):
            self.counters["late_dropped"] += 1
            self._last_seen[(view.camera, view.kind)] = self._emitted  # still a live stream
            return []
        group = self._find(view)
        if group is None:
            key = view.seq if self.join == "seq" else view.stamp_ns
            group = Group(key=key, views={}, first_arrival_ns=now_ns, latest=view)
            self.pending.append(group)
            self.pending.sort(key=lambda g: g.key)
        kinds = group.views.setdefault(view.camera, {})
        if view.kind in kinds:
            self.counters["duplicates"] += 1
        kinds[view.kind] = view
        group.latest = view
        out = []
        if self._complete(group):
            out = self._emit_through(group, "complete")
        while len(self.pending) > self.max_pending:
            out += self._emit_through(self.pending[0], "superseded")
        return out + self.poll(now_ns)

    def poll(self, now_ns: int) -> list[Group]:
        """Emit every group whose deadline has passed (and the older ones before it)."""
        out = []
        due = [g for g in self.pending if now_ns - g.first_arrival_ns >= self.deadline_ns]
        if due:
            out = self._emit_through(due[-1], "deadline")
        return out

    def flush(self) -> list[Group]:
        """Emit everything pending (at shutdown)."""
        return self._emit_through(self.pending[-1], "flush") if self.pending else []

    def next_deadline_ns(self) -> int | None:
        """Monotonic time at which :meth:`poll` will next emit something, or None."""
        if not self.pending:
            return None
        return min(g.first_arrival_ns for g in self.pending) + self.deadline_ns

    def _emit_through(self, group: Group, reason: str) -> list[Group]:
        """Emit ``group`` and every pending group older than it."""
        idx = self.pending.index(group)
        leaving, self.pending = self.pending[:idx + 1], self.pending[idx + 1:]
        for g in leaving:
            g.reason = reason if g is group else "superseded"
            g.late_streams = self._late(g)
            g.late_views = sorted({c for c, k in g.late_streams if k == self.primary})
            self._emitted += 1
            if self.join == "seq":
                self._ticks.handle(g.key, g.latest.stamp_ns,
                                   [(cam, kind) for cam, kinds in g.views.items() for kind in kinds])
            for cam, kinds in g.views.items():
                for kind in kinds:
                    self._last_seen[(cam, kind)] = self._emitted
            self._last_key = g.key if self._last_key is None else max(self._last_key, g.key)
            self.counters["groups"] += 1
            self.counters[g.reason] += 1
            self.counters["late_streams"] += len(g.late_streams)
        return leaving
