"""ZeroMQ sockets with deadlines (the only module besides messages.py that knows about the wire).

PUB binds (one publisher per topic family), SUB connects (to every endpoint of the families it
reads).  Every socket has LINGER 0, every receive a deadline; nothing here blocks forever.

Security (:mod:`kagami.runtime.security`): a service sets its own with :func:`use_security`, a tool
follows the last graph it loaded (its client key, :func:`follow_graph`).  With
CurveZMQ on, a PUB is a CURVE server with its service's key and a SUB a CURVE client that expects
each endpoint's service key.  ``max_message_bytes`` is enforced twice: a publisher refuses to send
a frame over it (:class:`OversizeError`, the node counts it), and a subscriber's socket refuses to
receive one (``ZMQ_MAXMSGSIZE``).  Measured with libzmq 4.3.5: a refused frame makes libzmq drop
the whole connection and *not* reconnect (it is a protocol error), so everything that publisher
sends afterwards would be lost for good; :meth:`Subscriber.check_links` notices the drop (socket
monitor) and reconnects, so only what is sent during the reconnect is lost.
"""
from __future__ import annotations

import logging
import math
import time
from typing import Iterable

import zmq
from zmq.utils.monitor import recv_monitor_message

from .errors import ConfigError, MessageError
from .messages import Message, decode_map, encode
from .security import PLAIN, Security, start_authenticator

log = logging.getLogger(__name__)

RECONNECT_CHECK_S = 0.5  # a drop libzmq has not begun to retry within this long is one it never will
_LINK_EVENTS = (zmq.EVENT_DISCONNECTED | zmq.EVENT_CONNECTED | zmq.EVENT_CONNECT_DELAYED
                | zmq.EVENT_CONNECT_RETRIED)
_explicit: Security | None = None   # set by use_security (a service: its own identity)
_provider = None                    # else the last graph loaded says (a tool: its client key)
_resolved: Security | None = None


class OversizeError(MessageError):
    """A frame larger than ``max_message_bytes``: not sent (receivers would refuse it)."""


def use_security(security: Security | None) -> None:
    """Every socket this process makes from now on follows ``security`` (None: the graph's)."""
    global _explicit
    _explicit = security


def follow_graph(provider) -> None:
    """Unless :func:`use_security` was called, sockets follow ``provider()`` (a tool's security
    from the graph just loaded), resolved at the first socket: loading a graph never needs keys."""
    global _provider, _resolved
    _provider, _resolved = provider, None


def current_security() -> Security:
    global _resolved
    if _explicit is not None:
        return _explicit
    if _provider is None:
        return PLAIN
    if _resolved is None:
        _resolved = _provider()
    return _resolved


def _nbytes(frame) -> int:
    return frame.nbytes if hasattr(frame, "nbytes") else len(frame)


def context() -> zmq.Context:
    return zmq.Context.instance()


class Publisher:
    """A bound PUB socket.  ``send`` never blocks: past ``hwm`` queued messages per slow
    subscriber, ZeroMQ drops (latest wins downstream)."""

    def __init__(self, endpoint: str, hwm: int = 100, security: Security | None = None):
        self.endpoint = endpoint
        sec = security or current_security()
        self.max_message_bytes = sec.max_message_bytes
        if sec.curve:
            start_authenticator(sec.public_dir)
        self.socket = context().socket(zmq.PUB)
        self.socket.setsockopt(zmq.LINGER, 0)
        self.socket.setsockopt(zmq.SNDHWM, hwm)
        if sec.curve:
            self.socket.setsockopt(zmq.CURVE_PUBLICKEY, sec.identity.public)
            self.socket.setsockopt(zmq.CURVE_SECRETKEY, sec.identity.secret)
            self.socket.setsockopt(zmq.CURVE_SERVER, 1)
        try:
            self.socket.bind(endpoint)
        except zmq.ZMQError as exc:
            self.socket.close(0)
            raise ConfigError(f"cannot bind {endpoint}: {exc}; is another kagami (or a replay) already "
                              "publishing there? stop it or change the port in config/pipeline.yaml") from exc

    def send(self, msg: Message) -> None:
        """Raises OversizeError (nothing sent) for a frame over ``max_message_bytes``."""
        self.send_frames(encode(msg))

    def send_frames(self, frames: list) -> None:
        """Send already-encoded frames ``[topic, map, *buffers]`` unchanged (a replay)."""
        if self.max_message_bytes:
            big = max(_nbytes(f) for f in frames)
            if big > self.max_message_bytes:
                raise OversizeError(f"a frame of {big} bytes on {bytes(frames[0])[:60]!r} is over max_message_bytes "
                                    f"{self.max_message_bytes} (config/pipeline.yaml): not sent; subscribers "
                                    "would refuse it. Send smaller images (or jpeg) or raise the limit")
        self.socket.send_multipart(frames, copy=False)

    def close(self) -> None:
        self.socket.close(0)


class Subscriber:
    """A SUB socket connected to ``endpoints`` and subscribed to topic prefixes ``prefixes``."""

    def __init__(self, endpoints: Iterable[str], prefixes: Iterable[str], hwm: int = 1000,
                 security: Security | None = None):
        self.security = sec = security or current_security()
        self.socket = context().socket(zmq.SUB)
        self.socket.setsockopt(zmq.LINGER, 0)
        self.socket.setsockopt(zmq.RCVHWM, hwm)
        if sec.curve:
            self.socket.setsockopt(zmq.CURVE_PUBLICKEY, sec.identity.public)
            self.socket.setsockopt(zmq.CURVE_SECRETKEY, sec.identity.secret)
        self._monitor = None
        if sec.max_message_bytes:
            self.socket.setsockopt(zmq.MAXMSGSIZE, sec.max_message_bytes)
            self._monitor = self.socket.get_monitor_socket(_LINK_EVENTS)
        self._lost: dict[str, float] = {}
        self.endpoints = list(dict.fromkeys(endpoints))
        for p in prefixes:
            self.socket.setsockopt(zmq.SUBSCRIBE, p.encode("utf-8"))
        try:
            for e in self.endpoints:
                self._connect(e)
        except BaseException:
            self.close()
            raise
        self._poller = zmq.Poller()
        self._poller.register(self.socket, zmq.POLLIN)

    def _connect(self, endpoint: str) -> None:
        if self.security.curve:  # applies to the connects that follow: one server key per endpoint
            self.socket.setsockopt(zmq.CURVE_SERVERKEY, self.security.server_key(endpoint))
        self.socket.connect(endpoint)

    def check_links(self) -> list[str]:
        """Endpoints whose connection libzmq dropped for good (a frame over max_message_bytes, or
        another protocol error), reconnected now; call it now and then (non-blocking)."""
        if self._monitor is None:
            return []
        now = time.monotonic()
        self._read_monitor()
        out = []
        for endpoint, since in list(self._lost.items()):
            if now - since < RECONNECT_CHECK_S:
                continue
            del self._lost[endpoint]
            if endpoint not in self.endpoints:
                continue
            try:
                self.socket.disconnect(endpoint)
            except zmq.ZMQError:  # libzmq may have forgotten the endpoint already
                pass
            self._connect(endpoint)
            out.append(endpoint)
        return out

    def _read_monitor(self) -> None:
        """Take the queued link events.  They must be read: libzmq blocks its I/O thread (and
        ``disable_monitor`` the caller, GIL held) once 1000 are queued, and an endpoint nobody binds
        yet gives about ten CONNECT_RETRIED a second."""
        now = time.monotonic()
        while self._monitor is not None and self._monitor.poll(0):
            event = recv_monitor_message(self._monitor)
            endpoint = event["endpoint"].decode("utf-8", "replace")
            if event["event"] == zmq.EVENT_DISCONNECTED:
                self._lost[endpoint] = now
            else:  # connecting again (or connected): libzmq is handling it
                self._lost.pop(endpoint, None)

    def wait(self, timeout_s: float) -> bool:
        """True when a message is ready within ``timeout_s`` seconds (rounded up to the next
        millisecond, ZeroMQ's unit: rounded down, the last fraction of a millisecond of every wait
        became ``poll(0)`` calls in a loop, a busy wait that cost a stage polling every 5 ms a
        fifth of a core)."""
        self._read_monitor()
        return bool(self._poller.poll(max(0, math.ceil(timeout_s * 1000))))

    def recv_frames_nowait(self):
        """The next message's frames (zmq.Frame list, uncopied), or None if none is queued."""
        try:
            return self.socket.recv_multipart(zmq.NOBLOCK, copy=False)
        except zmq.Again:
            return None

    def close(self) -> None:
        if self._monitor is not None:
            try:
                self._read_monitor()   # a full event queue would block disable_monitor for ever
                self.socket.disable_monitor()
            except zmq.ZMQError:
                pass
            self._monitor.close(0)
            self._monitor = None
        self.socket.close(0)


class FlowWatch:
    """The highest ``seq`` seen so far on some topic families (non-blocking), for flow control."""

    def __init__(self, endpoints: Iterable[str], prefixes: Iterable[str]):
        self._sub = Subscriber(endpoints, prefixes, hwm=10000)
        self._done = -1

    def done_seq(self) -> int:
        while True:
            frames = self._sub.recv_frames_nowait()
            if frames is None:
                return self._done
            try:
                _, wire = decode_map(frames)
            except Exception:  # a malformed message says nothing about progress
                continue
            self._done = max(self._done, wire["seq"])

    def close(self) -> None:
        self._sub.close()
