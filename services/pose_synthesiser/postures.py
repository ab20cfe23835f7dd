"""Finger postures the cameras cannot see, afforded by the scene (paper §3, docs/design.md §1.4).

The affordance engine names a preset per hand in ``targets.postures`` ("open", "relaxed", "grasp",
"pinch", "handshake"); the synthesiser carries the preset name and its finger flexion angles into
the ``skeleton`` message so the renderer can bend the avatar's fingers.

Angles are radians of flexion at each finger's three joints (knuckle, middle, tip; for the thumb:
base, knuckle, tip), positive curling toward the palm, plus a ``spread`` angle (radians) between
neighbouring fingers.  The same preset serves both hands (the renderer mirrors for the right).
"""
from __future__ import annotations

import logging
import math

from kagami.runtime.errors import ConfigError
from kagami.runtime.body import HANDS

log = logging.getLogger(__name__)

FINGERS = ("thumb", "index", "middle", "ring", "little")
DEFAULT = "relaxed"


def _deg(*values: float) -> list[float]:
    return [round(math.radians(v), 4) for v in values]


#: preset -> finger -> [3 flexion angles, rad]; "spread" -> rad between neighbouring fingers.
PRESETS: dict[str, dict] = {
    "open": {"thumb": _deg(0, 5, 5), "index": _deg(0, 0, 0), "middle": _deg(0, 0, 0),
             "ring": _deg(0, 0, 0), "little": _deg(0, 0, 0), "spread": _deg(12)[0]},
    "relaxed": {"thumb": _deg(15, 15, 10), "index": _deg(15, 25, 15), "middle": _deg(20, 30, 15),
                "ring": _deg(25, 35, 20), "little": _deg(30, 40, 20), "spread": _deg(5)[0]},
    "grasp": {"thumb": _deg(40, 30, 25), "index": _deg(55, 70, 40), "middle": _deg(60, 75, 40),
              "ring": _deg(60, 75, 40), "little": _deg(60, 70, 40), "spread": _deg(2)[0]},
    "pinch": {"thumb": _deg(45, 25, 20), "index": _deg(45, 50, 30), "middle": _deg(70, 90, 60),
              "ring": _deg(80, 95, 60), "little": _deg(85, 95, 60), "spread": _deg(0)[0]},
    "handshake": {"thumb": _deg(20, 10, 5), "index": _deg(35, 40, 25), "middle": _deg(40, 45, 25),
                  "ring": _deg(45, 50, 25), "little": _deg(50, 50, 25), "spread": _deg(0)[0]},
}


class Postures:
    """Keeps each hand's current preset; a message without postures keeps the last ones."""

    def __init__(self, default: str = DEFAULT):
        if default not in PRESETS:
            raise ConfigError(f"unknown default posture {default!r}; use one of {sorted(PRESETS)}")
        self.current = {h: default for h in HANDS}

    def update(self, postures) -> tuple[dict[str, str], list[str]]:
        """Take ``{left_hand: name, right_hand: name}`` (or None); return the current names and
        the problems found (an unknown name keeps that hand's previous preset, so a bad posture
        never costs the frame; the caller counts the problems)."""
        if postures is None:
            return dict(self.current), []
        if not isinstance(postures, dict):
            return dict(self.current), [f"postures must be a map {{left_hand: name, right_hand: name}}, "
                                        f"got {type(postures).__name__}; fix the sender of targets"]
        bad = []
        for hand in HANDS:
            name = postures.get(hand)
            if name is None:
                continue
            if name in PRESETS:
                self.current[hand] = name
            else:
                bad.append(f"{hand}={name!r}")
        problems = [f"unknown finger posture {', '.join(bad)}; known: {', '.join(sorted(PRESETS))}"] if bad else []
        return dict(self.current), problems

    def fingers(self) -> dict[str, dict]:
        """``{hand: {finger: [3 angles rad], spread: rad}}`` of the current presets."""
        return {h: PRESETS[self.current[h]] for h in HANDS}
