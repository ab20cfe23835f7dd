"""``kagami snapshot -o PNG``: save the renderer's current picture of the room.

Reads the next ``view`` message of the running pipeline (the renderer publishes one per tick) and
writes its picture as PNG (or JPEG, by the file's suffix).  Exit code 0 when saved, 1 when no
picture came within ``--timeout`` (is the renderer running? `kagami status` tells).
"""
from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

import cv2

from kagami.runtime.bus import Subscriber
from kagami.runtime.config import Graph
from kagami.runtime.errors import MessageError
from kagami.runtime.messages import decode

log = logging.getLogger("kagami.snapshot")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="kagami snapshot", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("-o", "--output", required=True, help="where to save the picture (.png or .jpg)")
    p.add_argument("--timeout", type=float, default=5.0, help="seconds to wait for a picture")
    p.add_argument("--pipeline", help="pipeline.yaml (default: config/pipeline.yaml)")
    args = p.parse_args(argv)
    graph = Graph.load(args.pipeline)
    sub = Subscriber(graph.connect_endpoints("view", []), ["view"], hwm=4)
    give_up = time.monotonic() + args.timeout
    try:
        while time.monotonic() < give_up:
            if not sub.wait(min(0.2, max(0.0, give_up - time.monotonic()))):
                continue
            frames = sub.recv_frames_nowait()
            if frames is None:
                continue
            try:
                msg = decode(frames)
            except MessageError as exc:
                log.warning("a malformed view message: %s", exc)
                continue
            out = Path(args.output)
            out.parent.mkdir(parents=True, exist_ok=True)
            if not cv2.imwrite(str(out), msg.body["image"]):
                log.error("could not write %s: give a .png or .jpg path in a writable folder", out)
                return 1
            h, w = msg.body["image"].shape[:2]
            print(f"saved {out} ({w}x{h}, seq {msg.seq}, {(time.time_ns() - msg.stamp_ns) / 1e6:.0f} ms after capture)")
            return 0
    finally:
        sub.close()
    log.error("no picture from the renderer within %.1f s: is it running (kagami status)?", args.timeout)
    return 1


if __name__ == "__main__":
    sys.exit(main())
