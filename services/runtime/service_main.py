"""Run one service of the graph as this process: ``kagami run-service NAME``.

Exit codes: 0 the service finished (a finite source ran out), 2 a KagamiError (bad config, bad
source: restarting would not help), 143 stopped by SIGTERM/SIGINT (a stop the supervisor did not
ask for is a death, and it restarts the service), 1 anything else (restarted too).
"""
from __future__ import annotations

import argparse
import importlib
import json
import logging
import os
import sys
from pathlib import Path

from .bus import use_security
from .cameras import CameraRig
from .config import Graph
from .context import ServiceContext, resolve_options
from .errors import ConfigError, KagamiError
from .logs import setup_logging
from .node import Node
from .options import is_options_class

log = logging.getLogger("kagami.service")

STOPPED_EXIT = 143  # 128 + SIGTERM: told to stop before the service was done


def load_service_module(module_name: str):
    """The module of a service, checked for ``OPTIONS`` (an options dataclass) and ``run(node, ctx)``."""
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        raise ConfigError(f"service module {module_name!r} is not installed ({exc}); "
                          "check `module:` in config/pipeline.yaml") from exc
    except Exception as exc:  # noqa: BLE001 - a module that fails to import (a missing library, ...)
        raise ConfigError(f"service module {module_name!r} fails to import: {type(exc).__name__}: {exc}; "
                          "install what it needs (bash scripts/setup.sh) or leave it out with "
                          "--without") from exc
    spec = getattr(module, "OPTIONS", None)
    if not callable(getattr(module, "run", None)) or not (isinstance(spec, dict) or is_options_class(spec)):
        raise ConfigError(f"{module_name} must define OPTIONS (an options dataclass) and run(node, ctx)")
    return module


def use_opencv_threads(n: int) -> None:
    """OpenCV's worker threads in this process (``opencv_threads:`` in the graph; 0 leaves OpenCV's
    default, one per core).  Measured on 2 cores (``kagami bench pipeline --source video``): with
    OpenCV's pool the tracker spent 24-25 ms of CPU per tick of 2 cameras, mostly its idle workers
    spinning, against 15-16 ms with 1 thread, at the same latency."""
    if n > 0:
        import cv2
        cv2.setNumThreads(int(n))
        log.debug("OpenCV threads: %d", cv2.getNumThreads())


def resolve_rig(graph: Graph, cameras_path: str | None) -> tuple[CameraRig, Path]:
    if not (cameras_path or graph.default_cameras):
        raise ConfigError(f"{graph.source}: no cameras: (a cameras.yaml, relative to the file) and no "
                          "--cameras given; name the rig in one of them")
    path = graph.resolve_path(cameras_path or graph.default_cameras)
    try:
        return CameraRig.load(path), path
    except KagamiError as exc:
        if cameras_path:
            raise
        raise type(exc)(f"{graph.source}: cameras: {exc}") from exc


def build(args) -> tuple[Node, ServiceContext, object]:
    graph = Graph.load(args.pipeline)
    spec = graph.service(args.service)
    if spec.nice > os.nice(0):
        os.nice(spec.nice - os.nice(0))  # `nice:` in the graph; inherited by the threads it starts
    use_opencv_threads(spec.opencv_threads)
    use_security(graph.security_for(spec.name))  # its own key pair (CurveZMQ on), max_message_bytes
    module = load_service_module(spec.module)
    rig, rig_path = resolve_rig(graph, args.cameras)
    graph.check_for_cameras(rig.names)
    instances = graph.instances(spec, rig.names)
    if not 0 <= args.replica < len(instances):
        raise ConfigError(f"{spec.name} has {len(instances)} replica(s); --replica {args.replica} is out of range")
    inst = instances[args.replica]
    try:
        overrides = json.loads(args.options) if args.options else {}
    except json.JSONDecodeError as exc:
        raise ConfigError(f"--options {args.options!r} is not valid JSON: {exc}") from exc
    if not isinstance(overrides, dict):
        raise ConfigError(f"--options must be a JSON object of option: value, got {args.options!r}")
    options = resolve_options(spec.name, module.OPTIONS, spec.options, overrides)
    running = args.running.split(",") if args.running else list(graph.services)
    ctx = ServiceContext(service=spec.name, instance=inst.name, options=options, rig=rig,
                         cameras_path=rig_path, camera=inst.camera,
                         sink_families=graph.sink_families(running), running=running, graph=graph)
    node = Node(
        service=spec.name, instance=inst.name,
        outputs={f: (graph.bind_endpoint(inst, f), o.hwm) for f, o in spec.outputs.items()},
        inputs={f: (graph.connect_endpoints(f, rig.names), i.policy, graph.input_prefixes(inst, f))
                for f, i in spec.inputs.items()},
        status_endpoint=graph.bind_endpoint(inst, "status"),
        heartbeat_s=graph.heartbeat_s, restarts=int(os.environ.get("KAGAMI_RESTARTS", "0")),
        resolve=lambda family: graph.connect_endpoints(family, rig.names))
    node.keep_jpeg = bool(getattr(module, "KEEP_JPEG", False))   # a service that only passes pictures on
    return node, ctx, module


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="kagami run-service", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("service", help="service name in config/pipeline.yaml")
    p.add_argument("--replica", type=int, default=0, help="replica index of a per-camera service")
    p.add_argument("--cameras", help="cameras.yaml for the whole pipeline (default: pipeline.yaml's)")
    p.add_argument("--options", help="JSON object of option overrides")
    p.add_argument("--running", help="comma-separated services running in this pipeline")
    p.add_argument("--pipeline", help="pipeline.yaml (default: config/pipeline.yaml)")
    p.add_argument("--log-level", default=os.environ.get("KAGAMI_LOG", "INFO"))
    args = p.parse_args(argv)
    setup_logging(args.log_level)
    node = None
    try:
        node, ctx, module = build(args)
        log.info("%s starting (pid %d)", ctx.instance, os.getpid())
        module.run(node, ctx)
        state = "finished" if node.running else "stopped"
        log.info("%s %s", ctx.instance, state)
        node.close(state)
        return 0 if state == "finished" else STOPPED_EXIT
    except KagamiError as exc:
        log.error("%s: %s", args.service, exc)
        if node is not None:
            node.status.last_error = str(exc)
            node.close("failed")
        return 2
    except KeyboardInterrupt:
        if node is not None:
            node.close("stopped")
        return STOPPED_EXIT


if __name__ == "__main__":
    sys.exit(main())
