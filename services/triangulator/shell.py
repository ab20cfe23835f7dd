"""The triangulator shell's parts apart from the loop: building the core and joiner from the
options, checking input messages into views, publishing a joined group (tests drive them)."""
from __future__ import annotations

import logging

from kagami.runtime.cameras import CameraRig
from kagami.runtime.errors import ConfigError, MessageError
from kagami.runtime.join import View, ViewJoiner
from kagami.runtime.paths import config_dir

from .core import EffectorsCore, parse_blobs
from .options import Options
from .panel import PanelModel, parse_markers
from .smoothing import lag_s

log = logging.getLogger(__name__)


def build(options: Options, rig: CameraRig | None) -> tuple[EffectorsCore, ViewJoiner]:
    """The core and the joiner for these options (raises ConfigError on a bad option)."""
    if isinstance(options, dict):           # a plain dict of overrides (benches, old callers)
        options = Options(**options)
    if options.cameras:
        rig = CameraRig.load(options.cameras)
    if rig is None or len(rig) < 2:
        raise ConfigError("triangulator: needs a calibrated rig of at least two cameras; give the "
                          "pipeline a cameras.yaml (--cameras) or set the option 'cameras'")
    panel = None
    if options.panel:
        path = config_dir() / options.panel if not str(options.panel).startswith("/") else options.panel
        panel = PanelModel.load(path)
    smoothing = options.smoothing_settings
    if smoothing is not None:
        log.info("smoothing: One Euro %s; it lags %.0f ms at rest, %.0f ms at 0.5 m/s, %.0f ms at 1 m/s",
                 smoothing, *(1000 * lag_s(v, smoothing["min_cutoff"], smoothing["beta"]) for v in (0, 0.5, 1)))
    try:
        core = EffectorsCore(rig, max_reprojection_px=options.max_reprojection_px, panel=panel,
                             panel_method=options.panel_method, smoothing=smoothing,
                             motion_gate=options.gate_settings,
                             min_blob_confidence=options.min_blob_confidence,
                             agree_labels=options.agree_labels, guess_max_px=options.guess_max_px,
                             robust=options.robust_settings)
        joiner = ViewJoiner(join=options.join, deadline_ms=options.deadline_ms,
                            stamp_tolerance_ms=options.stamp_tolerance_ms,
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


def publish_group(node, core: EffectorsCore, group):
    """One ``effectors`` message for a joined group of views (returns it)."""
    blobs = {cam: v.payload[1] for cam, v in group.get("blobs").items()}
    markers = {cam: v.payload[1] for cam, v in group.get("markers").items()}
    parent = group.latest.payload[0]
    body = core.step(blobs, markers, parent.stamp_ns, sorted(group.cameras, key=core.names.index),
                     group.late_views)
    return node.publish("effectors", "effectors", body, parent=parent)


class FirstGroupEcho:
    """The first group's ``effectors``, sent again once per re-sent copy of its views.

    During the first-tick handshake the source re-sends tick 0 until the last stages report it;
    the views come again, but the joiner has let that group go.  Sending its message again (same
    seq, stamp and body; the core does not step twice) is what lets a stage after this one that
    started late see tick 0, so the handshake ends instead of waiting out ``start_wait_s``."""

    def __init__(self):
        self.message = None
        self._copy: set[tuple[str, str]] = set()   # the (camera, kind) of the re-sent copy so far

    def remember(self, joiner, group, message) -> None:
        """``message`` was published for ``group``: kept if it is the first since the source
        (re)started."""
        if joiner.is_first_group(group):
            self.message, self._copy = message, set()

    def offer(self, node, joiner, view) -> None:
        if self.message is None or not joiner.repeats_the_first_group(view):
            return
        stream = (view.camera, view.kind)
        if not self._copy or stream in self._copy:   # the first view of another copy
            self._copy = set()
            node.republish(self.message)
            node.count("first_group_resent")
        self._copy.add(stream)


def report_counters(node, core: EffectorsCore, joiner: ViewJoiner, seen: dict) -> None:
    """Gauges of the joiner and the gate; counts of rejected and relabelled views since last time."""
    for name, value in joiner.counters.items():
        node.gauge(f"join.{name}", value)
    for name in ("rejected_views", "relabelled_views", "points_from_guesses", "points_as_labelled"):
        value = getattr(core, name)
        if value != seen.get(name, 0):
            node.count(name, value - seen.get(name, 0))
            seen[name] = value
    if core.gate is not None:
        node.gauge("motion_gated", core.gate.rejected)
