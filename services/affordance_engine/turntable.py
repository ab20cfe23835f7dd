"""Turntable: a disk on the desk driven by the marker panel's angle (paper §3.3, docs/affordances.md).

The disk's angle is ``angle_deg + gain (a - a0)``: ``a`` the panel's angle about its normal
(config/panel.yaml's convention, from the triangulator's ``effectors.panel.angle_deg``), unwrapped
over the run so it turns on past +-180 degrees, ``a0`` the panel's angle when it was first seen
(the offset at start).  While the panel is unseen the disk holds its angle; when it is seen again
the disk carries on from where the panel is (the offset is kept).  States: ``driven`` (the panel
is seen), ``idle`` (unseen for ``lost_s``).  Hands within ``grip_radius`` of the panel's centre get
the ``grasp`` posture (they hold the panel).
"""
from __future__ import annotations

from kagami.runtime.body import HANDS

import numpy as np

from .geometry import rot_z
from .hinged import wrap_deg
from .model import Affordance, Tick


class Turntable(Affordance):
    type = "turntable"
    DEFAULTS = {"angle_deg": 0.0, "gain": 1.0, "grip_radius": 0.22, "lost_s": 0.5}

    def __init__(self, obj, params, scene):
        super().__init__(obj, params, scene)
        self.base_rotation = obj.rotation.copy()
        self.first: float | None = None       # the panel's angle when first seen (unwrapped)
        self.last: float | None = None        # the last unwrapped panel angle
        self.last_seen_s: float | None = None
        self._set(float(self.p["angle_deg"]))
        obj.state = "idle"

    def _set(self, angle: float) -> None:
        self.obj.values["angle_deg"] = float(angle)
        self.obj.rotation = rot_z(angle) @ self.base_rotation

    def step(self, tick: Tick) -> None:
        o, panel = self.obj, tick.panel
        if panel is None:
            if self.last_seen_s is not None and tick.t_s - self.last_seen_s > self.p["lost_s"] and o.state == "driven":
                o.state = "idle"
                tick.emit("turntable_release", o.id, None, angle_deg=round(o.values["angle_deg"], 2))
            return
        raw = float(panel["angle_deg"])
        a = raw if self.last is None else self.last + wrap_deg(raw - self.last)
        if self.first is None:
            self.first = a
        self.last, self.last_seen_s = a, tick.t_s
        if o.state != "driven":
            o.state = "driven"
            tick.emit("turntable_engage", o.id, None, panel_deg=round(raw, 2))
        self._set(float(self.p["angle_deg"]) + float(self.p["gain"]) * (a - self.first))
        centre = np.asarray(panel["position"], float)
        for hand in HANDS:
            pos = tick.hands.get(hand)
            if pos is not None and hand not in tick.owner and np.linalg.norm(pos - centre) <= self.p["grip_radius"]:
                tick.postures[hand] = "grasp"
