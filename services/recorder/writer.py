"""Write received messages into an MCAP file with the official ``mcap`` library.

One channel per topic (message encoding ``msgpack``, the record encoding of
:mod:`kagami.runtime.recording`), the message's JSON Schema attached to its channel (encoding
``jsonschema``, bundled with ``common.schema.json`` so it stands alone), ``publish_time`` = the
message's ``stamp_ns``, ``log_time`` = the recorder's receive time, ``sequence`` = its ``seq``;
chunked (``chunk_mb``) and compressed (zstd or lz4).

Crash safety: the file is written without a user-space buffer and every chunk is handed to the
kernel when it closes, and at least every ``flush_s`` seconds, so a SIGKILL loses at most that
much: the file is readable up to its last complete chunk (:mod:`kagami.recorder.reader`), and
``kagami record --recover`` writes the index and summary back.  A full disk (ENOSPC, EDQUOT, or
EFBIG under a file-size limit; ``max_bytes`` simulates one) raises :class:`RecordingError` and
leaves what was written readable.
"""
from __future__ import annotations

import dataclasses
import errno
import json
import logging
import time
from pathlib import Path

import mcap.writer
import zstandard
from mcap.writer import CompressionType, Writer

from kagami.runtime.paths import schemas_dir
from kagami.runtime.recording import ENCODING, pack_frames

from .errors import RecordingError

log = logging.getLogger(__name__)

PROFILE = "kagami"
ZSTD_LEVEL = 1


class _FastZstd:
    """The mcap writer compresses chunks with ``zstandard.compress`` at its default level (3) and
    offers no setting.  On camera images (sensor noise) level 1 is about 4x faster (250 vs 67 MB/s
    measured here) for 1-2 % more bytes: the difference between keeping up with 2 x 640x480 x 30 fps
    on a fraction of a core and not.  This module is only imported by the recorder's process."""

    def compress(self, data: bytes) -> bytes:
        return zstandard.ZstdCompressor(level=ZSTD_LEVEL).compress(data)


mcap.writer.zstandard = _FastZstd()
_FULL = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG)


def bundled_schema(name: str) -> bytes | None:
    """schemas/<name>.schema.json with common.schema.json embedded (``$defs``), as JSON bytes;
    None when there is no such schema."""
    path = schemas_dir() / f"{name}.schema.json"
    if not path.is_file():
        return None
    doc = json.loads(path.read_text())
    common = json.loads((schemas_dir() / "common.schema.json").read_text())
    if name != "common":
        doc.setdefault("$defs", {})["kagami.common"] = common  # resolved by its $id
    return json.dumps(doc, separators=(",", ":")).encode("utf-8")


class _File:
    """An unbuffered output file that counts what it wrote and can pretend to be a full disk."""

    def __init__(self, path: Path, max_bytes: int | None):
        self.path = path
        self.max_bytes = max_bytes
        self._f = open(path, "wb", buffering=0)
        self.count = 0

    def write(self, data) -> int:
        view = memoryview(data).cast("B")
        if self.max_bytes is not None and self.count + view.nbytes > self.max_bytes:
            room = max(0, self.max_bytes - self.count)  # a real full disk writes what fits
            if room:
                self._f.write(view[:room])
                self.count += room
            raise OSError(errno.ENOSPC, f"simulated disk of {self.max_bytes} bytes is full")
        done = 0
        while done < view.nbytes:
            done += self._f.write(view[done:])
        self.count += done
        return done

    def tell(self) -> int:
        return self.count

    def flush(self) -> None:
        pass  # nothing is buffered in this process

    def close(self) -> None:
        self._f.close()


@dataclasses.dataclass
class TopicStats:
    messages: int = 0
    bytes: int = 0
    first_log_ns: int = 0
    last_log_ns: int = 0


class RecordingWriter:
    """Messages in, an MCAP file out.

    Args:
        path: the output file (created or overwritten).
        compression: ``zstd`` | ``lz4`` | ``none``.
        chunk_mb: chunk size before compression, MB.
        flush_s: longest time a message waits in memory before it reaches the file, seconds.
        max_bytes: behave as a disk of this many bytes (None: the real disk).
        metadata: name -> {key: str value} maps written at the start (cameras, pipeline, ...).
    Raises:
        RecordingError when the file cannot be created.
    """

    def __init__(self, path: str | Path, compression: str = "zstd", chunk_mb: float = 4.0,
                 flush_s: float = 1.0, max_bytes: int | None = None,
                 metadata: dict[str, dict[str, str]] | None = None):
        self.path = Path(path)
        kinds = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
        if compression not in kinds:
            raise RecordingError(f"compression {compression!r}: choose zstd, lz4 or none")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = _File(self.path, max_bytes)
        except OSError as exc:
            raise RecordingError(f"cannot create the recording {self.path}: {exc.strerror}; "
                                 "check the folder exists and is writable") from exc
        self._mcap = Writer(self._file, chunk_size=int(chunk_mb * 1e6), compression=kinds[compression])
        self.flush_s = float(flush_s)
        self.topics: dict[str, TopicStats] = {}
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self._next_flush = time.monotonic() + self.flush_s
        self.failed: str | None = None
        self.finished = False
        self._guard(lambda: self._mcap.start(profile=PROFILE, library="kagami recorder"))
        for name, data in (metadata or {}).items():
            self._guard(lambda: self._mcap.add_metadata(name, {k: str(v) for k, v in data.items()}))

    @property
    def bytes_written(self) -> int:
        return self._file.count

    @property
    def messages(self) -> int:
        return sum(t.messages for t in self.topics.values())

    def _guard(self, write):
        if self.failed:
            raise RecordingError(self.failed)
        try:
            return write()
        except OSError as exc:
            if exc.errno not in _FULL:
                self.failed = f"{self.path}: writing failed ({exc.strerror or exc})"
            else:
                self.failed = (f"{self.path}: the disk is full (or the file size limit was reached) after "
                               f"{self._file.count / 1e6:.1f} MB: recording stopped. What was recorded up to "
                               f"the last complete chunk ({self.messages} messages offered) stays readable; "
                               f"free some space and run `kagami record --recover {self.path}` to add the index")
            raise RecordingError(self.failed) from exc

    def _channel(self, topic: str, schema_name: str) -> int:
        cid = self._channels.get(topic)
        if cid is None:
            sid = self._schemas.get(schema_name)
            if sid is None:
                data = bundled_schema(schema_name)
                sid = 0 if data is None else self._guard(
                    lambda: self._mcap.register_schema(schema_name, "jsonschema", data))
                self._schemas[schema_name] = sid
            cid = self._guard(lambda: self._mcap.register_channel(
                topic, ENCODING, sid, {"kagami.schema": schema_name,
                                       "kagami.record": "msgpack map, then each buffer as msgpack bin"}))
            self._channels[topic] = cid
            self.topics[topic] = TopicStats()
        return cid

    def add(self, topic: str, schema_name: str, frames: list, seq: int, stamp_ns: int,
            log_time_ns: int) -> None:
        """Record one message from its received frames ``[topic, map, *buffers]``."""
        cid = self._channel(topic, schema_name)
        data = pack_frames(frames)
        self._guard(lambda: self._mcap.add_message(cid, log_time=int(log_time_ns), data=data,
                                                   publish_time=int(stamp_ns), sequence=int(seq) & 0xFFFFFFFF))
        stats = self.topics[topic]
        stats.messages += 1
        stats.bytes += len(data)
        stats.first_log_ns = stats.first_log_ns or int(log_time_ns)
        stats.last_log_ns = int(log_time_ns)
        self.maybe_flush()

    def maybe_flush(self) -> None:
        """Hand the open chunk to the file when it has waited ``flush_s``."""
        now = time.monotonic()
        if now >= self._next_flush and not self.failed:
            self._next_flush = now + self.flush_s
            self._guard(self._mcap.flush)

    def add_metadata(self, name: str, data: dict) -> None:
        self._guard(lambda: self._mcap.add_metadata(name, {k: str(v) for k, v in data.items()}))

    def close(self) -> None:
        """Write the last chunk, the index and the summary (a valid, finished file).  After a full
        disk the file is left as it is (readable up to its last complete chunk)."""
        if self.finished:
            return
        self.finished = True
        try:
            if not self.failed:
                self._guard(self._mcap.finish)
        finally:
            self._file.close()
        log.info("recording %s: %d messages on %d topics, %.1f MB", self.path, self.messages,
                 len(self.topics), self.bytes_written / 1e6)
