"""Test a service's shell without sockets: feed it messages, record what it publishes.

    node = FakeNode(inputs=[make_message("frames/cam0", "frame", {...}, seq=0)])
    service.run(node, ServiceContext.for_test(options={...}, rig=rig))
    assert node.published[0].topic == "blobs/cam0"

Published messages are round-tripped through the real encoder and decoder, so a body that could
not travel fails here as it would on the bus.
"""
from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Iterable, Iterator

import yaml

from .config import REPLICA_PORT_STRIDE, shift_ports
from .messages import Message, decode, encode
from .node import BaseNode
from .paths import config_dir


def make_message(topic: str, schema: str, body: dict, seq: int = 0, stamp_ns: int | None = None,
                 trace: list | None = None) -> Message:
    """A message as a service would receive it (recv_ns set, trace with one capture hop)."""
    stamp = time.time_ns() if stamp_ns is None else stamp_ns
    return Message(topic=topic, schema=schema, version=1, seq=seq, stamp_ns=stamp,
                   trace=trace if trace is not None else [["capture", stamp, stamp]], body=body,
                   recv_ns=time.time_ns())


class _FakeFlow:
    def __init__(self, node: "FakeNode"):
        self._node = node

    def done_seq(self) -> int:
        return self._node.flow_done_seq()

    def close(self) -> None:
        pass


class FakeNode(BaseNode):
    """A node with no sockets.

    Args:
        inputs: messages ``messages()`` yields, in order (None items are yielded as timeouts).
        max_ticks: how many ``sleep_until`` calls a source gets before ``running`` turns False.
        roundtrip: pass every published message through encode/decode (default True).
    """

    def __init__(self, inputs: Iterable[Message | None] = (), service: str = "test",
                 max_ticks: int | None = None, roundtrip: bool = True):
        super().__init__(service)
        self._inputs = list(inputs)
        self.published: list[Message] = []
        self.max_ticks = max_ticks
        self.ticks = 0
        self.roundtrip = roundtrip

    def feed(self, *messages: Message | None) -> None:
        self._inputs.extend(messages)

    def _emit(self, msg: Message) -> None:
        if self.roundtrip:
            msg = decode([bytes(memoryview(f)) for f in encode(msg)])
        self.published.append(msg)

    def pending(self) -> list[Message]:
        """Every input still queued (a test's inputs all count as queued now)."""
        out = [m for m in self._inputs if m is not None]
        self._inputs.clear()
        for msg in out:
            self.status.on_receive(msg.topic, msg.stamp_ns, msg.recv_ns or time.time_ns())
        return out

    def _emit_frames(self, topic: str, frames: list) -> None:
        self.published.append(decode([bytes(memoryview(f)) for f in frames]))

    def messages(self, timeout_s: float | None = None) -> Iterator[Message | None]:
        while self.running and self._inputs:
            msg = self._inputs.pop(0)
            if msg is None and timeout_s is None:
                continue
            if msg is not None:
                self.status.on_receive(msg.topic, msg.stamp_ns, msg.recv_ns or time.time_ns())
            yield msg

    def sleep_until(self, deadline: float) -> bool:
        self.ticks += 1
        if self.max_ticks is not None and self.ticks >= self.max_ticks:
            self.stop()
        return self.running

    def flow(self, families) -> _FakeFlow:
        return _FakeFlow(self)

    def flow_done_seq(self) -> int:
        """Downstream is instantaneous in a test: everything published is done."""
        return max((m.seq for m in self.published), default=-1)

    def topics(self) -> list[str]:
        return [m.topic for m in self.published]

    def on(self, topic: str) -> list[Message]:
        return [m for m in self.published if m.topic == topic]


# --- process-level tests: the real `kagami` command as a child process ------------------------
def kagami_cmd(*args: str) -> list[str]:
    return [sys.executable, "-m", "kagami.cli.main", *args]


class KagamiProcess:
    """A `kagami ...` child process (own process group) whose output goes to an unlinked temporary
    file: a long run never blocks on a full pipe, and ``output()`` reads what it printed so far (a
    test that times out shows it)."""

    def __init__(self, *args: str, env: dict | None = None):
        self.args = args
        fd, path = tempfile.mkstemp(prefix="kagami-test-", suffix=".log")   # the child writes to fd
        self._reader = open(path, errors="replace")
        os.unlink(path)
        self.started = time.monotonic()
        try:
            self.proc = subprocess.Popen(kagami_cmd(*args), stdout=fd, stderr=subprocess.STDOUT,
                                         env={**os.environ, **(env or {})}, start_new_session=True)
        finally:
            os.close(fd)

    def output(self) -> str:
        """Everything the process printed so far (stdout and stderr)."""
        self._reader.seek(0)
        return self._reader.read()

    def wait(self, timeout: float) -> tuple[int, str]:
        """(exit code, output); raises AssertionError (after killing it) if it runs past ``timeout``."""
        try:
            self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.kill()
            raise AssertionError(f"kagami {' '.join(self.args)} did not finish in {timeout} s:\n{self.output()}")
        return self.proc.returncode, self.output()

    def kill(self) -> None:
        """SIGTERM (so `kagami up` stops its children and frees their ports), SIGKILL after 8 s."""
        stop_process_group(self.proc, grace_s=8.0)


def stop_process_group(proc: subprocess.Popen, grace_s: float) -> None:
    """Stop a child started with ``start_new_session=True`` and everything it started: SIGTERM to its
    process group, SIGKILL after ``grace_s`` seconds if it is still there."""
    if proc.poll() is not None:
        return
    try:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=grace_s)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=5)
    except ProcessLookupError:
        pass


def run_kagami(*args: str, timeout: float = 60, env: dict | None = None) -> tuple[int, str]:
    """Run `kagami ...` to completion: (exit code, output)."""
    return KagamiProcess(*args, env=env).wait(timeout)


def wait_for(predicate, timeout: float, interval: float = 0.05, what: str = "condition"):
    """Poll ``predicate`` until it returns something true (returned), or fail after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(interval)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


# --- a private copy of the graph: a test's pipeline never meets another run's -----------------
EPHEMERAL_PORTS_FROM = 32768   # Linux's default ip_local_port_range starts here: outgoing connections' ports


def _bindable(port: int) -> bool:
    with socket.socket() as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def private_pipeline(folder: Path, replicas: int = 4) -> Path:
    """Write ``folder/pipeline.yaml``: config/pipeline.yaml with every port moved by one offset under
    which none of them (nor those of ``replicas`` per-camera replicas, ``port + 100*k``) is bound now,
    and the camera file's path made absolute.

    Offsets are multiples of 1000 from 5000, tried from one picked by the pid, and keep every port
    under the kernel's ephemeral range: there a port free now can be any outgoing connection's local
    port a moment later (a test once failed on ``Address already in use`` for that reason)."""
    doc = yaml.safe_load((config_dir() / "pipeline.yaml").read_text())
    cameras = Path(doc.get("cameras", "cameras/studio.yaml"))
    if not cameras.is_absolute():
        cameras = next((base / cameras for base in (config_dir(), config_dir().parent) if (base / cameras).exists()),
                       cameras)
    doc["cameras"] = str(cameras)
    base = [int(s["status_port"]) for s in doc["services"].values()]
    base += [int(o["port"]) + REPLICA_PORT_STRIDE * k for s in doc["services"].values()
             for o in (s.get("outputs") or {}).values() for k in range(replicas)]
    offsets = list(range(5000, EPHEMERAL_PORTS_FROM - max(base), 1000))
    start = os.getpid() % len(offsets)
    for offset in offsets[start:] + offsets[:start]:
        if all(_bindable(port + offset) for port in base):
            break
    else:
        raise RuntimeError(f"no block of free ports under {EPHEMERAL_PORTS_FROM} for a private pipeline "
                           f"(tried offsets {offsets[0]}-{offsets[-1]}): stop other pipelines on this machine")
    shift_ports(doc, offset)
    path = Path(folder) / "pipeline.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path
