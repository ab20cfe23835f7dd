"""Where a tick of the one capture source stands against those a stage already handled.

A stage that keeps one output per capture tick (the triangulator's join, the renderer's picture)
meets three things besides a newer tick, and must tell them apart by ``(seq, stamp_ns)`` alone:

- ``"first_again"``: the first tick handled since the source (re)started, again, with the same
  stamp, on a stream (a topic, a camera's view) that already delivered it -- the source re-sending
  it in the first-tick handshake (:mod:`kagami.runtime.pacing`) because a stage after this one has
  not reported it.  The stage should send its answer again (a stage after it that started late
  needs it); it must not handle the tick twice.
- ``"restart"``: a seq not newer than the last one, but stamped clearly later (``restart_after_s``;
  a new process takes longer than that to start) or a seq far behind (``restart_gap``): a new
  source process counting from 0 again (a restarted capture).  The stage starts afresh; were it to
  drop these ticks as old, the new source's handshake would wait out its ``start_wait_s`` and the
  stream would stay dark until the new seqs passed the old.
- ``"old"``: an older tick of the same source (a late view): dropped.

Stamps are the source's: a tick re-sent keeps its stamp, and a new process stamps later than the
old one's last tick (a replay that keeps recorded stamps is caught by ``restart_gap`` only).
"""
from __future__ import annotations

import dataclasses


@dataclasses.dataclass
class TickOrder:
    """Args:
        restart_gap: a seq this many ticks behind the last one means the source restarted.
        restart_after_s: so does a seq not newer than the last one stamped this much later (s).
    """

    restart_gap: int = 30
    restart_after_s: float = 0.5
    last_seq: int | None = None        # the newest tick handled since the source (re)started
    last_stamp_ns: int | None = None
    first: tuple[int, int] | None = None   # (seq, stamp_ns) of the first tick handled since then
    first_streams: set = dataclasses.field(default_factory=set)   # the streams that delivered it
    handled: int = 0                   # ticks handled since then

    def classify(self, seq: int, stamp_ns: int, stream=None) -> str:
        """``"new"`` | ``"first_again"`` | ``"restart"`` | ``"old"`` for a tick on ``stream`` (any
        hashable; see the module doc)."""
        if self.last_seq is None or seq > self.last_seq:
            return "new"
        if self.handled == 1 and (seq, stamp_ns) == self.first and stream in self.first_streams:
            return "first_again"
        if stamp_ns > self.last_stamp_ns + self.restart_after_s * 1e9 or seq < self.last_seq - self.restart_gap:
            return "restart"
        return "old"

    def handle(self, seq: int, stamp_ns: int, streams=()) -> None:
        """A tick was handled (its answer sent), from what ``streams`` delivered."""
        if self.first is None:
            self.first = (int(seq), int(stamp_ns))
        self.handled += 1
        for stream in streams:
            self.saw(seq, stamp_ns, stream)
        if self.last_seq is None or seq > self.last_seq:
            self.last_seq = int(seq)
        if self.last_stamp_ns is None or stamp_ns > self.last_stamp_ns:
            self.last_stamp_ns = int(stamp_ns)

    def saw(self, seq: int, stamp_ns: int, stream) -> None:
        """``stream`` delivered tick ``(seq, stamp_ns)`` (remembered for the first tick only)."""
        if (seq, stamp_ns) == self.first:
            self.first_streams.add(stream)

    def restart(self) -> None:
        """The source restarted: nothing handled yet."""
        self.last_seq = self.last_stamp_ns = self.first = None
        self.first_streams = set()
        self.handled = 0
