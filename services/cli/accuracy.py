"""``kagami accuracy``: the live pipeline's error against the synthetic studio's ``truth``.

Listens to ``truth``, ``effectors`` and ``skeleton`` on the bus, joins them by ``seq`` and prints,
every few seconds and at the end, the 3D error of the triangulated face and hands (RMS, median,
p95, cm, and how often each was present) and of the synthesised shoulders and elbows (median,
p90, cm).  Works on any source that publishes truth: the studio, or a video folder exported with
``kagami studio export`` (its truth.jsonl is replayed).
"""
from __future__ import annotations

import json
import time

import numpy as np

from kagami.runtime.bus import Subscriber
from kagami.runtime.config import Graph
from kagami.runtime.messages import decode
from kagami.runtime.body import EFFECTORS

POINTS = EFFECTORS
JOINTS = ("left_shoulder", "right_shoulder", "left_elbow", "right_elbow")


class AccuracyMeter:
    """Errors of effectors and skeletons against truth, joined by seq (metres in, cm out)."""

    def __init__(self, keep: int = 600):
        self.truth: dict[int, dict] = {}
        self.keep = keep
        self.point_err = {p: [] for p in POINTS}
        self.point_seen = {p: 0 for p in POINTS}
        self.point_visible = {p: 0 for p in POINTS}
        self.joint_err = {j: [] for j in JOINTS}
        self.pending: dict[int, list] = {}

    def add(self, topic: str, seq: int, body: dict) -> None:
        if topic == "truth":
            self.truth[seq] = body
            for old in [s for s in self.truth if s < seq - self.keep]:
                del self.truth[old]
            for old in [s for s in self.pending if s < seq - self.keep]:
                del self.pending[old]  # their truth never came
            for t, b in self.pending.pop(seq, []):
                self.add(t, seq, b)
            return
        truth = self.truth.get(seq)
        if truth is None:
            self.pending.setdefault(seq, []).append((topic, body))
            return
        if topic == "effectors":
            for p in POINTS:
                visible = sum(1 for cam in truth.get("visible", {}).values() if cam.get(p))
                if visible < 2:
                    continue  # seen by fewer than two cameras: missing is the right answer
                self.point_visible[p] += 1
                got = (body.get("points") or {}).get(p)
                if got and got.get("position") is not None:
                    self.point_seen[p] += 1
                    self.point_err[p].append(float(np.linalg.norm(np.subtract(got["position"], truth["points"][p]))))
        elif topic == "skeleton":
            for j in JOINTS:
                if j in body.get("joints", {}) and j in truth.get("joints", {}):
                    self.joint_err[j].append(float(np.linalg.norm(np.subtract(body["joints"][j], truth["joints"][j]))))

    def summary(self) -> dict:
        out = {"points": {}, "joints": {}}
        for p in POINTS:
            e = np.asarray(self.point_err[p]) * 100
            out["points"][p] = {
                "n": int(e.size),
                "present": self.point_seen[p] / self.point_visible[p] if self.point_visible[p] else None,
                "rms_cm": float(np.sqrt(np.mean(e ** 2))) if e.size else None,
                "median_cm": float(np.median(e)) if e.size else None,
                "p95_cm": float(np.percentile(e, 95)) if e.size else None}
        for j in JOINTS:
            e = np.asarray(self.joint_err[j]) * 100
            out["joints"][j] = {"n": int(e.size), "median_cm": float(np.median(e)) if e.size else None,
                                "p90_cm": float(np.percentile(e, 90)) if e.size else None}
        return out


def format_summary(s: dict) -> str:
    def f(v):
        return "-" if v is None else f"{v:.2f}"

    lines = [f"{'point':<11} {'n':>5} {'present':>8} {'RMS cm':>7} {'median':>7} {'p95':>7}"]
    for p, r in s["points"].items():
        present = "-" if r["present"] is None else f"{r['present'] * 100:.1f}%"
        lines.append(f"{p:<11} {r['n']:>5} {present:>8} {f(r['rms_cm']):>7} {f(r['median_cm']):>7} "
                     f"{f(r['p95_cm']):>7}")
    lines.append(f"{'joint':<15} {'n':>5} {'median cm':>10} {'p90 cm':>7}")
    for j, r in s["joints"].items():
        lines.append(f"{j:<15} {r['n']:>5} {f(r['median_cm']):>10} {f(r['p90_cm']):>7}")
    return "\n".join(lines)


def cmd_accuracy(args) -> int:
    graph = Graph.load(args.pipeline)
    families = ["truth", "effectors", "skeleton"]
    endpoints = [e for f in families for e in graph.connect_endpoints(f, [])]
    sub = Subscriber(endpoints, families, hwm=10000)
    meter = AccuracyMeter()
    t0 = last = time.monotonic()
    got_any = False
    try:
        while time.monotonic() - t0 < args.duration:
            if not sub.wait(0.1):
                continue
            while (frames := sub.recv_frames_nowait()) is not None:
                try:
                    msg = decode(frames)
                except Exception:  # noqa: BLE001 - bad input is skipped, never fatal
                    continue
                if msg.topic in families:
                    got_any = True
                    meter.add(msg.topic, msg.seq, msg.body)
            if not args.json and time.monotonic() - last >= args.every:
                last = time.monotonic()
                print(f"--- {last - t0:.0f} s\n{format_summary(meter.summary())}", flush=True)
    finally:
        sub.close()
    if not got_any:
        print("kagami accuracy: nothing heard on truth/effectors/skeleton; is `kagami up` running on a "
              "source with truth (the synthetic studio or an exported video folder)?")
        return 1
    summary = meter.summary()
    print(json.dumps(summary) if args.json else f"=== after {args.duration:g} s\n{format_summary(summary)}")
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser("accuracy", help="the live pipeline's 3D error against the studio's truth")
    p.add_argument("--duration", type=float, default=20.0, help="listen this long (s)")
    p.add_argument("--every", type=float, default=5.0, help="print a running summary this often (s)")
    p.add_argument("--json", action="store_true", help="print only the final summary, as JSON")
    p.add_argument("--pipeline", help="pipeline.yaml (default: config/pipeline.yaml)")
    p.set_defaults(func=cmd_accuracy)
