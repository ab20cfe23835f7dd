"""The recorder's core: received messages and heartbeats in, an MCAP file and loss counts out.

No sockets: the service shell (:mod:`kagami.recorder.service`) feeds it what the runtime
received (each :class:`~kagami.runtime.messages.Message` keeps its raw ``frames``) and the
publishers' heartbeats; tests feed it directly.
"""
from __future__ import annotations

import dataclasses
import logging
import socket
import time
from pathlib import Path

from kagami.runtime.errors import ConfigError
from kagami.runtime.messages import Message

from .ledger import Ledger
from .writer import RecordingWriter

log = logging.getLogger(__name__)


@dataclasses.dataclass(frozen=True)
class Options:
    output: str | None = None        # the MCAP file to write (required)
    topics: list | None = None       # topics or families to record (None: every family of the graph)
    compression: str = "zstd"        # chunk compression: zstd | lz4 | none
    chunk_mb: float = 4.0            # chunk size before compression (MB)
    flush_s: float = 1.0             # longest a message waits in memory (s): what a SIGKILL can lose
    max_mb: float | None = None      # behave as a disk of this size (MB), to try a full disk (None: the real one)
    drain_s: float = 0.3             # after STOP, keep recording until the inputs are quiet this long (s)
    drain_max_s: float = 2.0         #   ... but no longer than this (s), if a publisher keeps going


def topic_filter(topics: list | None, families: list[str]):
    """A predicate ``topic -> bool`` for the ``topics`` option (exact topics or families).

    Raises:
        ConfigError naming an unknown family and the families the graph has.
    """
    if topics is None:
        return lambda t: True
    wanted = [str(t).strip() for t in topics if str(t).strip()]
    unknown = [t for t in wanted if t.split("/", 1)[0] not in families]
    if unknown:
        raise ConfigError(f"recorder: unknown topic {', '.join(unknown)}; the graph publishes the families "
                          f"{', '.join(sorted(families))} (give families, or topics such as frames/cam0)")
    exact = {t for t in wanted if "/" in t}
    whole = {t for t in wanted if "/" not in t}
    return lambda t: t in exact or t.split("/", 1)[0] in whole


class Recorder:
    """Write what is offered into ``options.output`` and count it against the heartbeats.

    Args:
        options: :class:`Options`.
        families: the graph's topic families (to check ``options.topics``).
        started_ns: when the recorder began listening (wall clock, ns).
        cameras_path: the rig's cameras.yaml, stored in the file so a replay has the cameras.
    Raises:
        ConfigError (no output, unknown topic), RecordingError (cannot create the file).
    """

    def __init__(self, options: Options, families: list[str], started_ns: int | None = None,
                 cameras_path: str | Path | None = None, pipeline: str = ""):
        if not options.output:
            raise ConfigError("recorder: no output file; give `kagami record -o FILE.mcap` or "
                              "`kagami up --record FILE.mcap`")
        self.wanted = topic_filter(options.topics, families)
        self.options = options
        meta = {"host": socket.gethostname(), "started_ns": str(started_ns or time.time_ns()),
                "pipeline": pipeline, "topics": ",".join(options.topics or ["all"])}
        metadata = {"kagami": meta}
        if cameras_path is not None and Path(cameras_path).is_file():
            metadata["kagami.cameras"] = {"cameras.yaml": Path(cameras_path).read_text()}
        self.writer = RecordingWriter(options.output, options.compression, options.chunk_mb, options.flush_s,
                                      None if options.max_mb is None else int(options.max_mb * 1e6), metadata)
        self.ledger = Ledger(started_ns or time.time_ns(), self.wanted)
        self.skipped = 0

    def offer(self, msg: Message) -> bool:
        """Record ``msg`` if its topic is wanted (True when it was).  Raises RecordingError on a
        full disk."""
        if not self.wanted(msg.topic):
            self.skipped += 1
            return False
        self.writer.add(msg.topic, msg.schema, msg.frames, msg.seq, msg.stamp_ns, msg.recv_ns or time.time_ns())
        self.ledger.on_record(msg.topic)
        return True

    def heartbeat(self, msg: Message) -> None:
        self.ledger.on_heartbeat(msg.body, msg.stamp_ns)

    def idle(self) -> None:
        """Nothing arrived for a while: hand the open chunk to the file if it waited long enough."""
        self.writer.maybe_flush()

    def gauges(self) -> dict:
        return {"recorded": self.writer.messages, "lost": self.ledger.lost(),
                "file_mb": round(self.writer.bytes_written / 1e6, 2)}

    def close(self) -> None:
        """Store the accounting and finish the file (summary, index)."""
        if not self.writer.failed and not self.writer.finished:
            self.writer.add_metadata("kagami.accounting", self.ledger.as_metadata())
        self.writer.close()
        for row in self.ledger.rows():
            if row.lost > 0:
                log.warning("recorder: %s: %d published, %d recorded: %d lost", row.topic,
                            row.published - row.before, row.recorded, row.lost)
