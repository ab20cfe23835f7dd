"""Read a recording with the official ``mcap`` reader, finished or cut short.

A finished file is read through its summary and index (``SeekingReader``).  A file whose writer
was killed has no summary: it is read front to back (``NonSeekingReader``) up to its last complete
record, and :func:`recover` writes it out again with index and summary.  Anything that is not
MCAP, or lacks the topics asked for, is a :class:`RecordingReadError` saying so.
"""
from __future__ import annotations

import dataclasses
import logging
import os
import struct
from collections import deque
from pathlib import Path
from typing import Iterable, Iterator

from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader, SeekingReader
from mcap.writer import Writer

from kagami.runtime.recording import unpack_frames, unpack_message

from .errors import RecordingReadError

log = logging.getLogger(__name__)

MAGIC = b"\x89MCAP0\r\n"
_CUT = (McapError, EOFError, struct.error, ValueError, KeyError)  # what a cut-short file raises
TICK_LOOKAHEAD = 48      # records read ahead to gather a tick's records (Recording.ticks)


@dataclasses.dataclass
class Record:
    """One recorded message (not decoded).  Times in ns since the epoch."""

    topic: str
    schema_name: str
    log_time_ns: int
    publish_time_ns: int
    sequence: int
    data: bytes

    @property
    def family(self) -> str:
        return self.topic.split("/", 1)[0]

    def frames(self) -> list:
        """The message's ZeroMQ frames, exactly as recorded (for a replay)."""
        return unpack_frames(self.topic, self.data)

    def message(self):
        """The decoded :class:`~kagami.runtime.messages.Message`."""
        return unpack_message(self.topic, self.data, recv_ns=self.log_time_ns)


def select(topics: Iterable[str], wanted: Iterable[str] | None) -> list[str]:
    """The recorded topics matching ``wanted`` (exact topics or families; None: all)."""
    topics = list(topics)
    if wanted is None:
        return topics
    out = []
    for w in wanted:
        hit = [t for t in topics if t == w or t.split("/", 1)[0] == w]
        if not hit:
            raise RecordingReadError(f"the recording has no topic {w!r}; it has: "
                                     f"{', '.join(sorted(topics)) or 'nothing'}")
        out += [t for t in hit if t not in out]
    return out


class Recording:
    """An MCAP recording on disk.

    Attributes:
        path: the file.  complete: True when it has a summary (finished by its writer).
        counts: topic -> number of messages (from the summary, or counted front to back).
        start_ns, end_ns: first and last log time.  size: bytes on disk.
    Raises:
        RecordingReadError when the file is missing or not MCAP.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if not self.path.is_file():
            raise RecordingReadError(f"{self.path}: no such recording")
        with open(self.path, "rb") as f:
            head = f.read(len(MAGIC))
        if head != MAGIC:
            raise RecordingReadError(f"{self.path} is not an MCAP file (it starts with {head[:8]!r}); "
                                     "give a recording made by `kagami record`")
        self.size = self.path.stat().st_size
        self.complete = False
        self.counts: dict[str, int] = {}
        self.schemas: dict[str, str] = {}
        self.start_ns = self.end_ns = 0
        self.truncated_at: str | None = None
        try:
            with open(self.path, "rb") as f:
                summary = SeekingReader(f).get_summary()
            if summary is not None and summary.statistics is not None:
                self.complete = True
                stats = summary.statistics
                for cid, ch in summary.channels.items():
                    self.counts[ch.topic] = stats.channel_message_counts.get(cid, 0)
                    self.schemas[ch.topic] = ch.metadata.get("kagami.schema", "")
                self.start_ns, self.end_ns = stats.message_start_time, stats.message_end_time
        except _CUT:
            pass
        if not self.complete:
            for rec in self.records():
                self.counts[rec.topic] = self.counts.get(rec.topic, 0) + 1
                self.schemas[rec.topic] = rec.schema_name
                self.start_ns = min(self.start_ns or rec.log_time_ns, rec.log_time_ns)
                self.end_ns = max(self.end_ns, rec.log_time_ns)
            log.warning("%s has no index (its writer did not finish%s): read front to back, %d messages; "
                        "`kagami record --recover %s` writes the index", self.path,
                        f"; cut at {self.truncated_at}" if self.truncated_at else "", self.messages, self.path)

    @property
    def topics(self) -> list[str]:
        return sorted(self.counts)

    @property
    def messages(self) -> int:
        return sum(self.counts.values())

    @property
    def duration_s(self) -> float:
        return max(0.0, (self.end_ns - self.start_ns) / 1e9)

    def metadata(self) -> dict[str, dict[str, str]]:
        """name -> {key: value} of the file's metadata records (cameras, pipeline, accounting)."""
        out = {}
        with open(self.path, "rb") as f:
            reader = SeekingReader(f) if self.complete else NonSeekingReader(f)
            try:
                for m in reader.iter_metadata():
                    out[m.name] = dict(m.metadata)
            except _CUT:
                pass
        return out

    def records(self, topics: Iterable[str] | None = None) -> Iterator[Record]:
        """Every message (of ``topics``: exact topics or families) in log-time order."""
        chosen = None if topics is None else set(select(self.counts or self._scan_topics(), topics))
        with open(self.path, "rb") as f:
            if self.complete:
                it = SeekingReader(f).iter_messages(topics=chosen, log_time_order=True)
            else:
                it = NonSeekingReader(f).iter_messages(topics=chosen, log_time_order=False)
            while True:
                try:
                    schema, channel, msg = next(it)
                except StopIteration:
                    return
                except _CUT as exc:
                    self.truncated_at = f"byte {f.tell()} of {self.size} ({type(exc).__name__})"
                    return
                yield Record(channel.topic, channel.metadata.get("kagami.schema", schema.name if schema else ""),
                             msg.log_time, msg.publish_time, msg.sequence, msg.data)

    def ticks(self, topics: Iterable[str] | None = None) -> Iterator[list[Record]]:
        """The records of ``topics`` tick by tick: each list holds one seq's records (log-time
        order), the lists in the order the source published them (:func:`gather_ticks`)."""
        return gather_ticks(self.records(topics))

    def _scan_topics(self) -> list[str]:
        return sorted({r.topic for r in self.records()})

    def require(self, topics: Iterable[str]) -> list[str]:
        """The recorded topics for ``topics`` (families or exact); RecordingReadError naming what
        is missing and what the file has."""
        return select(self.topics, list(topics))

    def summary_lines(self) -> list[str]:
        """Topics, messages, duration and size, for the end of a command."""
        lines = [f"{self.path}: {len(self.counts)} topics, {self.messages} messages, "
                 f"{self.duration_s:.1f} s, {self.size / 1e6:.1f} MB" + ("" if self.complete else " (no index)")]
        lines += [f"  {t:<24} {n:>8}" for t, n in sorted(self.counts.items())]
        return lines


def recover(path: str | Path, out: str | Path | None = None) -> tuple[Path, int]:
    """Rewrite a cut-short recording with index and summary: every complete message kept.

    Writes ``out`` (default: the file itself, replaced atomically).  Returns (path, messages).
    """
    src = Recording(path)
    target = Path(out) if out else src.path
    tmp = target.with_name(target.name + ".recovering")
    channels: dict[str, int] = {}
    schemas: dict[str, int] = {}
    n = 0
    with open(src.path, "rb") as f, open(tmp, "wb") as g:
        w = Writer(g)
        w.start(profile="kagami", library="kagami record --recover")
        for name, data in src.metadata().items():
            w.add_metadata(name, data)
        it = NonSeekingReader(f).iter_messages(log_time_order=False)
        while True:
            try:
                schema, channel, msg = next(it)
            except StopIteration:
                break
            except _CUT:
                break
            if channel.topic not in channels:
                key = schema.name if schema else ""
                if schema is not None and key not in schemas:
                    schemas[key] = w.register_schema(schema.name, schema.encoding, schema.data)
                channels[channel.topic] = w.register_channel(channel.topic, channel.message_encoding,
                                                             schemas.get(key, 0), dict(channel.metadata))
            w.add_message(channels[channel.topic], log_time=msg.log_time, data=msg.data,
                          publish_time=msg.publish_time, sequence=msg.sequence)
            n += 1
        w.finish()
    os.replace(tmp, target)
    return target, n


def gather_ticks(records: Iterable[Record], lookahead: int = TICK_LOOKAHEAD) -> Iterator[list[Record]]:
    """Records (in log-time order) regrouped tick by tick, each tick whole.

    A recording's log-time order is the order the recorder received messages, over one connection
    per publisher, and ZeroMQ interleaves connections: a small message of tick k+1 (``truth``) can
    be logged between two big frames of tick k.  Read ``lookahead`` records ahead, the next tick is
    the lowest seq ahead, with all its records, up to a seq not above the last tick gathered: a
    source that counted from 0 again (or a late copy of a tick), gathered in its turn.
    """
    ahead: deque[Record] = deque()
    it = iter(records)
    more, last = True, None
    while True:
        while more and len(ahead) < lookahead:
            rec = next(it, None)
            if rec is None:
                more = False
            else:
                ahead.append(rec)
        if not ahead:
            return
        first = ahead[0].sequence
        base = last if last is not None and first > last else None   # None: a run starts at the head
        seq, until = first, len(ahead)
        for i, rec in enumerate(ahead):
            if i and base is not None and rec.sequence <= base:
                until = i
                break
            seq = min(seq, rec.sequence)
        taken = [i < until and rec.sequence == seq for i, rec in enumerate(ahead)]
        yield [rec for rec, take in zip(ahead, taken) if take]
        ahead = deque(rec for rec, take in zip(ahead, taken) if not take)
        last = seq
