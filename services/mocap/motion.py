"""Captured motion in kagami's world: :class:`Motion` and :func:`load`.

``load("clip.bvh")`` or ``load("skel.asf", "clip.amc")`` reads a clip and gives per-frame world
positions of kagami's joints (``kagami.runtime.body``: pelvis, spine, neck, head, left/right
shoulder, elbow, hand = palm centre) and of the measured points (``face``: in front of the head by
config/skeleton.yaml's ``measured_points.face`` offset, turned with the head; ``left_hand``,
``right_hand``: the palm centres), in kagami's world frame: metres, right-handed, +Z up, the clip's
first frame facing -Y (the person's own left +X).  Mocap files are usually Y-up in inches or cm:
the clip's up axis is the coordinate axis nearest head-above-pelvis, its unit the file's (ASF) or
the one that makes the torso a human size (BVH: m, cm, mm or inches).

The palm centre lies ``PALM_FROM_WRIST_M`` beyond the wrist along the hand (or the forearm when the
file has no hand bone).  The head centre is the middle of the head bone.

Placement: :meth:`Motion.placed` moves the whole clip (first pelvis at x, y, heading a yaw);
:meth:`Motion.rooted` holds the pelvis at one point facing -Y in every frame (a seated user: the
upper body's motion relative to the pelvis, as the pose synthesiser sees it).
"""
from __future__ import annotations

import dataclasses
import logging
import math
from pathlib import Path

import numpy as np

from kagami.runtime import body as body_mod

from . import asf as asf_mod
from . import bvh as bvh_mod
from .mapping import Recipe, for_asf, for_bvh
from .tree import MotionFileError, Tree

log = logging.getLogger(__name__)

JOINTS = ("pelvis", "spine", "neck", "head", "left_shoulder", "right_shoulder",
          "left_elbow", "right_elbow", "left_hand", "right_hand")
PALM_FROM_WRIST_M = 0.045
_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254}
#: plausible pelvis-to-head-centre distance of an adult, metres (for guessing a BVH's unit)
_TORSO_M = (0.35, 1.0)


@dataclasses.dataclass
class Motion:
    """A clip of an upper body in kagami's world.

    Attributes:
        fps: frames per second.
        names: the joint names of ``positions``' second axis (:data:`JOINTS`).
        positions: (F, 10, 3) joint positions, metres, world frame.
        face: (F, 3) the face point, metres.
        head_frames, pelvis_frames: (F, 3, 3) the head's / pelvis's body frame, columns (left,
            forward, up) as world unit vectors.
        source: the file(s) read.
    """

    fps: float
    names: tuple[str, ...]
    positions: np.ndarray
    face: np.ndarray
    head_frames: np.ndarray
    pelvis_frames: np.ndarray
    source: str

    @property
    def n_frames(self) -> int:
        return int(self.positions.shape[0])

    @property
    def duration_s(self) -> float:
        return self.n_frames / self.fps

    def joint(self, name: str) -> np.ndarray:
        """(F, 3) positions of one joint (or ``"face"``), metres."""
        return self.face if name == "face" else self.positions[:, self.names.index(name)]

    def frame(self, i: int) -> dict[str, np.ndarray]:
        """Frame ``i``: ``{joint: (3,)}`` for every joint plus ``"face"`` (``left_hand`` and
        ``right_hand`` are both joints and measured points), as the studio's truth."""
        out = {n: self.positions[i, k].copy() for k, n in enumerate(self.names)}
        out["face"] = self.face[i].copy()
        return out

    def points(self, i: int) -> dict[str, np.ndarray]:
        """The measured points of frame ``i``: ``{face, left_hand, right_hand: (3,)}``."""
        return {p: self.joint(p)[i].copy() for p in body_mod.EFFECTORS}

    def headings(self) -> np.ndarray:
        """(F,) yaw of the pelvis, radians about +Z, 0 when facing -Y."""
        f = self.pelvis_frames[:, :, 1]
        return np.arctan2(f[:, 0], -f[:, 1])

    def link_lengths(self, links=None) -> dict[str, float]:
        """``{"a-b": metres}``: the median distance over the clip of each link (default: the links of
        config/skeleton.yaml)."""
        if links is None:
            links = body_mod.load().links
        out = {}
        for name in links:
            a, b = name.split("-")
            out[name] = float(np.median(np.linalg.norm(self.joint(a) - self.joint(b), axis=1)))
        return out

    # --- resampling and pieces --------------------------------------------------------------
    def resample(self, fps: float) -> "Motion":
        """The clip at ``fps`` frames per second (positions interpolated linearly, frames too and
        made orthonormal again)."""
        if not fps > 0:
            raise MotionFileError(self.source, None, f"resample: fps must be > 0, got {fps}")
        n = max(int(math.floor(self.duration_s * fps + 1e-9)), 1)
        t = np.arange(n) * (self.fps / fps)
        i0 = np.minimum(np.floor(t).astype(int), self.n_frames - 1)
        i1 = np.minimum(i0 + 1, self.n_frames - 1)
        w = (t - i0)[:, None]

        def lerp(a):
            wx = w.reshape((-1,) + (1,) * (a.ndim - 1))
            return a[i0] * (1 - wx) + a[i1] * wx

        return Motion(fps=float(fps), names=self.names, positions=lerp(self.positions), face=lerp(self.face),
                      head_frames=_orthonormal(lerp(self.head_frames)),
                      pelvis_frames=_orthonormal(lerp(self.pelvis_frames)), source=self.source)

    def segment(self, start_s: float = 0.0, end_s: float | None = None) -> "Motion":
        """The frames from ``start_s`` to ``end_s`` seconds."""
        a = max(int(round(start_s * self.fps)), 0)
        b = self.n_frames if end_s is None else max(int(round(end_s * self.fps)), a + 1)
        return self._take(slice(a, b))

    def _take(self, sel) -> "Motion":
        return dataclasses.replace(self, positions=self.positions[sel], face=self.face[sel],
                                   head_frames=self.head_frames[sel], pelvis_frames=self.pelvis_frames[sel])

    # --- placement --------------------------------------------------------------------------
    def transformed(self, R: np.ndarray, t: np.ndarray) -> "Motion":
        """Every frame moved by ``x -> R @ x + t``: R (3, 3) or (F, 3, 3) rotations, t (3,) or (F, 3)."""
        R = np.broadcast_to(R, (self.n_frames, 3, 3))
        t = np.broadcast_to(t, (self.n_frames, 3))
        return dataclasses.replace(
            self, positions=np.einsum("fij,fkj->fki", R, self.positions) + t[:, None, :],
            face=np.einsum("fij,fj->fi", R, self.face) + t,
            head_frames=R @ self.head_frames, pelvis_frames=R @ self.pelvis_frames)

    def placed(self, x: float = 0.0, y: float = 0.0, yaw_rad: float = 0.0, z: float | None = None) -> "Motion":
        """The whole clip moved rigidly so its first pelvis stands at (x, y) (and height ``z`` if
        given) heading ``yaw_rad`` (0: facing -Y, positive turns toward +X... counter-clockwise)."""
        R = _rot_z(yaw_rad - float(self.headings()[0]))
        p0 = R @ self.positions[0, 0]
        t = np.array([x - p0[0], y - p0[1], 0.0 if z is None else z - p0[2]])
        return self.transformed(R, t)

    def rooted(self, pelvis=None) -> "Motion":
        """Every frame moved so the pelvis is at ``pelvis`` (3,) (default: kagami's seat, the
        rest pelvis of config/skeleton.yaml scaled to this body) and faces -Y: the upper body's
        motion relative to the pelvis, as a seated user's."""
        if pelvis is None:
            sk = self.skeleton()
            pelvis = sk.rest[sk.index["pelvis"]]
        R = _rot_z(-self.headings())
        return self.transformed(R, np.asarray(pelvis, float) - np.einsum("fij,fj->fi", R, self.positions[:, 0]))

    # --- a kagami skeleton of this body ----------------------------------------------------
    def skeleton(self, base: body_mod.Skeleton | None = None) -> body_mod.Skeleton:
        """kagami's skeleton (default config/skeleton.yaml) with this clip's link lengths: the
        height scaled by the clip's median pelvis-to-head distance, the links set to the clip's,
        the torso's rest shape the clip's median (in the pelvis frame), arms hanging."""
        base = base or body_mod.load()
        ix = base.index
        ref = float(np.linalg.norm(base.rest[ix["head"]] - base.rest[ix["pelvis"]]))
        torso = float(np.median(np.linalg.norm(self.joint("head") - self.joint("pelvis"), axis=1)))
        height = float(np.clip(base.height_m * torso / ref, 0.6, 2.4))
        sk = base.scaled(height)
        lengths = self.link_lengths(sk.links)
        sk.lengths = np.array([lengths[n] for n in sk.links])
        sk.rest = _rest_from_clip(self, sk)
        return sk


def _rest_from_clip(m: Motion, sk: body_mod.Skeleton) -> np.ndarray:
    """(N, 3) rest pose: the torso links' median directions in the pelvis frame of each frame,
    arms hanging as the base skeleton's, then every link set to its length, parent first."""
    R = np.transpose(m.pelvis_frames, (0, 2, 1))          # world -> (left, forward, up)
    rest_dirs = {}
    for i, name in enumerate(sk.links):
        a, b = name.split("-")
        if "elbow" in name or "hand" in name:
            continue
        d = np.einsum("fij,fj->fi", R, m.joint(b) - m.joint(a))
        med = np.median(d, axis=0)
        rest_dirs[b] = np.array([med[0], -med[1], med[2]])   # body frame -> world facing -Y
    out = sk.rest.copy()
    for a, b, length in zip(sk.link_a, sk.link_b, sk.lengths):
        d = rest_dirs.get(sk.names[b], sk.rest[b] - sk.rest[a])
        out[b] = out[a] + d * (length / max(float(np.linalg.norm(d)), 1e-12))
    return out


def _rot_z(yaw) -> np.ndarray:
    """(3, 3) or (F, 3, 3) rotation by ``yaw`` radians about +Z."""
    yaw = np.asarray(yaw, float)
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.zeros(yaw.shape + (3, 3))
    R[..., 0, 0], R[..., 0, 1], R[..., 1, 0], R[..., 1, 1], R[..., 2, 2] = c, -s, s, c, 1.0
    return R


def _orthonormal(R: np.ndarray) -> np.ndarray:
    u, _, vt = np.linalg.svd(R)
    return u @ vt


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, 1e-12)


def load(path: str | Path, amc: str | Path | None = None, fps: float | None = None,
         units: str | None = None) -> Motion:
    """Read a BVH file, or an ASF skeleton with its AMC motion (``amc``; an AMC path alone finds
    the ASF beside it when there is exactly one).  ``fps``: the AMC's rate (default 120, CMU's);
    ``units``: a BVH's unit (m, cm, mm, in; default: guessed from the body's size).  Raises
    :class:`MotionFileError` naming the file and line."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".amc" and amc is None:
        found = sorted(path.parent.glob("*.asf"))
        if len(found) != 1:
            raise MotionFileError(path, None, "an AMC clip needs its ASF skeleton: give both (skel.asf clip.amc)")
        path, amc = found[0], path
    if amc is not None or suffix == ".asf":
        if amc is None:
            raise MotionFileError(path, None, "an ASF skeleton needs its AMC motion: give both (skel.asf clip.amc)")
        tree = asf_mod.load(path, amc, fps=fps or 120.0)
        recipe = for_asf(tree)
    elif suffix == ".bvh":
        tree = bvh_mod.load(path)
        recipe = for_bvh(tree)
    else:
        raise MotionFileError(path, None, "unknown motion format; give a .bvh file or an .asf with its .amc")
    if fps and amc is None and abs(fps - tree.fps) > 1e-6:
        log.info("%s: the file's %.3f fps is kept; resample() to change it", path, tree.fps)
    return from_tree(tree, recipe, units)


def from_tree(tree: Tree, r: Recipe, units: str | None = None) -> Motion:
    """The :class:`Motion` of a :class:`Tree` by a :class:`Recipe` (see :func:`load`)."""
    P, rest = tree.positions, tree.rest

    def head_pt(X):
        a, b, f = r.head
        return X[..., a, :] + f * (X[..., b, :] - X[..., a, :])

    def palm(X, side):
        a, b = r.hand_dir[side]
        w = X[..., r.wrist[side], :]
        return w, _unit(X[..., b, :] - X[..., a, :])

    # the scale
    torso_units = float(np.linalg.norm(head_pt(rest) - rest[r.pelvis]))
    if units is not None:
        if units not in _UNITS:
            raise MotionFileError(tree.source, None, f"units {units!r}: use one of {sorted(_UNITS)}")
        scale = _UNITS[units]
    elif tree.metres_per_unit is not None:
        scale = tree.metres_per_unit
    else:
        fits = [u for u in ("m", "cm", "in", "mm") if _TORSO_M[0] <= torso_units * _UNITS[u] <= _TORSO_M[1]]
        if not fits:
            raise MotionFileError(tree.source, None, f"pelvis to head is {torso_units:.4g} file units: no unit "
                                                     "(m, cm, mm, in) makes that a human torso; give units=")
        scale = _UNITS[fits[0]]
    # the clip's body frame at rest (columns left, forward, up; clip coordinates)
    up_r = _unit(head_pt(rest) - rest[r.pelvis])
    left_r = rest[r.shoulder["left"]] - rest[r.shoulder["right"]]
    left_r = _unit(left_r - (left_r @ up_r) * up_r)
    B_rest = np.stack([left_r, np.cross(left_r, up_r), up_r], axis=1)
    # world: the coordinate axis nearest the mean head-above-pelvis is up; the first frame faces -Y
    mean_up = np.mean(_unit(head_pt(P) - P[:, r.pelvis]), axis=0)
    k = int(np.argmax(np.abs(mean_up)))
    up = np.zeros(3)
    up[k] = math.copysign(1.0, mean_up[k])
    root0 = tree.rotations[0, r.root_frame] @ B_rest
    fwd0 = root0[:, 1] - (root0[:, 1] @ up) * up
    if np.linalg.norm(fwd0) < 1e-6:
        fwd0 = root0[:, 2] - (root0[:, 2] @ up) * up
    fwd0 = _unit(fwd0)
    Rw = np.stack([np.cross(up, fwd0), -fwd0, up], axis=0)   # rows: world X, Y, Z in clip coordinates
    S = Rw * scale

    def world(X):
        return np.einsum("ij,...j->...i", S, X)

    cols = {"pelvis": P[:, r.pelvis], "spine": P[:, r.spine], "neck": P[:, r.neck], "head": head_pt(P)}
    for side in ("left", "right"):
        cols[f"{side}_shoulder"] = P[:, r.shoulder[side]]
        cols[f"{side}_elbow"] = P[:, r.elbow[side]]
    positions = np.stack([world(cols[n]) if n in cols else np.zeros((tree.positions.shape[0], 3))
                          for n in JOINTS], axis=1)
    for side in ("left", "right"):
        w, d = palm(P, side)
        positions[:, JOINTS.index(f"{side}_hand")] = world(w) + PALM_FROM_WRIST_M * np.einsum("ij,fj->fi", Rw, d)
    head_frames = Rw @ tree.rotations[:, r.head_frame] @ B_rest
    pelvis_frames = Rw @ tree.rotations[:, r.root_frame] @ B_rest
    motion = Motion(fps=tree.fps, names=JOINTS, positions=positions, face=np.zeros((len(P), 3)),
                    head_frames=_orthonormal(head_frames), pelvis_frames=_orthonormal(pelvis_frames),
                    source=tree.source)
    base = body_mod.load()
    j, offset = base.offsets["face"]
    ref = float(np.linalg.norm(base.rest[base.index["head"]] - base.rest[base.index["pelvis"]]))
    body_scale = float(np.median(np.linalg.norm(motion.joint("head") - motion.joint("pelvis"), axis=1))) / ref
    motion.face = positions[:, JOINTS.index("head")] + np.einsum("fij,j->fi", motion.head_frames, offset * body_scale)
    if not np.all(np.isfinite(motion.positions)):
        raise MotionFileError(tree.source, None, "the clip's joints are not finite in some frames")
    return motion
