"""A stand-in last stage for the capture process tests: acknowledges frames/cam0, logs the seqs."""
from __future__ import annotations

import time

OPTIONS = {"delay_s": 0.0, "out_path": None}


def run(node, ctx) -> None:
    with open(ctx.options["out_path"], "a", encoding="utf-8") as out:
        for msg in node.messages():
            if msg.topic != "frames/cam0":
                continue
            time.sleep(ctx.options["delay_s"])
            out.write(f"{msg.seq}\n")
            out.flush()
            node.publish("acks", "ack", {"frame_index": msg.body["frame_index"]}, parent=msg)
