"""The capture service's typed options (resolved by the runtime from the graph and ``--set``)."""
from __future__ import annotations

import dataclasses

from kagami.runtime.pacing import FlowSettings, parse_rate


@dataclasses.dataclass(frozen=True)
class Options:
    source: str = "synthetic"               # synthetic | camera:<ids> | video:<dir>
    scenario: str = "tea"                   # synthetic studio scenario
    rate: float | str | None = None         # None (the source's fps) | ticks per second | "max"
    loop: bool | None = None                # restart a finite source at its end (None: the synthetic
                                            #   studio loops its script, a video folder ends)
    seed: int = 0                           # synthetic studio randomness
    fps: float = 30.0                       # synthetic studio frame rate (frames per second)
    performer_height_m: float | None = None  # synthetic studio: the performer's height (None: 1.70 m)
    noise: bool = True                      # synthetic studio: sensor noise, blur and light drift
    motion: str | None = None               # synthetic studio: captured motion file in place of the script
    place: str | None = None                # synthetic studio: "X,Y[,YAW]" where the performer is (m, deg)
    enter_s: float = 0.0                    # synthetic studio: the performer enters after this (s)
    cameras: str | None = None              # cameras.yaml overriding ctx.rig (required for camera:<ids>)
    max_frames: int | None = None           # stop after this many ticks
    flow_window: int = FlowSettings.window              # rate max: ticks in flight ahead of the sinks
    flow_timeout_s: float = FlowSettings.timeout_s      # rate max: give up waiting for the sinks (s)
    start_wait_s: float = FlowSettings.start_wait_s     # with sinks: re-send the first tick until they report it (s)
    resend_s: float = FlowSettings.resend_s             #   ... every this many seconds
    end_wait_s: float = FlowSettings.end_wait_s         # at the end: wait this long for the last seq (s)
    verify: bool = True                     # video: decode every file at open to find truncation early
    reconnect_min_s: float = 0.5            # camera: first reconnect delay (s)
    reconnect_max_s: float = 8.0            # camera: reconnect delay cap (s)

    def __post_init__(self):
        object.__setattr__(self, "rate", parse_rate(self.rate))  # ConfigError naming a bad rate

    @property
    def flow(self) -> FlowSettings:
        return FlowSettings(window=self.flow_window, timeout_s=self.flow_timeout_s,
                            start_wait_s=self.start_wait_s, resend_s=self.resend_s,
                            end_wait_s=self.end_wait_s)
