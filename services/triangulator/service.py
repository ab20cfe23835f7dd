"""The triangulator service shell: join ``blobs/<cam>`` and ``markers/<cam>``, publish ``effectors``.

Inputs (wired by config/pipeline.yaml): ``blobs/<camera>`` and ``markers/<camera>`` of every camera.
Views are joined per capture tick (:mod:`kagami.runtime.join`); each group becomes one
``effectors`` message (:mod:`kagami.triangulator.core`) whose parent is the group's last view (so
it carries the group's seq and the capture's stamp_ns).  The loop waits at most ``poll_ms`` for a
message, so a group whose views do not all come leaves at its deadline.

A malformed message (unknown camera, bad centroid or corners) is counted as malformed and skipped.
Gauges: ``join.<counter>`` (groups, complete, deadline, superseded, late_dropped, duplicates),
``motion_gated`` (points dropped by the motion gate) and the count ``rejected_views``.
"""
from __future__ import annotations

import logging
import time

from kagami.runtime.cameras import CameraRig
from kagami.runtime.errors import ConfigError, MessageError
from kagami.runtime.paths import config_dir

from .core import EffectorsCore, parse_blobs
from kagami.runtime.join import View, ViewJoiner
from .panel import PanelModel, parse_markers
from .smoothing import lag_s

log = logging.getLogger(__name__)

OPTIONS = {
    "join": "seq",                # seq: cameras share capture ticks | stamp: nearest stamp_ns
    "deadline_ms": 40.0,          # a group waits this long after its first view for the others
    "stamp_tolerance_ms": 15.0,   # join=stamp: widest stamp difference within a group
    "max_reprojection_px": 3.0,   # a view further off than this is rejected (see below)
    "min_blob_confidence": 0.2,   # blobs below are not used (0.15 = the tracker's prediction of a hidden hand)
    "smoothing": None,            # None | {min_cutoff: Hz, beta: Hz per m/s, d_cutoff: Hz, max_gap_s}
    "motion_gate": {},            # None | {max_accel_m_s2, slack_m, relock_frames, max_gap_s}: jumps -> missing
    "panel": "panel.yaml",        # the marker panel (relative to config/), or None for no panel
    "panel_method": "triangulate",  # triangulate (corners + Kabsch) | pnp (per view, fused)
    "cameras": None,              # a cameras.yaml overriding the pipeline's rig
    "poll_ms": 5.0,               # longest wait for a message before checking deadlines
}

# Why 3 px: with 1-1.5 px of centroid noise the two-view residual stays under 3 px (no point is lost,
# `kagami bench triangulator --accuracy --source projected --noise-px 1.5`), while the studio's
# partly occluded hands give 3-5 px residuals with 2-5 cm 3D errors (end to end through the tracker).
SMOOTHING_DEFAULTS = {"min_cutoff": 1.0, "beta": 10.0, "d_cutoff": 1.0, "max_gap_s": 0.5}
GATE_DEFAULTS = {"max_accel_m_s2": 20.0, "slack_m": 0.03, "relock_frames": 3, "max_gap_s": 0.5}


def _map_option(name: str, value, defaults: dict, off: str) -> dict | None:
    """None, or ``value`` (a map with keys among ``defaults``) over ``defaults``."""
    if value is None:
        return None
    if not isinstance(value, dict) or set(value) - set(defaults):
        raise ConfigError(f"triangulator option {name}={value!r}: give {off} or a map with "
                          f"keys among {', '.join(defaults)}")
    return {**defaults, **value}


def build(options: dict, rig: CameraRig | None) -> tuple[EffectorsCore, ViewJoiner]:
    """The core and the joiner for these options (raises ConfigError on a bad option)."""
    if options.get("cameras"):
        rig = CameraRig.load(options["cameras"])
    if rig is None or len(rig) < 2:
        raise ConfigError("triangulator: needs a calibrated rig of at least two cameras; give the "
                          "pipeline a cameras.yaml (--cameras) or set the option 'cameras'")
    panel = None
    if options.get("panel"):
        path = config_dir() / options["panel"] if not str(options["panel"]).startswith("/") else options["panel"]
        panel = PanelModel.load(path)
    smoothing = _map_option("smoothing", options.get("smoothing"), SMOOTHING_DEFAULTS, "null")
    if smoothing is not None:
        log.info("smoothing: One Euro %s; it lags %.0f ms at rest, %.0f ms at 0.5 m/s, %.0f ms at 1 m/s",
                 smoothing, *(1000 * lag_s(v, smoothing["min_cutoff"], smoothing["beta"]) for v in (0, 0.5, 1)))
    gate = _map_option("motion_gate", options.get("motion_gate"), GATE_DEFAULTS, "null (off)")
    try:
        core = EffectorsCore(rig, max_reprojection_px=float(options["max_reprojection_px"]),
                             panel=panel, panel_method=options["panel_method"], smoothing=smoothing,
                             motion_gate=gate, min_blob_confidence=float(options["min_blob_confidence"]))
        joiner = ViewJoiner(join=options["join"], deadline_ms=float(options["deadline_ms"]),
                            stamp_tolerance_ms=float(options["stamp_tolerance_ms"]),
                            cameras=rig.names, kinds=("blobs",))
    except (ValueError, TypeError) as exc:
        raise ConfigError(f"triangulator: bad option: {exc}") from exc
    return core, joiner


def to_view(msg, core: EffectorsCore) -> View:
    """Check one input message and make it a View (payload: (message, parsed data))."""
    if msg.family == "blobs":
        cam, px, conf = parse_blobs(msg.body, core.rig)
        return View(cam, "blobs", msg.seq, msg.stamp_ns, (msg, (px, conf)))
    if msg.family == "markers":
        cam = msg.body.get("camera") if isinstance(msg.body, dict) else None
        if cam not in core.names:
            raise MessageError(f"markers message for camera {cam!r}, which is not in the rig "
                               f"({', '.join(core.names)})")
        ids = core.panel.ids if core.panel is not None else []
        return View(cam, "markers", msg.seq, msg.stamp_ns, (msg, parse_markers(msg.body, ids)))
    raise MessageError(f"triangulator: unexpected topic {msg.topic!r}; it reads blobs/<cam> and markers/<cam>")


def publish_group(node, core: EffectorsCore, group) -> None:
    blobs = {cam: v.payload[1] for cam, v in group.get("blobs").items()}
    markers = {cam: v.payload[1] for cam, v in group.get("markers").items()}
    parent = group.latest.payload[0]
    body = core.step(blobs, markers, parent.stamp_ns, sorted(group.cameras, key=core.names.index),
                     group.late_views)
    node.publish("effectors", "effectors", body, parent=parent)


def run(node, ctx) -> None:
    core, joiner = build(ctx.options, ctx.rig)
    timeout = float(ctx.options["poll_ms"]) / 1000.0
    rejected = 0
    for msg in node.messages(timeout_s=timeout):
        now = time.monotonic_ns()
        if msg is None:
            groups = joiner.poll(now)
        else:
            try:
                groups = joiner.add(to_view(msg, core), now)
            except MessageError as exc:
                node.report_error("malformed", f"{msg.topic} seq {msg.seq}: {exc}")
                groups = joiner.poll(now)
        for group in groups:
            publish_group(node, core, group)
        if groups:
            for name, value in joiner.counters.items():
                node.gauge(f"join.{name}", value)
            if core.rejected_views != rejected:
                node.count("rejected_views", core.rejected_views - rejected)
                rejected = core.rejected_views
            if core.gate is not None:
                node.gauge("motion_gated", core.gate.rejected)
    if node.running:  # the input ended (a test, a finite replay): what is pending still goes out
        for group in joiner.flush():
            publish_group(node, core, group)
