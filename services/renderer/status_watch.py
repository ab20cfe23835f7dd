"""The status heartbeats of the running pipeline (``status/<instance>``), read without blocking,
for the live view's status panel (the same stream ``kagami status`` reads)."""
from __future__ import annotations

import logging

from kagami.runtime.bus import Subscriber
from kagami.runtime.errors import MessageError
from kagami.runtime.messages import decode

log = logging.getLogger(__name__)


class StatusWatch:
    """Subscribes to every running instance's heartbeat publisher.

    Args:
        graph: the pipeline graph; cameras: the rig's camera names; running: services running.
    """

    def __init__(self, graph, cameras: list[str], running: list[str]):
        self.instances = [inst.name for name in running if name in graph.services
                          for inst in graph.instances(graph.service(name), cameras)]
        self.absent = [name for name, spec in graph.services.items()  # observers run only when asked
                       if name not in running and not getattr(spec, "observer", False)]
        self._sub = Subscriber(list(graph.status_endpoints(cameras, list(running)).values()), ["status/"])

    def poll(self) -> list[dict]:
        """The heartbeat bodies received since the last call (malformed ones skipped)."""
        out = []
        for _ in range(200):
            frames = self._sub.recv_frames_nowait()
            if frames is None:
                break
            try:
                out.append(decode(frames).body)
            except MessageError as exc:
                log.debug("a malformed heartbeat: %s", exc)
        return out

    def close(self) -> None:
        self._sub.close()
