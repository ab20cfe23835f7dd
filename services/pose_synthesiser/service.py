"""The pose-synthesiser service shell: ``targets`` or ``effectors`` in, ``skeleton`` out (docs/design.md §1.3).

Inputs (config/pipeline.yaml): ``targets`` from the affordance engine and ``effectors`` from the
triangulator, both latest-wins.  They are treated alike (the same ``points``; ``targets`` also
carries finger ``postures``), but targets override: while a ``targets`` message arrived within
``targets_timeout_s`` (capture time), ``effectors`` are skipped (counted ``effectors_superseded``),
so each capture tick gives one skeleton.  Each message is relaxed (warm-started from the previous
frame), fitted, and published on ``skeleton`` with the input as parent (same seq and stamp).  The
same tick again (same family, seq and stamp: the source re-sending its first tick until the last
stages report it) is answered with the skeleton already made, not relaxed again (counted
``inputs_resent``): how many copies come depends on how fast the stages start, and relaxing each
would make every later warm-started frame depend on it.

A malformed message is counted in ``malformed`` and skipped; an unknown posture name is counted
(``bad_postures``) and the hand keeps its previous posture.  Gauges: ``iterations``,
``residual_mm``, ``height_m``; counts: ``not_converged``, ``unreached`` (a hand short of its target).
"""
from __future__ import annotations

import dataclasses
import logging

from kagami.runtime.errors import KagamiError

from . import synthesis
from .synthesis import PoseSynthesiser

log = logging.getLogger(__name__)


@dataclasses.dataclass(frozen=True)
class Options(synthesis.Options):
    """The core's options (:class:`kagami.pose_synthesiser.synthesis.Options`) and the shell's."""

    targets_timeout_s: float = 0.5     # effectors are skipped this long after a targets message, s


OPTIONS = Options


def build(options: Options) -> PoseSynthesiser:
    """The core for these options (raises ConfigError on a bad option)."""
    core_fields = {f.name for f in dataclasses.fields(synthesis.Options)}
    return PoseSynthesiser(synthesis.Options(**{k: v for k, v in dataclasses.asdict(options).items()
                                                if k in core_fields}))


def run(node, ctx) -> None:
    core = build(ctx.options)
    timeout_ns = int(ctx.options.targets_timeout_s * 1e9)
    last_targets_ns = None
    answered: tuple | None = None          # (family, seq, stamp_ns, skeleton body) of the last answer
    for msg in node.messages():
        if answered is not None and answered[:3] == (msg.family, msg.seq, msg.stamp_ns):
            node.count("inputs_resent")
            node.publish("skeleton", "skeleton", answered[3], parent=msg)
            continue
        if msg.family != "targets" and last_targets_ns is not None \
                and 0 <= msg.stamp_ns - last_targets_ns <= timeout_ns:
            node.count("effectors_superseded")
            continue
        try:
            body = core.step(msg.body, msg.stamp_ns * 1e-9)
        except KagamiError as exc:
            node.report_error("malformed", f"{msg.topic} seq {msg.seq}: {exc}")
            continue
        if msg.family == "targets":  # only a good targets message supersedes the effectors
            last_targets_ns = msg.stamp_ns
        for problem in core.problems:
            node.count("bad_postures")
            log.warning("%s seq %d: %s", msg.topic, msg.seq, problem)
        node.publish("skeleton", "skeleton", body, parent=msg)
        answered = (msg.family, msg.seq, msg.stamp_ns, body)
        node.gauge("iterations", body["iterations"])
        node.gauge("residual_mm", round(body["residual_m"] * 1000.0, 4))
        node.gauge("height_m", round(body["height_m"], 3))
        if not body["converged"]:
            node.count("not_converged")
        for hand in ("left_hand", "right_hand"):
            f = body["flags"][hand]
            if (f["tracked"] or f["holding"]) and not f["reached"]:
                node.count("unreached")
