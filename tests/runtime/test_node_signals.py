"""A service told to stop by SIGTERM stops, whatever its main thread was doing when it landed."""
from __future__ import annotations

import os
import signal
import threading
import time

from kagami.runtime.node import Node


def test_a_sigterm_landing_while_the_wait_lock_is_held_stops_the_node_without_hanging():
    # A signal handler runs in the main thread between two bytecodes, so it can land inside
    # Event.wait while the event's lock is held; a handler that takes that lock never returns
    # (a recorder told to stop hung until SIGKILL).  Here another thread holds the lock instead,
    # and lets go only when the main thread has come back from the handler.
    saved = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGINT)}
    node = Node("toy", "toy", outputs={}, inputs={}, status_endpoint="tcp://127.0.0.1:*")
    held, back = threading.Event(), threading.Event()
    outcome = {}

    def hold_the_wait_lock():
        with node._stop._cond:
            held.set()
            outcome["main thread came back"] = back.wait(10)

    holder = threading.Thread(target=hold_the_wait_lock)
    try:
        holder.start()
        assert held.wait(5)
        os.kill(os.getpid(), signal.SIGTERM)  # the handler runs here, in the main thread
        time.sleep(0.05)  # a few bytecodes: the pending handler has run by now
        back.set()
        holder.join(15)
        assert outcome == {"main thread came back": True}
        assert not node.running
        assert not node.sleep_until(time.monotonic() + 5)  # a source's sleep ends at once after it
    finally:
        back.set()
        node.close()
        for sig, handler in saved.items():
            signal.signal(sig, handler)
