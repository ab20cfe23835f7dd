"""Drive an engine with scripted hand paths (no cameras): what the unit tests share."""
from __future__ import annotations

import copy

import numpy as np

from kagami.affordance_engine.engine import Engine
from kagami.affordance_engine.scene_file import load_scene_file, parse_scene

FPS = 30.0
FACE = np.array([0.0, -0.20, 1.20])
REST = {"left_hand": np.array([0.20, -0.40, 0.765]), "right_hand": np.array([-0.20, -0.40, 0.765])}


def engine(name: str = "tea", edit=None) -> Engine:
    """The engine of a shipped scene, optionally with its document edited first."""
    spec = load_scene_file(name)
    if edit is None:
        return Engine(spec)
    doc = {"name": spec.name, "objects": copy.deepcopy(spec.objects),
           "places": {k: v.tolist() for k, v in spec.places.items()}, "studio": spec.studio}
    edit(doc)
    return Engine(parse_scene(doc, "test.yaml"))


class Driver:
    """Steps an engine at 30 fps with hands that move in straight lines or hold."""

    def __init__(self, eng: Engine, noise_m: float = 0.0, seed: int = 0):
        self.eng, self.t, self.seq = eng, 0.0, 0
        self.hands = {k: v.copy() for k, v in REST.items()}
        self.face = FACE.copy()
        self.panel = None
        self.rng = np.random.default_rng(seed)
        self.noise = noise_m
        self.events, self.steps = [], []

    def tick(self, lost=()):
        pts = {"face": {"position": self.face.tolist()}}
        for h, p in self.hands.items():
            q = p + self.rng.normal(0, self.noise, 3) if self.noise else p
            pts[h] = None if h in lost else {"position": q.tolist()}
        step = self.eng.step({"points": pts, "panel": self.panel}, self.t, self.seq)
        self.events += step.events
        self.steps.append(step)
        self.t += 1 / FPS
        self.seq += 1
        return step

    def hold(self, seconds: float, lost=()):
        for _ in range(int(round(seconds * FPS))):
            step = self.tick(lost)
        return step

    def move(self, hand: str, to, seconds: float, lost=()):
        start, to = self.hands[hand].copy(), np.asarray(to, float)
        n = max(1, int(round(seconds * FPS)))
        for k in range(1, n + 1):
            self.hands[hand] = start + (to - start) * k / n
            step = self.tick(lost)
        return step

    def types(self):
        return [(e["type"], e["object"]) for e in self.events]
