"""``kagami bench tour``: the studio tours every scene by gesture alone, through the whole pipeline.

``kagami up --scenario tour --rate max`` (studio -> tracker -> triangulator -> affordance engine ->
pose synthesiser -> renderer, real processes on a private copy of the graph with its ports moved)
while ``kagami tap`` records ``events`` and ``view``.  Printed: every scene switch (from, to, hand)
with its latency, split in two —

- *gesture → decision*: from the hands going up (``detail.gesture_start_s``) to the tick the button
  press switched the scene (script seconds: at the studio's 30 fps, wall seconds live);
- *decision → screen*: from that tick's capture (its ``stamp_ns``) to the renderer publishing the
  first ``view`` that drew the new scene (``scene_seq`` at or after the switch; the renderer's send
  time in the view's trace), wall milliseconds through the real processes;

and each scene's own events between the switches.  The baseline beside it: the same pipeline's
capture-to-view latency of every other tick (what any change of the scene costs anyway).

``--replay FILE.jsonl ...`` instead replays tapped ``effectors`` (``kagami tap effectors --json``, or
the files ``kagami bench affordance`` leaves in ``/tmp/kagami-<scene>-*/``) through the selector in
the scene the file is named after and prints how often it opened and switched (the goal: never) and
how close the lower hand came to the summon height.
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


from .bench import tapped_run

TOPICS = ("events", "view")


def run_tour(tour: str = "tour", offset: int = 1700, timeout_s: float = 600.0, folder: Path | None = None,
             extra: tuple = ()) -> list[dict]:
    """One pass of the tour through the whole pipeline: the tapped rows (tap --json)."""
    folder = Path(folder or tempfile.mkdtemp(prefix=f"kagami-{tour}-"))
    return tapped_run(tour, TOPICS, offset, timeout_s, folder,
                      ("--without", "live-view", "--log-dir", str(folder / "logs"), *extra),
                      tap_timeout_s=120.0)


def _sent_ns(row: dict, stage: str) -> int | None:
    """The send time (ns, wall) of ``stage`` in a row's trace (hops ``[stage, recv_ns, send_ns]``)."""
    for hop in row.get("trace") or []:
        if str(hop[0]).startswith(stage):
            return int(hop[2])
    return None


def analyse(rows: list[dict], fps: float = 30.0) -> dict:
    """Switches with their latencies, each scene's events, the baseline capture-to-view latency."""
    events = sorted((r for r in rows if r["topic"] == "events"), key=lambda r: r["seq"])
    views = sorted((r for r in rows if r["topic"] == "view"), key=lambda r: r["seq"])
    switches, per_scene, current = [], {}, None
    for r in events:
        b = r["body"]
        if b["type"] == "scene_switch":
            d = b["detail"]
            shown = next((v for v in views if v["body"]["scene_seq"] >= r["seq"]), None)
            sent = _sent_ns(shown, "renderer") if shown else None
            switches.append({"from": d["from"], "to": d["to"], "hand": b["hand"], "seq": r["seq"],
                             "gesture_to_decision_s": d["took_s"],
                             "decision_to_screen_ms": None if sent is None else round((sent - r["stamp_ns"]) / 1e6, 1)})
            current = d["to"]
            continue
        scene = b["scene"] if current is None else current
        if not b["type"].startswith("selector") and not (b["type"] == "release"
                                                         and b["detail"].get("reason") == "scene_switch"):
            per_scene.setdefault(scene, []).append(f"{b['type']}({b['object']})")
    base = [(s - v["stamp_ns"]) / 1e6 for v in views if (s := _sent_ns(v, "renderer")) is not None]
    return {"switches": switches, "events": per_scene,
            "selector_opens": sum(r["body"]["type"] == "selector_open" for r in events),
            "views": len(views),
            "capture_to_view_ms_median": round(float(np.median(base)), 1) if base else None,
            "capture_to_view_ms_p95": round(float(np.percentile(base, 95)), 1) if base else None}


def replay_effectors(path: Path, scene: str | None = None) -> dict:
    """Tapped effectors through a SceneSwitcher in ``scene`` (default: the file's stem): opens,
    switches, and the closest the lower hand came to the summon height (metres, negative: short)."""
    from .scene_file import load_scene_file
    from .selector import load_selector
    from .switching import SceneSwitcher

    path = Path(path)
    spec = load_selector()
    scene = scene or path.stem
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.startswith("{")]
    effectors = sorted((r for r in rows if r["topic"] == "effectors"), key=lambda r: r["seq"])
    switcher = SceneSwitcher(load_scene_file(scene), spec)
    opens = switches = 0
    closest = -np.inf
    for r in effectors:
        step = switcher.step(r["body"], r["seq"] / 30.0, r["seq"])
        opens += sum(e["type"] == "selector_open" for e in step.events)
        switches += sum(e["type"] == "scene_switch" for e in step.events)
        pts = r["body"].get("points") or {}
        if all(pts.get(k) for k in ("face", "left_hand", "right_hand")):
            lower = min(pts["left_hand"]["position"][2], pts["right_hand"]["position"][2])
            closest = max(closest, lower - pts["face"]["position"][2] - spec.above_face_m)
    return {"scene": scene, "ticks": len(effectors), "opens": opens, "switches": switches,
            "closest_m": round(float(closest), 3)}


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="kagami bench tour", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--tour", default="tour", help="a tour of config/selector.yaml")
    p.add_argument("--port-offset", type=int, default=1700, help="move the private graph's ports by this")
    p.add_argument("--json", action="store_true", help="print the figures as one JSON object")
    p.add_argument("--timeout", type=float, default=1800.0, help="give up after this many seconds (the tour "
                   "is 4032 ticks; on a busy 2-core machine it takes 10-20 min)")
    p.add_argument("--replay", nargs="+", metavar="FILE.jsonl", help="tapped effectors through the selector "
                   "instead (the scene is the file's name)")
    args = p.parse_args(argv)
    if args.replay:
        for path in args.replay:
            r = replay_effectors(Path(path))
            print(json.dumps(r) if args.json else f"{r['scene']}: {r['ticks']} ticks, selector opened {r['opens']} "
                  f"times, switched {r['switches']} times; the lower hand came {-100 * r['closest_m']:.1f} cm short "
                  "of the summon height at the closest")
        return 0
    t0 = time.perf_counter()
    fig = analyse(run_tour(args.tour, args.port_offset, timeout_s=args.timeout))
    fig["wall_s"] = round(time.perf_counter() - t0, 1)
    if args.json:
        print(json.dumps(fig))
        return 0
    print(f"== {args.tour}: {fig['views']} views in {fig['wall_s']} s, selector opened {fig['selector_opens']} times")
    for s in fig["switches"]:
        total = s["gesture_to_decision_s"] + (s["decision_to_screen_ms"] or 0) / 1e3
        print(f"   {s['from']} -> {s['to']} ({s['hand']}): gesture -> decision {s['gesture_to_decision_s']:.2f} s "
              f"(script), decision -> screen {s['decision_to_screen_ms']} ms (wall); total {total:.2f} s")
    print(f"   baseline, capture -> view of every tick: median {fig['capture_to_view_ms_median']} ms, "
          f"p95 {fig['capture_to_view_ms_p95']} ms")
    for scene, evs in fig["events"].items():
        print(f"   {scene}: {', '.join(evs)}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
