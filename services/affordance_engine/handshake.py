"""A handshake agent: a small robot arm that offers its hand and shakes the user's (docs/affordances.md).

The robot: a column with a shoulder at ``shoulder`` (object frame), an upper arm and a forearm
(``links``, metres), a spherical hand.  Joint angles are solved each tick in closed form (yaw
about the column, shoulder pitch, elbow bend, elbow up) for wherever its hand is.

State machine (metres, m/s, seconds):
- ``rest``: the hand at ``rest``.  When a free user's hand comes within ``engage_m`` of the
  ``offer`` place -> ``reach`` (that hand is the partner).
- ``reach``: the robot's hand moves toward the partner's hand at ``reach_speed``; within
  ``contact_m`` -> ``shake`` (``handshake_start``).  If the partner's hand goes back out past
  ``1.5 engage_m`` or is lost for ``lost_s`` -> ``retreat`` (no handshake).
- ``shake``: the hands are clasped: the robot's hand is at the partner's hand every tick, the
  partner's posture is ``handshake``; vertical reversals of more than ``shake_m`` are counted as
  shakes.  While the partner's hand is unseen (up to ``lost_s``) the avatar's hand is held in the
  robot's (a constrained target).  When the partner's hand is ``release_m`` from where the shake began, or lost for
  ``lost_s`` -> ``retreat`` (``handshake_end`` with the shakes counted).
- ``retreat``: back to ``rest`` at ``retreat_speed``; it offers again only after the partner's hand
  has left ``engage_m`` of the offer place.
"""
from __future__ import annotations

import math

import numpy as np

from kagami.runtime.body import HANDS

from .geometry import segment_part
from .model import Affordance, Tick


class HandshakeAgent(Affordance):
    type = "handshake_agent"
    DEFAULTS = {"shoulder": [0.0, 0.0, 0.30], "links": [0.24, 0.24], "engage_m": 0.20, "contact_m": 0.03,
                "release_m": 0.12, "reach_speed": 0.35, "retreat_speed": 0.25, "shake_m": 0.015,
                "lost_s": 1.0, "link_radius": 0.022, "colour": [0.9, 0.55, 0.1, 1.0]}

    def __init__(self, obj, params, scene):
        super().__init__(obj, params, scene)
        self.offer = np.asarray(scene.places[self.p["offer"]], float)
        self.rest = np.asarray(self.p["rest"], float)
        self.shoulder = obj.position + obj.rotation @ np.asarray(self.p["shoulder"], float)
        self.l1, self.l2 = (float(v) for v in self.p["links"])
        self.hand = self.rest.copy()
        self.partner: str | None = None
        self.armed = {h: True for h in HANDS}
        self.shake_from: np.ndarray | None = None
        self.shakes, self._extreme, self._going = 0, None, 0
        obj.state = "rest"
        self._pose()

    def _clamp(self, point: np.ndarray) -> np.ndarray:
        v = point - self.shoulder
        n = float(np.linalg.norm(v))
        reach = 0.98 * (self.l1 + self.l2)
        return self.shoulder + v * (reach / n) if n > reach else point.copy()

    def _move(self, goal: np.ndarray, speed: float, dt: float) -> float:
        """Move the hand toward ``goal`` at ``speed``; the distance left (m)."""
        goal = self._clamp(goal)
        v = goal - self.hand
        n = float(np.linalg.norm(v))
        step = speed * dt
        self.hand = goal.copy() if n <= step else self.hand + v * (step / n)
        return max(0.0, n - step)

    def _count_shake(self, z: float) -> None:
        """Count a reversal of the vertical motion of more than ``shake_m`` as one shake."""
        if self._extreme is None:
            self._extreme, self._going = z, 0
        elif self._going == 0:
            if abs(z - self._extreme) > self.p["shake_m"]:
                self._going, self._extreme = (1 if z > self._extreme else -1), z
        elif (z - self._extreme) * self._going > 0:
            self._extreme = z
        elif abs(z - self._extreme) > self.p["shake_m"]:
            self.shakes += 1
            self._going, self._extreme = -self._going, z

    def step(self, tick: Tick) -> None:
        o, p = self.obj, self.p
        for h in HANDS:
            pos = tick.hands.get(h)
            if pos is not None and np.linalg.norm(pos - self.offer) > p["engage_m"] and h != self.partner:
                self.armed[h] = True
        if o.state == "rest":
            for h in tick.free_hands():
                if self.armed[h] and np.linalg.norm(tick.hands[h] - self.offer) <= p["engage_m"]:
                    self.partner, o.state, o.held_by = h, "reach", h
                    tick.owner[h] = o.id
                    self.armed[h] = False
                    break
        elif o.state == "reach":
            pos = tick.hands.get(self.partner)
            if pos is None:
                if self.lost_hand(tick, self.partner):
                    self._retreat(tick, None)
            elif np.linalg.norm(pos - self.offer) > 1.5 * p["engage_m"]:
                self._retreat(tick, None)
            else:
                tick.postures[self.partner] = "handshake"
                if self._move(pos, p["reach_speed"], tick.dt_s) <= p["contact_m"] and \
                        np.linalg.norm(self.hand - pos) <= p["contact_m"]:
                    o.state, self.shake_from = "shake", pos.copy()
                    self.shakes, self._extreme, self._going = 0, None, 0
                    tick.emit("handshake_start", o.id, self.partner,
                              gap_m=round(float(np.linalg.norm(self.hand - pos)), 4))
        elif o.state == "shake":
            pos = tick.hands.get(self.partner)
            if pos is None:
                if self.lost_hand(tick, self.partner):
                    self._retreat(tick, "hand_lost")
                else:                  # clasped: the avatar's unseen hand stays in the robot's
                    tick.constrain(self.partner, self.hand, "handshake")
            elif np.linalg.norm(pos - self.shake_from) > p["release_m"]:
                self._retreat(tick, "hand_left")
            else:
                self.hand = self._clamp(pos)
                self._count_shake(float(pos[2]))
                tick.postures[self.partner] = "handshake"
        elif o.state == "retreat":
            if self._move(self.rest, p["retreat_speed"], tick.dt_s) <= 1e-4:
                o.state = "rest"
        self._pose()

    def _retreat(self, tick: Tick, reason: str | None) -> None:
        o = self.obj
        if o.state == "shake":
            tick.emit("handshake_end", o.id, self.partner, reason=reason, shakes=self.shakes)
        tick.owner.pop(self.partner, None)
        o.state, o.held_by, self.partner = "retreat", None, None

    def _pose(self) -> None:
        """Joint angles for the current hand, and the link parts."""
        o, s = self.obj, self.shoulder
        v = self.hand - s
        yaw = math.atan2(v[1], v[0])
        horizontal = math.hypot(v[0], v[1])
        dist = min(float(np.linalg.norm(v)), self.l1 + self.l2 - 1e-6)
        cos_elbow = (self.l1 ** 2 + self.l2 ** 2 - dist ** 2) / (2 * self.l1 * self.l2)
        elbow = math.pi - math.acos(max(-1.0, min(1.0, cos_elbow)))
        pitch = math.atan2(v[2], horizontal) + math.acos(
            max(-1.0, min(1.0, (self.l1 ** 2 + dist ** 2 - self.l2 ** 2) / (2 * self.l1 * max(dist, 1e-6)))))
        e = s + self.l1 * np.array([math.cos(pitch) * math.cos(yaw), math.cos(pitch) * math.sin(yaw), math.sin(pitch)])
        o.values.update(yaw_deg=math.degrees(yaw), shoulder_deg=math.degrees(pitch),
                        elbow_deg=math.degrees(elbow), reach_m=float(np.linalg.norm(self.hand - self.rest)),
                        shakes=float(self.shakes))
        r, c = float(self.p["link_radius"]), self.p["colour"]
        o.extra_parts = [segment_part("upper_arm", s, e, r, c), segment_part("forearm", e, self.hand, r * 0.85, c),
                         {"name": "hand", "shape": "sphere", "size": [0.03, 0.03, 0.03],
                          "position": [float(x) for x in self.hand], "rotation": [1.0, 0.0, 0.0, 0.0],
                          "colour": [float(x) for x in c]}]
