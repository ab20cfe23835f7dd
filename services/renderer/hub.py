"""What the live view shows, shared between the bus loop (writer) and the web server (reader).

Latest wins per stream: :meth:`LiveHub.put_image` replaces a stream's picture, so a browser that
is slow only ever gets the newest one.  Camera pictures are drawn and JPEG-encoded lazily, the
first time a browser asks for that version (at most at the browser's pace), not per frame.
Thread-safe; a waker registered by the server is called (from the writer's thread) on every change.
"""
from __future__ import annotations

import collections
import threading
import time
from typing import Callable

import numpy as np


class LiveHub:
    """Streams (``room``, ``camera/<name>``) of JPEG pictures with metadata, plus a status document."""

    def __init__(self, latency_window: int = 600):
        self._lock = threading.Lock()
        self._streams: dict[str, dict] = {}
        self._status: dict = {"services": [], "events": [], "missing": []}
        self._status_version = 0
        self._waker: Callable[[], None] | None = None
        self._latency = collections.defaultdict(lambda: collections.deque(maxlen=latency_window))
        self._at_send = collections.defaultdict(lambda: collections.deque(maxlen=latency_window))
        self._at_ready = collections.defaultdict(lambda: collections.deque(maxlen=latency_window))
        self.clients = 0

    # --- writer side (the bus loop) ---------------------------------------------------------
    def set_waker(self, waker: Callable[[], None] | None) -> None:
        self._waker = waker

    def _wake(self) -> None:
        if self._waker is not None:
            self._waker()

    def put_image(self, name: str, jpeg: bytes | None = None, meta: dict | None = None,
                  make: Callable[[], bytes] | None = None) -> None:
        """New picture on stream ``name``: JPEG bytes, or ``make()`` producing them when first asked."""
        stamp = (meta or {}).get("stamp_ns")
        with self._lock:
            if isinstance(stamp, int):
                self._at_ready[name].append((time.time_ns() - stamp) * 1e-6)
            old = self._streams.get(name)
            self._streams[name] = {"version": (old["version"] + 1) if old else 1, "jpeg": jpeg, "make": make,
                                   "meta": dict(meta or {}), "at": time.monotonic()}
        self._wake()

    def put_status(self, doc: dict) -> None:
        with self._lock:
            self._status = doc
            self._status_version += 1
        self._wake()

    # --- reader side (the web server) -------------------------------------------------------
    def versions(self) -> dict[str, int]:
        with self._lock:
            return {name: s["version"] for name, s in self._streams.items()}

    def image(self, name: str) -> tuple[int, bytes, dict] | None:
        """(version, JPEG bytes, metadata) of a stream's newest picture (encoding it if needed)."""
        with self._lock:
            s = self._streams.get(name)
            if s is None:
                return None
            version, jpeg, make, meta = s["version"], s["jpeg"], s["make"], s["meta"]
        if jpeg is None and make is not None:
            jpeg = make()  # outside the lock: the writer never waits for an encoder
            with self._lock:
                if self._streams.get(name, {}).get("version") == version:
                    self._streams[name]["jpeg"] = jpeg
        return version, jpeg, meta

    def status(self) -> tuple[int, dict]:
        with self._lock:
            return self._status_version, self._status

    # --- latency the browsers report --------------------------------------------------------
    def add_latency(self, stream: str, samples_ms) -> None:
        """Browser receive time minus capture ``stamp_ns`` (milliseconds) of pictures it got."""
        good = [float(s) for s in samples_ms if isinstance(s, (int, float)) and np.isfinite(s)][:1000]
        with self._lock:
            self._latency[stream].extend(good)

    def add_sent(self, stream: str, age_ms: float) -> None:
        """A picture handed to a browser's socket ``age_ms`` after its capture (the server's share)."""
        with self._lock:
            self._at_send[stream].append(float(age_ms))

    def latency(self) -> dict[str, dict]:
        """``{stream: {n, p50_ms, p90_ms[, at_ready_p50_ms, at_send_p50_ms]}}`` over the recent samples:
        capture to the browser's receipt, capture to the picture being ready in the hub (rendered,
        or a camera frame with its blobs), and capture to the server sending it."""
        with self._lock:
            samples = {k: np.asarray(v, dtype=np.float64) for k, v in self._latency.items() if v}
            shares = {key: {k: float(np.percentile(np.asarray(v, dtype=np.float64), 50)) for k, v in d.items() if v}
                      for key, d in (("at_ready_p50_ms", self._at_ready), ("at_send_p50_ms", self._at_send))}
        out = {k: {"n": int(a.size), "p50_ms": round(float(np.percentile(a, 50)), 2),
                   "p90_ms": round(float(np.percentile(a, 90)), 2)} for k, a in samples.items()}
        for k, v in out.items():
            for key, p50 in shares.items():
                if k in p50:
                    v[key] = round(p50[k], 2)
        return out
