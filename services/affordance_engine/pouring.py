"""Pourable, fillable, drinkable: the tea (docs/affordances.md).

The effectors carry no hand orientation, so the tilt of a held pourable is the engine's: it tilts
toward a fillable of its ``into`` list while the holding hand is over that fillable — within
``pour_radius`` of its axis horizontally, ``height_range`` [min, max] above its rim — at
``tilt_rate_deg_s`` up to ``max_tilt_deg``, and back upright at the same rate anywhere else.
Above ``tilt_threshold_deg`` it pours (``pour_start`` / ``pour_stop``): the fillable's ``fill``
(0..1) rises at ``flow_rate`` per second.  While the holding hand is out of sight the tilt and the
pouring carry on as they were.

A drinkable (graspable and fillable) is drunk while it is held with the hand's mean position over
``dwell_s`` within ``near_face_m`` of the face: one ``drink`` event per approach (re-armed when the
hand is ``rearm_m`` from the face), the fill falling at ``sip_rate`` per second meanwhile.  A hand
over the face is often lost by the tracker (it merges with the face): a holding hand that vanished
within ``lost_near_m`` of the face, approaching it, and stays unseen ``dwell_s`` is drinking too.
"""
from __future__ import annotations

import math

import numpy as np

from .geometry import UP, rot_axis
from .model import Affordance, Tick


class Fillable(Affordance):
    """Holds ``fill`` (0..1); draws its liquid as the part ``liquid`` of the current height."""

    type = "fillable"
    DEFAULTS = {"level": 0.0, "rim": 0.09, "liquid": None}

    def __init__(self, obj, params, scene):
        super().__init__(obj, params, scene)
        obj.values["fill"] = float(self.p["level"])

    def add(self, amount: float) -> float:
        """Change the fill by ``amount`` (clamped to 0..1); returns the change made."""
        old = self.obj.values["fill"]
        self.obj.values["fill"] = min(1.0, max(0.0, old + amount))
        return self.obj.values["fill"] - old

    def rim_point(self) -> np.ndarray:
        return self.obj.position + self.obj.rotation @ np.array([0.0, 0.0, self.p["rim"]])

    def step(self, tick: Tick) -> None:
        liquid = self.p["liquid"]
        if not liquid:
            return
        h = max(1e-3, self.obj.values["fill"] * float(liquid["height"]))
        r = float(liquid["radius"])
        self.obj.overrides["tea"] = {"size": [r, r, h], "at": [0.0, 0.0, float(liquid["bottom"]) + h / 2],
                                     "colour": liquid["colour"] if self.obj.values["fill"] > 0 else [0, 0, 0, 0]}


class Pourable(Affordance):
    type = "pourable"
    DEFAULTS = {"pour_radius": 0.12, "height_range": [0.08, 0.40], "tilt_rate_deg_s": 90.0,
                "max_tilt_deg": 70.0, "tilt_threshold_deg": 45.0, "flow_rate": 0.4}

    def __init__(self, obj, params, scene):
        super().__init__(obj, params, scene)
        obj.values["tilt_deg"] = 0.0
        self.pouring_into: str | None = None
        self.poured = 0.0
        self.direction = np.array([1.0, 0.0, 0.0])

    def _over(self, hand_pos: np.ndarray):
        """(fillable affordance, horizontal direction to it) the hand is over, or (None, None)."""
        lo, hi = self.p["height_range"]
        for oid in self.p["into"]:
            fill = self.scene.affordance(oid, "fillable")
            rim = fill.rim_point()
            d = rim[:2] - hand_pos[:2]
            if np.linalg.norm(d) <= self.p["pour_radius"] and lo <= hand_pos[2] - rim[2] <= hi:
                return fill, np.array([d[0], d[1], 0.0])
        return None, None

    def step(self, tick: Tick) -> None:
        o = self.obj
        grasp = self.scene.affordance(o.id, "graspable")
        hand = o.held_by
        if hand is not None and tick.hands.get(hand) is None:     # out of sight: it carries on as it was
            if self.pouring_into is not None:
                self.poured += self.scene.affordance(self.pouring_into, "fillable").add(self.p["flow_rate"] * tick.dt_s)
            return
        tilt = o.values["tilt_deg"]
        target, rate = None, self.p["tilt_rate_deg_s"] * tick.dt_s
        if hand is not None:
            target, d = self._over(tick.hands[hand])
            if d is not None and np.linalg.norm(d) > 1e-3:
                self.direction = d / np.linalg.norm(d)
        if hand is None:
            tilt = 0.0
        elif target is not None:
            tilt = min(self.p["max_tilt_deg"], tilt + rate)
        else:
            tilt = max(0.0, tilt - rate)
        o.values["tilt_deg"] = tilt
        grasp.tilt = rot_axis(np.cross(UP, self.direction), math.radians(tilt)) if tilt > 0 else np.eye(3)
        pouring = tilt >= self.p["tilt_threshold_deg"] and target is not None
        if pouring and self.pouring_into is None:
            self.pouring_into, self.poured = target.obj.id, 0.0
            tick.emit("pour_start", o.id, hand, into=target.obj.id, tilt_deg=round(tilt, 1))
        elif not pouring and self.pouring_into is not None:
            tick.emit("pour_stop", o.id, hand, into=self.pouring_into, poured=round(self.poured, 3),
                      fill=round(self.scene.objects[self.pouring_into].values["fill"], 3))
            self.pouring_into = None
        if self.pouring_into is not None:
            self.poured += self.scene.affordance(self.pouring_into, "fillable").add(self.p["flow_rate"] * tick.dt_s)
            o.state = "pouring"


class Drinkable(Affordance):
    type = "drinkable"
    DEFAULTS = {"near_face_m": 0.13, "dwell_s": 0.4, "sip_rate": 0.3, "rearm_m": 0.25, "lost_near_m": 0.20}

    def __init__(self, obj, params, scene):
        super().__init__(obj, params, scene)
        self.armed = True
        self.drinking = False

    def step(self, tick: Tick) -> None:
        o, hand = self.obj, self.obj.held_by
        if hand is None or tick.face is None:
            self.drinking = False
            return
        pos = tick.hands.get(hand)
        if pos is not None and np.linalg.norm(pos - tick.face) > self.p["rearm_m"]:
            self.armed = True
        hist = tick.history[hand]
        near = hist.mean_within(tick.t_s, self.p["dwell_s"], tick.face, self.p["near_face_m"]) or (
            pos is None and hist.lost_for(tick.t_s) >= self.p["dwell_s"]
            and hist.vanished_near(tick.t_s, tick.face, self.p["lost_near_m"], self.p["dwell_s"]))
        if near and self.armed:
            self.armed = False
            tick.emit("drink", o.id, hand, fill=round(o.values.get("fill", 0.0), 3))
        self.drinking = near
        if near:
            self.scene.affordance(o.id, "fillable").add(-self.p["sip_rate"] * tick.dt_s)
            o.state = "drinking"
