"""A minimal stage for testing the runtime: republishes every ``ticks`` message as ``echoes``."""
from __future__ import annotations

OPTIONS = {"delay_s": 0.0}


def run(node, ctx) -> None:
    import time

    for msg in node.messages():
        if ctx.options["delay_s"]:
            time.sleep(ctx.options["delay_s"])
        node.publish("echoes", "tick", {"n": msg.body["n"], "payload": msg.body["payload"]}, parent=msg)
