"""``kagami record``, ``kagami replay`` and ``kagami export`` (each parses its own arguments).

    kagami record -o run.mcap [--topics frames,effectors,skeleton]   until Ctrl-C / SIGTERM
    kagami record --recover run.mcap                                 index a cut-short file
    kagami replay run.mcap [--topics effectors] [--rate 1|max] [--loop]
    kagami export run.mcap --format csv|jsonl|bvh|foxglove -o OUT
"""
from __future__ import annotations

import argparse
import json
import logging
import os
import signal

from kagami.runtime.errors import KagamiError
from kagami.runtime.logs import setup_logging

log = logging.getLogger("kagami.record")


def _topics(text: str | None) -> list[str] | None:
    return [t.strip() for t in text.split(",") if t.strip()] if text else None


def record_main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="kagami record", description="Record the running pipeline's "
                                "streams into an MCAP file until Ctrl-C or SIGTERM (docs/recording.md).")
    p.add_argument("-o", "--output", help="the MCAP file to write")
    p.add_argument("--topics", help="comma-separated topics or families (default: every family)")
    p.add_argument("--compression", default="zstd", choices=["zstd", "lz4", "none"])
    p.add_argument("--max-mb", type=float, help="behave as a disk of this many MB (to try a full disk)")
    p.add_argument("--duration", type=float, help="stop after this many seconds")
    p.add_argument("--recover", metavar="FILE", help="rewrite a cut-short recording with its index and summary")
    p.add_argument("--pipeline", help="pipeline.yaml (default: config/pipeline.yaml)")
    p.add_argument("--cameras", help="cameras.yaml of the rig (stored in the recording)")
    p.add_argument("--log-level", default=os.environ.get("KAGAMI_LOG", "INFO"))
    args = p.parse_args(argv)
    setup_logging(args.log_level)
    from .reader import Recording, recover

    try:
        if args.recover:
            path, n = recover(args.recover)
            print("\n".join(Recording(path).summary_lines()))
            print(f"recovered {n} messages into {path}")
            return 0
        if not args.output:
            p.error("give -o FILE.mcap (or --recover FILE)")
        from kagami.runtime.config import Graph

        graph = Graph.load(args.pipeline)
        options = {"output": os.path.abspath(args.output), "topics": _topics(args.topics),
                   "compression": args.compression, "max_mb": args.max_mb}
        from .recorder import topic_filter

        topic_filter(options["topics"], graph.families)  # an unknown topic fails here, before anything runs
    except KagamiError as exc:
        log.error("%s", exc)
        return 2
    running = [s for s in graph.services if not graph.service(s).observer] + ["recorder"]
    svc = ["recorder", "--options", json.dumps(options), "--running", ",".join(running),
           "--log-level", args.log_level]
    svc += ["--pipeline", args.pipeline] if args.pipeline else []
    svc += ["--cameras", args.cameras] if args.cameras else []
    if args.duration:
        signal.signal(signal.SIGALRM, lambda *_: os.kill(os.getpid(), signal.SIGTERM))
        signal.setitimer(signal.ITIMER_REAL, args.duration)
    from kagami.runtime.service_main import STOPPED_EXIT, main as service_main

    code = service_main(svc)
    if code not in (0, STOPPED_EXIT):
        return code
    try:
        print("\n".join(Recording(options["output"]).summary_lines()))
    except KagamiError as exc:
        log.error("%s", exc)
        return 2
    return 0


def replay_main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="kagami replay", description="Publish a recording in place of "
                                "the stages that recorded it, with its seqs, stamps and pacing.")
    p.add_argument("file", help="a recording (.mcap)")
    p.add_argument("--topics", help="comma-separated topics or families (default: all recorded)")
    p.add_argument("--rate", default="1", help="R times the recorded pace, or 'max' (as fast as the pipeline takes it)")
    p.add_argument("--loop", action="store_true", help="start again at the end (paced rates only)")
    p.add_argument("--wait", type=float, default=1.5, help="seconds to listen for running stages first")
    p.add_argument("--pipeline", help="pipeline.yaml (default: config/pipeline.yaml)")
    p.add_argument("--log-level", default=os.environ.get("KAGAMI_LOG", "INFO"))
    args = p.parse_args(argv)
    setup_logging(args.log_level)
    from kagami.runtime.config import Graph
    from kagami.runtime.node import Node
    from kagami.runtime.pacing import parse_rate

    from .reader import Recording
    from .replay import REPLAY_HWM, alive_services, play, plan

    node = None
    try:
        rate = parse_rate(args.rate) or 1.0
        rec = Recording(args.file)
        graph = Graph.load(args.pipeline)
        cameras = _recorded_cameras(rec) or []
        running = alive_services(graph, cameras, args.wait)
        the_plan = plan(graph, rec, _topics(args.topics), cameras, running)
        log.info("replaying %s (%s) in place of %s; following %s", rec.path, ", ".join(the_plan.topics),
                 ", ".join(the_plan.replaced), ", ".join(the_plan.sinks) or "nothing (no stage downstream runs)")
        node = Node("replay", "replay", {f: (e, REPLAY_HWM) for f, e in the_plan.outputs.items()}, {},
                    the_plan.status_endpoint, graph.heartbeat_s,
                    resolve=lambda family: graph.connect_endpoints(family, cameras))
        sent = play(node, rec, the_plan, rate, args.loop)
        node.close("finished" if node.running else "stopped")
    except KagamiError as exc:
        log.error("%s", exc)
        if node is not None:
            node.close("failed")
        return 2
    print(f"replayed {sum(sent.values())} messages from {rec.path}:")
    for topic, n in sorted(sent.items()):
        print(f"  {topic:<24} {n:>8}")
    return 0


def _recorded_cameras(rec) -> list[str] | None:
    import yaml

    text = rec.metadata().get("kagami.cameras", {}).get("cameras.yaml")
    if not text:
        return None
    try:
        doc = yaml.safe_load(text)
        return list(doc.get("cameras", {}))
    except (yaml.YAMLError, AttributeError):
        return None


def export_main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="kagami export", description="Convert a recording: csv/jsonl "
                                "(effectors, skeleton), bvh (the avatar), foxglove (an MCAP the Foxglove app shows).")
    p.add_argument("file", help="a recording (.mcap)")
    p.add_argument("--format", required=True, choices=["csv", "jsonl", "bvh", "foxglove", "sheet"])
    p.add_argument("-o", "--output", required=True, help="the file to write")
    p.add_argument("--topics", help="csv/jsonl: topics or families (default: effectors,skeleton)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--log-level", default=os.environ.get("KAGAMI_LOG", "INFO"))
    args = p.parse_args(argv)
    setup_logging(args.log_level)
    from .export import export

    try:
        lines = export(args.file, args.format, args.output, _topics(args.topics),
                       progress=not args.no_progress)
    except KagamiError as exc:
        log.error("%s", exc)
        return 2
    print("\n".join(lines))
    return 0
