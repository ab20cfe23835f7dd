"""The synthetic studio's performer: a seated upper body acting out a keyframed script.

Pure geometry (numpy in, numpy out).  World frame: right-handed, metres, +Z up; the performer faces
-Y, the person's own left is +X (docs/contracts.md).  Link lengths are exactly those of
``config/skeleton.yaml``, scaled by ``height_m / reference_height_m``.

A script (``config/studio/<scenario>.yaml``, see :mod:`kagami.studio.script`) gives hand targets,
torso and head angles and the panel pose at keyframes; between keyframes every channel follows a
minimum-jerk profile.  Arms are solved by analytic two-bone IK from the shoulder to the hand target;
the elbow swivels to where gravity would hang it (as low as the arm allows, a little outward and
back), with a small seeded variation.  A seeded, loop-periodic idle sway and breathing move the
torso, head and hands a little.
"""
from __future__ import annotations

import dataclasses
import logging
from pathlib import Path

import numpy as np

from kagami.runtime import body as body_model
from kagami.runtime.errors import ConfigError

from .script import Script, door_knob, minimum_jerk

log = logging.getLogger(__name__)

SIDES = ("left", "right")


def rot_x(deg: float) -> np.ndarray:
    a = np.radians(deg)
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(deg: float) -> np.ndarray:
    a = np.radians(deg)
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(deg: float) -> np.ndarray:
    a = np.radians(deg)
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v)
    return v / n if n > 1e-12 else v


@dataclasses.dataclass
class Skeleton:
    """The skeleton of ``config/skeleton.yaml`` scaled to one performer.

    Attributes:
        rest: joint -> (3,) rest position, metres.
        lengths: (joint_a, joint_b) -> link length, metres.
        offsets: measured point -> (joint, (3,) offset in the body frame: x left, y forward, z up).
        body: drawing radii (metres), scaled.
        scale: height_m / reference_height_m.
    """

    rest: dict[str, np.ndarray]
    lengths: dict[tuple[str, str], float]
    offsets: dict[str, tuple[str, np.ndarray]]
    body: dict[str, object]
    scale: float

    @classmethod
    def load(cls, height_m: float | None = None, path: str | Path | None = None) -> "Skeleton":
        """The skeleton model (:func:`kagami.runtime.body.load`, one home) scaled to ``height_m``."""
        model = body_model.load(path)
        ref = model.reference_height_m
        scale = 1.0 if height_m is None else float(height_m) / ref
        if not 0.5 < scale < 1.5:
            raise ConfigError(f"performer height {height_m} m is implausible for a "
                              f"{ref} m reference skeleton; give {0.5 * ref:.2f}-{1.5 * ref:.2f} m")
        if not model.body:
            raise ConfigError(f"{path or body_model.default_path()}: the skeleton has no body radii "
                              "(body: ...), which the studio needs to draw the performer")
        return cls.from_model(model, scale)

    @classmethod
    def from_model(cls, model: body_model.Skeleton, scale: float = 1.0) -> "Skeleton":
        """This drawing-side view of a :class:`kagami.runtime.body.Skeleton`, times ``scale``."""
        names = model.names
        rest = {n: model.rest[i] * scale for i, n in enumerate(names)}
        lengths = {(names[a], names[b]): float(n) * scale
                   for a, b, n in zip(model.link_a, model.link_b, model.lengths)}
        offsets = {k: (names[j], np.asarray(o, float) * scale) for k, (j, o) in model.offsets.items()}
        body = {k: (np.asarray(v, float) * scale if isinstance(v, list) else float(v) * scale)
                for k, v in model.body.items()}
        return cls(rest, lengths, offsets, body, scale)

    def length(self, a: str, b: str) -> float:
        return self.lengths.get((a, b)) or self.lengths[(b, a)]


@dataclasses.dataclass
class Pose:
    """The performer at one moment (world frame, metres).

    Attributes:
        t_s: script time, seconds.
        phase: the script's name for this moment.
        joints: joint -> (3,) position (every joint of the skeleton).
        points: ``face``, ``left_hand``, ``right_hand`` -> (3,) measured points.
        torso: (3, 3) columns = the torso's left, forward and up unit axes.
        head: (3, 3) columns = the head's left, forward and up unit axes.
        hands: side -> (3, 3) columns = hand width, palm-normal (thickness) and length unit axes.
        panel: None, or ``{"position": (3,), "rotation": (3, 3) columns x, y, normal, "angle_deg"}``.
        reach_error: side -> metres the hand target lay beyond the arm's reach (0 when reached).
    """

    t_s: float
    phase: str
    joints: dict[str, np.ndarray]
    points: dict[str, np.ndarray]
    torso: np.ndarray
    head: np.ndarray
    hands: dict[str, np.ndarray]
    panel: dict | None
    reach_error: dict[str, float]


class LoopNoise:
    """Smooth seeded noise, periodic over the script (so a looping script has no jump).

    Each channel is a sum of sinusoids whose frequencies are whole multiples of 1/period and at most
    ``max_hz``; values have roughly unit standard deviation.
    """

    def __init__(self, rng: np.random.Generator, channels: int, period_s: float,
                 max_hz: float = 0.35, terms: int = 3):
        kmax = max(1, int(max_hz * period_s))
        self.freq = rng.integers(1, kmax + 1, size=(channels, terms)) / period_s
        self.phase = rng.uniform(0, 2 * np.pi, size=(channels, terms))
        self.amp = np.sqrt(2.0 / terms)

    def __call__(self, t_s: float) -> np.ndarray:
        """(channels,) values at time ``t_s``."""
        return self.amp * np.sin(2 * np.pi * self.freq * t_s + self.phase).sum(axis=1)


class Performer:
    """Poses of one performer following one script.

    Args:
        script: the parsed scenario script.
        skeleton: the scaled skeleton (default: the reference performer).
        seed: seeds the idle sway, breathing and elbow variation.
        sway: scale of the idle motion (0 = none, 1 = the default few mm / degrees).
    """

    SWAY_DEG = np.array([0.8, 1.2, 0.5, 1.5, 1.0])   # torso lean, turn, tilt; head yaw, pitch
    HAND_JITTER_M = 0.003
    SWIVEL_JITTER_DEG = 4.0

    def __init__(self, script: Script, skeleton: Skeleton | None = None, seed: int = 0,
                 sway: float = 1.0):
        self.script = script
        self.sk = skeleton or Skeleton.load()
        rng = np.random.default_rng([int(seed), 0x5157A7])
        self._noise = LoopNoise(rng, 5 + 6 + 2, script.duration_s)
        self._breath_hz = max(1, round(0.25 * script.duration_s)) / script.duration_s
        self.sway = float(sway)
        sk = self.sk
        self._upper = {s: sk.length(f"{s}_shoulder", f"{s}_elbow") for s in SIDES}
        self._fore = {s: sk.length(f"{s}_elbow", f"{s}_hand") for s in SIDES}

    # --- the body chain ---------------------------------------------------------------------
    def _chain(self, R: np.ndarray, a: str, b: str) -> np.ndarray:
        """(3,) rest direction a->b rotated by R, at the exact link length."""
        sk = self.sk
        return R @ _unit(sk.rest[b] - sk.rest[a]) * sk.length(a, b)

    def pose_at(self, t_s: float) -> Pose:
        """The pose at script time ``t_s`` (seconds, wrapped into one pass of the script)."""
        t = float(t_s) % self.script.duration_s
        ch = self.script.sample(t)
        n = self._noise(t) * self.sway
        sw = n[:5] * self.SWAY_DEG
        breath = np.sin(2 * np.pi * self._breath_hz * t) * self.sway
        sk = self.sk
        lean = ch["lean_deg"] + sw[0] + 0.4 * breath
        R_t = rot_z(ch["turn_deg"] + sw[1]) @ rot_x(lean) @ rot_y(ch["tilt_deg"] + sw[2])
        j: dict[str, np.ndarray] = {"pelvis": sk.rest["pelvis"].copy()}
        j["spine"] = j["pelvis"] + self._chain(R_t, "pelvis", "spine")
        j["neck"] = j["spine"] + self._chain(R_t, "spine", "neck")
        for s, sign in (("left", 1.0), ("right", -1.0)):
            shrug = rot_y(-sign * 0.8 * breath)         # breathing lifts both shoulders a little
            j[f"{s}_shoulder"] = j["neck"] + self._chain(R_t @ shrug, "neck", f"{s}_shoulder")
        R_h = R_t @ rot_z(ch["head_yaw_deg"] + sw[3]) @ rot_x(ch["head_pitch_deg"] + sw[4])
        j["head"] = j["neck"] + self._chain(R_h, "neck", "head")
        torso = R_t @ np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, 1.0]])   # columns left, fwd, up
        head = R_h @ np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, 1.0]])
        points = {"face": self._measured("face", j, head)}

        panel = self.script.panel_pose(ch)
        anchors = {"face": (points["face"], np.eye(3)), "world": (np.zeros(3), np.eye(3))}
        if panel is not None:
            anchors["panel"] = (panel["position"], panel["rotation"])
        if "door" in self.script.objects:
            anchors["door"] = door_knob(self.script.objects["door"], ch["door_deg"])
        hands, reach = {}, {}
        for k, s in enumerate(SIDES):
            target = self.script.hand_target(ch, s, anchors)
            target = target + n[5 + 3 * k:8 + 3 * k] * self.HAND_JITTER_M * self.sway
            swivel = n[11 + k] * self.SWIVEL_JITTER_DEG * self.sway
            side_axis = torso[:, 0] * (1.0 if s == "left" else -1.0)
            elbow, hand, reach[s] = two_bone_ik(j[f"{s}_shoulder"], target, self._upper[s],
                                                self._fore[s], side_axis, -torso[:, 1], swivel)
            j[f"{s}_elbow"], j[f"{s}_hand"] = elbow, hand
            palm = self.script.palm_normal(ch, s, anchors)
            hands[s] = hand_frame(elbow, hand, palm, torso[:, 1])
            points[f"{s}_hand"] = self._measured(f"{s}_hand", j, torso)
        return Pose(t, ch["phase"], j, points, torso, head, hands, panel, reach)

    def _measured(self, name: str, joints: dict, frame: np.ndarray) -> np.ndarray:
        """A measured point: its joint plus the skeleton's offset in ``frame`` (columns left,
        forward, up: the head's frame for the face, the torso's for the hands)."""
        joint, off = self.sk.offsets[name]
        return joints[joint] + frame @ off


def two_bone_ik(shoulder: np.ndarray, target: np.ndarray, upper: float, fore: float,
                outward: np.ndarray, back: np.ndarray, swivel_deg: float = 0.0
                ) -> tuple[np.ndarray, np.ndarray, float]:
    """Analytic two-bone IK with a gravity-hung elbow.

    Args:
        shoulder, target: (3,) world points, metres.
        upper, fore: link lengths shoulder-elbow and elbow-hand, metres.
        outward: (3,) unit vector to the arm's own side (the elbow leans a little that way).
        back: (3,) unit vector behind the torso (the elbow tucks a little that way).
        swivel_deg: extra rotation of the elbow about the shoulder-hand axis.
    Returns:
        (elbow (3,), hand (3,), reach_error_m): the hand is the target when reachable, else the
        closest reachable point on the shoulder->target line; the links keep their exact lengths.
    """
    v = target - shoulder
    d0 = float(np.linalg.norm(v))
    u = v / d0 if d0 > 1e-9 else np.array([0.0, 0.0, -1.0])
    d = float(np.clip(d0, abs(upper - fore) + 1e-4, (upper + fore) * (1 - 1e-7)))
    hand = shoulder + u * d
    x = (upper ** 2 - fore ** 2 + d ** 2) / (2 * d)
    r = np.sqrt(max(upper ** 2 - x ** 2, 0.0))

    def perp(w):
        return w - (w @ u) * u

    e = perp(np.array([0.0, 0.0, -1.0])) + 0.2 * perp(outward) + 0.15 * perp(back)
    e = _unit(e)
    if swivel_deg:
        a = np.radians(swivel_deg)
        e = e * np.cos(a) + np.cross(u, e) * np.sin(a)
    elbow = shoulder + u * x + r * e
    return elbow, hand, max(0.0, d0 - d)


def hand_frame(elbow: np.ndarray, hand: np.ndarray, palm: np.ndarray, forward: np.ndarray
               ) -> np.ndarray:
    """(3, 3) columns = width, palm-normal and length unit axes of a hand.

    The length axis continues the forearm (elbow -> palm); the palm normal is ``palm`` made
    orthogonal to it (falling back to ``forward`` when ``palm`` is parallel to the forearm).
    """
    length = _unit(hand - elbow)
    nrm = palm - (palm @ length) * length
    if np.linalg.norm(nrm) < 1e-3:
        nrm = forward - (forward @ length) * length
    nrm = _unit(nrm)
    width = np.cross(length, nrm)
    return np.stack([width, nrm, length], axis=1)


__all__ = ["Performer", "Pose", "Skeleton", "two_bone_ik", "hand_frame", "minimum_jerk",
           "rot_x", "rot_y", "rot_z", "SIDES"]
