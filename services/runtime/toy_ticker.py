"""A minimal source for testing the runtime: publishes ``ticks`` with a counter and an optional
array payload at ``rate_hz``.  Not part of the pipeline; see tests/runtime/toy_pipeline.yaml."""
from __future__ import annotations

import time

import numpy as np

OPTIONS = {"rate_hz": 50.0, "payload_bytes": 0, "max_ticks": None, "crash_after": None}


def run(node, ctx) -> None:
    opts = ctx.options
    period = 1.0 / float(opts["rate_hz"])
    payload = np.arange(int(opts["payload_bytes"]), dtype=np.uint8)
    t_next = time.monotonic()
    i = 0
    while node.running:
        if opts["max_ticks"] is not None and i >= opts["max_ticks"]:
            return
        if opts["crash_after"] is not None and i >= opts["crash_after"]:
            raise RuntimeError("toy ticker crashing on purpose")
        node.publish("ticks", "tick", {"n": i, "payload": payload}, seq=i)
        i += 1
        t_next += period
        if not node.sleep_until(t_next):
            return
