"""The body: the measured effectors and the skeleton model (docs/contracts.md, paper §2.2).

One home for the body's names and shape: ``EFFECTORS`` (what the cameras measure), ``HANDS``, the
required joints, and :class:`Skeleton` (joints, links, measured points, body radii).

Loaded from ``config/skeleton.yaml`` and scaled linearly to the user's height.  Joints are held in a
fixed order (the order of the file's ``joints`` map) so a pose is one ``(N, 3)`` float array in
metres, world frame (+Z up, user facing -Y, the person's left is +X).  Links are index arrays, so
the solver works on whole arrays at once.

:class:`HeightEstimator` estimates the user's height from the measured face over the first seconds.
"""
from __future__ import annotations

import dataclasses
import logging
from pathlib import Path

import numpy as np

from kagami.runtime.errors import ConfigError
from .yamlfile import load_yaml

log = logging.getLogger(__name__)

#: Joints every skeleton must have (docs/design.md §4).
REQUIRED_JOINTS = ("head", "neck", "spine", "pelvis", "left_shoulder", "right_shoulder",
                   "left_elbow", "right_elbow", "left_hand", "right_hand")
#: The measured effectors (the skin blobs), in the order every stage uses.
EFFECTORS = ("face", "left_hand", "right_hand")
#: The two hands, person's own left first.
HANDS = ("left_hand", "right_hand")
POINTS = EFFECTORS  # the solver's name for them
SIDES = ("left", "right")


def default_path() -> Path:
    from kagami.runtime.paths import config_dir
    return config_dir() / "skeleton.yaml"


@dataclasses.dataclass
class Skeleton:
    """A skeleton at one scale.

    Attributes:
        names: joint names, length N; ``index[name]`` is a joint's row in a pose.
        rest: (N, 3) rest pose, metres, world frame.
        links: link names ``"<a>-<b>"``, length L.
        link_a, link_b: (L,) joint indices of each link's two ends (a is the parent side).
        lengths: (L,) link lengths, metres.
        offsets: measured point -> (joint index, (3,) offset in the body frame x left, y forward,
            z up, metres).
        body: body radii (metres, scaled), as in the file's ``body`` map.
        height_m: the user height this skeleton is scaled to; ``scale`` = height / reference.
    """

    names: tuple[str, ...]
    rest: np.ndarray
    links: tuple[str, ...]
    link_a: np.ndarray
    link_b: np.ndarray
    lengths: np.ndarray
    offsets: dict
    body: dict
    height_m: float
    reference_height_m: float

    @property
    def index(self) -> dict[str, int]:
        return {n: i for i, n in enumerate(self.names)}

    @property
    def scale(self) -> float:
        return self.height_m / self.reference_height_m

    @property
    def n_joints(self) -> int:
        return len(self.names)

    def scaled(self, height_m: float) -> "Skeleton":
        """The same skeleton scaled to ``height_m`` (every length and rest position, linearly)."""
        if not np.isfinite(height_m) or not 0.5 <= height_m <= 2.5:
            raise ConfigError(f"user height {height_m!r} m is not plausible; give height_m between 0.5 and 2.5")
        f = height_m / self.height_m
        return dataclasses.replace(
            self, rest=self.rest * f, lengths=self.lengths * f, height_m=float(height_m),
            offsets={k: (j, o * f) for k, (j, o) in self.offsets.items()},
            body={k: (np.asarray(v) * f).tolist() if isinstance(v, list) else v * f
                  for k, v in self.body.items()})

    def pose_dict(self, pose: np.ndarray) -> dict[str, list[float]]:
        """``{joint: [x, y, z]}`` of an (N, 3) pose."""
        return {n: [float(v) for v in pose[i]] for i, n in enumerate(self.names)}

    def pose_array(self, joints: dict) -> np.ndarray:
        """(N, 3) pose from ``{joint: [x, y, z]}`` (every joint required)."""
        try:
            return np.array([joints[n] for n in self.names], dtype=np.float64).reshape(-1, 3)
        except (KeyError, ValueError, TypeError) as exc:
            raise ConfigError(f"a pose needs every joint {list(self.names)} as [x, y, z]: {exc}") from exc

    def link_errors(self, pose: np.ndarray) -> np.ndarray:
        """(L,) signed length error of every link in ``pose`` (N, 3), metres."""
        d = pose[self.link_a] - pose[self.link_b]
        return np.sqrt(np.einsum("ij,ij->i", d, d)) - self.lengths


def load(path: str | Path | None = None, height_m: float | None = None) -> Skeleton:
    """Load a skeleton file (default ``config/skeleton.yaml``), scaled to ``height_m`` if given."""
    path = Path(path) if path is not None else default_path()
    doc = load_yaml(path, "the skeleton", required=("reference_height_m", "joints", "links", "measured_points"))
    try:
        ref = float(doc["reference_height_m"])
        names = tuple(doc["joints"])
        rest = np.array([doc["joints"][n] for n in names], dtype=np.float64).reshape(-1, 3)
        index = {n: i for i, n in enumerate(names)}
        links, la, lb, lens = [], [], [], []
        for a, b, length in doc["links"]:
            links.append(f"{a}-{b}")
            la.append(index[a])
            lb.append(index[b])
            lens.append(float(length))
        offsets = {k: (index[v["joint"]], np.asarray(v["offset"], dtype=np.float64).reshape(3))
                   for k, v in doc["measured_points"].items()}
        body = dict(doc.get("body", {}))
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError(f"{path}: malformed skeleton ({exc!r}); it needs reference_height_m, joints, "
                          "links [a, b, length] and measured_points {joint, offset}") from exc
    missing = [j for j in REQUIRED_JOINTS if j not in index] + [p for p in POINTS if p not in offsets]
    if missing:
        raise ConfigError(f"{path}: the skeleton lacks {missing}; add them (docs/design.md §4)")
    sk = Skeleton(names=names, rest=rest, links=tuple(links), link_a=np.array(la), link_b=np.array(lb),
                  lengths=np.array(lens), offsets=offsets, body=body, height_m=ref, reference_height_m=ref)
    bad = np.abs(sk.link_errors(rest)) > 0.002
    if bad.any():
        log.warning("%s: rest pose disagrees with link lengths for %s", path,
                    [sk.links[i] for i in np.flatnonzero(bad)])
    sk.rest = _true_up(rest, sk.link_a, sk.link_b, sk.lengths)
    return sk.scaled(height_m) if height_m is not None else sk


def _true_up(rest: np.ndarray, a: np.ndarray, b: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """The rest pose with every link at its configured length: walking the links (listed parent
    first), each child keeps its rest direction from its parent."""
    out = rest.copy()
    for i, j, length in zip(a, b, lengths):
        d = rest[j] - rest[i]
        out[j] = out[i] + d * (length / max(float(np.linalg.norm(d)), 1e-12))
    return out


class HeightEstimator:
    """Estimate the user's height from the measured face over the first ``window_s`` seconds.

    Seated (the default): the pelvis of a user of height h sits at ``h / reference`` times its rest
    place, and the face stays at about ``h / reference`` times its rest distance from it however
    the user leans (the torso pivots at the pelvis), so each face gives h from
    ``|face - s * pelvis0| = s * D0`` (a quadratic in the scale s).  Standing / unseated: the face's
    height above the floor, a high percentile (the user looks down at times).  The median of the
    per-face estimates is taken, then frozen after the window.  Until the first face arrives it
    answers the reference height; it never leaves [``lo``, ``hi``] metres.
    """

    def __init__(self, skeleton: Skeleton, window_s: float = 2.0, lo: float = 1.40, hi: float = 2.10,
                 seated: bool = True):
        j, off = skeleton.offsets["face"]
        unit = skeleton.height_m / skeleton.reference_height_m
        face0 = (skeleton.rest[j] + off * np.array([1.0, -1.0, 1.0])) / unit   # world: forward is -Y
        self._pelvis0 = skeleton.rest[skeleton.index["pelvis"]] / unit
        self._d0 = float(np.linalg.norm(face0 - self._pelvis0))
        self._face_z0 = float(face0[2])
        self.seated = seated
        self.window_s, self.lo, self.hi = window_s, lo, hi
        self.reference = skeleton.reference_height_m
        self._t0: float | None = None
        self._est: list[float] = []
        self.frozen = False
        self.height_m = self.reference

    def _scale(self, face: np.ndarray) -> float:
        if not self.seated:
            return float(face[2]) / self._face_z0
        p0 = self._pelvis0
        a = self._d0 ** 2 - float(p0 @ p0)
        b = 2.0 * float(face @ p0)
        c = -float(face @ face)
        disc = b * b - 4 * a * c
        if abs(a) < 1e-12 or disc < 0:
            return float(face[2]) / self._face_z0
        return (-b + np.sqrt(disc)) / (2 * a)

    def update(self, t_s: float, face: np.ndarray | None) -> float:
        """Feed a face position (3,) seen at ``t_s`` seconds (or None); return the current estimate, m."""
        if self.frozen:
            return self.height_m
        if self._t0 is None and face is not None:
            self._t0 = t_s
        if face is not None and np.all(np.isfinite(face)):
            self._est.append(self._scale(np.asarray(face, float)) * self.reference)
            est = np.percentile(self._est, 50 if self.seated else 90)
            self.height_m = float(np.clip(est, self.lo, self.hi))
        if self._t0 is not None and t_s - self._t0 >= self.window_s and len(self._est) >= 5:
            self.frozen = True
            log.info("user height estimated at %.3f m from %d face positions", self.height_m, len(self._est))
        return self.height_m
