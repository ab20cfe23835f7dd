"""The engine's shared state: objects, the tick every affordance steps in, and supports.

An :class:`ObjectState` is one virtual object (pose, state, holder, values, local parts).  An
affordance (one module per type) reads the :class:`Tick` — the measured hands and face, their recent
past, the panel — and changes its object, claims or frees hands, overrides hand targets
(``Tick.constrain``) and postures, and emits events.  World frame, metres, seconds.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from kagami.runtime.body import HANDS

from .geometry import rot_z


@dataclasses.dataclass
class ObjectState:
    """One virtual object.

    Attributes:
        id: its name in the scene file; kind: e.g. "teapot".
        position: (3,) origin, world metres; rotation: (3, 3) local -> world.
        home: (3,) where it started (a graspable's place on its support).
        state: the affordance state ("idle", "held", "engaged", "shaking", ...).
        held_by: None or the hand holding/engaging it.
        values: name -> float (fill, angle_deg, ...).
        parts: the local parts as written in the scene file.
        overrides: part name -> replaced fields this tick (e.g. the tea level's size).
        extra_parts: world-placed parts an affordance builds itself (the robot's links).
    """

    id: str
    kind: str
    position: np.ndarray
    rotation: np.ndarray
    home: np.ndarray
    state: str = "idle"
    held_by: str | None = None
    values: dict = dataclasses.field(default_factory=dict)
    parts: list = dataclasses.field(default_factory=list)
    overrides: dict = dataclasses.field(default_factory=dict)
    extra_parts: list = dataclasses.field(default_factory=list)

    @classmethod
    def from_spec(cls, oid: str, spec: dict) -> "ObjectState":
        pos = np.asarray(spec["position"], float)
        return cls(id=oid, kind=str(spec["kind"]), position=pos.copy(),
                   rotation=rot_z(float(spec.get("yaw_deg", 0.0))), home=pos.copy(),
                   parts=list(spec.get("parts") or []))


@dataclasses.dataclass
class Tick:
    """What one tick of the engine sees and produces.

    Attributes:
        t_s: capture time, seconds; dt_s: since the previous tick (0 on the first).
        seq: the capture tick.
        hands: hand -> (3,) measured position or None (lost).
        face: (3,) the face, or its last place while lost for up to ``FACE_HOLD_S``; or None.
        panel: the effectors' panel (position, rotation, angle_deg, ...) or None.
        history: hand -> its :class:`HandHistory` (including this tick).
        owner: hand -> object id holding/engaging it (persistent across ticks, shared).
        targets: hand -> (3,) constrained target (set by an affordance this tick).
        postures: hand -> posture name (set by an affordance this tick).
        events: what happened this tick: ``(type, object, hand, detail)``.
    """

    t_s: float
    dt_s: float
    seq: int
    hands: dict
    face: np.ndarray | None
    panel: dict | None
    history: dict
    owner: dict
    targets: dict = dataclasses.field(default_factory=dict)
    postures: dict = dataclasses.field(default_factory=dict)
    events: list = dataclasses.field(default_factory=list)

    def emit(self, kind: str, obj: str, hand: str | None = None, **detail) -> None:
        self.events.append((kind, obj, hand, detail))

    def free_hands(self):
        """The hands seen this tick that hold or engage nothing, in HANDS order."""
        return [h for h in HANDS if self.hands.get(h) is not None and h not in self.owner]

    def constrain(self, hand: str, point: np.ndarray, posture: str | None = None) -> None:
        self.targets[hand] = np.asarray(point, float)
        if posture:
            self.postures[hand] = posture


class Affordance:
    """Base of the affordance types: ``step(tick)`` once per tick, ``values()`` to publish."""

    type = ""
    DEFAULTS: dict = {}

    def __init__(self, obj: ObjectState, params: dict, scene: "SceneState"):
        self.obj = obj
        self.p = {**self.DEFAULTS, **params}
        self.scene = scene

    def step(self, tick: Tick) -> None:       # pragma: no cover - every type overrides it
        raise NotImplementedError

    def lost_hand(self, tick: Tick, hand: str) -> bool:
        """True when ``hand`` is unseen now and was last seen more than ``lost_s`` ago."""
        last = tick.history[hand].last_seen_s
        return tick.hands.get(hand) is None and (last is None or tick.t_s - last > self.p["lost_s"])


@dataclasses.dataclass
class Surface:
    """A horizontal support surface: centre (3,) of its top, its rotation, [x, y] extents."""

    object: str
    centre: np.ndarray
    rotation: np.ndarray
    size: tuple

    def below(self, base: np.ndarray, height_m: float, margin_m: float = 0.0) -> float | None:
        """How far ``base`` (3,) sits above this surface (m) when it is over the surface and at
        most ``height_m`` above it (or up to 1.5 cm into it); None otherwise."""
        local = self.rotation.T @ (np.asarray(base, float) - self.centre)
        if abs(local[0]) > self.size[0] / 2 + margin_m or abs(local[1]) > self.size[1] / 2 + margin_m:
            return None
        return float(local[2]) if -0.015 <= local[2] <= height_m else None


@dataclasses.dataclass
class SceneState:
    """Every object and the support surfaces of one scene."""

    name: str
    objects: dict
    surfaces: list
    places: dict
    affordances: dict = dataclasses.field(default_factory=dict)   # (object id, type) -> Affordance

    def affordance(self, oid: str, kind: str):
        """The ``kind`` affordance of object ``oid`` (the scene loader checked it exists)."""
        return self.affordances[(oid, kind)]

    def support_under(self, base: np.ndarray, height_m: float, exclude: str) -> Surface | None:
        """The nearest surface under ``base`` (not of ``exclude``) it may be put down on."""
        found = [(s.below(base, height_m), s) for s in self.surfaces if s.object != exclude]
        found = [(d, s) for d, s in found if d is not None]
        return min(found, key=lambda x: x[0])[1] if found else None
