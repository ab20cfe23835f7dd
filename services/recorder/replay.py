"""Replay a recording onto the bus in place of the stages that published it.

Each replayed family is bound where its publisher in config/pipeline.yaml binds it, so the stages
downstream connect to the replay as they would to the original (run the pipeline without that
publisher: ``kagami up --without triangulator`` + ``kagami replay FILE --topics effectors``).  The
frames go out exactly as recorded: the same bytes, so the same seq, stamp_ns and trace.

Pacing: ``rate`` R plays at R times the recorded pace (log times); ``max`` goes as fast as the
last running stages downstream take it, without dropping, through the runtime's
:class:`~kagami.runtime.pacing.TickGate` (as capture's ``rate: max``).  Either way the first tick
is re-sent until those stages report it (ZeroMQ's slow joiner).  Which stages run is learnt from
their heartbeats.
"""
from __future__ import annotations

import dataclasses
import logging
import time
from typing import Iterable

from kagami.runtime.config import Graph, Instance
from kagami.runtime.errors import ConfigError
from kagami.runtime.pacing import FlowSettings, TickGate
from kagami.runtime.recording import StatusWatch

from .reader import Recording

log = logging.getLogger(__name__)

REPLAY_HWM = 1000  # messages queued per subscriber before ZeroMQ drops (paced bursts)


@dataclasses.dataclass
class Plan:
    """What a replay binds and follows."""

    topics: list[str]
    outputs: dict[str, str]        # family -> bind endpoint
    status_endpoint: str
    replaced: list[str]            # the services whose families are replayed
    sinks: list[str]               # the families whose progress is the pipeline's (may be empty)


def alive_services(graph: Graph, cameras: list[str], wait_s: float) -> list[str]:
    """The services whose heartbeats arrive within ``wait_s`` seconds."""
    watch = StatusWatch(graph.status_endpoints(cameras).values())
    seen: set[str] = set()
    try:
        deadline = time.monotonic() + wait_s
        while time.monotonic() < deadline:
            for beat in watch.poll():
                if beat.body.get("state", "running") == "running":
                    seen.add(str(beat.body.get("service")))
            time.sleep(0.05)
    finally:
        watch.close()
    return sorted(seen)


def downstream(graph: Graph, families: Iterable[str], running: list[str]) -> list[str]:
    """Running, non-observer services that read ``families``, and those reading them, and so on."""
    reached: list[str] = []
    frontier = set(families)
    while frontier:
        new = [s for s in running if s not in reached and not graph.service(s).observer
               and frontier & set(graph.service(s).inputs)]
        reached += new
        frontier = {f for s in new for f in graph.service(s).outputs}
    return reached


def plan(graph: Graph, recording: Recording, topics: list[str] | None, cameras: list[str],
         running: list[str]) -> Plan:
    """Check the topics against the recording and the graph; find endpoints and sinks.

    Raises:
        RecordingReadError (a topic the file lacks), ConfigError (a family no stage publishes).
    """
    wanted = recording.require(topics) if topics else [t for t in recording.topics if not t.startswith("status/")]
    families = sorted({t.split("/", 1)[0] for t in wanted})
    replaced: list[str] = []
    outputs = {}
    for family in families:
        spec = graph.publisher_of(family)
        if spec.replicas == "per_camera":
            raise ConfigError(f"replaying {family!r}: its publisher {spec.name} runs one process per camera "
                              "(replicas: per_camera), each on its own port; a replay binds one port per "
                              "family, so set replicas: single to replay it")
        outputs[family] = graph.bind_endpoint(Instance(spec), family)
        if spec.name not in replaced:
            replaced.append(spec.name)
    clash = [s for s in replaced if s in running]
    if clash:
        raise ConfigError(f"{', '.join(clash)} is running and publishes what this replay would; "
                          f"start the pipeline without it (kagami up --without {','.join(clash)})")
    after = downstream(graph, families, [s for s in running if s not in replaced])
    sinks = graph.sink_families(after) if after else []
    status = graph.bind_endpoint(Instance(graph.service(replaced[0])), "status")
    return Plan(wanted, outputs, status, replaced, sinks)


def play(node, recording: Recording, the_plan: Plan, rate: float | str, loop: bool = False,
         progress=None) -> dict[str, int]:
    """Publish the recording's messages (see the module doc).  Returns topic -> messages sent."""
    if loop and rate == "max":
        raise ConfigError("--loop replays at a paced rate (seqs start again each loop); give --rate R")
    settings = FlowSettings() if rate == "max" else FlowSettings(window=1 << 62)  # paced: handshake only
    gate = TickGate(node, the_plan.sinks, "max", 30.0, live=False, settings=settings)
    sent: dict[str, int] = {}
    high, last = -1, -1
    first = True
    while node.running:
        t0_wall = t0_log = None
        for group in recording.ticks(the_plan.topics):
            seq = group[0].sequence
            if rate != "max":
                t0_log = group[0].log_time_ns if t0_log is None else t0_log
                t0_wall = time.monotonic() if t0_wall is None else t0_wall
                if not node.sleep_until(t0_wall + (group[0].log_time_ns - t0_log) / 1e9 / float(rate)):
                    break
            elif seq > high and not gate.wait_turn(seq):
                break
            frames = [(r.topic, r.frames()) for r in group]
            for topic, f in frames:
                node.publish_frames(topic, f)
                sent[topic] = sent.get(topic, 0) + 1
            high, last = max(high, seq), seq
            if progress:
                progress(sum(sent.values()))
            if first:
                first = False
                if not gate.published(seq, resend=lambda: [node.publish_frames(t, f) for t, f in frames]):
                    break
                if rate != "max":
                    t0_wall = time.monotonic() - (group[0].log_time_ns - t0_log) / 1e9 / float(rate)
        if not loop:
            break
    if node.running and rate == "max":
        gate.finish(last)
    return sent
