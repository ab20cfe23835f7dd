"""The pose synthesiser's core: measured points in, a fitted skeleton out (docs/design.md §1.3).

One :meth:`PoseSynthesiser.step` per ``effectors`` or ``targets`` message:

1. read the points (face, hands); NaN, inf or ``null`` mean "not seen";
2. scale the skeleton to the user (``height_m``, or estimated from the face over the first seconds);
3. pins: the head from the face (face = head + body-frame offset; the way the face looks is the
   horizontal direction from the pelvis to the face, or with ``face_heading: torso`` the previous
   frame's torso forward), the pelvis of a seated user, each seen hand at its point;
   a hand not seen holds its last place for ``hold_s``, then hangs free under gravity; a hand
   target inside the torso is moved to the torso's surface; for a target beyond reach (or too
   close to the shoulder to fold onto) the arm stretches toward it, the relaxer pinning the hand
   at the nearest point it reaches (flagged not reached);
4. relax (warm-started from the previous frame), fit the body parts, carry the finger postures.

No input makes it raise anything but :class:`MessageError` (a malformed message), and nothing it
returns is NaN.
"""
from __future__ import annotations

import dataclasses
import logging
import math
from pathlib import Path
from typing import Literal

import numpy as np

from kagami.runtime.errors import ConfigError, MessageError

from kagami.runtime import body as skeleton_mod
from kagami.runtime.options import resolve as resolve_options
from kagami.runtime.yamlfile import load_yaml
from . import swivel as swivel_mod
from .fitting import Fitter
from .postures import HANDS, Postures
from .relax import RelaxParams, Relaxer, RelaxResult, _sub, body_frame

log = logging.getLogger(__name__)

@dataclasses.dataclass(frozen=True)
class Options:
    """The pose synthesiser's options (config/pipeline.yaml ``options``, ``--set``)."""

    height_m: float | None = None      # user height, m; None: estimated from the face over height_window_s
    height_window_s: float = 2.0       # how long the height estimate watches the face, s
    seated: bool = True                # pin the pelvis at the (scaled) configured seat position
    max_iterations: int = 200          # relaxation sweeps per frame, at most
    tolerance_m: float = 0.001         # largest link-length error accepted, m
    hold_s: float = 0.5                # how long a lost hand holds its place before it hangs, s
    gravity_step: float = 0.01         # Δg, m per sweep
    stiffness: float = 1.0             # K·Δf, fraction of a link's error corrected per sweep, (0, 1]
    time_cap_s: float = 0.02           # the solve stops after this much CPU time, s
    reach_tol_m: float = 0.01          # a hand within this of its target has reached it, m
    elbow_out: float = 0.2             # an elbow's weight leans this much outward ... (0, 0: plain gravity)
    elbow_back: float = 0.15           # ... and back: a relaxed arm hangs slightly abducted
    face_heading: Literal["pelvis", "torso"] = "pelvis"   # how the face's look direction is estimated
    torso_follows_face: float = 0.4    # the torso's yaw prior turns this fraction of the face's heading
    skeleton: str | None = None        # skeleton file (relative to config/); None: config/skeleton.yaml
    # beyond the paper (issue 15); None: as config/skeleton.yaml's `synthesis` section says
    swivel: bool | None = None         # elbows at the swivel-angle model's angle about the shoulder-hand line
    continuity: bool | None = None     # the swivel angle moves smoothly from frame to frame
    reach: bool | None = None          # a shoulder turns (about the neck) toward a hand beyond its arm's reach

    def __post_init__(self):
        if not (0.0 < self.stiffness <= 1.0 and self.max_iterations >= 1 and self.tolerance_m > 0
                and self.gravity_step >= 0 and self.time_cap_s > 0 and self.hold_s >= 0):
            raise ConfigError("pose-synthesiser: need 0 < stiffness <= 1, max_iterations >= 1, tolerance_m > 0, "
                              "gravity_step >= 0, time_cap_s > 0 and hold_s >= 0")


DEFAULTS = {f.name: f.default for f in dataclasses.fields(Options)}
SWITCHES = ("swivel", "continuity", "reach")   # the additions beyond the paper (skeleton.yaml `synthesis`)


def _skeleton_path(path: str | None) -> Path:
    from kagami.runtime.paths import config_dir
    if path is None:
        return skeleton_mod.default_path()
    return Path(path) if Path(path).is_absolute() else config_dir() / path


def _synthesis_settings(path: str | None) -> dict:
    """The skeleton file's ``synthesis`` section (the additions beyond the paper), checked."""
    file = _skeleton_path(path)
    doc = load_yaml(file, "the skeleton")
    sec = doc.get("synthesis") or {}
    out = {k: bool(sec.get(k, False)) for k in SWITCHES}
    out.update(swivel_follow=float(sec.get("swivel_follow", 1.0)), swivel_model=None,
               reach_fraction=float(sec.get("reach_fraction", 0.98)),
               reach_max_deg=float(sec.get("reach_max_deg", 20.0)))
    model = sec.get("swivel_model")
    if model is not None:
        try:
            W = np.asarray(model, dtype=np.float64)
        except (TypeError, ValueError):
            W = np.zeros(0)
        if W.shape != (swivel_mod.N_FEATURES, 2) or not np.all(np.isfinite(W)):
            raise ConfigError(f"{file}: synthesis.swivel_model must be {swivel_mod.N_FEATURES} rows of 2 numbers "
                              "(refit with kagami bench pose --fit-swivel CLIP)")
        out["swivel_model"] = tuple(tuple(float(v) for v in row) for row in W)
    elif out["swivel"]:
        raise ConfigError(f"{file}: synthesis.swivel is on but synthesis.swivel_model is missing; "
                          "fit one with kagami bench pose --fit-swivel CLIP")
    if not (0.5 <= out["reach_fraction"] <= 1.0 and 0.0 <= out["reach_max_deg"] <= 90.0):
        raise ConfigError(f"{file}: synthesis.reach_fraction must be in [0.5, 1] and reach_max_deg in [0, 90]")
    if not 0.0 < out["swivel_follow"] <= 1.0:
        raise ConfigError(f"{file}: synthesis.swivel_follow must be in (0, 1], got {out['swivel_follow']}")
    return out


def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-12 else np.array([0.0, -1.0, 0.0])


def head_from_face(face: np.ndarray, heading: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """(3,) head centre from the face point (3,), the horizontal unit ``heading`` (3,) the face
    looks along, and the face's body-frame ``offset`` (3,: left, forward, up; metres); the head is
    taken upright (its pitch and roll cannot be seen from one point)."""
    left = np.array([-heading[1], heading[0], 0.0])          # up x forward
    return face - (offset[0] * left + offset[1] * heading + offset[2] * np.array([0.0, 0.0, 1.0]))


def parse_points(points) -> dict[str, np.ndarray | None]:
    """``{face|left_hand|right_hand: (3,) float or None}`` from a message's ``points`` map.

    A missing key, ``null``, or a position with NaN/inf is "not seen".  Raises MessageError when
    the map or an entry has the wrong shape.
    """
    if not isinstance(points, dict):
        raise MessageError(f"'points' must be a map of face/left_hand/right_hand, got {type(points).__name__}; "
                           "fix the sender (triangulator or affordance engine)")
    out: dict[str, np.ndarray | None] = {}
    for name in skeleton_mod.POINTS:
        entry = points.get(name)
        if entry is None:
            out[name] = None
            continue
        pos = entry.get("position") if isinstance(entry, dict) else None
        try:
            arr = np.asarray(pos, dtype=np.float64).reshape(3)
        except (TypeError, ValueError) as exc:
            raise MessageError(f"points.{name}.position must be [x, y, z] metres, got {pos!r}; "
                               "send null for a point not seen") from exc
        out[name] = arr if np.all(np.isfinite(arr)) and np.all(np.abs(arr) < 1e3) else None
    return out


class PoseSynthesiser:
    """The stateful per-frame core (one per service); see the module docstring."""

    def __init__(self, options: dict | None = None, skeleton: skeleton_mod.Skeleton | None = None):
        """``options``: see DEFAULTS; ``skeleton``: a body to use instead of the skeleton file
        (e.g. a captured clip's, :meth:`kagami.mocap.Motion.skeleton`), scaled by ``height_m``."""
        if not isinstance(options, Options):
            options = resolve_options("pose-synthesiser", Options, options or {}, where="the options given")
        self.options = options
        opts = self.opts = dataclasses.asdict(options)
        path = opts["skeleton"]
        self.synthesis = _synthesis_settings(path)
        on = {k: (self.synthesis.get(k, False) if opts[k] is None else opts[k])
              for k in SWITCHES}
        self.features = on
        if on["swivel"] and self.synthesis["swivel_model"] is None:
            raise ConfigError("pose-synthesiser: swivel is on but the skeleton file has no synthesis.swivel_model; "
                              "fit one with kagami bench pose --fit-swivel CLIP")
        self.params = RelaxParams(max_iterations=opts["max_iterations"], tolerance_m=opts["tolerance_m"],
                                  gravity_step=opts["gravity_step"], stiffness=opts["stiffness"],
                                  time_cap_s=opts["time_cap_s"], elbow_out=opts["elbow_out"],
                                  elbow_back=opts["elbow_back"],
                                  swivel_model=self.synthesis["swivel_model"] if on["swivel"] else None,
                                  swivel_follow=self.synthesis["swivel_follow"] if on["continuity"] else 1.0,
                                  reach_fraction=self.synthesis["reach_fraction"] if on["reach"] else None,
                                  reach_max_rad=math.radians(self.synthesis["reach_max_deg"]))
        self.base = skeleton if skeleton is not None else skeleton_mod.load(_skeleton_path(path))
        self.estimator = None
        height = opts["height_m"]
        if height is None:
            self.estimator = skeleton_mod.HeightEstimator(self.base, window_s=opts["height_window_s"],
                                                          seated=opts["seated"])
            height = self.estimator.height_m
        self._rescale(float(height))
        self.postures = Postures()
        self.pose: np.ndarray | None = None
        self.last_seen: dict[str, tuple[float, np.ndarray]] = {}
        self.problems: list[str] = []
        self.heading = np.array([0.0, -1.0, 0.0])
        self.pins: dict[str, np.ndarray] = {}       # the last frame's pinned joints (name -> (3,))
        if opts["face_heading"] not in ("pelvis", "torso"):
            raise ConfigError(f"face_heading {opts['face_heading']!r}: use 'pelvis' or 'torso'")

    def _rescale(self, height_m: float) -> None:
        old = getattr(self, "sk", None)
        self.sk = self.base.scaled(height_m)
        self.relaxer = Relaxer(self.sk, self.params)
        prev_q = self.fitter.prev_q if old is not None else None
        self.fitter = Fitter(self.sk)
        self.fitter.prev_q = prev_q                          # quaternion signs stay continuous
        ix = self.sk.index
        self.ix = ix
        self.arm = {}                                        # hand -> (shoulder, hand, upper, fore)
        for h in HANDS:
            shoulder, elbow = h.replace("hand", "shoulder"), h.replace("hand", "elbow")
            upper = self.sk.lengths[self.sk.links.index(f"{shoulder}-{elbow}")]
            fore = self.sk.lengths[self.sk.links.index(f"{elbow}-{h}")]
            self.arm[h] = (ix[shoulder], ix[h], float(upper), float(fore))
        if old is not None and getattr(self, "pose", None) is not None:
            self.pose = self.pose * (height_m / old.height_m)

    def reset(self) -> None:
        """Forget the previous frame (the next solve starts cold, from the rest pose)."""
        self.pose = None
        self.last_seen.clear()
        self.fitter.prev_q = None

    # --- one frame ---------------------------------------------------------------------------
    def solve(self, pts: dict[str, np.ndarray | None], t_s: float, warm: bool = True
              ) -> tuple[RelaxResult, dict, dict]:
        """Relax onto parsed points ({name: (3,) or None}; non-finite counts as not seen);
        returns the result, the flags and the targets used."""
        pts = {k: None if v is None or not np.isfinite(v).all() else np.asarray(v, np.float64)
               for k, v in pts.items()}
        if self.estimator is not None and not self.estimator.frozen:
            h = self.estimator.update(t_s, pts["face"])
            if abs(h - self.sk.height_m) > 0.01 or (self.estimator.frozen and h != self.sk.height_m):
                self._rescale(h)
        sk, ix = self.sk, self.ix
        init = self.pose if (warm and self.pose is not None) else sk.rest
        Q = init.tolist()                                   # the previous frame's torso frame
        frame = np.array(body_frame(Q[ix["pelvis"]], Q[ix["neck"]], (0.0, -1.0, 0.0),
                                    _sub(Q[ix["left_shoulder"]], Q[ix["right_shoulder"]]), 0.0)).T
        pins: dict[int, np.ndarray] = {}
        flags: dict[str, dict] = {}
        if self.opts["seated"]:
            pins[ix["pelvis"]] = sk.rest[ix["pelvis"]]
        pins[ix["head"]], flags["face"] = self._head(pts["face"], t_s, frame, init)
        targets = {}
        for hand in HANDS:
            target, flag = self._hand_target(hand, pts[hand], t_s)
            flags[hand] = flag
            if target is None:
                continue
            targets[hand] = target
            target, _ = self._out_of_torso(target, init, frame)
            pins[self.arm[hand][1]] = target                # the relaxer keeps it within reach
        k = self.options.torso_follows_face
        facing = _unit(np.array([0.0, -1.0, 0.0]) * (1.0 - k) + self.heading * k)
        self.pins = {sk.names[j]: p for j, p in pins.items()}
        res = self.relaxer.solve(init, pins, forward_ref=facing)
        if not np.all(np.isfinite(res.pose)):               # never publish NaN: start again cold
            log.error("relaxation produced a non-finite pose; restarting from the rest pose")
            res = self.relaxer.solve(sk.rest, pins, {})
        for hand in HANDS:
            t = targets.get(hand)
            flags[hand]["reached"] = bool(t is not None and np.linalg.norm(res.pose[ix[hand]] - t)
                                          <= self.opts["reach_tol_m"])
        self.pose = res.pose
        return res, flags, targets

    def _heading(self, face, frame, init) -> np.ndarray:
        """(3,) horizontal unit vector: the way the face looks.

        ``face_heading: pelvis`` takes the horizontal direction from the pelvis to the face (a
        seated user's face sits in front of and above the pelvis, so this turns with the head);
        ``torso`` takes the previous frame's torso forward (from its shoulder line).
        """
        fwd = frame[:, 1].copy()
        if self.opts["face_heading"] == "pelvis":
            v = face - init[self.ix["pelvis"]]
            if np.hypot(v[0], v[1]) > 0.03:
                fwd = v
        fwd[2] = 0.0
        n = float(np.linalg.norm(fwd))
        return fwd / n if n > 1e-6 else np.array([0.0, -1.0, 0.0])

    def _head(self, face, t_s, frame, init):
        """Head pin from the face (or its last place); the relaxer puts it where the torso reaches."""
        if face is not None:
            fwd = self._heading(face, frame, init)
            self.heading = fwd
            head = head_from_face(face, fwd, self.sk.offsets["face"][1])
            self.last_seen["face"] = (t_s, head)
            flag = {"tracked": True, "holding": False}
        elif "face" in self.last_seen:
            head = self.last_seen["face"][1]
            flag = {"tracked": False, "holding": True}
        else:
            head = init[self.ix["head"]]
            flag = {"tracked": False, "holding": False}
        return np.array(head, dtype=np.float64), flag

    def _hand_target(self, hand, pos, t_s):
        if pos is not None:
            self.last_seen[hand] = (t_s, pos)
            return pos, {"tracked": True, "reached": False, "holding": False}
        seen = self.last_seen.get(hand)
        if seen is not None and 0.0 <= t_s - seen[0] <= self.opts["hold_s"]:
            return seen[1], {"tracked": False, "reached": False, "holding": True}
        return None, {"tracked": False, "reached": False, "holding": False}

    def _out_of_torso(self, target, pose, frame):
        """A target inside the torso (elliptic cylinder pelvis -> neck) moved to just outside it."""
        ix = self.ix
        pel, neck = pose[ix["pelvis"]], pose[ix["neck"]]
        loc = frame.T @ (target - pel)
        a, b = (v * 1.02 for v in self.relaxer.torso_ab)
        e = (loc[0] / a) ** 2 + (loc[1] / b) ** 2
        if not (0.0 < loc[2] < float(np.dot(neck - pel, frame[:, 2])) and e < 1.0):
            return target, False
        if e < 1e-8:
            loc[1] = b                                       # on the axis: out to the front
        else:
            loc[:2] /= math.sqrt(e)
        return pel + frame @ loc, True

    def step(self, body: dict, t_s: float) -> dict:
        """One ``effectors``/``targets`` body -> the ``skeleton`` body (docs/contracts.md)."""
        if not isinstance(body, dict):
            raise MessageError(f"message body must be a map, got {type(body).__name__}")
        pts = parse_points(body.get("points"))
        names, self.problems = self.postures.update(body.get("postures"))
        res, flags, _ = self.solve(pts, t_s)
        pos, q, length = self.fitter.fit(res.pose)
        sk = self.sk
        links = {name: {"from": sk.names[a], "to": sk.names[b], "position": pos[i].tolist(),
                        "rotation": q[i].tolist(), "length": float(length[i])}
                 for i, (name, a, b) in enumerate(zip(sk.links, sk.link_a, sk.link_b))}
        return {"joints": sk.pose_dict(res.pose), "links": links, "flags": flags, "postures": names,
                "fingers": self.postures.fingers(), "iterations": int(res.iterations),
                "residual_m": float(res.residual_m), "converged": bool(res.converged),
                "height_m": float(sk.height_m)}
