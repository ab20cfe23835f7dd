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

import logging
import math
from pathlib import Path

import numpy as np

from kagami.runtime.errors import ConfigError, MessageError

from kagami.runtime import body as skeleton_mod
from .fitting import Fitter
from .postures import HANDS, Postures
from .relax import RelaxParams, Relaxer, RelaxResult, _sub, body_frame

log = logging.getLogger(__name__)

DEFAULTS = {
    "height_m": None,          # None: estimate from the face over the first `height_window_s`
    "height_window_s": 2.0,
    "seated": True,            # pin the pelvis at the (scaled) configured seat position
    "max_iterations": 200,
    "tolerance_m": 0.001,      # largest link-length error accepted
    "hold_s": 0.5,             # how long a lost hand holds its place before it hangs
    "gravity_step": 0.01,      # Δg, metres per sweep
    "stiffness": 1.0,          # K·Δf, fraction of a link's error corrected per sweep
    "time_cap_s": 0.02,        # the solve never takes longer than this
    "reach_tol_m": 0.01,       # a hand within this of its target has reached it
    "elbow_out": 0.2,          # an elbow's weight leans this much outward ... (0, 0: plain gravity)
    "elbow_back": 0.15,        # ... and back: a relaxed arm hangs slightly abducted
    "face_heading": "pelvis",  # how the face's look direction is estimated: pelvis | torso
    "torso_follows_face": 0.4, # the torso's yaw prior turns this fraction of the face's heading
    "skeleton": None,          # skeleton file (relative to config/); None: config/skeleton.yaml
}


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

    def __init__(self, options: dict | None = None):
        opts = dict(DEFAULTS)
        unknown = set(options or {}) - set(DEFAULTS)
        if unknown:
            raise ConfigError(f"unknown pose-synthesiser options {sorted(unknown)}; known: {sorted(DEFAULTS)}")
        opts.update(options or {})
        self.opts = opts
        try:
            self.params = RelaxParams(max_iterations=int(opts["max_iterations"]),
                                      tolerance_m=float(opts["tolerance_m"]), gravity_step=float(opts["gravity_step"]),
                                      stiffness=float(opts["stiffness"]), time_cap_s=float(opts["time_cap_s"]),
                                      elbow_out=float(opts["elbow_out"]), elbow_back=float(opts["elbow_back"]))
            for key in ("hold_s", "reach_tol_m", "height_window_s", "torso_follows_face"):
                opts[key] = float(opts[key])
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"pose-synthesiser: a numeric option is not a number ({exc}); "
                              "check its options in config/pipeline.yaml or --set") from exc
        p = self.params
        if not (0.0 < p.stiffness <= 1.0 and p.max_iterations >= 1 and p.tolerance_m > 0
                and p.gravity_step >= 0 and p.time_cap_s > 0 and opts["hold_s"] >= 0):
            raise ConfigError("pose-synthesiser: need 0 < stiffness <= 1, max_iterations >= 1, tolerance_m > 0, "
                              "gravity_step >= 0, time_cap_s > 0 and hold_s >= 0")
        path = opts["skeleton"]
        if path is not None and not Path(path).is_absolute():
            from kagami.runtime.paths import config_dir
            path = config_dir() / path
        self.base = skeleton_mod.load(path)
        self.estimator = None
        height = opts["height_m"]
        if height is None:
            self.estimator = skeleton_mod.HeightEstimator(self.base, window_s=float(opts["height_window_s"]),
                                                          seated=bool(opts["seated"]))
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
        k = float(self.opts["torso_follows_face"])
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
