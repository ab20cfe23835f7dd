"""The ``kagami`` command (docs/design.md §6).

    kagami up                      the whole pipeline on the synthetic studio
    kagami up --source video:DIR   ... replaying a video folder in place of the cameras
    kagami tap frames/cam0 --hz    look at a stream
    kagami status | graph          every service's health | the graph and its endpoints
    kagami accuracy                the live pipeline's error against the studio's truth
    kagami bench bus|studio|tracker|triangulator|pose
    kagami calibrate cameras|skin  kagami studio export
    kagami record -o F.mcap        record every stream (kagami up --record F.mcap does it too)
    kagami replay F.mcap           republish a recording;  kagami export F.mcap --format csv|jsonl|bvh|foxglove
    kagami snapshot -o view.png    the renderer's current picture (the live view: http://127.0.0.1:8080/)
"""
from __future__ import annotations

import argparse
import importlib
import logging
import sys
from pathlib import Path

from kagami.runtime.errors import KagamiError
from kagami.runtime.logs import setup_logging
from kagami.runtime.options import parse_assignments

log = logging.getLogger("kagami")

# verb -> name -> "module:function" taking argv (the tool parses its own arguments)
TOOLS = {
    "bench": {
        "bus": "kagami.runtime.bench:main",
        "studio": "kagami.studio.bench:main",
        "tracker": "kagami.blob_tracker.bench:main",
        "triangulator": "kagami.triangulator.bench:main",
        "pose": "kagami.pose_synthesiser.bench:main",
        "record": "kagami.recorder.bench:main",
        "affordance": "kagami.affordance_engine.bench:main",
        "tour": "kagami.affordance_engine.tour_bench:main",
        "render": "kagami.renderer.bench:main",
        "pipeline": "kagami.launch.bench_pipeline:main",
    },
    "calibrate": {
        "cameras": "kagami.calibration.cli:main",
        "skin": "kagami.blob_tracker.calibrate_skin:main",
    },
    "studio": {
        "export": "kagami.studio.export:main",
    },
}

# verbs handled whole by another module's main(argv) (they parse their own arguments)
DIRECT = {
    "record": "kagami.recorder.cli:record_main",
    "replay": "kagami.recorder.cli:replay_main",
    "export": "kagami.recorder.cli:export_main",
    "snapshot": "kagami.renderer.snapshot:main",
}

# `kagami up` flags that set an option of the capture service
CAPTURE_FLAGS = ("source", "scenario", "rate", "loop", "seed", "motion", "place", "enter")


def _call_tool(verb: str, name: str, argv: list[str]) -> int:
    target = TOOLS[verb].get(name)
    if target is None:
        raise KagamiError(f"kagami {verb}: unknown {verb} {name!r}; choose from {', '.join(TOOLS[verb])}")
    module_name, func = target.split(":")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        raise KagamiError(f"kagami {verb} {name}: {module_name} is not built in this installation ({exc})") from exc
    return int(getattr(module, func)(argv) or 0)


def _parse_set(items: list[str], services: list[str]) -> dict[str, dict]:
    """``--set service.key=value`` (value read as YAML) -> {service: {key: value}}."""
    out = parse_assignments(items, "--set", scoped=True)
    for service in out:
        if service not in services:
            raise KagamiError(f"--set {service}.…: no service {service!r}; services: {', '.join(services)}")
    return out


def _selected_services(graph, only: str | None, without: str | None, record: bool = False) -> list[str]:
    names = [n for n in graph.services if record or not graph.service(n).observer
             or n in (only or "").split(",")]  # observers (the recorder) run only when asked
    for flag, value in (("--only", only), ("--without", without)):
        for n in (value or "").split(","):
            if n and n not in names:
                raise KagamiError(f"{flag}: no service {n!r}; services: {', '.join(names)}")
    if only:
        names = [n for n in names if n in only.split(",") or (record and graph.service(n).observer)]
    if without:
        names = [n for n in names if n not in without.split(",")]
    built = [n for n in names if graph.service(n).built]
    for n in names:
        if n not in built:
            log.warning("%s is not built yet (%s is missing): skipped", n, graph.service(n).module)
    if not built:
        raise KagamiError("nothing to run: every selected service is missing")
    return built


def cmd_up(args) -> int:
    from kagami.launch.supervisor import Supervisor
    from kagami.runtime.config import Graph

    graph = Graph.load(args.pipeline)
    overrides = _parse_set(args.set or [], list(graph.services))
    for flag in CAPTURE_FLAGS:
        value = getattr(args, flag)
        if value is not None and value is not False:  # --seed 0 is a seed
            if flag == "motion":                      # a path of the user's, from here
                value = str(Path(value).resolve()) if ":" not in value else ":".join(
                    str(Path(p).resolve()) for p in value.split(":", 1))
            overrides.setdefault("capture", {})["enter_s" if flag == "enter" else flag] = value
    if args.scenario and "affordance-engine" in graph.services:  # the engine loads the same scene
        overrides.setdefault("affordance-engine", {}).setdefault("scene", args.scenario)
    if args.rate == "max" and "affordance-engine" in graph.services:  # its dwell times: script time
        overrides.setdefault("affordance-engine", {}).setdefault("clock", "seq")
    source = overrides.get("capture", {}).get("source")
    for kind in ("video:", "mcap:"):
        if isinstance(source, str) and source.startswith(kind):  # paths are the user's, from here
            overrides["capture"]["source"] = kind + str(Path(source[len(kind):]).resolve())
    if args.record:
        overrides.setdefault("recorder", {})["output"] = str(Path(args.record).resolve())
    if args.video:
        overrides.setdefault("renderer", {})["video"] = str(Path(args.video).resolve())
    if args.rate not in (None, "max"):
        try:
            overrides["capture"]["rate"] = float(args.rate)
        except ValueError:
            raise KagamiError(f"--rate {args.rate!r}: give frames per second (e.g. 15) or 'max'") from None
    cameras = str(Path(args.cameras).resolve()) if args.cameras else None
    source = overrides.get("capture", {}).get("source", "")
    if cameras is None and isinstance(source, str) and source.startswith("video:"):
        cameras = str(Path(source[len("video:"):]) / "cameras.yaml")
    if cameras is None and isinstance(source, str) and source.startswith("mcap:"):
        from kagami.capture.mcap_source import recorded_cameras_file

        cameras = str(recorded_cameras_file(source[len("mcap:"):], graph.root / "out" / "replay"))
    services = _selected_services(graph, args.only, args.without, record=bool(args.record))
    if "affordance-engine" in services:  # a bad scene file stops `up` before anything starts
        from kagami.affordance_engine.scene_file import load_scene_file
        from kagami.affordance_engine.service import Options, scene_name
        from kagami.affordance_engine.switching import start_scene
        load_scene_file(start_scene(overrides.get("affordance-engine", {}).get("scene")
                                    or scene_name(Options(), graph)))
        if str(overrides.get("affordance-engine", {}).get("selector", True)).lower() not in ("false", "0"):
            from kagami.affordance_engine.selector import load_selector
            load_selector()                       # a bad config/selector.yaml, named before anything starts
    table = sys.stdout.isatty() and not args.no_table
    log_dir = Path(args.log_dir) if args.log_dir else None
    if table and log_dir is None:  # the live table owns the terminal: service logs go to files
        log_dir = graph.root / "out" / "logs"
    default_source = graph.services["capture"].options.get("source") if "capture" in graph.services else None
    title = f"kagami up: {', '.join(services)}"
    if source or default_source:
        title += f" on {source or default_source}"
    if overrides.get("capture", {}).get("scenario"):
        title += f" ({overrides['capture']['scenario']})"
    live = _live_view_address(graph, services, overrides)
    if live:
        title += f"  live view: {live}"
        print(f"kagami up: the live view is at {live}", flush=True)
    sup = Supervisor(graph, services, cameras_path=cameras, overrides=overrides, duration_s=args.duration,
                     table=table, log_dir=log_dir, pipeline_path=args.pipeline, title=title)
    return sup.run()


LIVE_VIEW = "live-view"   # the service serving the web page (config/pipeline.yaml)


def _live_view_address(graph, services: list[str], overrides: dict) -> str | None:
    """The live view's address, or None when the live-view service does not run."""
    if LIVE_VIEW not in services or LIVE_VIEW not in graph.services:
        return None
    opts = {**graph.service(LIVE_VIEW).options, **overrides.get(LIVE_VIEW, {})}
    return f"http://{opts.get('web_host', '127.0.0.1')}:{opts.get('web_port', 8080)}/"


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="kagami", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--log-level", default=None, help="DEBUG, INFO (default), WARNING, ERROR")
    sub = p.add_subparsers(dest="verb", required=True, metavar="VERB")

    up = sub.add_parser("up", help="run the pipeline, every service a supervised process")
    up.add_argument("--source", help="synthetic (default) | camera:0,1 | video:DIR | mcap:FILE (a recording)")
    up.add_argument("--record", metavar="FILE.mcap", help="record every stream into this MCAP file (docs/recording.md)")
    up.add_argument("--scenario", help="tea | handshake | door | turntable (synthetic studio), or a tour "
                    "of config/selector.yaml (tour: every scene, switched by gesture)")
    up.add_argument("--motion", metavar="FILE", help="captured motion drives the studio's performer (.bvh, "
                    ".amc beside its .asf, or SKELETON.asf:CLIP.amc)")
    up.add_argument("--place", metavar="X,Y[,YAW]", help="the studio's performer placed there (metres, degrees)")
    up.add_argument("--enter", type=float, metavar="S", help="the studio's performer enters after S seconds")
    up.add_argument("--rate", help="replay rate of a video folder: fps, or 'max'")
    up.add_argument("--loop", action="store_true", help="loop a video folder instead of ending")
    up.add_argument("--seed", type=int, help="seed of the synthetic studio")
    up.add_argument("--cameras", help="cameras.yaml for every stage (default: the source's or pipeline.yaml's)")
    up.add_argument("--duration", type=float, help="stop after this many seconds")
    up.add_argument("--only", help="comma-separated services to run (the rest may be replaced)")
    up.add_argument("--without", help="comma-separated services not to run")
    up.add_argument("--set", action="append", metavar="SERVICE.KEY=VALUE", help="override a service option")
    up.add_argument("--video", metavar="OUT.mp4", help="write the rendered room of the run to this video file")
    up.add_argument("--no-table", action="store_true", help="log status lines instead of a live table")
    up.add_argument("--log-dir", help="write each service's log to DIR/<service>.log")
    up.add_argument("--pipeline", help="pipeline.yaml (default: config/pipeline.yaml)")
    up.set_defaults(func=cmd_up)

    rs = sub.add_parser("run-service", help="run one service in this process (what `up` starts)", add_help=False)
    rs.add_argument("rest", nargs=argparse.REMAINDER)
    rs.set_defaults(func=lambda a: __import__("kagami.runtime.service_main", fromlist=["main"]).main(a.rest))

    for verb, help_text in (("record", "record streams into an MCAP file"), ("replay", "republish a recording"),
                            ("snapshot", "save the renderer's current picture of the room (PNG)"),
                            ("export", "a recording as csv | jsonl | bvh | foxglove")):
        sub.add_parser(verb, help=help_text, add_help=False)  # handled by _dispatch_early

    from . import accuracy, compose, inspect as inspect_cmds, keys

    inspect_cmds.add_parsers(sub)
    accuracy.add_parser(sub)
    compose.add_parser(sub)
    keys.add_parser(sub)

    for verb, names in TOOLS.items():
        tp = sub.add_parser(verb, help=f"{verb}: {' | '.join(names)}", add_help=False)
        tp.add_argument("name", nargs="?", help=" | ".join(names))
        tp.add_argument("rest", nargs=argparse.REMAINDER)
        tp.set_defaults(func=lambda a, verb=verb, names=names: (
            _call_tool(verb, a.name, a.rest) if a.name and a.name not in ("-h", "--help")
            else (print(f"usage: kagami {verb} {{{','.join(names)}}} [--help]"), 0)[1]))
    return p


def _dispatch_early(argv: list[str]) -> int | None:
    """Verbs whose arguments (and --help) belong to another parser: hand them over untouched."""
    if not argv:
        return None
    verb, rest = argv[0], argv[1:]
    if verb == "run-service":
        from kagami.runtime.service_main import main as service_main

        return service_main(rest)
    if verb in DIRECT:
        module_name, func = DIRECT[verb].split(":")
        return int(getattr(importlib.import_module(module_name), func)(rest) or 0)
    if verb in TOOLS:
        setup_logging(None)
        if not rest or rest[0] in ("-h", "--help"):
            print(f"usage: kagami {verb} {{{','.join(TOOLS[verb])}}} [--help]\n")
            for name, target in TOOLS[verb].items():
                print(f"  kagami {verb} {name:<13} ({target.split(':')[0]})")
            return 0
        try:
            return _call_tool(verb, rest[0], rest[1:])
        except KagamiError as exc:
            log.error("%s", exc)
            return 2
    return None


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    early = _dispatch_early(argv)
    if early is not None:
        return early
    parser = build_parser()
    args = parser.parse_args(argv)
    setup_logging(args.log_level)
    try:
        return int(args.func(args) or 0)
    except KagamiError as exc:
        log.error("%s", exc)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
