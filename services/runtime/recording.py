"""The record encoding of a message (what ``kagami record`` stores in an MCAP message's data).

A message travels as the ZeroMQ frames ``[topic, map, *buffers]`` (:mod:`kagami.runtime.messages`).
In a recording the topic is the MCAP channel, and the message data is a **msgpack stream**: the
map frame's bytes exactly as they were received, then each buffer frame as one msgpack ``bin``
object, in order::

    data = map_bytes + packb(bin(buffer0)) + packb(bin(buffer1)) + ...

The first object validates against the channel's JSON Schema (arrays appear there as their
``__ndarray__`` descriptors, whose index is the buffer's position); nothing is re-encoded, so a
replay sends back the very bytes that were published (seq, stamp_ns and trace included).  See
docs/recording.md.

This module and :mod:`kagami.runtime.messages` are the only ones that know msgpack.
"""
from __future__ import annotations

import time
from typing import Iterable, Sequence

import msgpack

from .bus import Subscriber
from .errors import MessageError
from .messages import Message, decode, decode_map

ENCODING = "msgpack"  # the MCAP message encoding of a recorded channel


def _bytes(frame) -> memoryview:
    return memoryview(getattr(frame, "buffer", frame))


def pack_frames(frames: Sequence) -> bytes:
    """``[topic, map, *buffers]`` -> the record data (map bytes, then each buffer as msgpack bin)."""
    if len(frames) < 2:
        raise MessageError(f"a message needs at least 2 frames [topic, map], got {len(frames)}")
    parts = [_bytes(frames[1])]
    for frame in frames[2:]:
        buf = _bytes(frame)
        n = buf.nbytes
        if n < 1 << 8:
            parts.append(b"\xc4" + n.to_bytes(1, "big"))
        elif n < 1 << 16:
            parts.append(b"\xc5" + n.to_bytes(2, "big"))
        elif n < 1 << 32:
            parts.append(b"\xc6" + n.to_bytes(4, "big"))
        else:
            raise MessageError(f"buffer of {n} bytes is larger than msgpack bin allows (4 GiB)")
        parts.append(buf)
    return b"".join(parts)


def unpack_frames(topic: str, data: bytes) -> list:
    """Record data -> the frames ``[topic bytes, map bytes, *buffer bytes]`` it was packed from.

    Raises:
        MessageError when the data is not a map followed by bin objects.
    """
    unpacker = msgpack.Unpacker(raw=False, strict_map_key=True, max_buffer_size=0)
    unpacker.feed(data)
    try:
        first = unpacker.unpack()
    except Exception as exc:  # msgpack raises several unrelated types on garbage
        raise MessageError(f"record of {topic!r} does not start with a msgpack map: {exc}") from exc
    if not isinstance(first, dict):
        raise MessageError(f"record of {topic!r} starts with a {type(first).__name__}, not a map")
    end = unpacker.tell()
    frames = [topic.encode("utf-8"), bytes(data[:end])]
    for item in unpacker:
        if not isinstance(item, bytes):
            raise MessageError(f"record of {topic!r}: after the map come buffers (bin), got {type(item).__name__}")
        frames.append(item)
    return frames


def unpack_message(topic: str, data: bytes, recv_ns: int = 0) -> Message:
    """Record data -> the decoded :class:`Message` (``frames`` holds the raw frames for a replay)."""
    return decode(unpack_frames(topic, data), recv_ns=recv_ns)


def unpack_map(topic: str, data: bytes) -> dict:
    """Only the map of a record (envelope and body, arrays as descriptors): cheap."""
    return decode_map(unpack_frames(topic, data)[:2])[1]


class StatusWatch:
    """Heartbeats (``status/<instance>``) of some services, received without blocking."""

    def __init__(self, endpoints: Iterable[str]):
        self._sub = Subscriber(endpoints, ["status/"], hwm=1000)

    def poll(self) -> list[Message]:
        """Every heartbeat queued now (malformed ones skipped)."""
        out = []
        while True:
            frames = self._sub.recv_frames_nowait()
            if frames is None:
                return out
            try:
                out.append(decode(frames, recv_ns=time.time_ns()))
            except MessageError:
                continue

    def close(self) -> None:
        self._sub.close()
