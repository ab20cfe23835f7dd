"""Hinged: a door turning about a vertical axis, opened by its knob (paper eq. 3, docs/affordances.md).

The object's origin is the hinge axis at knob height; its frame at angle q has the columns
``d(q)`` (along the door away from the hinge), up, ``n(q)`` (outer normal):
``d(q) = cos q closed_dir + sin q opens_toward``, ``n(q) = -sin q closed_dir + cos q opens_toward``.
The grip point — where the palm holds the knob — is
``p_o(q) = hinge + knob_radius d(q) + (knob_standoff + grip_standoff) n(q)``.

States ``closed`` / ``open`` (angle below or above ``open_deg``) and ``engaged`` (a hand holds the
knob).  Rules (metres, seconds, degrees):
- engage: a free hand's mean over ``dwell_s`` within ``engage_radius`` of ``p_o(q)``, the hand
  nearly still meanwhile (RMS spread under ``dwell_still_m``).
- while engaged: ``q* = argmin_q |p_o(q) - p_v|`` over ``range_deg`` (closed form: the hand's
  angle about the axis less the grip point's angular offset, clamped to the nearer end of the
  range), the door's angle is ``q*`` and the avatar's hand target is ``p_o(q*)`` (constrained, with
  the ``posture``), so the avatar's hand stays on the knob's arc when the user's goes past a stop.
- disengage: the user's hand is more than ``disengage_m`` from ``p_o(q*)``, or it has been lost
  for ``lost_s`` (until then the door holds and the avatar's hand stays on the knob).  A door let
  go within ``latch_deg`` of its closed stop shuts (a cabinet's catch).
"""
from __future__ import annotations

import math

import numpy as np

from .geometry import UP
from .model import Affordance, Tick


def wrap_deg(a: float) -> float:
    """``a`` wrapped into (-180, 180] degrees."""
    return -((-a + 180.0) % 360.0 - 180.0)


class Hinged(Affordance):
    type = "hinged"
    DEFAULTS = {"knob_standoff": 0.02, "grip_standoff": 0.0, "angle_deg": 0.0, "open_deg": 60.0,
                "engage_radius": 0.05, "dwell_s": 0.25, "disengage_m": 0.08, "lost_s": 1.0, "latch_deg": 8.0,
                "dwell_still_m": 0.02,
                "posture": "grasp"}

    def __init__(self, obj, params, scene):
        super().__init__(obj, params, scene)
        self.hinge = obj.position.copy()
        self.d0 = np.asarray(self.p["closed_dir"], float)
        self.n0 = np.asarray(self.p["opens_toward"], float)
        self.lo, self.hi = (float(v) for v in self.p["range_deg"])
        self.radius = float(self.p["knob_radius"])
        self.out = float(self.p["knob_standoff"]) + float(self.p["grip_standoff"])
        self.offset_deg = math.degrees(math.atan2(self.out, self.radius))
        self.set_angle(float(self.p["angle_deg"]))
        self.was_open = obj.values["angle_deg"] >= self.p["open_deg"]
        obj.state = "open" if self.was_open else "closed"

    def axes(self, q_deg: float) -> np.ndarray:
        q = math.radians(q_deg)
        d = math.cos(q) * self.d0 + math.sin(q) * self.n0
        n = -math.sin(q) * self.d0 + math.cos(q) * self.n0
        return np.stack([d, UP, n], axis=1)

    def grip_point(self, q_deg: float) -> np.ndarray:
        """(3,) p_o(q): where the palm holds the knob at door angle ``q_deg``."""
        ax = self.axes(q_deg)
        return self.hinge + self.radius * ax[:, 0] + self.out * ax[:, 2]

    def nearest_angle(self, hand: np.ndarray) -> float:
        """q* = argmin over range_deg of |p_o(q) - hand| (degrees)."""
        rel = np.asarray(hand, float) - self.hinge
        theta = math.degrees(math.atan2(rel @ self.n0, rel @ self.d0))
        mid = (self.lo + self.hi) / 2
        q = mid + wrap_deg(theta - self.offset_deg - mid)
        return min(self.hi, max(self.lo, q))

    def set_angle(self, q_deg: float) -> None:
        self.obj.values["angle_deg"] = float(q_deg)
        self.obj.rotation = self.axes(q_deg)

    def step(self, tick: Tick) -> None:
        o = self.obj
        q = o.values["angle_deg"]
        if o.held_by is None:
            knob = self.grip_point(q)
            for hand in tick.free_hands():
                hist = tick.history[hand]
                if hist.mean_within(tick.t_s, self.p["dwell_s"], knob, self.p["engage_radius"]) and \
                        hist.still(tick.t_s, self.p["dwell_s"], self.p["dwell_still_m"]) is not None:
                    o.held_by, o.state = hand, "engaged"
                    tick.owner[hand] = o.id
                    tick.emit("door_engage", o.id, hand, angle_deg=round(q, 2))
                    tick.constrain(hand, knob, self.p["posture"])
                    break
        else:
            hand = o.held_by
            pos = tick.hands.get(hand)
            if pos is not None:
                q_star = self.nearest_angle(pos)
                if np.linalg.norm(pos - self.grip_point(q_star)) > self.p["disengage_m"]:
                    self._disengage(tick, "hand_left")
                else:
                    self.set_angle(q_star)
            elif self.lost_hand(tick, hand):
                self._disengage(tick, "hand_lost")
            if o.held_by is not None:
                tick.constrain(hand, self.grip_point(o.values["angle_deg"]), self.p["posture"])
        q = o.values["angle_deg"]
        is_open = q >= self.p["open_deg"] if not self.was_open else q > self.lo + 2.0
        if is_open != self.was_open:
            tick.emit("door_open" if is_open else "door_closed", o.id, o.held_by, angle_deg=round(q, 2))
            self.was_open = is_open
        if o.held_by is None:
            o.state = "open" if self.was_open else "closed"

    def _disengage(self, tick: Tick, reason: str) -> None:
        o = self.obj
        if o.values["angle_deg"] <= self.lo + self.p["latch_deg"]:
            self.set_angle(self.lo)           # the catch: a door let go near its closed stop shuts
        tick.emit("door_release", o.id, o.held_by, reason=reason, angle_deg=round(o.values["angle_deg"], 2))
        tick.owner.pop(o.held_by, None)
        o.held_by = None
