"""Changing the scene by moving: the engine of the current scene plus the selector, in one step.

:class:`SceneSwitcher` has the :class:`~.engine.Engine` interface (``step(effectors, t_s, seq) ->
Step``, ``name``) and adds the :mod:`.selector` to every scene: its events join the scene's, and it
is drawn as the object ``selector`` of the ``scene`` body.  When a button is pressed, on that same
tick:

1. every object of the old scene held or engaged by a hand is let go: one ``release`` event each
   (``detail.reason: scene_switch``, in the old scene), and no hand stays claimed;
2. the new scene file is loaded and its engine built (its clock continues the old one's, so ``t_s``
   keeps counting from the first tick of the run); the pressing hand is offered to the new scene's
   objects only once it has left the button by ``LEAVE_M`` and come to rest (``SETTLE_S``);
3. a ``scene_switch`` event (``object: selector``, ``hand``: the pressing hand, ``scene``: the new
   scene; ``detail``: ``from``, ``to``, ``gesture``, ``gesture_start_s``, ``summoned_s``,
   ``released``) and the new engine steps the same effectors at once, so the returned ``scene`` body
   is already the new scene's.

Pure: no sockets.  Scene files are loaded through ``loader`` (default
:func:`~.scene_file.load_scene_file`), so a bad file raises ConfigError at the switch and the old
scene stays (the shell reports it; the engine carries on).
"""
from __future__ import annotations

import logging

import numpy as np

from kagami.runtime.body import HANDS
from kagami.runtime.errors import ConfigError

from .engine import FACE_HOLD_S, Engine, Step, _point
from .scene_file import SceneFile, load_scene_file
from .selector import GESTURE, Selector, SelectorSpec

log = logging.getLogger(__name__)

LEAVE_M = 0.15      # the pressing hand is the new scene's once this far from the button, metres,
SETTLE_S = 0.3      #   and kept still this long (seconds) within SETTLE_M (RMS, metres): the
SETTLE_M = 0.02     #   choosing motion has ended, it is not passing through an object's zone


class SceneSwitcher:
    """The current scene's engine and the selector.

    Args:
        scene: the scene to start in.
        selector: the selector file (``load_selector()``).
        history_s: hand history for the dwell rules, seconds.
        loader: scene name -> :class:`SceneFile`.
    """

    def __init__(self, scene: SceneFile, selector: SelectorSpec, history_s: float = 2.0,
                 loader=load_scene_file):
        self.history_s = history_s
        self.loader = loader
        self.engine = Engine(scene, history_s=history_s)
        self.selector = Selector(selector, history_s)
        self.switches: list[dict] = []         # every scene_switch event's body, in order
        self.problems: list[str] = []          # switches refused (a bad scene file), for the shell
        self.reported = 0                      # switches the shell has counted
        self.pressed: tuple | None = None      # (hand, (3,) button) the pressing hand is kept from
                                               #   the new scene's objects until it leaves the button
        self._face: tuple | None = None

    @property
    def name(self) -> str:
        return self.engine.name

    def step(self, effectors: dict, t_s: float, seq: int = 0) -> Step:
        """One tick of the scene and the selector; on a press, the switch (module docstring)."""
        self._free_pressing_hand(effectors)
        step = self.engine.step(effectors, t_s, seq)      # MessageError for a non-effectors body
        t_rel = float(t_s) - self.engine.t0
        seen = {h: _point(effectors["points"].get(h), h, []) for h in (*HANDS, "face")}
        if seen["face"] is not None:
            self._face = (t_rel, seen["face"])
        face = self._face[1] if self._face and t_rel - self._face[0] <= FACE_HOLD_S else None
        sel_events, choice = self.selector.step(t_rel, seen, face, self.name)
        events = step.events + [self._event(kind, obj, hand, detail, t_rel)
                                for kind, obj, hand, detail in sel_events]
        if choice is not None:
            switched = self._switch(choice, effectors, t_s, seq, t_rel)
            if switched is not None:
                events += switched.events[:-1]
                step = Step(switched.targets, switched.scene, [], step.problems)
                events.append(switched.events[-1])
        step.scene["objects"]["selector"] = self.selector.body(self.name)
        return Step(step.targets, step.scene, events, step.problems)

    def _switch(self, choice, effectors: dict, t_s: float, seq: int, t_rel: float) -> Step | None:
        old = self.engine
        try:
            scene = self.loader(choice.scene)
        except ConfigError as exc:
            self.problems.append(f"cannot switch to {choice.scene!r}: {exc}; staying in {old.name!r}")
            log.error("%s", self.problems[-1])
            return None
        released = []
        events = []
        for oid, obj in old.state.objects.items():
            if obj.held_by is not None:
                released.append(oid)
                events.append(self._event("release", oid, obj.held_by,
                                          {"reason": "scene_switch", "at": [float(v) for v in obj.position]},
                                          t_rel, scene=old.name))
        old.owner.clear()
        new = Engine(scene, history_s=self.history_s)
        new.t0, new.last_t = old.t0, old.last_t           # one clock for the whole run
        new.owner[choice.hand] = "selector"
        self.pressed = (choice.hand, self.selector.buttons()[choice.scene])
        self.engine = new
        first = new.step(effectors, t_s, seq)
        detail = {"from": old.name, "to": new.name, "gesture": GESTURE,
                  "gesture_start_s": round(choice.gesture_start_s, 3), "summoned_s": round(choice.summoned_s, 3),
                  "took_s": round(t_rel - choice.gesture_start_s, 3), "released": released}
        switch = self._event("scene_switch", "selector", choice.hand, detail, t_rel)
        self.switches.append(switch)
        log.info("scene switch %s -> %s by the %s (gesture %.2f s before), released: %s",
                 old.name, new.name, choice.hand, detail["took_s"], ", ".join(released) or "nothing")
        return Step(first.targets, first.scene, events + first.events + [switch], first.problems)

    def _free_pressing_hand(self, effectors: dict) -> None:
        """The hand that pressed is offered to the new scene once it is ``LEAVE_M`` from the button
        and has come to rest (still for ``SETTLE_S``): the button may sit near an object of the new
        scene (the robot's offer), which must not take the hand on its way back from the button."""
        if self.pressed is None or not isinstance(effectors, dict) or not isinstance(effectors.get("points"), dict):
            return
        hand, button = self.pressed
        pos = _point(effectors["points"].get(hand), hand, [])
        history = self.selector.history[hand]
        if pos is not None and history.last_seen_s is not None and float(np.linalg.norm(pos - button)) > LEAVE_M \
                and history.still(history.last_seen_s, SETTLE_S, SETTLE_M) is not None:
            self.engine.owner.pop(hand, None)
            self.pressed = None

    def _event(self, kind: str, obj: str, hand, detail: dict, t_rel: float, scene: str | None = None) -> dict:
        return {"type": kind, "object": obj, "hand": hand, "scene": scene or self.name,
                "t_s": float(t_rel), "detail": detail}



# --- what the service shell uses -------------------------------------------------------------------
def start_scene(name: str) -> str:
    """The scene a name starts in: a studio tour's first scene (config/selector.yaml ``tours``), else
    the name itself."""
    from .selector import load_selector, selector_path, visit_scene

    if selector_path().is_file():
        tours = load_selector().tours
        if name in tours:
            return visit_scene(tours[name][0])
    return name


def make_engine(scene: SceneFile, history_s: float, selector: bool):
    """The engine the shell steps: with the selector a :class:`SceneSwitcher`, else a bare Engine."""
    from .selector import load_selector

    return SceneSwitcher(scene, load_selector(), history_s) if selector else Engine(scene, history_s=history_s)


def report_switches(node, engine) -> None:
    """After a step: count a switch, keep the ``scene`` gauge current, report a refused switch."""
    if not isinstance(engine, SceneSwitcher):
        return
    if len(engine.switches) > engine.reported:
        engine.reported = len(engine.switches)
        node.count("scene_switches")
        node.gauge("scene", engine.name)
    while engine.problems:
        node.report_error("scene_switch", engine.problems.pop(0))


__all__ = ["SceneSwitcher", "start_scene", "make_engine", "report_switches"]
