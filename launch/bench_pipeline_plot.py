"""The picture of ``kagami bench pipeline``: left, the capture → skeleton latency histogram of every
configuration; right, where the time goes: per configuration, each stage's median wait (transport
and queue, light) and work (receive → send, dark), stacked in pipeline order.  Drawn with OpenCV."""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from kagami.runtime.errors import KagamiError

BG, INK, GRID = (255, 255, 255), (40, 40, 40), (220, 220, 220)
LINE_COLOURS = [(200, 90, 30), (40, 40, 220), (40, 160, 40), (160, 40, 160), (30, 160, 200), (120, 120, 120)]
STAGE_COLOURS = {"blob-tracker": (60, 120, 230), "triangulator": (70, 170, 70), "affordance-engine": (180, 110, 40),
                 "pose-synthesiser": (170, 60, 170)}   # the skeleton's trace ends at the pose synthesiser
FONT = cv2.FONT_HERSHEY_SIMPLEX


def _text(img, s, xy, scale=0.42, colour=INK):
    cv2.putText(img, s, (int(xy[0]), int(xy[1])), FONT, scale, colour, 1, cv2.LINE_AA)


def _histograms(img, results, x0, y0, w, h) -> None:
    top = max(max(r.pct(99) for r in results) * 1.15, 10.0)
    bins = np.linspace(0.0, top, 41)
    hists = [np.histogram(np.clip(r.latency_ms, 0, top), bins)[0] / max(1, len(r.latency_ms)) for r in results]
    peak = max(max(hh.max() for hh in hists), 1e-6)
    cv2.rectangle(img, (x0, y0), (x0 + w, y0 + h), GRID, 1)
    for k in range(6):
        x = x0 + int(w * k / 5)
        cv2.line(img, (x, y0), (x, y0 + h), GRID, 1)
        _text(img, f"{top * k / 5:.0f}", (x - 8, y0 + h + 16))
    _text(img, "capture -> skeleton latency (ms); share of skeletons per bin", (x0, y0 - 10), 0.48)
    for i, (r, hh) in enumerate(zip(results, hists)):
        colour = LINE_COLOURS[i % len(LINE_COLOURS)]
        centres = (bins[:-1] + bins[1:]) / 2
        pts = np.stack([x0 + centres / top * w, y0 + h - hh / peak * (h - 10)], 1).astype(np.int32)
        cv2.polylines(img, [pts], False, colour, 2, cv2.LINE_AA)
        _text(img, f"{r.config}: p50 {r.pct(50):.0f}, p99 {r.pct(99):.0f} ms", (x0 + w - 230, y0 + 18 + 17 * i),
              0.42, colour)


def _costs(img, results, x0, y0, w, h) -> None:
    rows = [(r.config, [(s, float(np.median(v["wait_ms"])), float(np.median(v["work_ms"])))
                        for s, v in r.hops.items()]) for r in results]
    top = max(max(sum(a + b for _, a, b in hops) for _, hops in rows) * 1.1, 5.0)
    _text(img, "median ms per stage: wait (light) + work (dark)", (x0, y0 - 10), 0.48)
    bar = min(34, (h - 40) // max(1, len(rows)))
    for i, (name, hops) in enumerate(rows):
        y = y0 + 10 + i * (bar + 8)
        _text(img, name, (x0, y + bar * 0.7))
        x = x0 + 70.0
        for stage, wait, work in hops:
            dark = STAGE_COLOURS.get(stage, (120, 120, 120))
            light = tuple(int(c + (255 - c) * 0.6) for c in dark)
            for ms, colour in ((wait, light), (work, dark)):
                x1 = x + ms / top * (w - 80)
                cv2.rectangle(img, (int(x), y), (max(int(x) + 1, int(x1)), y + bar), colour, -1)
                x = x1
    ly = y0 + h - 6
    lx = x0
    for stage, colour in STAGE_COLOURS.items():
        cv2.rectangle(img, (lx, ly - 10), (lx + 12, ly), colour, -1)
        _text(img, stage, (lx + 16, ly), 0.38)
        lx += 24 + 7 * len(stage)
    _text(img, f"0 .. {top:.0f} ms", (x0 + w - 90, y0 - 10 + 0), 0.38)


def plot(results: list, path: Path, width: int = 1100, height: int = 430) -> Path:
    """Write the picture to ``path`` (PNG) and return it."""
    img = np.full((height, width, 3), BG, np.uint8)
    _histograms(img, results, 40, 40, width // 2 - 70, height - 90)
    _costs(img, results, width // 2 + 10, 40, width // 2 - 30, height - 60)
    _text(img, "kagami bench pipeline", (40, height - 12), 0.42, (120, 120, 120))
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), img, [cv2.IMWRITE_PNG_COMPRESSION, 9]):
        raise KagamiError(f"could not write {path}; give a .png path in a writable folder")
    return path
