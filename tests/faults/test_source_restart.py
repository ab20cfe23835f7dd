"""A restarted source counts its ticks from 0 again: downstream joins must start afresh, not drop
every view as late until the new count passes the old one (what SIGKILL of capture showed)."""
from __future__ import annotations

from kagami.runtime.join import View, ViewJoiner


def _views(joiner, seqs, now_ns=0):
    out = []
    for seq in seqs:
        for cam in ("cam0", "cam1"):
            out += joiner.add(View(cam, "blobs", seq, seq * 33_000_000, None), now_ns)
    return [g.key for g in out]


def test_a_source_that_restarts_from_seq_0_is_joined_again_at_once():
    j = ViewJoiner(cameras=["cam0", "cam1"], restart_gap=30)
    assert _views(j, range(400, 405)) == [400, 401, 402, 403, 404]
    assert _views(j, range(0, 3)) == [0, 1, 2]
    assert j.counters["source_restarts"] == 1 and j.counters["late_dropped"] == 0


def test_a_view_a_little_late_is_still_dropped_as_late():
    j = ViewJoiner(cameras=["cam0", "cam1"], restart_gap=30)
    _views(j, range(400, 405))
    assert _views(j, [380]) == []
    assert j.counters["late_dropped"] == 2 and j.counters["source_restarts"] == 0
