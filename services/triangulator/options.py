"""The triangulator's typed options (resolved by the runtime from the graph and ``--set``)."""
from __future__ import annotations

import dataclasses

from kagami.runtime.errors import ConfigError

# Why 3 px: with 1-1.5 px of centroid noise the two-view residual stays under 3 px (no point is lost,
# `kagami bench triangulator --accuracy --source projected --noise-px 1.5`), while the studio's
# partly occluded hands give 3-5 px residuals with 2-5 cm 3D errors (end to end through the tracker).
SMOOTHING_DEFAULTS = {"min_cutoff": 1.0, "beta": 10.0, "d_cutoff": 1.0, "max_gap_s": 0.5}
# Why these: a clean hand blob's centroid lies within 0.3 px (median) of the hand's projection, a
# face's within 0.9 px (each view sees another part of the head); the polish starts at about 1.5
# times that (CMU clip, 3 cameras: hands 0.01-0.08 cm better at four placements, one hand 0.03 cm
# worse at the fifth, face within 0.01 cm; see docs/captured-motion.md)
ROBUST_DEFAULTS = {"face": 1.5, "hands": 0.5}
GATE_DEFAULTS = {"max_accel_m_s2": 50.0, "slack_m": 0.03, "relock_frames": 3, "max_gap_s": 0.5,
                 "max_speed_m_s": 6.0}


def _map_option(name: str, value, defaults: dict, off: str) -> dict | None:
    """None, or ``value`` (a map with keys among ``defaults``) over ``defaults``."""
    if value is None:
        return None
    if not isinstance(value, dict) or set(value) - set(defaults):
        raise ConfigError(f"triangulator option {name}={value!r}: give {off} or a map with "
                          f"keys among {', '.join(defaults)}")
    return {**defaults, **value}


@dataclasses.dataclass(frozen=True)
class Options:
    join: str = "seq"                   # seq: cameras share capture ticks | stamp: nearest stamp_ns
    deadline_ms: float = 40.0           # a group waits this long after its first view for the others (ms)
    stamp_tolerance_ms: float = 15.0    # join=stamp: widest stamp difference within a group (ms)
    max_reprojection_px: float = 3.0    # a view further off than this is rejected (pixels)
    min_blob_confidence: float = 0.2    # blobs below are not used (0.15 = a hidden hand's prediction)
    agree_labels: bool = True           # a view whose labels are permuted is corrected (labels.py)
    guess_max_px: float = 1.0           # a hidden hand's prediction fills a point the blobs leave missing
    #                                     when it meets a measured ray within this (px); 0: never
    smoothing: dict | None = None       # None | {min_cutoff: Hz, beta: Hz per m/s, d_cutoff: Hz, max_gap_s}
    motion_gate: dict | None = dataclasses.field(default_factory=dict)  # None (off) | {max_accel_m_s2,
    #                                     slack_m, relock_frames, max_gap_s, max_speed_m_s}: jumps -> missing
    robust: dict | None = dataclasses.field(default_factory=dict)  # None (off) | {face, hands}: px
    #                                     above which a view of a 3+-view point counts less (Huber)
    panel: str | None = "panel.yaml"    # the marker panel (relative to config/), or None for no panel
    panel_method: str = "triangulate"   # triangulate (corners + Kabsch) | pnp (per view, fused)
    cameras: str | None = None          # a cameras.yaml overriding the pipeline's rig
    poll_ms: float = 5.0                # longest wait for a message before checking deadlines (ms)

    def __post_init__(self):
        if self.join not in ("seq", "stamp"):
            raise ConfigError(f"triangulator option join={self.join!r}: give seq or stamp")
        if self.panel_method not in ("triangulate", "pnp"):
            raise ConfigError(f"triangulator option panel_method={self.panel_method!r}: give triangulate or pnp")
        for name, value in (("max_reprojection_px", self.max_reprojection_px), ("poll_ms", self.poll_ms),
                            ("deadline_ms", self.deadline_ms)):
            if not value > 0:
                raise ConfigError(f"triangulator option {name}={value}: must be > 0")
        _map_option("smoothing", self.smoothing, SMOOTHING_DEFAULTS, "null")
        _map_option("motion_gate", self.motion_gate, GATE_DEFAULTS, "null (off)")
        _map_option("robust", self.robust, ROBUST_DEFAULTS, "null (off)")

    @property
    def smoothing_settings(self) -> dict | None:
        return _map_option("smoothing", self.smoothing, SMOOTHING_DEFAULTS, "null")

    @property
    def gate_settings(self) -> dict | None:
        return _map_option("motion_gate", self.motion_gate, GATE_DEFAULTS, "null (off)")

    @property
    def robust_settings(self) -> dict | None:
        return _map_option("robust", self.robust, ROBUST_DEFAULTS, "null (off)")
