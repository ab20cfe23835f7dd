"""Keyframed scripts of the synthetic studio (the ``studio:`` block of ``config/scenes/<scenario>.yaml``).

A script is a list of keys; each key sets some channels at time ``t`` (seconds) and names the phase
that *starts* at it (``truth.phase`` until the next key).  Channels a key omits keep their previous
value, so a key with only ``t`` and ``phase`` holds the pose.  Between two keys every channel moves
on a minimum-jerk profile (zero velocity and acceleration at both keys).  The first key is at 0 and
must set the hands; the last key is at ``duration_s`` and should equal the first so the loop is
smooth.

Channels of a key::

    torso: {lean: deg forward, turn: deg toward the person's left, tilt: deg toward the left}
    head:  {yaw: deg toward the left, pitch: deg down}          (relative to the torso)
    door:  {angle: deg open}     (scenes with a hinged object ``door``)
    left / right:  {at: [x, y, z], from: world | face | panel | door, palm: [x, y, z],
                    palm_from: world | panel}
        at: the palm point, metres; world coordinates, or an offset from the face point (world
        axes), from the panel's centre (panel axes: x long side, y up, z normal to the cameras) or
        from the door's knob at the current door angle (door axes: along the door away from the
        hinge, up, the door's outer normal)
        palm: the direction the palm faces (default [0, 0, -1]: palm down)
    panel: {position: [x, y, z], angle: deg about its normal, tilt: deg back toward the cameras}
"""
from __future__ import annotations

import dataclasses
import logging
from pathlib import Path

import numpy as np

from kagami.runtime.errors import ConfigError

log = logging.getLogger(__name__)

_SCALARS = {("torso", "lean"): "lean_deg", ("torso", "turn"): "turn_deg",
            ("torso", "tilt"): "tilt_deg", ("head", "yaw"): "head_yaw_deg",
            ("head", "pitch"): "head_pitch_deg", ("door", "angle"): "door_deg"}
_ANCHORS = ("world", "face", "panel", "door")


def minimum_jerk(s: float) -> float:
    """Minimum-jerk blend 10 s^3 - 15 s^4 + 6 s^5 of a segment fraction s in [0, 1]."""
    s = min(max(s, 0.0), 1.0)
    return s * s * s * (10 - 15 * s + 6 * s * s)


@dataclasses.dataclass
class Key:
    t: float
    phase: str
    scalars: dict[str, float]
    hands: dict[str, dict]
    panel: dict | None


class Script:
    """One scenario's script.

    Attributes:
        name: scenario name.
        duration_s: length of one pass, seconds.
        keys: the filled-in keys (every channel set), sorted by time.
        objects: the virtual objects the performer reaches for (name -> dict, world metres).
        source: the file it came from.
    """

    def __init__(self, doc: dict, source: str = "<memory>", name: str | None = None):
        self.source = source
        try:
            self.name = str(name or doc["name"])
            self.duration_s = float(doc["duration_s"])
            self.objects = dict(doc.get("objects") or {})
            raw = list(doc["keys"])
        except (KeyError, TypeError, ValueError) as exc:
            raise ConfigError(f"{source}: a studio script needs name, duration_s and keys ({exc})") from exc
        self.keys = self._fill(raw)
        self._times = np.array([k.t for k in self.keys])

    @classmethod
    def load(cls, scenario: str, directory: str | Path | None = None) -> "Script":
        """The ``studio:`` script of the scene file ``config/scenes/<scenario>.yaml`` (or
        ``<directory>/<scenario>.yaml``), validated with the whole scene file; ``objects`` are the
        scene's objects and places (kagami.affordance_engine.scene_file, one definition)."""
        from kagami.affordance_engine.scene_file import load_scene_file, scene_path

        path = Path(directory) / f"{scenario}.yaml" if directory else scene_path(scenario)
        if not path.is_file():
            raise ConfigError(f"{path}: no studio script for scenario {scenario!r}; "
                              f"add config/scenes/{scenario}.yaml or pick another --scenario")
        scene = load_scene_file(path)
        doc = {"name": scenario, "duration_s": scene.studio["duration_s"], "keys": scene.studio["keys"],
               "objects": scene.studio_objects()}
        return cls(doc, source=str(path), name=scenario)

    # --- parsing -----------------------------------------------------------------------------
    def _fill(self, raw: list) -> list[Key]:
        where = self.source
        scalars = {v: 0.0 for v in _SCALARS.values()}
        hands: dict[str, dict] = {}
        panel: dict | None = None
        keys: list[Key] = []
        for i, item in enumerate(raw):
            if not isinstance(item, dict) or "t" not in item:
                raise ConfigError(f"{where}: key {i} must be a mapping with a time 't'")
            t = float(item["t"])
            if keys and t <= keys[-1].t:
                raise ConfigError(f"{where}: key {i} at t={t} s is not after the previous key "
                                  f"({keys[-1].t} s); keys must be in increasing time")
            for (group, name), channel in _SCALARS.items():
                if name in (item.get(group) or {}):
                    scalars[channel] = float(item[group][name])
            for side in ("left", "right"):
                if side in item:
                    hands[side] = self._hand(hands.get(side), item[side], f"{where}: key {i} {side}")
            if "panel" in item:
                p = item["panel"]
                panel = None if p is None else {
                    "position": np.asarray((p or {}).get("position", (panel or {}).get("position")),
                                           float),
                    "angle": float(p.get("angle", (panel or {}).get("angle", 0.0))),
                    "tilt": float(p.get("tilt", (panel or {}).get("tilt", 0.0)))}
                if panel is not None and panel["position"].shape != (3,):
                    raise ConfigError(f"{where}: key {i}: panel.position must be [x, y, z]")
            if set(hands) != {"left", "right"}:
                raise ConfigError(f"{where}: key {i}: both hands need a target by the first key")
            keys.append(Key(t, str(item.get("phase", keys[-1].phase if keys else "rest")),
                            dict(scalars), {s: dict(h) for s, h in hands.items()},
                            None if panel is None else dict(panel)))
        if not keys or keys[0].t != 0.0:
            raise ConfigError(f"{where}: the first key must be at t = 0")
        if abs(keys[-1].t - self.duration_s) > 1e-9:
            raise ConfigError(f"{where}: the last key is at {keys[-1].t} s but duration_s is "
                              f"{self.duration_s}; end the script with a key at duration_s")
        return keys

    @staticmethod
    def _hand(prev: dict | None, spec: dict, where: str) -> dict:
        if not isinstance(spec, dict):
            raise ConfigError(f"{where}: expected a mapping like {{at: [x, y, z]}}")
        out = dict(prev or {"from": "world", "palm": np.array([0.0, 0.0, -1.0]),
                            "palm_from": "world"})
        if "at" in spec:
            out["at"] = np.asarray(spec["at"], float)
            out["from"] = str(spec.get("from", "world"))
        if "palm" in spec:
            out["palm"] = np.asarray(spec["palm"], float)
            out["palm_from"] = str(spec.get("palm_from", "world"))
        if "at" not in out or out["at"].shape != (3,):
            raise ConfigError(f"{where}: 'at' must be [x, y, z] metres")
        if out["from"] not in _ANCHORS or out["palm_from"] not in ("world", "panel"):
            raise ConfigError(f"{where}: 'from' must be one of {_ANCHORS}, 'palm_from' world|panel")
        return out

    # --- sampling ----------------------------------------------------------------------------
    def sample(self, t: float) -> dict:
        """The channels at time t (seconds in [0, duration_s]).

        Returns a dict: the five scalar channels (degrees), ``phase``, ``keys`` = (key a, key b,
        blend s in [0, 1]) for the hands and the panel.
        """
        k = int(np.searchsorted(self._times, t, side="right")) - 1
        k = min(max(k, 0), len(self.keys) - 1)
        a = self.keys[k]
        b = self.keys[min(k + 1, len(self.keys) - 1)]
        span = b.t - a.t
        s = minimum_jerk((t - a.t) / span) if span > 0 else 0.0
        out = {c: (1 - s) * a.scalars[c] + s * b.scalars[c] for c in _SCALARS.values()}
        out.update(phase=a.phase, keys=(a, b, s))
        return out

    def panel_pose(self, ch: dict) -> dict | None:
        """The panel at the sampled moment: position (3,), rotation (3, 3) (columns x, y, normal),
        angle_deg; None when the scene has no panel."""
        a, b, s = ch["keys"]
        if a.panel is None and b.panel is None:
            return None
        pa, pb = a.panel or b.panel, b.panel or a.panel
        pos = (1 - s) * pa["position"] + s * pb["position"]
        angle = (1 - s) * pa["angle"] + s * pb["angle"]
        tilt = np.radians((1 - s) * pa["tilt"] + s * pb["tilt"])
        return {"position": pos, "rotation": panel_rotation(angle, tilt), "angle_deg": angle}

    def hand_target(self, ch: dict, side: str, anchors: dict) -> np.ndarray:
        """(3,) palm target of ``side`` in the world, from the two keys' anchored targets."""
        a, b, s = ch["keys"]
        return (1 - s) * self._place(a.hands[side], anchors) + s * self._place(b.hands[side], anchors)

    def palm_normal(self, ch: dict, side: str, anchors: dict) -> np.ndarray:
        a, b, s = ch["keys"]
        pa = self._palm(a.hands[side], anchors)
        pb = self._palm(b.hands[side], anchors)
        v = (1 - s) * pa + s * pb
        return v / max(np.linalg.norm(v), 1e-9)

    def _place(self, hand: dict, anchors: dict) -> np.ndarray:
        if hand["from"] not in anchors:
            raise ConfigError(f"{self.source}: a hand is placed relative to {hand['from']!r} but the "
                              "script has none at that moment (add a panel to the keys)")
        origin, axes = anchors[hand["from"]]
        return origin + axes @ hand["at"]

    def _palm(self, hand: dict, anchors: dict) -> np.ndarray:
        v = hand["palm"]
        if hand["palm_from"] == "panel":
            v = anchors["panel"][1] @ v
        return v / max(np.linalg.norm(v), 1e-9)

    def phase_intervals(self) -> list[tuple[str, float, float]]:
        """[(phase, start_s, end_s)] of one pass, consecutive keys of one phase merged."""
        out: list[list] = []
        for a, b in zip(self.keys[:-1], self.keys[1:]):
            if out and out[-1][0] == a.phase:
                out[-1][2] = b.t
            else:
                out.append([a.phase, a.t, b.t])
        return [tuple(x) for x in out]


def door_knob(door: dict, angle_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """The knob of a door hinged about a vertical axis, opened by ``angle_deg``.

    ``door``: {hinge: [x, y, z] (the hinge axis at knob height), knob_radius: m from the hinge,
    knob_standoff: m out of the door's outer face, closed_dir: [x, y, 0] unit direction from the
    hinge along the closed door, opens_toward: [x, y, 0] unit outer normal of the closed door}.
    The door swings from ``closed_dir`` toward ``opens_toward``.
    Returns: knob position (3,) and the door axes (3, 3), columns = along the door away from the
    hinge, up, outer normal.
    """
    q = np.radians(angle_deg)
    d0 = np.asarray(door["closed_dir"], float)
    n0 = np.asarray(door["opens_toward"], float)
    d = np.cos(q) * d0 + np.sin(q) * n0
    n = -np.sin(q) * d0 + np.cos(q) * n0
    up = np.array([0.0, 0.0, 1.0])
    knob = (np.asarray(door["hinge"], float) + float(door["knob_radius"]) * d
            + float(door.get("knob_standoff", 0.0)) * n)
    return knob, np.stack([d, up, n], axis=1)


def panel_rotation(angle_deg: float, tilt_rad: float = 0.0) -> np.ndarray:
    """(3, 3) panel rotation, columns = panel x, y and normal in the world.

    The normal faces the cameras (-Y), tilted back (up) by ``tilt_rad``; the angle is
    counter-clockwise about the normal from h = normalise(Z x n) (config/panel.yaml).
    """
    n = np.array([0.0, -np.cos(tilt_rad), np.sin(tilt_rad)])
    h = np.cross([0.0, 0.0, 1.0], n)
    h /= np.linalg.norm(h)
    a = np.radians(angle_deg)
    x = np.cos(a) * h + np.sin(a) * np.cross(n, h)
    y = np.cross(n, x)
    return np.stack([x, y, n], axis=1)
