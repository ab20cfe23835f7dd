"""Graspable: an object a hand takes, carries and puts down on a support (docs/affordances.md).

States: ``idle`` (resting on a support) -> ``held`` (moves with the hand: its grasp point at the
hand) -> ``idle`` again when released.  ``lost`` is ``held`` with the hand unseen (the object stays
where it was).

Rules (seconds, metres):
- grasp: a free hand's mean position over the last ``dwell_s`` lies within ``reach_radius`` of the
  grasp point, the hand nearly still meanwhile (RMS spread under ``dwell_still_m``: a hand passing
  by does not grasp) (and ``requires``, if given, holds: another object's value >= min).
- carry: the object's grasp point is put at the hand; the hand gets the finger ``posture``.
- release only onto a support: once the object has been carried ``lift_m`` from where it was
  taken (so the grasp itself cannot release it), the hand keeps still for ``release_dwell_s``
  (RMS spread under ``still_m``) and the object's base is over a support surface and at most
  ``release_height_m`` above it (or up to 1.5 cm into it).  It is put on the surface there.
- a hand that put the object down takes it again only after its mean over ``dwell_s`` has been
  ``2 reach_radius`` away.
- put back: a release on the support the object started on, within ``home_snap_m`` of its start,
  puts it exactly on its start (its place on the shelf); 0 turns this off.
- hands out of sight (two cameras lose a hand at the edge of a view, or over the face):
  - a free hand that vanished within ``approach_m`` of the grasp point, having come 2 cm closer
    over its last ``dwell_s`` of sight, and stays unseen for ``dwell_s`` took the object (``grasp``
    with ``inferred: true``);
  - a held object stays where it was (``lost``) while its hand is unseen; once carried (armed),
    a hand unseen for ``release_dwell_s`` with the object over a support within
    ``release_height_m`` put it down there (``reason: hand_lost_at_support``);
  - unseen for ``lost_s``: it is put back where it was taken from (``reason: hand_lost``).
"""
from __future__ import annotations

import numpy as np

from kagami.runtime.body import HANDS

from .model import Affordance, Tick


class Graspable(Affordance):
    type = "graspable"
    DEFAULTS = {"reach_radius": 0.04, "dwell_s": 0.3, "posture": "grasp", "lift_m": 0.05,
                "release_height_m": 0.04, "release_dwell_s": 0.3, "still_m": 0.012, "lost_s": 4.0,
                "dwell_still_m": 0.02,
                "approach_m": 0.08, "home_snap_m": 0.0,
                "requires": None}

    def __init__(self, obj, params, scene):
        super().__init__(obj, params, scene)
        self.grasp_local = np.asarray(self.p["grasp"], float)
        self.taken_from: np.ndarray | None = None
        self.armed = False
        self.tilt = np.eye(3)            # set by a pourable while it tilts the object
        self.base_rotation = obj.rotation.copy()
        self.home = obj.position.copy()
        self.blocked: str | None = None  # the hand that just put it down, until it moves away

    def grasp_point(self) -> np.ndarray:
        return self.obj.position + self.obj.rotation @ self.grasp_local

    def allowed(self) -> bool:
        req = self.p["requires"]
        if not req:
            return True
        other = self.scene.objects[req["object"]]
        return float(other.values.get(req["value"], -np.inf)) >= float(req["min"])

    def step(self, tick: Tick) -> None:
        o = self.obj
        if o.held_by is None:
            if not self.allowed():
                return
            point = self.grasp_point()
            if self.blocked and (self.lost_hand(tick, self.blocked) or tick.history[self.blocked].window(
                    tick.t_s, self.p["dwell_s"]) is not None and not tick.history[self.blocked].mean_within(
                    tick.t_s, self.p["dwell_s"], point, 2 * self.p["reach_radius"])):
                self.blocked = None
            for hand in tick.free_hands():
                if hand == self.blocked:
                    continue
                hist = tick.history[hand]
                if hist.mean_within(tick.t_s, self.p["dwell_s"], point, self.p["reach_radius"]) and \
                        hist.still(tick.t_s, self.p["dwell_s"], self.p["dwell_still_m"]) is not None:
                    self._grasp(tick, hand, point, inferred=False)
                    return
            for hand in HANDS:                 # a hand that went out of sight at the object took it
                hist = tick.history[hand]
                if hand not in tick.owner and hand != self.blocked and tick.hands.get(hand) is None and \
                        self.p["dwell_s"] <= hist.lost_for(tick.t_s) <= self.p["lost_s"] and \
                        hist.vanished_near(tick.t_s, point, self.p["approach_m"], self.p["dwell_s"]):
                    self._grasp(tick, hand, point, inferred=True)
                    return
            return
        hand = o.held_by
        pos = tick.hands.get(hand)
        if pos is None:
            o.state = "lost"
            base = o.position.copy()
            surface = self.scene.support_under(base, self.p["release_height_m"], exclude=o.id) if self.armed else None
            if surface is not None and tick.history[hand].lost_for(tick.t_s) >= self.p["release_dwell_s"]:
                self._release(tick, np.array([base[0], base[1], surface.centre[2]]), "hand_lost_at_support",
                              surface.object)
            elif self.lost_hand(tick, hand):
                self._release(tick, self.taken_from, reason="hand_lost", support=None)
            return
        o.state = "held"
        o.rotation = self.tilt @ self.base_rotation
        o.position = pos - o.rotation @ self.grasp_local
        tick.postures[hand] = self.p["posture"]
        if not self.armed and np.linalg.norm(o.position - self.taken_from) > self.p["lift_m"]:
            self.armed = True
        if not self.armed:
            return
        still = tick.history[hand].still(tick.t_s, self.p["release_dwell_s"], self.p["still_m"])
        if still is None:
            return
        base = still - self.base_rotation @ self.grasp_local
        surface = self.scene.support_under(base, self.p["release_height_m"], exclude=o.id)
        if surface is not None:
            put = np.array([base[0], base[1], surface.centre[2]])
            self._release(tick, put, reason="put_down", support=surface.object)

    def _grasp(self, tick: Tick, hand: str, point: np.ndarray, inferred: bool) -> None:
        o = self.obj
        o.held_by, o.state = hand, "lost" if inferred else "held"
        tick.owner[hand] = o.id
        self.taken_from, self.armed = o.position.copy(), False
        tick.emit("grasp", o.id, hand, at=[float(v) for v in point], inferred=inferred)

    def _release(self, tick: Tick, where: np.ndarray, reason: str, support: str | None) -> None:
        o = self.obj
        hand = o.held_by
        if support is not None and np.linalg.norm(where - self.home) <= self.p["home_snap_m"]:
            where = self.home.copy()             # put back on its own place
        drop = float(o.position[2] - where[2])
        o.position, o.rotation, self.tilt = np.asarray(where, float).copy(), self.base_rotation.copy(), np.eye(3)
        o.held_by, o.state = None, "idle"
        tick.owner.pop(hand, None)
        self.blocked = hand if reason != "hand_lost" else None
        tick.emit("release", o.id, hand, reason=reason, support=support, drop_m=round(drop, 4),
                  at=[float(v) for v in o.position])
