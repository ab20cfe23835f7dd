"""A progress bar for long work (stderr): redrawn in place on a terminal, a line every 10 % otherwise."""
from __future__ import annotations

import sys
import time


class Progress:
    """``Progress(total, "export").update(done)`` ... ``.close()``; ``total`` in any unit (messages)."""

    def __init__(self, total: int, label: str, stream=None, width: int = 30):
        self.total = max(1, int(total))
        self.label = label
        self.stream = stream or sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.width = width
        self.t0 = time.monotonic()
        self._last_draw = 0.0
        self._last_decile = -1

    def update(self, done: int) -> None:
        frac = min(1.0, done / self.total)
        now = time.monotonic()
        if self.tty:
            if now - self._last_draw < 0.1 and done < self.total:
                return
            self._last_draw = now
            fill = int(frac * self.width)
            rate = done / max(now - self.t0, 1e-6)
            self.stream.write(f"\r{self.label} [{'#' * fill}{'.' * (self.width - fill)}] {frac * 100:5.1f} % "
                              f"{done}/{self.total} ({rate:.0f}/s)")
        else:
            decile = int(frac * 10)
            if decile == self._last_decile:
                return
            self._last_decile = decile
            self.stream.write(f"{self.label}: {frac * 100:.0f} % ({done}/{self.total})\n")
        self.stream.flush()

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()
