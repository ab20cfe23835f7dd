"""An idle stage waiting for input sleeps in ZeroMQ's poll; it does not spin (issue 14: the
triangulator, polling every 5 ms, spent a fifth of a core on ``poll(0)`` calls)."""
from __future__ import annotations

from kagami.runtime.node import Node


def test_waiting_with_a_short_timeout_polls_a_few_times_per_timeout_not_in_a_loop():
    node = Node("toy", "toy", outputs={}, inputs={"things": (["tcp://127.0.0.1:1"], "latest")},
                status_endpoint="tcp://127.0.0.1:*", install_signals=False)
    calls = {"wait": 0}
    wait = node._sub.wait

    def counted(timeout_s):
        calls["wait"] += 1
        return wait(timeout_s)

    node._sub.wait = counted
    try:
        nones = 0
        for msg in node.messages(timeout_s=0.0037):   # not a whole number of milliseconds
            assert msg is None                        # nothing publishes there
            nones += 1
            if nones == 40:
                break
        # a wait whose remainder was under a millisecond used to become poll(0) in a loop
        # (dozens of calls per timeout); a sleeping one needs one or two
        assert calls["wait"] <= 3 * nones, f"{calls['wait']} polls for {nones} timeouts"
    finally:
        node.close()
