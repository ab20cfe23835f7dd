"""The affordance-engine service shell: ``effectors`` in; ``targets``, ``scene``, ``events`` out.

Loads the scene file ``config/scenes/<scene>.yaml`` (a bad file stops the service at start with an
error naming the file, the object and the field), then steps the :class:`~.engine.Engine` once per
``effectors`` message: ``targets`` and ``scene`` every tick (``scene`` is state: a late subscriber
has it at once), one ``events`` message per transition.  All carry the effectors' seq and stamp.

A body that is not an effectors body is counted in ``malformed`` and skipped; a malformed point
is counted (``malformed``) and treated as unseen for that tick.  Counters: ``events``,
``constrained`` (ticks with a hand target moved by the scene).
"""
from __future__ import annotations

import dataclasses
import logging

from kagami.runtime.errors import ConfigError

from .scene_file import load_scene_file
from .switching import make_engine, report_switches, start_scene

log = logging.getLogger(__name__)


@dataclasses.dataclass(frozen=True)
class Options:
    scene: str | None = None    # scene name (config/scenes/<name>.yaml) or a path; None: the
                                #   capture service's scenario (what `kagami up --scenario` sets)
    history_s: float = 2.0      # how much of each hand's past the dwell rules keep, seconds
    clock: str = "stamp"        # the engine's time: "stamp" (capture time, live) or "seq" (tick
                                #   / fps: a replay at `--rate max` runs at the script's pace)
    fps: float = 30.0           # with clock "seq": ticks per second of the source
    selector: bool = True       # the scene selector (config/selector.yaml) in every scene: switch
                                #   scenes by gesture (docs/affordances.md)

    def __post_init__(self):
        if self.clock not in ("stamp", "seq") or not self.fps > 0:
            raise ConfigError(f"affordance-engine: clock must be 'stamp' or 'seq' and fps positive, "
                              f"got clock={self.clock!r}, fps={self.fps}")


OPTIONS = Options


def scene_name(options: Options, graph=None) -> str:
    """The scene to load: the option, else the capture scenario of the graph, else ``tea`` (a
    studio tour's first scene for a tour)."""
    if options.scene:
        return start_scene(options.scene)
    capture = getattr(graph, "services", {}).get("capture") if graph is not None else None
    return start_scene(str((getattr(capture, "options", None) or {}).get("scenario") or "tea"))


def run(node, ctx) -> None:
    scene = load_scene_file(scene_name(ctx.options, ctx.graph))
    engine = make_engine(scene, ctx.options.history_s, ctx.options.selector)
    ctx.log.info("scene %s: %d objects (%s)", scene.name, len(scene.objects), scene.source)
    node.gauge("scene", scene.name)

    def handle(msg) -> None:
        t_s = msg.seq / ctx.options.fps if ctx.options.clock == "seq" else msg.stamp_ns * 1e-9
        step = engine.step(msg.body, t_s, msg.seq)   # a MessageError is counted by serve
        report_switches(node, engine)                # the scene gauge; a switch refused
        for problem in step.problems:
            node.report_error("malformed", f"{msg.topic} seq {msg.seq}: {problem}; that point is "
                                           "treated as unseen this tick")
        node.publish("targets", "targets", step.targets, parent=msg)
        node.publish("scene", "scene", step.scene, parent=msg)
        for event in step.events:
            node.publish("events", "event", event, parent=msg)
            node.count("events")
        if any(p and p.get("constrained") for p in step.targets["points"].values()):
            node.count("constrained")

    node.serve(handle)
