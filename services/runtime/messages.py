"""The wire format (docs/design.md §3): one message = the ZeroMQ frames ``[topic, map, *buffers]``.

``map`` is a msgpack map holding the envelope (``schema`` {name, version}, ``seq``, ``stamp_ns``,
``trace``) and the body's keys side by side.  Every numpy array in the body, at any depth, is
replaced in the map by a descriptor ``{"__ndarray__": i, "dtype", "shape", "encoding"}`` and travels
as buffer frame ``i`` after the map, uncopied on send and viewed in place (read-only) on receive.

``decode`` trusts nothing: every way a peer can get the frames wrong raises :class:`MessageError`
with what was wrong, so a receiver counts it as malformed and carries on.
"""
from __future__ import annotations

import dataclasses
import math
import time
from typing import Any, Sequence

import msgpack
import numpy as np

from .errors import MessageError

ENVELOPE_KEYS = ("schema", "seq", "stamp_ns", "trace")
ARRAY_KEY = "__ndarray__"
_ARRAY_KEY_BYTES = ARRAY_KEY.encode()   # a map frame without these bytes describes no array
# dtypes allowed on the wire: numbers and bools only (never object arrays).
_ALLOWED_KINDS = set("biufc")
_MAX_DIMS = 8


@dataclasses.dataclass
class Message:
    """One decoded (or to-be-sent) message.

    Attributes:
        topic: e.g. ``frames/cam0``.
        schema: schema name, e.g. ``frame`` (the JSON Schema is ``schemas/<schema>.schema.json``).
        version: schema version (int >= 1).
        seq: the capture tick this message derives from.
        stamp_ns: capture time, wall clock, ns since the epoch (set once at capture, carried on).
        trace: hops so far, each ``[stage, receive_ns, send_ns]`` (wall clock).
        body: the payload; numpy arrays anywhere in it.
        recv_ns: wall-clock time this process received it (0 if never received).
        wire: the map as it travelled (array descriptors intact), for schema validation.
        frames: the received frames ``[topic, map, *buffers]`` undecoded (None for a message
            built here), so a recorder keeps them exactly as they came.
    """

    topic: str
    schema: str
    version: int
    seq: int
    stamp_ns: int
    trace: list = dataclasses.field(default_factory=list)
    body: dict = dataclasses.field(default_factory=dict)
    recv_ns: int = 0
    wire: dict | None = dataclasses.field(default=None, repr=False)
    frames: list | None = dataclasses.field(default=None, repr=False)

    @property
    def family(self) -> str:
        """The topic family: ``frames`` for ``frames/cam0``."""
        return self.topic.split("/", 1)[0]


@dataclasses.dataclass(frozen=True)
class EncodedImage:
    """An image already compressed, sent as an array with ``encoding: jpeg``: the receiver's
    decoder turns it back into a uint8 array of ``shape`` (H, W, 3), so a body may carry
    ``EncodedImage(cv2.imencode(".jpg", bgr)[1].tobytes(), bgr.shape)`` where an image goes."""

    data: bytes
    shape: tuple


# --- encoding -------------------------------------------------------------------------------
_CONTAINERS = (dict, list, tuple)


def _array_packer(buffers: list):
    """msgpack's ``default`` hook: what msgpack cannot pack itself.  An array (or an
    :class:`EncodedImage`) goes to ``buffers`` and its descriptor into the map; a numpy scalar
    becomes its Python value.  Everything else (maps, lists, numbers, strings) msgpack packs in C:
    a skeleton in 30 us instead of 280 with a walk in Python over every value."""
    def pack(value: Any) -> Any:
        if isinstance(value, EncodedImage):
            buffers.append(value.data)
            return {ARRAY_KEY: len(buffers) - 1, "dtype": "|u1", "shape": [int(n) for n in value.shape],
                    "encoding": "jpeg"}
        if isinstance(value, np.ndarray):
            if value.dtype.kind not in _ALLOWED_KINDS:
                raise MessageError(f"cannot send an array of dtype {value.dtype}: numbers and bools only")
            arr = value if value.flags.c_contiguous else np.ascontiguousarray(value)
            buffers.append(arr)
            return {ARRAY_KEY: len(buffers) - 1, "dtype": arr.dtype.str, "shape": list(arr.shape),
                    "encoding": "raw"}
        if isinstance(value, np.generic):
            return value.item()
        raise TypeError(f"cannot serialize {type(value).__name__!r} object")
    return pack


def _bad_keys(value: Any, max_containers: int = 100_000) -> list:
    """Map keys that are not strings, anywhere in ``value`` (receivers refuse them); at most 3.
    Looks at no more than ``max_containers`` maps and lists: a body that refers to itself is then
    left to msgpack, which refuses it (nesting limit) instead of this loop running for ever."""
    stack, bad, seen = [value], [], 0
    while stack and seen < max_containers:
        seen += 1
        v = stack.pop()
        if isinstance(v, dict):
            for k, x in v.items():
                if type(k) is not str:
                    bad.append(k)
                if isinstance(x, _CONTAINERS):
                    stack.append(x)
            if len(bad) >= 3:
                break
        else:
            for x in v:
                if isinstance(x, _CONTAINERS):
                    stack.append(x)
    return bad[:3]


def encode(msg: Message) -> list:
    """Message -> ZeroMQ frames ``[topic bytes, map bytes, *array buffers]`` (arrays not copied)."""
    clash = [k for k in ENVELOPE_KEYS if k in msg.body]
    if clash:
        raise MessageError(f"body of {msg.topic!r} uses reserved envelope keys {clash}")
    bad = _bad_keys(msg.body)
    if bad:
        raise MessageError(f"map keys must be strings (receivers refuse others), got {bad[:3]!r}")
    buffers: list = []
    wire = {
        "schema": {"name": msg.schema, "version": int(msg.version)},
        "seq": int(msg.seq),
        "stamp_ns": int(msg.stamp_ns),
        "trace": [[str(s), int(r), int(t)] for s, r, t in msg.trace],
    }
    wire.update(msg.body)
    try:
        packed = msgpack.packb(wire, use_bin_type=True, default=_array_packer(buffers))
    except (TypeError, ValueError, OverflowError) as exc:
        raise MessageError(f"body of {msg.topic!r} holds a value msgpack cannot carry: {exc}") from exc
    return [msg.topic.encode("utf-8"), packed, *buffers]


# --- decoding -------------------------------------------------------------------------------
def _frame_bytes(frame) -> memoryview:
    """A zmq.Frame, bytes or memoryview -> memoryview (no copy)."""
    buf = getattr(frame, "buffer", frame)
    return memoryview(buf)


def _check_envelope(wire: Any) -> None:
    if not isinstance(wire, dict):
        raise MessageError(f"the map frame holds a {type(wire).__name__}, not a map")
    missing = [k for k in ENVELOPE_KEYS if k not in wire]
    if missing:
        raise MessageError(f"missing envelope fields {missing}")
    schema = wire["schema"]
    if not (isinstance(schema, dict) and isinstance(schema.get("name"), str)
            and isinstance(schema.get("version"), int)):
        raise MessageError("'schema' must be a map {name: str, version: int}")
    if type(wire["seq"]) is not int or wire["seq"] < 0:
        raise MessageError(f"'seq' must be a non-negative integer, got {wire['seq']!r}")
    if type(wire["stamp_ns"]) is not int or wire["stamp_ns"] < 0:
        raise MessageError(f"'stamp_ns' must be a non-negative integer, got {wire['stamp_ns']!r}")
    trace = wire["trace"]
    if not isinstance(trace, list) or not all(
            isinstance(h, list) and len(h) == 3 and isinstance(h[0], str)
            and isinstance(h[1], int) and isinstance(h[2], int) for h in trace):
        raise MessageError("'trace' must be a list of [stage, recv_ns, send_ns]")


def _unpack_arrays(value: Any, buffers: Sequence[memoryview], used: set, keep_jpeg: bool = False) -> Any:
    if isinstance(value, dict):
        if ARRAY_KEY in value:
            return _make_array(value, buffers, used, keep_jpeg)
        return {k: _unpack_arrays(v, buffers, used, keep_jpeg) for k, v in value.items()}
    if isinstance(value, list):
        return [_unpack_arrays(v, buffers, used, keep_jpeg) for v in value]
    return value


def _make_array(desc: dict, buffers: Sequence[memoryview], used: set, keep_jpeg: bool = False
                ) -> np.ndarray | EncodedImage:
    index, shape = desc.get(ARRAY_KEY), desc.get("shape")
    if type(index) is not int or not 0 <= index < len(buffers):
        raise MessageError(f"array descriptor points at buffer {index!r}, but {len(buffers)} buffers came")
    if index in used:
        raise MessageError(f"buffer {index} is claimed by two arrays")
    used.add(index)
    if not (isinstance(shape, list) and len(shape) <= _MAX_DIMS
            and all(type(n) is int and n >= 0 for n in shape)):
        raise MessageError(f"array {index} has a bad shape {shape!r}")
    if not isinstance(desc.get("dtype"), str):
        raise MessageError(f"array {index} names no dtype (a string such as '|u1' or '<f8')")
    try:
        dtype = np.dtype(desc["dtype"])
    except (TypeError, ValueError) as exc:
        raise MessageError(f"array {index} has an unknown dtype {desc.get('dtype')!r}") from exc
    if dtype.kind not in _ALLOWED_KINDS:
        raise MessageError(f"array {index} has a forbidden dtype {dtype}")
    encoding = desc.get("encoding", "raw")
    buf = buffers[index]
    if encoding == "jpeg" and keep_jpeg:
        if not (len(shape) == 3 and dtype == np.uint8 and buf.nbytes):
            raise MessageError(f"array {index}: a jpeg must be a non-empty (H, W, 3) uint8 image, got {shape}")
        return EncodedImage(bytes(buf), tuple(shape))
    if encoding == "jpeg":
        import cv2  # only needed for compressed images

        try:
            image = cv2.imdecode(np.frombuffer(buf, np.uint8), cv2.IMREAD_UNCHANGED) if buf.nbytes else None
        except cv2.error:
            image = None
        if image is None or list(image.shape) != shape:
            raise MessageError(f"array {index}: jpeg buffer does not decode to shape {shape}")
        return image
    if encoding != "raw":
        raise MessageError(f"array {index} has an unknown encoding {encoding!r} (raw or jpeg)")
    expected = math.prod(shape) * dtype.itemsize  # Python ints: no overflow on absurd shapes
    if buf.nbytes != expected:
        raise MessageError(f"array {index}: buffer holds {buf.nbytes} bytes, shape {shape} of {dtype} "
                           f"needs {expected}")
    arr = np.frombuffer(buf, dtype=dtype).reshape(shape)
    arr.flags.writeable = False  # a view of the received frame: copy before changing it
    return arr


def decode_map(frames: Sequence) -> tuple[str, dict]:
    """Frames -> (topic, wire map) after checking the framing and the envelope."""
    if len(frames) < 2:
        raise MessageError(f"a message needs at least 2 frames [topic, map], got {len(frames)}")
    try:
        topic = bytes(_frame_bytes(frames[0])).decode("utf-8")
    except UnicodeDecodeError as exc:
        raise MessageError("topic frame is not UTF-8") from exc
    try:
        wire = msgpack.unpackb(_frame_bytes(frames[1]), raw=False, strict_map_key=True)
    except Exception as exc:  # msgpack raises several unrelated types on garbage
        raise MessageError(f"map frame of {topic!r} is not valid msgpack: {exc}") from exc
    _check_envelope(wire)
    return topic, wire


def decode(frames: Sequence, recv_ns: int | None = None, keep_jpeg: bool = False) -> Message:
    """ZeroMQ frames -> :class:`Message` (arrays view the received buffers, read-only).

    With ``keep_jpeg`` a JPEG-encoded image stays an :class:`EncodedImage` (its bytes as sent, not
    decoded): for a consumer that only passes the picture on (the live view)."""
    topic, wire = decode_map(frames)
    buffers = [_frame_bytes(f) for f in frames[2:]]
    used: set = set()
    if buffers or _ARRAY_KEY_BYTES in bytes(_frame_bytes(frames[1])):
        body = {k: _unpack_arrays(v, buffers, used, keep_jpeg) for k, v in wire.items() if k not in ENVELOPE_KEYS}
    else:   # no array descriptor anywhere in the map: the body is the map (its maps shared with wire)
        body = {k: v for k, v in wire.items() if k not in ENVELOPE_KEYS}
    if len(used) != len(buffers):
        raise MessageError(f"{len(buffers) - len(used)} buffer frame(s) of {topic!r} are described by no array")
    return Message(topic=topic, schema=wire["schema"]["name"], version=wire["schema"]["version"],
                   seq=wire["seq"], stamp_ns=wire["stamp_ns"], trace=wire["trace"], body=body,
                   recv_ns=time.time_ns() if recv_ns is None else recv_ns, wire=wire, frames=list(frames))


def summarise(value: Any, max_items: int = 8) -> Any:
    """A printable/JSON-able view of a body: arrays become ``'<uint8 (480, 640, 3)>'``."""
    if isinstance(value, np.ndarray):
        if value.size <= 6:
            return value.tolist()
        return f"<{value.dtype} {tuple(value.shape)}>"
    if isinstance(value, dict):
        return {k: summarise(v, max_items) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        items = [summarise(v, max_items) for v in value[:max_items]]
        if len(value) > max_items:
            items.append(f"... {len(value) - max_items} more")
        return items
    if isinstance(value, bytes):
        return f"<{len(value)} bytes>"
    return value
