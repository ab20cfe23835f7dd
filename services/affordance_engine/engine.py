"""The affordance engine: every object of a scene stepped once per tick (pure: no sockets).

``Engine(scene_file).step(effectors_body, t_s, seq)`` takes the triangulator's ``effectors`` body
(docs/contracts.md) and returns a :class:`Step` with the three bodies the service publishes:
``targets`` (where the avatar's hands must be: the measured points except where an affordance
constrains them, with finger postures), ``scene`` (every object's full state and drawable parts)
and ``events`` (the transitions of this tick).  Time is the capture time in seconds; the scene's
``t_s`` counts from the first tick.
"""
from __future__ import annotations

import dataclasses
import logging
import math

import numpy as np

from kagami.runtime.body import EFFECTORS, HANDS
from kagami.runtime.errors import MessageError

from .geometry import HandHistory, place_parts
from .graspable import Graspable
from .handshake import HandshakeAgent
from .hinged import Hinged
from .model import ObjectState, SceneState, Surface, Tick
from .pouring import Drinkable, Fillable, Pourable
from .scene_file import SceneFile
from .turntable import Turntable

log = logging.getLogger(__name__)

#: the affordance types in the order they step within a tick
TYPES = {"turntable": Turntable, "hinged": Hinged, "graspable": Graspable, "handshake_agent": HandshakeAgent,
         "pourable": Pourable, "drinkable": Drinkable, "fillable": Fillable}
MAX_DT_S = 0.2              # a longer gap between ticks counts as this long (no jumps after a stall)
DEFAULT_POSTURE = "relaxed"
FACE_HOLD_S = 2.0           # the rules use the face's last place this long after it is lost (a hand
                            #   over the face hides it), seconds


@dataclasses.dataclass
class Step:
    """One tick's output: the bodies of ``targets``, ``scene`` and each ``events`` message, and
    the problems found in the input (malformed points, counted by the shell)."""

    targets: dict
    scene: dict
    events: list
    problems: list


def _point(value, name: str, problems: list) -> np.ndarray | None:
    """The (3,) position of an effectors point, or None (unseen or malformed: noted in problems)."""
    if value is None:
        return None
    try:
        pos = np.asarray(value["position"], float)
    except (TypeError, KeyError, ValueError):
        problems.append(f"points.{name}: expected null or {{position: [x, y, z]}}, got {value!r:.80}")
        return None
    if pos.shape != (3,) or not np.all(np.isfinite(pos)):
        problems.append(f"points.{name}.position: expected 3 finite numbers (metres), got {pos.tolist()!r:.80}")
        return None
    return pos


def _panel(value, problems: list) -> dict | None:
    if value is None:
        return None
    try:
        out = {"position": np.asarray(value["position"], float), "angle_deg": float(value["angle_deg"])}
    except (TypeError, KeyError, ValueError):
        problems.append("panel: expected null or {position: [3], angle_deg, ...}")
        return None
    if out["position"].shape != (3,) or not np.all(np.isfinite(out["position"])) or not math.isfinite(out["angle_deg"]):
        problems.append("panel: position must be 3 finite numbers and angle_deg finite")
        return None
    return out


class Engine:
    """The objects of one scene and their affordances.

    Args:
        scene: a validated :class:`SceneFile`.
        history_s: how much of each hand's past is kept for the dwell rules, seconds.
    """

    def __init__(self, scene: SceneFile, history_s: float = 2.0):
        self.name = scene.name
        objects = {oid: ObjectState.from_spec(oid, spec) for oid, spec in scene.objects.items()}
        surfaces = []
        for oid, spec in scene.objects.items():
            for s in ((spec.get("affordances") or {}).get("support") or {}).get("surfaces", []):
                o = objects[oid]
                surfaces.append(Surface(oid, o.position + o.rotation @ np.asarray(s.get("at", (0, 0, 0)), float),
                                        o.rotation, tuple(float(v) for v in s["size"])))
        self.state = SceneState(scene.name, objects, surfaces, dict(scene.places))
        self.affordances = []
        for kind, cls in TYPES.items():
            for oid, spec in scene.objects.items():
                params = (spec.get("affordances") or {}).get(kind)
                if params is not None:
                    aff = cls(objects[oid], params, self.state)
                    self.state.affordances[(oid, kind)] = aff
                    self.affordances.append(aff)
        self.history = {h: HandHistory(history_s) for h in HANDS}
        self.owner: dict = {}
        self.t0: float | None = None
        self.last_t: float | None = None
        self.postures = {h: DEFAULT_POSTURE for h in HANDS}
        self.last_face: tuple | None = None

    def step(self, effectors: dict, t_s: float, seq: int = 0) -> Step:
        """One tick: ``effectors`` body in, the three output bodies out.

        Raises MessageError when the body is not an effectors body at all (no ``points`` map);
        a malformed point is treated as unseen and reported in ``Step.problems``.
        """
        if not isinstance(effectors, dict) or not isinstance(effectors.get("points"), dict):
            raise MessageError("effectors body needs a 'points' map {face, left_hand, right_hand}")
        problems: list[str] = []
        pts = effectors["points"]
        seen = {name: _point(pts.get(name), name, problems) for name in EFFECTORS}
        panel = _panel(effectors.get("panel"), problems)
        t_s = float(t_s)
        if self.t0 is None:
            self.t0 = t_s
        dt = 0.0 if self.last_t is None else min(MAX_DT_S, max(0.0, t_s - self.last_t))
        self.last_t = t_s
        t_rel = t_s - self.t0
        for h in HANDS:
            self.history[h].add(t_rel, seen[h])
        if seen["face"] is not None:
            self.last_face = (t_rel, seen["face"])
        face = self.last_face[1] if self.last_face and t_rel - self.last_face[0] <= FACE_HOLD_S else None
        tick = Tick(t_s=t_rel, dt_s=dt, seq=seq, hands={h: seen[h] for h in HANDS}, face=face,
                    panel=panel, history=self.history, owner=self.owner)
        for aff in self.affordances:
            aff.step(tick)
        return Step(self._targets(pts, seen, tick), self._scene(t_rel), self._events(tick, t_rel), problems)

    # --- output bodies ---------------------------------------------------------------------------
    def _targets(self, pts: dict, seen: dict, tick: Tick) -> dict:
        points = {}
        for name in EFFECTORS:
            if name in tick.targets:
                points[name] = {"position": [float(v) for v in tick.targets[name]], "constrained": True}
            elif seen[name] is not None:
                src = pts[name]
                point = {"position": [float(v) for v in seen[name]], "constrained": False}
                for key in ("residual_px", "confidence"):
                    if isinstance(src.get(key), (int, float)):
                        point[key] = float(src[key])
                if isinstance(src.get("views"), list):
                    point["views"] = [str(v) for v in src["views"]]
                points[name] = point
            else:
                points[name] = None
        for h in HANDS:
            self.postures[h] = tick.postures.get(h, DEFAULT_POSTURE)
        return {"points": points, "postures": dict(self.postures), "source": "affordance-engine"}

    def _scene(self, t_rel: float) -> dict:
        objects = {}
        for oid, o in self.state.objects.items():
            parts = place_parts(o.parts, o.position, o.rotation, o.overrides) + list(o.extra_parts)
            objects[oid] = {"kind": o.kind, "state": o.state, "held_by": o.held_by,
                            "position": [float(v) for v in o.position],
                            "values": {k: float(v) for k, v in o.values.items()}, "parts": parts}
        return {"name": self.name, "t_s": float(t_rel), "objects": objects}

    def _events(self, tick: Tick, t_rel: float) -> list:
        out = []
        for kind, obj, hand, detail in tick.events:
            log.info("%s: %s %s%s at %.2f s", self.name, kind, obj, f" ({hand})" if hand else "", t_rel)
            out.append({"type": kind, "object": obj, "hand": hand, "scene": self.name, "t_s": float(t_rel),
                        "detail": detail})
        return out
