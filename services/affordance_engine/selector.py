"""The scene selector: an affordance present in every scene that switches the scene by motion alone.

Hidden until summoned: both hands held above the face (``summon.above_face_m``) for
``summon.hold_s`` opens a shelf of buttons, one per scene of ``config/selector.yaml``, in front of the
chest (placed relative to the face where it was at the summon).  A hand kept still on a button
(within ``press.radius_m`` of its centre, RMS spread under ``press.still_m``) for ``press.dwell_s``
chooses that scene.  A hand or the face lost for up to ``GAP_S`` breaks neither the hold nor the
dwell (the tracker loses a hand for a frame or two now and then).  The shelf closes by itself after
``open_s`` without a press; it can be summoned again only once a hand has come down (no re-opening
while the hands stay up).

Drawn as the ``scene`` message's object ``selector`` (kind ``selector``): while hidden it has no
parts; while summoning a disc above the head grows with ``values.summon_progress`` (0..1); while
open, a box per button (``button:<scene>``; the current scene's greyed) and a dwell disc in front of
the button under a hand, its radius growing with ``values.progress`` (0..1), so the user sees a
switch coming.  World frame, metres, seconds.
"""
from __future__ import annotations

import dataclasses
import logging
from pathlib import Path

import numpy as np

from kagami.runtime.body import HANDS
from kagami.runtime.errors import ConfigError
from kagami.runtime.paths import config_dir
from kagami.runtime.schemas import errors_for
from kagami.runtime.yamlfile import load_yaml

from .geometry import HandHistory, quat_from_matrix, rot_axis

log = logging.getLogger(__name__)

GESTURE = "both_hands_up+dwell"          # what the scene_switch event names as the gesture
GREY = [0.55, 0.55, 0.58, 0.45]
DEFAULT_COLOUR = [0.85, 0.75, 0.30, 1.0]
RING_COLOUR = [1.0, 0.95, 0.35, 1.0]
GAP_S = 0.3                              # a hand (or the face) unseen this long does not break the
                                         #   summon's hold or a press's dwell, seconds
FACING = quat_from_matrix(rot_axis(np.array([1.0, 0.0, 0.0]), np.pi / 2))  # a disc's axis along -Y


@dataclasses.dataclass(frozen=True)
class SelectorSpec:
    """A validated ``config/selector.yaml`` (fields as in the file; metres, seconds)."""

    scenes: tuple
    above_face_m: float
    hold_s: float
    open_s: float
    centre: np.ndarray
    spacing_m: float
    button: tuple
    radius_m: float
    dwell_s: float
    still_m: float
    colours: dict
    tours: dict
    source: str

    def button_offsets(self) -> dict:
        """scene -> (3,) its button's centre from the face point at the summon (world axes), the
        first scene at the user's left (+X)."""
        n = len(self.scenes)
        return {s: self.centre + np.array([(n - 1) / 2 * self.spacing_m - i * self.spacing_m, 0.0, 0.0])
                for i, s in enumerate(self.scenes)}


def selector_path() -> Path:
    return config_dir() / "selector.yaml"


def load_selector(path: str | Path | None = None) -> SelectorSpec:
    """Load and check the selector file; ConfigError naming the file and the field."""
    path = Path(path) if path else selector_path()
    doc = load_yaml(path, "the selector file")
    problems = errors_for("selector_file", doc)
    if problems:
        raise ConfigError(f"{path}: bad selector file: " + "; ".join(problems[:4])
                          + ". Fix the file (schemas/selector_file.schema.json, docs/affordances.md).")
    from .scene_file import available_scenes

    have = available_scenes()
    named = list(doc["scenes"]) + [v["scene"] if isinstance(v, dict) else v
                                   for tour in (doc.get("tours") or {}).values() for v in tour]
    missing = sorted({s for s in named if s not in have})
    if missing:
        raise ConfigError(f"{path}: bad selector file: scene(s) {', '.join(missing)} have no file in "
                          f"config/scenes/ (scenes: {', '.join(have)})")
    clash = sorted(set(doc.get("tours") or {}) & set(have))
    if clash:
        raise ConfigError(f"{path}: bad selector file: tour name(s) {', '.join(clash)} are also scene names")
    return SelectorSpec(
        scenes=tuple(doc["scenes"]), above_face_m=float(doc["summon"]["above_face_m"]),
        hold_s=float(doc["summon"]["hold_s"]), open_s=float(doc["open_s"]),
        centre=np.asarray(doc["shelf"]["centre"], float), spacing_m=float(doc["shelf"]["spacing_m"]),
        button=tuple(float(v) for v in doc["shelf"]["button"]), radius_m=float(doc["press"]["radius_m"]),
        dwell_s=float(doc["press"]["dwell_s"]), still_m=float(doc["press"]["still_m"]),
        colours={k: [float(c) for c in v] for k, v in (doc.get("colours") or {}).items()},
        tours={k: list(v) for k, v in (doc.get("tours") or {}).items()}, source=str(path))


def visit_scene(visit) -> str:
    """The scene of a tour's visit (a name, or ``{scene, from_s, until_s}``)."""
    return visit["scene"] if isinstance(visit, dict) else str(visit)


@dataclasses.dataclass
class Choice:
    """A button pressed: the scene chosen, the hand, when the gesture began and how long it took."""

    scene: str
    hand: str
    gesture_start_s: float
    summoned_s: float
    pressed_s: float


class Selector:
    """The selector's state machine: ``hidden`` → ``summoning`` → ``open`` (→ ``pressing``) → hidden.

    Args:
        spec: the selector file.
        history_s: how much of each hand's past is kept, seconds (at least ``dwell_s``).
    """

    def __init__(self, spec: SelectorSpec, history_s: float = 2.0):
        self.spec = spec
        self.history = {h: HandHistory(max(history_s, spec.dwell_s + 0.5)) for h in HANDS}
        self.state = "hidden"
        self.up_since: float | None = None      # both hands above the face since (s)
        self.armed = True                       # a hand came down since the shelf last closed
        self.opened_s = 0.0
        self.origin: np.ndarray | None = None   # the face point at the summon
        self.on_button: dict = {}               # hand -> (scene, since s)
        self.progress = 0.0
        self.summon_progress = 0.0
        self.gesture_start_s = 0.0              # when the hands went up for the open shelf (s)
        self.now = 0.0
        self.last_up_s = -1e9                   # the last tick both hands were seen up (s)

    # --- stepping --------------------------------------------------------------------------------
    def step(self, t_s: float, hands: dict, face: np.ndarray | None, current: str) -> tuple[list, Choice | None]:
        """One tick.  ``hands``: hand -> (3,) or None; ``face``: (3,) or None; ``current``: the scene
        now.  Returns the events ``(type, object, hand, detail)`` and the choice made (or None)."""
        self.now = t_s
        for h in HANDS:
            self.history[h].add(t_s, hands.get(h))
        events: list = []
        up = face is not None and all(
            hands.get(h) is not None and hands[h][2] >= face[2] + self.spec.above_face_m for h in HANDS)
        unseen = face is None or any(hands.get(h) is None for h in HANDS)
        if up:
            self.last_up_s = t_s
        elif unseen and self.up_since is not None and t_s - self.last_up_s <= GAP_S:
            up = True                           # a hand lost for a moment does not break the hold
        if not up and self.state == "hidden" and all(hands.get(h) is not None for h in HANDS):
            self.armed = True                   # a hand came down after the shelf closed
        if self.state in ("hidden", "summoning"):
            self._summon(t_s, up, face, events)
            return events, None
        if t_s - self.opened_s > self.spec.open_s:
            self._close(t_s, "timeout", events)
            return events, None
        choice = self._press(t_s, hands, current)
        if choice is not None:
            events.append(("selector_press", "selector", choice.hand,
                           {"to": choice.scene, "dwell_s": round(t_s - self.on_button[choice.hand][1], 3)}))
            self._close(t_s, "pressed", events)
        return events, choice

    def _summon(self, t_s: float, up: bool, face, events: list) -> None:
        if not (up and self.armed):
            self.up_since, self.state, self.summon_progress = None, "hidden", 0.0
            return
        if self.up_since is None:
            self.up_since = t_s
        self.state = "summoning"
        self.summon_progress = min(1.0, (t_s - self.up_since) / self.spec.hold_s)
        if face is not None:
            self.origin = np.asarray(face, float).copy()
        if t_s - self.up_since >= self.spec.hold_s - 1e-9:
            self.state, self.opened_s, self.armed = "open", t_s, False
            self.gesture_start_s = self.up_since
            self.on_button, self.progress = {}, 0.0
            events.append(("selector_open", "selector", None,
                           {"gesture": "both_hands_up", "held_s": round(t_s - self.up_since, 3),
                            "at": [round(float(v), 4) for v in self.origin]}))

    def _press(self, t_s: float, hands: dict, current: str) -> Choice | None:
        buttons = self.buttons()
        best = 0.0
        for h in HANDS:
            p = hands.get(h)
            near = None
            if p is None and h in self.on_button and self.history[h].lost_for(t_s) <= GAP_S:
                best = max(best, min(1.0, (t_s - self.on_button[h][1]) / self.spec.dwell_s))
                continue                        # lost for a moment: the dwell goes on
            if p is not None:
                d = {s: float(np.linalg.norm(p - c)) for s, c in buttons.items() if s != current}
                s = min(d, key=d.get) if d else None
                near = s if s is not None and d[s] <= self.spec.radius_m else None
            if near is None:
                self.on_button.pop(h, None)
                continue
            if self.on_button.get(h, (None,))[0] != near:
                self.on_button[h] = (near, t_s)
            held = t_s - self.on_button[h][1]
            best = max(best, min(1.0, held / self.spec.dwell_s))
            mean = self.history[h].still(t_s, self.spec.dwell_s, self.spec.still_m)
            if held >= self.spec.dwell_s - 1e-9 and mean is not None \
                    and float(np.linalg.norm(mean - buttons[near])) <= self.spec.radius_m:
                self.progress = 1.0
                return Choice(near, h, self.gesture_start_s, self.opened_s, t_s)
        self.progress = best
        self.state = "pressing" if self.on_button else "open"
        return None

    def _close(self, t_s: float, reason: str, events: list) -> None:
        events.append(("selector_close", "selector", None,
                       {"reason": reason, "open_s": round(t_s - self.opened_s, 3)}))
        self.state, self.up_since, self.on_button = "hidden", None, {}
        self.progress = self.summon_progress = 0.0

    # --- drawing ---------------------------------------------------------------------------------
    def buttons(self) -> dict:
        """scene -> (3,) world centre of its button (only meaningful once summoned)."""
        origin = self.origin if self.origin is not None else np.zeros(3)
        return {s: origin + off for s, off in self.spec.button_offsets().items()}

    def body(self, current: str) -> dict:
        """The ``scene`` message's entry for the selector (docs/contracts.md object fields)."""
        parts: list = []
        if self.state == "summoning" and self.origin is not None:
            r = 0.015 + 0.045 * self.summon_progress
            parts.append(_disc("summon", self.origin + np.array([0.0, -0.12, 0.20]), r, RING_COLOUR))
        elif self.state in ("open", "pressing"):
            for s, c in self.buttons().items():
                colour = GREY if s == current else self.spec.colours.get(s, DEFAULT_COLOUR)
                parts.append({"name": f"button:{s}", "shape": "box", "size": list(self.spec.button),
                              "position": [float(v) for v in c], "rotation": [1.0, 0.0, 0.0, 0.0],
                              "colour": list(colour)})
            for h, (s, _) in sorted(self.on_button.items()):
                centre = self.buttons()[s] - np.array([0.0, self.spec.button[1] / 2 + 0.004, 0.0])
                r = 0.006 + (self.spec.radius_m - 0.006) * self.progress
                parts.append(_disc(f"ring:{h}", centre, r, RING_COLOUR))
        pressing = next(iter(self.on_button.values()), (None,))[0]
        values = {"progress": float(self.progress), "summon_progress": float(self.summon_progress),
                  "choice": float(self.spec.scenes.index(pressing)) if pressing else -1.0,
                  "open_left_s": float(max(0.0, self.spec.open_s - (self.now - self.opened_s)))
                  if self.state in ("open", "pressing") else 0.0}
        position = self.origin if self.origin is not None else np.zeros(3)
        return {"kind": "selector", "state": self.state, "held_by": None,
                "position": [float(v) for v in position], "values": values, "parts": parts}


def _disc(name: str, centre: np.ndarray, radius: float, colour) -> dict:
    """A thin cylinder facing the cameras (axis along -Y) of ``radius`` metres at ``centre`` (3,)."""
    return {"name": name, "shape": "cylinder", "size": [float(radius), float(radius), 0.004],
            "position": [float(v) for v in centre], "rotation": list(FACING), "colour": list(colour)}


__all__ = ["Selector", "SelectorSpec", "Choice", "load_selector", "selector_path", "GESTURE"]
