"""The studio's performer driven by captured motion, and where any performer stands.

:class:`Placement` moves a pose rigidly: ``--place X,Y[,YAW]`` puts the performer's seat (the world
origin of docs/contracts.md, under the pelvis) at (X, Y) on the floor, turned YAW degrees
counter-clockwise seen from above (0: facing -Y, toward the desk and the cameras), and can keep the
performer out of the room until ``enter_s``, then slide them in from the person's left over
``ENTER_SLIDE_S`` (a user who arrives seconds after the start).

:class:`CapturedPerformer` plays a clip read by :mod:`kagami.mocap` (BVH or ASF/AMC, already in
kagami's world frame): resampled to the camera rate, placed where the clip puts it (or where
:class:`Placement` says: the clip's first pelvis at (X, Y), its first heading turned to YAW), with
the studio's performer scaled to the clip's own proportions (:func:`clip_height_m`).  Its poses
are :class:`~kagami.studio.performer.Pose` like the scripted performer's, so the studio draws them
and writes their truth the same way; ``phase`` is ``"captured"``.
"""
from __future__ import annotations

import dataclasses
import logging
import math
from pathlib import Path

import numpy as np

from kagami.runtime.errors import ConfigError

from .performer import Pose, hand_frame, rot_z

log = logging.getLogger(__name__)

ENTER_SLIDE_S = 1.0          # a late performer slides in over this long (s)
OUTSIDE_X_M = 1.8            # where a performer waits before entering: beside the room's view (+X)


def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-12 else v


@dataclasses.dataclass(frozen=True)
class Placement:
    """Where the performer is: seat at (x, y) metres, turned ``yaw_deg``, entering at ``enter_s``."""

    x: float = 0.0
    y: float = 0.0
    yaw_deg: float = 0.0
    enter_s: float = 0.0

    @classmethod
    def parse(cls, text: str | None, enter_s: float = 0.0) -> "Placement":
        """``"X,Y"`` or ``"X,Y,YAW"`` (metres, metres, degrees); None or "" -> at the origin."""
        if text in (None, ""):
            return cls(enter_s=float(enter_s))
        parts = [p.strip() for p in str(text).split(",")]
        try:
            vals = [float(p) for p in parts]
        except ValueError:
            vals = []
        if len(vals) not in (2, 3) or not all(math.isfinite(v) for v in vals):
            raise ConfigError(f"--place {text!r}: give X,Y or X,Y,YAW (metres, metres, degrees), "
                              "e.g. --place 0.3,0.5,-20")
        return cls(vals[0], vals[1], vals[2] if len(vals) == 3 else 0.0, float(enter_s))

    @property
    def moved(self) -> bool:
        return bool(self.x or self.y or self.yaw_deg or self.enter_s > 0)

    def offset_at(self, t_s: float) -> np.ndarray:
        """(3,) extra translation at time ``t_s`` (the slide-in of a late performer)."""
        if self.enter_s <= 0 or t_s >= self.enter_s:
            return np.zeros(3)
        f = min(1.0, (self.enter_s - t_s) / ENTER_SLIDE_S)
        return np.array([OUTSIDE_X_M * f, 0.0, 0.0]) if f < 1.0 else np.array([OUTSIDE_X_M * 4, 0.0, 0.0])

    def apply(self, pose: Pose, t_s: float, yaw: bool = True, shift: bool = True) -> Pose:
        """``pose`` moved: rotated by the yaw about the origin's vertical, then translated."""
        R = rot_z(self.yaw_deg) if yaw else np.eye(3)
        t = (np.array([self.x, self.y, 0.0]) if shift else np.zeros(3)) + self.offset_at(t_s)
        if not yaw and not t.any():
            return pose
        return transformed(pose, R, t)


def transformed(pose: Pose, R: np.ndarray, t: np.ndarray) -> Pose:
    """The pose moved by ``x -> R @ x + t`` (points, frames and the panel)."""
    panel = pose.panel
    if panel is not None:
        panel = dict(panel, position=R @ panel["position"] + t, rotation=R @ panel["rotation"])
    return dataclasses.replace(
        pose, joints={k: R @ v + t for k, v in pose.joints.items()},
        points={k: R @ v + t for k, v in pose.points.items()}, torso=R @ pose.torso,
        head=R @ pose.head, hands={k: R @ v for k, v in pose.hands.items()}, panel=panel)


def load_motion(path: str | Path):
    """A clip from ``path``: a ``.bvh``, or an ``.amc`` with its ``.asf`` beside it (same stem or
    the only one in the folder), or ``skel.asf:clip.amc``.  Raises ConfigError naming the file."""
    try:
        from kagami.mocap import MotionFileError, load
    except ImportError as exc:           # pragma: no cover - the package ships with kagami
        raise ConfigError(f"captured motion needs kagami.mocap ({exc})") from exc
    text = str(path)
    if ":" in text and text.lower().split(":", 1)[0].endswith(".asf"):
        files = tuple(Path(p) for p in text.split(":", 1))
    else:
        p = Path(text)
        if p.suffix.lower() == ".amc":
            asf = p.with_suffix(".asf")
            if not asf.is_file():
                found = sorted(p.parent.glob("*.asf"))
                asf = found[0] if len(found) == 1 else asf
            files = (asf, p)
        else:
            files = (p,)
    for f in files:
        if not f.is_file():
            raise ConfigError(f"{f}: motion file not found; give a .bvh, an .amc beside its .asf, "
                              "or SKELETON.asf:CLIP.amc")
    try:
        return load(*[str(f) for f in files])
    except MotionFileError as exc:
        raise ConfigError(str(exc)) from exc


def clip_height_m(motion) -> float:
    """The height of the clip's body (metres), from its own proportions."""
    return float(motion.skeleton().height_m)


class CapturedPerformer:
    """Poses from a captured clip, at the studio's frame rate.

    Args:
        motion: a :class:`kagami.mocap.Motion`.
        fps: the camera rate (the clip is resampled to it).
        placement: where to put it (None: where the clip puts it).
    """

    objects: dict = {}

    def __init__(self, motion, fps: float, placement: Placement | None = None):
        m = motion.resample(fps) if abs(motion.fps - fps) > 1e-6 else motion
        place = placement or Placement()
        if place.x or place.y or place.yaw_deg:
            m = m.placed(place.x, place.y, math.radians(place.yaw_deg))
        self.motion, self.fps, self.placement = m, float(fps), place
        self.duration_s = m.n_frames / self.fps
        self._names = list(m.names)
        log.info("captured motion %s: %d frames at %.1f fps (%.1f s), first pelvis at %s",
                 m.source, m.n_frames, self.fps, self.duration_s, np.round(m.positions[0, 0], 2).tolist())

    def pose_at(self, t_s: float) -> Pose:
        """The clip's pose at ``t_s`` (seconds, looping), as a studio :class:`Pose`."""
        i = int(round(float(t_s) * self.fps)) % self.motion.n_frames
        m = self.motion
        j = {n: m.positions[i, k].copy() for k, n in enumerate(self._names)}
        head = m.head_frames[i]
        left = _unit(j["left_shoulder"] - j["right_shoulder"])
        up = _unit(j["neck"] - j["pelvis"])
        up = _unit(up - (up @ left) * left)
        torso = np.stack([left, np.cross(left, up), up], axis=1)      # columns left, forward, up
        points = {"face": m.face[i].copy(), "left_hand": j["left_hand"].copy(),
                  "right_hand": j["right_hand"].copy()}
        hands = {}
        for s, sign in (("left", 1.0), ("right", -1.0)):
            # no finger data: the palm faces the body's midline, as a hanging hand does
            hands[s] = hand_frame(j[f"{s}_elbow"], j[f"{s}_hand"], -sign * torso[:, 0], torso[:, 1])
        pose = Pose(float(t_s), "captured", j, points, torso, head, hands, None,
                    {"left": 0.0, "right": 0.0})
        return self.placement.apply(pose, float(t_s), yaw=False, shift=False)
