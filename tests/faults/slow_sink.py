"""A stand-in consumer that reads frames and skeletons at most ``--fps`` messages a second (a slow
renderer or a tap over a bad link); prints how many it read.  Run: python slow_sink.py ENDPOINT..."""
from __future__ import annotations

import argparse
import signal
import time

from kagami.runtime.bus import Subscriber


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("endpoints", nargs="+")
    p.add_argument("--fps", type=float, default=5.0)
    p.add_argument("--duration", type=float, default=10.0)
    args = p.parse_args()
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    sub = Subscriber(args.endpoints, ["frames", "skeleton"], hwm=4)
    got, t_end = 0, time.monotonic() + args.duration
    while not stop and time.monotonic() < t_end:
        if sub.wait(0.1) and sub.recv_frames_nowait() is not None:
            got += 1
            time.sleep(1.0 / args.fps)
    sub.close()
    print(f"read {got} messages in {args.duration:g} s", flush=True)


if __name__ == "__main__":
    main()
