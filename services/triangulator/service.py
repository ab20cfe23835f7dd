"""The triangulator service shell: join ``blobs/<cam>`` and ``markers/<cam>``, publish ``effectors``.

Inputs (wired by config/pipeline.yaml): ``blobs/<camera>`` and ``markers/<camera>`` of every camera,
latest-wins: a triangulator that lags keeps each camera's newest view and drops the older ones
(counted), where a queue fell seconds behind (4 cameras x 30 fps on 2 cores: p50 5.2 s; 0.19 s).
Views are joined per capture tick (:mod:`kagami.runtime.join`); each group becomes one
``effectors`` message (:mod:`kagami.triangulator.core`) whose parent is the group's last view (so
it carries the group's seq and the capture's stamp_ns).  The loop waits at most ``poll_ms`` for a
message, so a group whose views do not all come leaves at its deadline.

A malformed message (unknown camera, bad centroid or corners) is counted as malformed and skipped.
Gauges: ``join.<counter>`` (groups, complete, deadline, superseded, late_dropped, duplicates),
``motion_gated`` (points dropped by the motion gate); counts ``rejected_views`` and
``relabelled_views`` (with three cameras or more, a view whose labels disagreed with the others').
While only the first group has left, a second copy of its views (the source re-sending its first
tick for a stage downstream that started after it) makes the triangulator publish that group's
``effectors`` again (count ``first_group_resent``), so a late-starting stage still gets tick 0.
The parts are in :mod:`.shell`; the options in :mod:`.options`.
"""
from __future__ import annotations

import logging
import time

from kagami.runtime.errors import MessageError

from .options import GATE_DEFAULTS, SMOOTHING_DEFAULTS, Options  # noqa: F401  (re-exported)
from .shell import FirstGroupEcho, build, publish_group, report_counters, to_view

log = logging.getLogger(__name__)

OPTIONS = Options


def run(node, ctx) -> None:
    """Join, triangulate and publish until told to stop (then flush what is pending)."""
    opts: Options = ctx.options
    core, joiner = build(opts, ctx.rig)
    seen: dict = {}
    first = FirstGroupEcho()
    for msg in node.messages(timeout_s=opts.poll_ms / 1000.0):
        now = time.monotonic_ns()
        if msg is None:
            groups = joiner.poll(now)
        else:
            try:
                view = to_view(msg, core)
                first.offer(node, joiner, view)
                groups = joiner.add(view, now)
            except MessageError as exc:
                node.report_error("malformed", f"{msg.topic} seq {msg.seq}: {exc}")
                groups = joiner.poll(now)
        for group in groups:
            first.remember(joiner, group, publish_group(node, core, group))
        if groups:
            report_counters(node, core, joiner, seen)
    if node.running:  # the input ended (a test, a finite replay): what is pending still goes out
        for group in joiner.flush():
            publish_group(node, core, group)
