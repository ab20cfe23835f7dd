"""``kagami bench affordance``: each scene performed end to end, with the issue's figures.

For every scene: ``kagami up --scenario NAME --rate max`` runs the whole pipeline (studio ->
tracker -> triangulator -> affordance engine -> pose synthesiser; not the renderer) on one pass of
the scene's script, on a private copy of the graph with its ports moved (``--port-offset``) so it
does not meet another pipeline on this machine, while ``kagami tap`` records events, scene,
skeleton, truth and effectors.  Printed per scene: the event sequence and the figures of
:mod:`.figures` (tea fill and homes, door hand-to-arc and angle range, handshake gap, turntable
angle error), and the events the other scenes' engines fire on this scene's effectors (the goal:
none).  ``--json`` prints one JSON object per scene instead; ``--plot F.png`` draws each scene's
values and events over its script.
"""
from __future__ import annotations

import argparse
import json
import logging
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

from kagami.runtime.config import shift_ports
from kagami.runtime.paths import config_dir
from kagami.runtime.testing import KagamiProcess, kagami_cmd

from .figures import SCENES, analyse, cross_events

log = logging.getLogger(__name__)

TOPICS = ("events", "scene", "skeleton", "truth", "effectors")


def private_pipeline(folder: Path, offset: int) -> Path:
    """A copy of config/pipeline.yaml with every port moved by ``offset``; its path."""
    doc = yaml.safe_load((config_dir() / "pipeline.yaml").read_text())
    doc["cameras"] = str((config_dir() / "cameras" / "studio.yaml").resolve())
    shift_ports(doc, offset)
    path = folder / "pipeline.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def tapped_run(name: str, topics: tuple, offset: int, timeout_s: float, folder: Path | None,
               up_args: tuple, tap_timeout_s: float = 90.0) -> list[dict]:
    """``kagami up --scenario name --rate max`` on a private copy of the graph (ports moved by
    ``offset``) until the studio's script ends, with ``kagami tap topics --json`` listening from
    before the start; the tapped rows (tap's JSON objects), in arrival order.

    Raises:
        RuntimeError with the tail of ``up``'s output when the script did not run to its end.
    """
    folder = Path(folder or tempfile.mkdtemp(prefix=f"kagami-{name}-"))
    pipeline = private_pipeline(folder, offset)
    out = folder / f"{name}.jsonl"
    with open(out, "w") as sink:
        tap_proc = subprocess.Popen(kagami_cmd("tap", *topics, "--json", "--pipeline", str(pipeline),
                                               "--timeout", str(int(tap_timeout_s))),
                                    stdout=sink, stderr=subprocess.DEVNULL, start_new_session=True)
        try:
            time.sleep(1.5)            # the tap connects first, so it misses nothing
            up = KagamiProcess("up", "--pipeline", str(pipeline), "--scenario", name, "--rate", "max",
                               "--set", "capture.loop=false", "--no-table", "--duration", str(int(timeout_s)),
                               *up_args)
            code, text = up.wait(timeout_s + 30)
            if code != 0 or "capture reached the end of its source" not in text:
                raise RuntimeError(f"kagami up --scenario {name} did not finish its script (exit {code}):\n"
                                   + text[-3000:])
            time.sleep(1.0)
        finally:
            tap_proc.terminate()
            tap_proc.wait(10)
    return [json.loads(line) for line in out.read_text().splitlines() if line.startswith("{")]


def run_scene(scene: str, offset: int = 1300, timeout_s: float = 240.0, folder: Path | None = None) -> list[dict]:
    """One pass of ``scene`` through the whole pipeline: the tapped rows (``{topic, seq, body}``)."""
    rows = tapped_run(scene, TOPICS, offset, timeout_s, folder, ("--without", "renderer"))
    return [{"topic": r["topic"], "seq": r["seq"], "body": r["body"]} for r in rows]


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="kagami bench affordance", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenario", default="all", help="tea, door, handshake, turntable or all")
    p.add_argument("--port-offset", type=int, default=1300, help="move the private graph's ports by this")
    p.add_argument("--json", action="store_true", help="one JSON object per scene")
    p.add_argument("--plot", help="draw each scene's values and events over its script into this PNG")
    args = p.parse_args(argv)
    runs = {}
    scenes = SCENES if args.scenario == "all" else tuple(args.scenario.split(","))
    for scene in scenes:
        t0 = time.perf_counter()
        rows = runs[scene] = run_scene(scene, args.port_offset)
        fig = analyse(scene, rows)
        fig["cross_events"] = cross_events(scene, rows)
        fig["wall_s"] = round(time.perf_counter() - t0, 1)
        if args.json:
            print(json.dumps(fig))
            continue
        print(f"== {scene}: {fig.pop('ticks')} ticks through the pipeline in {fig.pop('wall_s')} s")
        print("   events: " + ", ".join(fig.pop("events")))
        cross = fig.pop("cross_events")
        for key, value in fig.items():
            if key != "scene":
                print(f"   {key}: {value}")
        print("   other scenes' engines on this script: " +
              "; ".join(f"{k}: {len(v)} events{' ' + str(v) if v else ''}" for k, v in cross.items()))
        sys.stdout.flush()
    if args.plot:
        from .plots import plot_scenes
        print(f"picture: {plot_scenes(runs, args.plot)}")
    return 0


if __name__ == "__main__":
    logging.basicConfig(level=os.environ.get("KAGAMI_LOG", "WARNING"))
    sys.exit(main(sys.argv[1:]))
