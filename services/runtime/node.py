"""The node: what a service's shell sees of the bus (named inputs and outputs, no sockets).

    def run(node, ctx):
        for msg in node.messages():            # latest wins per topic; ends on STOP
            node.publish("blobs/cam0", "blobs", body, parent=msg)

:class:`BaseNode` holds everything that does not touch a socket (building messages and traces,
counters, timing, error reporting), shared by the real :class:`Node` and the test
:class:`~kagami.runtime.testing.FakeNode`.
"""
from __future__ import annotations

import contextlib
import logging
import signal
import threading
import time
from typing import Callable, Iterator

from .bus import FlowWatch, OversizeError, Publisher, Subscriber
from .errors import ConfigError, KagamiError, MessageError
from .messages import Message, decode
from .status import StatusCounters

log = logging.getLogger(__name__)

_MAX_DRAIN = 10000
_STOP_POLL_S = 0.05


class BaseNode:
    """Message building, counters and error reporting (no sockets)."""

    def __init__(self, service: str, instance: str | None = None, restarts: int = 0):
        self.service = service
        self.instance = instance or service
        self.status = StatusCounters(service, self.instance, restarts)
        self._stop = threading.Event()
        self._signalled = False  # set by SIGTERM/SIGINT: a plain flag, no lock (see _on_stop_signal)
        self._seq_out: dict[str, int] = {}
        self._busy_since: float | None = None
        self._error_log_counts: dict[str, int] = {}

    # --- lifecycle --------------------------------------------------------------------------
    @property
    def running(self) -> bool:
        return not (self._signalled or self._stop.is_set())

    def stop(self) -> None:
        self._stop.set()

    # --- publishing -------------------------------------------------------------------------
    def make(self, topic: str, schema: str, body: dict, parent: Message | None = None,
             seq: int | None = None, stamp_ns: int | None = None, version: int = 1) -> Message:
        """Build an outgoing message: seq, stamp and trace come from ``parent`` when given."""
        now = time.time_ns()
        if parent is not None:
            seq = parent.seq if seq is None else seq
            stamp_ns = parent.stamp_ns if stamp_ns is None else stamp_ns
            trace = [*parent.trace, [self.instance, parent.recv_ns or now, now]]
        else:
            if seq is None:
                seq = self._seq_out.get(topic, -1) + 1
            stamp_ns = now if stamp_ns is None else stamp_ns
            trace = [[self.instance, int(stamp_ns), now]]
        self._seq_out[topic] = seq
        return Message(topic=topic, schema=schema, version=version, seq=int(seq),
                       stamp_ns=int(stamp_ns), trace=trace, body=body)

    def publish(self, topic: str, schema: str, body: dict, parent: Message | None = None,
                seq: int | None = None, stamp_ns: int | None = None, version: int = 1) -> Message:
        msg = self.make(topic, schema, body, parent, seq, stamp_ns, version)
        self._emit(msg)
        self.status.on_publish(topic)
        return msg

    def republish(self, msg: Message) -> None:
        """Send a message this node published before again, unchanged (seq, stamp, trace, body)."""
        self._emit(msg)
        self.status.on_publish(msg.topic)

    def publish_frames(self, topic: str, frames: list) -> None:
        """Send a recorded message's frames ``[topic, map, *buffers]`` exactly as recorded (seq,
        stamp_ns and trace unchanged): what a replay does.  Counted as published on ``topic``."""
        self._emit_frames(topic, frames)
        self.status.on_publish(topic)

    def _emit(self, msg: Message) -> None:
        raise NotImplementedError

    def _emit_frames(self, topic: str, frames: list) -> None:
        raise NotImplementedError

    # --- counters and errors ----------------------------------------------------------------
    def count(self, name: str, n: float = 1) -> None:
        self.status.counters[name] += n

    def gauge(self, name: str, value) -> None:
        self.status.gauges[name] = value

    def report_error(self, kind: str, text: str) -> None:
        """Log a clear error and count it (``kind='malformed'`` counts as malformed input)."""
        if kind == "malformed":
            self.status.malformed += 1
        else:
            self.status.errors += 1
        self.status.counters[f"error.{kind}"] += 1
        self.status.last_error = f"{kind}: {text}"
        n = self._error_log_counts.get(kind, 0) + 1
        self._error_log_counts[kind] = n
        if n <= 5 or n % 100 == 0:  # never let bad input flood the log
            log.error("%s: %s: %s%s", self.instance, kind, text, f" (x{n})" if n > 5 else "")

    @contextlib.contextmanager
    def processing(self):
        """Time a piece of work for the status p50/p99."""
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.status.on_processing(time.perf_counter() - t0)

    def _begin_work(self) -> None:
        self._busy_since = time.perf_counter()

    def _end_work(self) -> None:
        if self._busy_since is not None:
            self.status.on_processing(time.perf_counter() - self._busy_since)
            self._busy_since = None

    # --- handler style ----------------------------------------------------------------------
    def serve(self, handler: Callable[[Message], None], timeout_s: float | None = None,
              on_idle: Callable[[], None] | None = None) -> None:
        """Call ``handler(msg)`` for every input until STOP.  A KagamiError raised by the handler is
        counted (MessageError as malformed) and logged; the loop carries on.  With ``timeout_s``,
        ``on_idle()`` runs whenever that long passes with no message."""
        for msg in self.messages(timeout_s=timeout_s):
            try:
                if msg is None:
                    if on_idle is not None:
                        on_idle()
                else:
                    handler(msg)
            except MessageError as exc:
                self.report_error("malformed", f"{getattr(msg, 'topic', '?')} seq {getattr(msg, 'seq', '?')}: {exc}")
            except KagamiError as exc:
                self.report_error("error", str(exc))

    def messages(self, timeout_s: float | None = None) -> Iterator[Message | None]:
        raise NotImplementedError


class Node(BaseNode):
    """The real node: bound publishers, one subscriber for every input, heartbeats, STOP."""

    def __init__(self, service: str, instance: str, outputs: dict[str, tuple[str, int]],
                 inputs: dict[str, tuple[list[str], str]], status_endpoint: str,
                 heartbeat_s: float = 1.0, restarts: int = 0, install_signals: bool = True,
                 resolve: Callable[[str], list[str]] | None = None):
        """
        Args:
            outputs: family -> (bind endpoint, send high-water mark).
            inputs: family -> (connect endpoints, policy ``latest`` | ``queue``[, topic prefixes]);
                the prefixes default to the family (a per-camera replica reads only its camera).
            status_endpoint: where this instance binds its heartbeat publisher.
            resolve: family -> endpoints publishing it (for :meth:`flow`).
        """
        super().__init__(service, instance, restarts)
        self.keep_jpeg = False    # True: received JPEG images stay EncodedImage (a service's KEEP_JPEG)
        self._resolve = resolve
        self.heartbeat_s = heartbeat_s
        self._policies = {family: spec[1] for family, spec in inputs.items()}
        self._publishers: dict[str, Publisher] = {}
        self._sub: Subscriber | None = None
        self._prefixes: list[str] = []
        self._flows: list[FlowWatch] = []
        self._status_pub: Publisher | None = None
        try:
            self._status_pub = Publisher(status_endpoint, hwm=10)
            for family, (endpoint, hwm) in outputs.items():
                self._publishers[family] = Publisher(endpoint, hwm)
            if inputs:
                endpoints = [e for spec in inputs.values() for e in spec[0]]
                self._prefixes = [p for family, spec in inputs.items()
                                  for p in (spec[2] if len(spec) > 2 else [family])]
                lossless = any(policy == "queue" for policy in self._policies.values())
                # latest-wins readers keep a short queue: a stalled one must not hoard frames
                self._sub = Subscriber(endpoints, self._prefixes, hwm=1000 if lossless else 16)
        except BaseException:
            self.close()
            raise
        self._next_beat = 0.0
        if install_signals and threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGTERM, signal.SIGINT):
                signal.signal(sig, self._on_stop_signal)

    def _on_stop_signal(self, signum, frame) -> None:
        """SIGTERM/SIGINT: only a flag.  A handler runs in the main thread between two bytecodes,
        possibly inside ``Event.wait`` while it holds the event's lock; ``Event.set`` here would
        wait for that lock forever (a recorder told to stop hung until SIGKILL and lost its index).
        Every wait of the node is at most ``_STOP_POLL_S``, so the flag is seen within 50 ms."""
        self._signalled = True

    # --- publishing -------------------------------------------------------------------------
    def _emit(self, msg: Message) -> None:
        self._send(msg.topic, lambda pub: pub.send(msg))
        self._end_work()
        self._heartbeat_if_due()

    def _emit_frames(self, topic: str, frames: list) -> None:
        self._send(topic, lambda pub: pub.send_frames(frames))
        self._heartbeat_if_due()

    def _send(self, topic: str, send: Callable) -> None:
        """``send(publisher)`` on the publisher of ``topic``'s family; an oversize message is
        refused by it and counted (``oversize_dropped``), never sent."""
        pub = self._publishers.get(topic.split("/", 1)[0])
        if pub is None:
            raise ConfigError(f"{self.instance} publishes {topic!r}, but its outputs in "
                              f"config/pipeline.yaml are {sorted(self._publishers)}")
        try:
            send(pub)
        except OversizeError as exc:
            self.count("oversize_dropped")
            self.report_error("oversize", str(exc))

    def heartbeat(self) -> None:
        if self._status_pub is not None:
            self._status_pub.send(self.make(f"status/{self.instance}", "status", self.status.snapshot(),
                                            seq=self.status.published))

    def _heartbeat_if_due(self) -> None:
        now = time.monotonic()
        if now >= self._next_beat:
            self._next_beat = now + self.heartbeat_s
            self.heartbeat()

    # --- receiving --------------------------------------------------------------------------
    def _check_links(self) -> None:
        """Reconnect inputs that libzmq dropped for good (see kagami.runtime.bus), counted."""
        for endpoint in self._sub.check_links():
            self.count("connections_dropped")
            self.report_error("oversize", f"{endpoint} sent a frame over max_message_bytes "
                              f"({self._sub.security.max_message_bytes}) or broke the protocol: libzmq dropped "
                              "the connection; reconnected (what it sent meanwhile is lost)")

    def _drain(self) -> list[Message]:
        """Everything queued now, decoded; latest wins per topic where the policy says so."""
        pending: list[Message] = []
        latest_index: dict[str, int] = {}
        for _ in range(_MAX_DRAIN):
            self._heartbeat_if_due()
            frames = self._sub.recv_frames_nowait()
            if frames is None:
                break
            try:
                msg = decode(frames, keep_jpeg=self.keep_jpeg)
            except MessageError as exc:
                self.report_error("malformed", str(exc))
                continue
            if msg.family not in self._policies or not any(
                    msg.topic == p or msg.topic.startswith(p + "/") for p in self._prefixes):
                continue  # a topic that only shares our prefix (frames/cam10 for frames/cam1)
            self.status.on_receive(msg.topic, msg.stamp_ns, msg.recv_ns)
            if self._policies[msg.family] == "latest" and msg.topic in latest_index:
                pending[latest_index[msg.topic]] = None  # superseded: latest wins
                self.status.dropped += 1
            latest_index[msg.topic] = len(pending)
            pending.append(msg)
        return [m for m in pending if m is not None]

    def messages(self, timeout_s: float | None = None) -> Iterator[Message | None]:
        """Input messages until STOP (see module doc).  With ``timeout_s``, yields None each time
        that long passes with nothing."""
        if self._sub is None:
            raise ConfigError(f"{self.instance} has no inputs in config/pipeline.yaml; a source loops on "
                              "node.running and node.sleep_until()")
        idle_since = time.monotonic()
        while self.running:
            self._end_work()
            self._heartbeat_if_due()
            self._check_links()
            wait = min(_STOP_POLL_S, max(0.0, self._next_beat - time.monotonic()))
            if timeout_s is not None:
                wait = min(wait, max(0.0, idle_since + timeout_s - time.monotonic()))
            if self._sub.wait(wait):
                for msg in self._drain():
                    if not self.running:
                        return
                    self._begin_work()
                    yield msg
                    self._end_work()
                    self._heartbeat_if_due()   # a long backlog is no hang: keep beating through it
                idle_since = time.monotonic()
            elif timeout_s is not None and time.monotonic() - idle_since >= timeout_s:
                self._begin_work()
                yield None
                idle_since = time.monotonic()

    def pending(self) -> list[Message]:
        """Every input message queued now, without waiting (also after STOP): a recorder drains
        its queue with this so the last messages before a stop are not lost."""
        return self._drain() if self._sub is not None else []

    # --- sources ----------------------------------------------------------------------------
    def sleep_until(self, deadline: float) -> bool:
        """Sleep until ``time.monotonic() >= deadline`` while beating; False once told to stop."""
        self._end_work()
        while self.running:
            self._heartbeat_if_due()
            left = deadline - time.monotonic()
            if left <= 0:
                break
            self._stop.wait(min(left, _STOP_POLL_S, max(0.001, self._next_beat - time.monotonic())))
        self._begin_work()
        return self.running

    def flow(self, families: list[str]) -> FlowWatch:
        """Watch how far downstream stages have got: ``.done_seq()`` is the highest seq seen on
        ``families`` so far (non-blocking; -1 before any)."""
        if self._resolve is None:
            raise ConfigError(f"{self.instance}: flow control needs the pipeline graph")
        endpoints = [e for f in families for e in self._resolve(f)]
        watch = FlowWatch(endpoints, families)
        self._flows.append(watch)
        return watch

    def close(self, state: str = "stopped") -> None:
        """Send a last heartbeat and close every socket (linger 0)."""
        self.status.state = state
        try:
            self.heartbeat()
        except Exception:  # closing must never raise
            pass
        for s in [*self._publishers.values(), self._sub, self._status_pub, *self._flows]:
            if s is not None:
                s.close()
        self._publishers.clear()
        self._sub = self._status_pub = None
        self._flows = []
