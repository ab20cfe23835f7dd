"""ZeroMQ sockets with deadlines (the only module besides messages.py that knows about the wire).

PUB binds (one publisher per topic family), SUB connects (to every endpoint of the families it
reads).  Every socket has LINGER 0, every receive a deadline; nothing here blocks forever.
"""
from __future__ import annotations

import logging
from typing import Iterable

import zmq

from .errors import ConfigError
from .messages import Message, decode_map, encode

log = logging.getLogger(__name__)


def context() -> zmq.Context:
    return zmq.Context.instance()


class Publisher:
    """A bound PUB socket.  ``send`` never blocks: past ``hwm`` queued messages per slow
    subscriber, ZeroMQ drops (latest wins downstream)."""

    def __init__(self, endpoint: str, hwm: int = 100):
        self.endpoint = endpoint
        self.socket = context().socket(zmq.PUB)
        self.socket.setsockopt(zmq.LINGER, 0)
        self.socket.setsockopt(zmq.SNDHWM, hwm)
        try:
            self.socket.bind(endpoint)
        except zmq.ZMQError as exc:
            self.socket.close(0)
            raise ConfigError(f"cannot bind {endpoint}: {exc}; is another kagami (or a replay) already "
                              "publishing there? stop it or change the port in config/pipeline.yaml") from exc

    def send(self, msg: Message) -> None:
        self.socket.send_multipart(encode(msg), copy=False)

    def send_frames(self, frames: list) -> None:
        """Send already-encoded frames ``[topic, map, *buffers]`` unchanged (a replay)."""
        self.socket.send_multipart(frames, copy=False)

    def close(self) -> None:
        self.socket.close(0)


class Subscriber:
    """A SUB socket connected to ``endpoints`` and subscribed to topic prefixes ``prefixes``."""

    def __init__(self, endpoints: Iterable[str], prefixes: Iterable[str], hwm: int = 1000):
        self.socket = context().socket(zmq.SUB)
        self.socket.setsockopt(zmq.LINGER, 0)
        self.socket.setsockopt(zmq.RCVHWM, hwm)
        self.endpoints = list(dict.fromkeys(endpoints))
        for p in prefixes:
            self.socket.setsockopt(zmq.SUBSCRIBE, p.encode("utf-8"))
        for e in self.endpoints:
            self.socket.connect(e)
        self._poller = zmq.Poller()
        self._poller.register(self.socket, zmq.POLLIN)

    def wait(self, timeout_s: float) -> bool:
        """True when a message is ready within ``timeout_s`` seconds."""
        return bool(self._poller.poll(max(0, int(timeout_s * 1000))))

    def recv_frames_nowait(self):
        """The next message's frames (zmq.Frame list, uncopied), or None if none is queued."""
        try:
            return self.socket.recv_multipart(zmq.NOBLOCK, copy=False)
        except zmq.Again:
            return None

    def close(self) -> None:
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
