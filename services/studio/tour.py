"""Studio tours: one script that plays several scenes and switches between them by the gesture alone.

A tour is a list of scenes in ``config/selector.yaml`` (``tours: {tour: [tea, door, handshake,
turntable]}``); a visit may play an excerpt of a scene's script (``{scene, from_s, until_s}``, key
times of that script: the pose carried to ``from_s`` is the excerpt's first key).  Its script is
built from the scene files' own ``studio:`` scripts, nothing written twice: each scene's keys
(shifted in time), then the selector's gesture toward the next scene —

- ``summon``: both hands rise beside the head, ``RAISED`` above the face (higher than the selector's
  ``summon.above_face_m``) and hold there ``HOLD_S`` (longer than ``summon.hold_s``);
- ``press``: the hand on the button's side moves onto the next scene's button (the shelf's place from
  the face, the selector file's ``shelf``) and keeps still ``PRESS_S`` (longer than
  ``press.dwell_s``), the other hand goes back to the desk;
- then the next scene's first pose and script.

:func:`tour_script` returns the :class:`~.script.Script` (``kagami up --scenario tour``) and
:func:`tour_plan` the segments (each scene's start and end, each gesture's start and its target).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from kagami.runtime.errors import ConfigError

from .script import Script

RAISED = np.array([0.20, -0.05, 0.13])   # the left hand's place from the face while summoning (the
                                         #   right hand's mirrored in x), metres
REST = {"left": [0.20, -0.40, 0.765], "right": [-0.20, -0.40, 0.765]}  # the free hand on the desk
RAISE_S = 1.2       # hands from the scene's last pose up beside the head, seconds
HOLD_S = 1.6        # held up (the selector opens after its summon.hold_s), seconds
REACH_S = 1.0       # from up to the button, seconds
PRESS_S = 1.8       # kept on the button (the switch comes after press.dwell_s), seconds
RETURN_S = 1.2      # from the button to the next scene's first pose, seconds


@dataclasses.dataclass(frozen=True)
class Segment:
    """One part of a tour: a scene played (``kind`` "scene") or a gesture to the next (``gesture``).

    Attributes: kind; scene (the scene played, or the one the gesture chooses); start_s, end_s
    (script time, seconds); hand (the pressing hand of a gesture, else None).
    """

    kind: str
    scene: str
    start_s: float
    end_s: float
    hand: str | None = None


def tour_names() -> dict:
    """tour name -> its scenes (config/selector.yaml), {} without a selector file."""
    from kagami.affordance_engine.selector import load_selector, selector_path

    return load_selector().tours if selector_path().is_file() else {}


def is_tour(name: str) -> bool:
    return str(name) in tour_names()


def tour_plan(name: str) -> tuple[dict, list[Segment]]:
    """The tour's script document (for :class:`Script`) and its segments."""
    from kagami.affordance_engine.scene_file import load_scene_file
    from kagami.affordance_engine.selector import load_selector

    spec = load_selector()
    if name not in spec.tours:
        raise ConfigError(f"{spec.source}: no tour {name!r} (tours: {', '.join(spec.tours) or 'none'})")
    visits = [v if isinstance(v, dict) else {"scene": v} for v in spec.tours[name]]
    scenes = [load_scene_file(v["scene"]) for v in visits]
    offsets = spec.button_offsets()
    keys, objects, segments, t0 = [], {}, [], 0.0
    for i, (scene, visit) in enumerate(zip(scenes, visits)):
        for oid, entry in scene.studio_objects().items():
            objects.setdefault(oid, entry)
        part, length = excerpt(scene.studio, visit.get("from_s", 0.0), visit.get("until_s"))
        keys += [{**key, "t": round(t0 + float(key["t"]), 6)} for key in part]
        end = t0 + length
        segments.append(Segment("scene", scene.name, t0, end))
        if i + 1 == len(scenes):
            break
        nxt = scenes[i + 1]
        if nxt.name not in offsets:
            raise ConfigError(f"{spec.source}: tour {name!r} visits {nxt.name!r}, which has no button "
                              f"(scenes: {', '.join(spec.scenes)})")
        button = offsets[nxt.name]
        hand, other = ("left", "right") if button[0] >= 0 else ("right", "left")
        up = {"left": {"from": "face", "at": RAISED.tolist(), "palm": [0, -1, 0]},
              "right": {"from": "face", "at": (RAISED * [-1, 1, 1]).tolist(), "palm": [0, -1, 0]}}
        t = end + RAISE_S
        keys.append({"t": round(t, 6), "phase": "summon", **up})
        t += HOLD_S
        keys.append({"t": round(t, 6), "phase": "press"})
        t += REACH_S
        keys.append({"t": round(t, 6), "phase": "press",
                     hand: {"from": "face", "at": button.tolist(), "palm": [0, -1, 0]},
                     other: {"from": "world", "at": REST[other], "palm": [0, 0, -1]}})
        t += PRESS_S
        keys.append({"t": round(t, 6), "phase": "press"})
        segments.append(Segment("gesture", nxt.name, end, t, f"{hand}_hand"))
        t0 = t + RETURN_S
    doc = {"name": name, "duration_s": keys[-1]["t"], "keys": keys, "objects": objects}
    return doc, segments


def excerpt(studio: dict, from_s: float = 0.0, until_s: float | None = None) -> tuple[list, float]:
    """The keys of a ``studio:`` script between ``from_s`` and ``until_s`` (key times, seconds),
    shifted to start at 0, the first carrying every channel set so far; and the excerpt's length."""
    until_s = float(studio["duration_s"] if until_s is None else until_s)
    carried: dict = {}
    out = []
    for key in studio["keys"]:
        t = float(key["t"])
        if t <= from_s + 1e-9:
            for channel, value in key.items():
                carried[channel] = _merged(carried.get(channel), value, hand=channel in ("left", "right"))
            continue
        if t > until_s + 1e-9:
            break
        out.append({**key, "t": round(t - from_s, 6)})
    first = {**carried, "t": 0.0}
    return [first] + out, until_s - from_s


def _merged(before, value, hand: bool):
    """A channel's value after a key (the script's rule: a hand's ``at`` without ``from`` is world)."""
    if not isinstance(value, dict) or not isinstance(before, dict):
        return value
    out = {**before, **value}
    if hand and "at" in value and "from" not in value:
        out["from"] = "world"
    if hand and "palm" in value and "palm_from" not in value:
        out["palm_from"] = "world"
    return out


def tour_script(name: str) -> Script:
    """The studio :class:`Script` of a tour."""
    doc, _ = tour_plan(name)
    return Script(doc, source=f"config/selector.yaml (tour {name})", name=name)


__all__ = ["Segment", "excerpt", "tour_plan", "tour_script", "tour_names", "is_tour"]
