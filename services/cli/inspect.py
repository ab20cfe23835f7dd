"""Looking at the running pipeline: ``kagami tap``, ``kagami status``, ``kagami graph``."""
from __future__ import annotations

import json
import sys
import time

from kagami.runtime.bus import Subscriber
from kagami.runtime.config import STATUS_FAMILY, Graph
import logging

from kagami.runtime.errors import KagamiError
from kagami.runtime.messages import Message, decode, summarise
from kagami.runtime.schemas import validate_message
from kagami.runtime.service_main import resolve_rig
from kagami.runtime.rates import RateMeter

log = logging.getLogger("kagami")


def _graph_and_cameras(args) -> tuple[Graph, list[str]]:
    graph = Graph.load(args.pipeline)
    try:
        rig, _ = resolve_rig(graph, args.cameras)
        cameras = rig.names
    except KagamiError as exc:
        cameras = []  # only per-camera replicas need the names
        if any(s.replicas == "per_camera" for s in graph.services.values()):
            log.warning("per-camera replicas are left out: %s", exc)
    return graph, cameras


def _endpoints_for(graph: Graph, cameras: list[str], topics: list[str]) -> list[str]:
    endpoints: list[str] = []
    for topic in topics:
        family = topic.split("/", 1)[0]
        if family == STATUS_FAMILY:
            endpoints += graph.status_endpoints(cameras).values()
        else:
            endpoints += graph.connect_endpoints(family, cameras)
    return list(dict.fromkeys(endpoints))


# --- tap ------------------------------------------------------------------------------------
def hop_latencies(msg: Message) -> list[tuple[str, float]]:
    """(label, ms) for every hop of ``msg.trace``: time inside each stage and between stages,
    the last hop ending at this process's receive time; then end to end from ``stamp_ns``."""
    out: list[tuple[str, float]] = []
    prev_stage, prev_send = None, None
    for stage, recv, send in msg.trace:
        if prev_stage is not None:
            out.append((f"{prev_stage}->{stage}", (recv - prev_send) / 1e6))
        out.append((stage, (send - recv) / 1e6))
        prev_stage, prev_send = stage, send
    if prev_stage is not None:
        out.append((f"{prev_stage}->tap", (msg.recv_ns - prev_send) / 1e6))
    out.append(("end-to-end", (msg.recv_ns - msg.stamp_ns) / 1e6))
    return out


class TopicRates:
    """Per-topic receive rates for ``--hz`` (one :class:`~kagami.runtime.rates.RateMeter` a topic)."""

    def __init__(self, window: int = 100):
        self.window = window
        self.meters: dict[str, RateMeter] = {}

    def add(self, topic: str, t: float) -> None:
        self.meters.setdefault(topic, RateMeter(self.window)).tick(t)

    def report(self) -> list[str]:
        return [f"{topic}: {m.summary()}" for topic, m in sorted(self.meters.items())]


def cmd_tap(args) -> int:
    graph, cameras = _graph_and_cameras(args)
    endpoints = _endpoints_for(graph, cameras, args.topics)
    sub = Subscriber(endpoints, args.topics, hwm=10000)
    out = sys.stdout
    meter = TopicRates()
    n = invalid = malformed = 0
    t0 = last_msg = last_report = time.monotonic()
    hop_sums: dict[str, list[float]] = {}
    skewed: set[str] = set()
    try:
        while args.count is None or n < args.count:
            now = time.monotonic()
            if args.duration is not None and now - t0 >= args.duration:
                break
            if args.timeout is not None and now - last_msg >= args.timeout:
                print(f"kagami tap: no message on {' '.join(args.topics)} within {args.timeout:g} s "
                      f"(endpoints {', '.join(endpoints)}); is its publisher running? try `kagami status`",
                      file=sys.stderr)
                return 1
            if args.hz and now - last_report >= 1.0:
                last_report = now
                for line in meter.report():
                    print(line, file=out, flush=True)
            for endpoint in sub.check_links():  # libzmq dropped it for a frame over max_message_bytes
                print(f"kagami tap: {endpoint} sent a frame over max_message_bytes or broke the protocol; "
                      "reconnected (messages sent meanwhile are lost)", file=sys.stderr, flush=True)
            if not sub.wait(0.1):
                continue
            frames = sub.recv_frames_nowait()
            if frames is None:
                continue
            try:
                msg = decode(frames, recv_ns=time.time_ns())
            except Exception as exc:  # noqa: BLE001 - tap reports bad input, never dies of it
                malformed += 1
                print(f"MALFORMED: {exc}", file=out, flush=True)
                continue
            if not any(msg.topic == t or msg.topic.startswith(t.rstrip("/") + "/") for t in args.topics):
                continue
            n += 1
            last_msg = time.monotonic()
            meter.add(msg.topic, last_msg)
            if args.validate:
                problems = validate_message(msg.wire)
                if problems:
                    invalid += 1
                    print(f"INVALID {msg.topic} seq={msg.seq} ({msg.schema}/{msg.version}): " + "; ".join(problems[:5]),
                          file=out, flush=True)
                elif not args.quiet:
                    print(f"ok {msg.topic} seq={msg.seq} ({msg.schema}/{msg.version})", file=out, flush=True)
                continue
            if args.hz:
                continue
            if args.latency:
                hops = hop_latencies(msg)
                for label, ms in clock_skew(hops):
                    if label not in skewed:
                        skewed.add(label)
                        print(f"kagami tap: hop {label} took {ms:.1f} ms: the clocks of these hosts disagree by at "
                              "least that much (stamps are each host's wall clock); synchronise them with chrony "
                              "or PTP (docs/deploy.md)", file=sys.stderr, flush=True)
                for label, ms in hops:
                    hop_sums.setdefault(label, []).append(ms)
                if args.json:
                    print(json.dumps({"topic": msg.topic, "seq": msg.seq, "hops_ms": dict(hops)}), file=out, flush=True)
                else:
                    print(f"{msg.topic} seq={msg.seq}  " + "  ".join(f"{k} {v:.2f}ms" for k, v in hops),
                          file=out, flush=True)
                continue
            if args.json:
                print(json.dumps({"topic": msg.topic, "schema": msg.schema, "version": msg.version, "seq": msg.seq,
                                  "stamp_ns": msg.stamp_ns, "trace": msg.trace, "body": summarise(msg.body)},
                                 default=str), file=out, flush=True)
            else:
                print(f"{msg.topic} seq={msg.seq} {msg.schema}/{msg.version} "
                      f"age={(msg.recv_ns - msg.stamp_ns) / 1e6:.1f}ms {summarise(msg.body)}", file=out, flush=True)
    finally:
        sub.close()
    if args.hz:
        for line in meter.report():
            print(line, file=out)
    if args.latency and hop_sums and not args.json:
        print("latency over %d messages (ms): " % n + "  ".join(
            f"{k} p50 {_pct(v, 50):.2f} p99 {_pct(v, 99):.2f}" for k, v in hop_sums.items()), file=out)
    if args.validate:
        print(f"{n} messages checked, {invalid} invalid, {malformed} malformed", file=out)
        return 1 if (invalid or malformed) else 0
    return 0


def _pct(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, int(round(q / 100 * (len(s) - 1))))]


def clock_skew(hops: list[tuple[str, float]]) -> list[tuple[str, float]]:
    """The hops between stages (``a->b``) that took negative time: ``stamp_ns`` and ``trace`` are
    wall clock of each stage's own host, so a negative hop means the receiving host's clock is
    behind the sender's by at least that much (a hop that jumps when a clock is stepped is the
    same fault).  Fix: synchronise the hosts (chrony, or PTP for sub-millisecond; docs/deploy.md)."""
    return [(label, ms) for label, ms in hops if "->" in label and ms < 0]


# --- status ---------------------------------------------------------------------------------
def collect_status(graph: Graph, cameras: list[str], wait_s: float, only: str | None = None) -> dict[str, dict]:
    """Latest heartbeat per instance (or only the instance ``only``) heard within ``wait_s`` seconds."""
    endpoints = {k: v for k, v in graph.status_endpoints(cameras).items() if only is None or k == only}
    sub = Subscriber(list(endpoints.values()), ["status/"])
    seen: dict[str, dict] = {}
    deadline = time.monotonic() + wait_s
    try:
        while time.monotonic() < deadline:
            if sub.wait(min(0.1, max(0.0, deadline - time.monotonic()))):
                frames = sub.recv_frames_nowait()
                try:
                    msg = decode(frames)
                except Exception:  # noqa: BLE001 - a bad heartbeat is skipped
                    continue
                seen[msg.body.get("instance", msg.topic)] = msg.body
            if len(seen) == len(endpoints):
                break
    finally:
        sub.close()
    return seen


def cmd_status(args) -> int:
    from kagami.launch.table import render_table

    graph, cameras = _graph_and_cameras(args)
    if args.service:  # one instance, for a healthcheck: exit 0 only if it beats and is running
        if args.service not in graph.status_endpoints(cameras):
            raise KagamiError(f"kagami status --service {args.service!r}: no such instance; "
                              f"instances: {', '.join(graph.status_endpoints(cameras))}")
        hb = collect_status(graph, cameras, args.wait, only=args.service).get(args.service)
        state = hb.get("state", "?") if hb else "down"
        print(f"{args.service}: {state}")
        return 0 if state == "running" else 1
    while True:
        seen = collect_status(graph, cameras, args.wait)
        rows = []
        for name in graph.status_endpoints(cameras):
            hb = seen.get(name)
            rows.append(dict(hb, service=name) if hb else {"service": name, "state": "down"})
        if args.json:
            print(json.dumps(rows))
        else:
            if args.watch:
                sys.stdout.write("\x1b[H\x1b[2J")
            print(render_table(rows))
        if not args.watch:
            return 0 if seen else 1


# --- graph ----------------------------------------------------------------------------------
def cmd_graph(args) -> int:
    graph, cameras = _graph_and_cameras(args)
    if args.format == "mermaid":
        print("flowchart LR")
        for spec in graph.services.values():
            for family in spec.inputs:
                src = graph.publisher_of(family)
                label = f"{family}/&lt;cam&gt;" if src.outputs[family].per_camera else family
                a, b = src.name.replace("-", "_"), spec.name.replace("-", "_")
                print(f"  {a}[{src.name}] -- {label} --> {b}[{spec.name}]")
        return 0
    for spec in graph.services.values():
        insts = graph.instances(spec, cameras)
        print(f"{spec.name}  ({spec.module}{'' if spec.built else ', not built yet'})  host {graph.host_of(spec)}"
              f"  {len(insts)} process{'es' if len(insts) > 1 else ''}")
        for family, inp in spec.inputs.items():
            eps = ", ".join(graph.connect_endpoints(family, cameras))
            print(f"    in   {family:<10} {inp.policy:<6} from {graph.publisher_of(family).name} @ {eps}")
        for family, o in spec.outputs.items():
            topics = f"{family}/<camera>" if o.per_camera else family
            eps = ", ".join(graph.bind_endpoint(i, family) for i in insts)
            print(f"    out  {topics:<18} bind {eps}")
        eps = ", ".join(graph.bind_endpoint(i, STATUS_FAMILY) for i in insts)
        print(f"    out  status/{spec.name:<11} bind {eps}")
    return 0


def add_parsers(sub) -> None:
    def common(p):
        p.add_argument("--pipeline", help="pipeline.yaml (default: config/pipeline.yaml)")
        p.add_argument("--cameras", help="cameras.yaml (for per-camera replicas)")

    tap = sub.add_parser("tap", help="print the messages of one or more topics")
    tap.add_argument("topics", nargs="+", metavar="TOPIC",
                     help="a topic (frames/cam0) or a family prefix (frames, status)")
    tap.add_argument("--count", type=int, help="stop after N messages")
    tap.add_argument("--duration", type=float, help="stop after S seconds")
    tap.add_argument("--timeout", type=float, help="fail if no message comes for S seconds")
    tap.add_argument("--json", action="store_true", help="one JSON object a line (arrays summarised)")
    tap.add_argument("--hz", action="store_true", help="print receive rates every second")
    tap.add_argument("--latency", action="store_true", help="per-hop latency from trace, end to end from stamp_ns")
    tap.add_argument("--validate", action="store_true", help="check every message against its schema")
    tap.add_argument("--quiet", action="store_true", help="with --validate: print only the invalid ones")
    tap.set_defaults(func=cmd_tap)
    common(tap)

    st = sub.add_parser("status", help="every service's health from its heartbeat")
    st.add_argument("--wait", type=float, default=2.5, help="listen this long for heartbeats (s)")
    st.add_argument("--watch", action="store_true", help="refresh until Ctrl-C")
    st.add_argument("--json", action="store_true")
    st.add_argument("--service", metavar="INSTANCE",
                    help="only this instance: exit 0 if it beats and runs (a healthcheck)")
    st.set_defaults(func=cmd_status)
    common(st)

    gr = sub.add_parser("graph", help="services, topics and endpoints")
    gr.add_argument("--format", choices=["text", "mermaid"], default="text")
    gr.set_defaults(func=cmd_graph)
    common(gr)
