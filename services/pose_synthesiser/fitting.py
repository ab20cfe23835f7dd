"""Body-part fitting (paper §2.2, last step): a translation and a rotation for every link.

Each link's body part is a model whose local **+Z runs from the link's ``from`` joint to its ``to``
joint**, centred at the link's midpoint (so a trimesh capsule, which lies along +Z about its
origin, is placed by ``position`` and ``rotation`` alone).  The twist about +Z is consistent: a
link's rest frame (local X = the body's left, as far as the rest direction allows) is carried to
its current direction by the smallest rotation that does so, measured in its parent's frame: the
torso's frame (left from the shoulder line, up from pelvis to neck) for torso, head, shoulder and
upper-arm links; the upper arm's frame for the forearm (the elbow is a hinge).  The result moves
continuously with the pose, and quaternion signs are kept continuous from frame to frame.

Quaternions are ``[w, x, y, z]``, unit, rotating the part's local frame into the world.
"""
from __future__ import annotations

import numpy as np

from .skeleton import Skeleton


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, 1e-12)


def torso_frame(pose: np.ndarray, ix: dict[str, int]) -> np.ndarray:
    """(3, 3) rotation whose columns are the torso's left, forward, up axes in the world.

    Up runs pelvis -> neck; left is the shoulder line (right -> left shoulder) made orthogonal.
    """
    up = _unit(pose[ix["neck"]] - pose[ix["pelvis"]])
    left = pose[ix["left_shoulder"]] - pose[ix["right_shoulder"]]
    left = left - (left @ up) * up
    if np.linalg.norm(left) < 1e-9:
        left = np.array([1.0, 0.0, 0.0]) - up[0] * up
    left = _unit(left)
    return np.stack([left, np.cross(left, up), up], axis=1)


def min_rotation(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(K, 3, 3) smallest rotations taking unit vectors u (K, 3) onto v (K, 3).

    Opposite vectors (a 180° turn, whose axis is undefined) turn about an axis perpendicular to u.
    """
    c = np.einsum("ij,ij->i", u, v)
    axis = np.cross(u, v)
    opposite = c < -1.0 + 1e-9
    if opposite.any():
        alt = np.cross(u[opposite], np.array([1.0, 0.0, 0.0]))
        weak = np.linalg.norm(alt, axis=1) < 1e-6
        alt[weak] = np.cross(u[opposite][weak], np.array([0.0, 1.0, 0.0]))
        axis[opposite] = _unit(alt) * 1e-6
        c = np.where(opposite, -1.0 + 1e-12, c)
    k = np.zeros((len(u), 3, 3))
    k[:, 0, 1], k[:, 0, 2], k[:, 1, 2] = -axis[:, 2], axis[:, 1], -axis[:, 0]
    k[:, 1, 0], k[:, 2, 0], k[:, 2, 1] = axis[:, 2], -axis[:, 1], axis[:, 0]
    s2 = np.einsum("ij,ij->i", axis, axis)
    f = np.where(s2 > 1e-18, (1.0 - c) / np.maximum(s2, 1e-18), 0.5)
    return np.eye(3)[None] + k + f[:, None, None] * (k @ k)


def quaternions(R: np.ndarray) -> np.ndarray:
    """(K, 4) unit quaternions [w, x, y, z] of rotation matrices R (K, 3, 3), w >= 0."""
    m = R
    t = np.stack([1 + m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2], 1 + m[:, 0, 0] - m[:, 1, 1] - m[:, 2, 2],
                  1 - m[:, 0, 0] + m[:, 1, 1] - m[:, 2, 2], 1 - m[:, 0, 0] - m[:, 1, 1] + m[:, 2, 2]], axis=1)
    best = np.argmax(t, axis=1)
    q = np.empty((len(R), 4))
    for k in range(4):
        sel = best == k
        if not sel.any():
            continue
        s = np.sqrt(np.maximum(t[sel, k], 1e-300)) * 2.0
        r = m[sel]
        if k == 0:
            q[sel] = np.stack([s / 4, (r[:, 2, 1] - r[:, 1, 2]) / s, (r[:, 0, 2] - r[:, 2, 0]) / s,
                               (r[:, 1, 0] - r[:, 0, 1]) / s], axis=1)
        elif k == 1:
            q[sel] = np.stack([(r[:, 2, 1] - r[:, 1, 2]) / s, s / 4, (r[:, 0, 1] + r[:, 1, 0]) / s,
                               (r[:, 0, 2] + r[:, 2, 0]) / s], axis=1)
        elif k == 2:
            q[sel] = np.stack([(r[:, 0, 2] - r[:, 2, 0]) / s, (r[:, 0, 1] + r[:, 1, 0]) / s, s / 4,
                               (r[:, 1, 2] + r[:, 2, 1]) / s], axis=1)
        else:
            q[sel] = np.stack([(r[:, 1, 0] - r[:, 0, 1]) / s, (r[:, 0, 2] + r[:, 2, 0]) / s,
                               (r[:, 1, 2] + r[:, 2, 1]) / s, s / 4], axis=1)
    q *= np.where(q[:, :1] < 0, -1.0, 1.0)
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """(K, 3, 3) rotation matrices of quaternions q (K, 4) [w, x, y, z]."""
    w, x, y, z = _unit(q).T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1)], axis=1)


class Fitter:
    """Fits every link of a skeleton; keeps the previous quaternions for sign continuity."""

    def __init__(self, skeleton: Skeleton):
        self.sk = skeleton
        ix = skeleton.index
        self.ix = ix
        rest = skeleton.rest
        self.a, self.b = skeleton.link_a, skeleton.link_b
        body0 = torso_frame(rest, ix)
        # rest direction of each link in its parent frame, and the link's rest frame in that frame
        self.parent = np.full(len(self.a), -1)
        names = skeleton.links
        for side in ("left", "right"):
            fore, upper = f"{side}_elbow-{side}_hand", f"{side}_shoulder-{side}_elbow"
            if fore in names and upper in names:
                self.parent[names.index(fore)] = names.index(upper)
        dirs_world = _unit(rest[self.b] - rest[self.a])
        self.rest_frames = np.empty((len(self.a), 3, 3))       # link frame in the world, rest pose
        x_ref = body0[:, 0]
        for i, z in enumerate(dirs_world):
            x = x_ref - (x_ref @ z) * z
            if np.linalg.norm(x) < 1e-6:
                x = body0[:, 1] - (body0[:, 1] @ z) * z
            x = _unit(x)
            self.rest_frames[i] = np.stack([x, np.cross(z, x), z], axis=1)
        self.body0 = body0
        self.prev_q: np.ndarray | None = None
        self.roots = np.flatnonzero(self.parent < 0)
        self.children = np.flatnonzero(self.parent >= 0)
        # rest link frames relative to their parent's rest frame (body frame for roots)
        self.rest_local = np.empty_like(self.rest_frames)
        self.rest_local[self.roots] = body0.T[None] @ self.rest_frames[self.roots]
        self.rest_local[self.children] = (np.transpose(self.rest_frames[self.parent[self.children]], (0, 2, 1))
                                          @ self.rest_frames[self.children])

    def fit(self, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Body parts of ``pose`` (N, 3): (L, 3) positions (midpoints), (L, 4) quaternions,
        (L, 3, 3) rotation matrices, (L,) lengths (metres)."""
        d = pose[self.b] - pose[self.a]
        length = np.linalg.norm(d, axis=1)
        z = np.where(length[:, None] > 1e-9, d / np.maximum(length, 1e-12)[:, None],
                     self.rest_frames[:, :, 2])
        body = torso_frame(pose, self.ix)
        R = np.empty((len(d), 3, 3))
        for group, parents in ((self.roots, None), (self.children, self.parent[self.children])):
            if not len(group):
                continue
            P = np.broadcast_to(body, (len(group), 3, 3)) if parents is None else R[parents]
            Pt = np.transpose(P, (0, 2, 1))
            rest_local = self.rest_local[group]
            cur_local = np.einsum("kij,kj->ki", Pt, z[group])
            swing = min_rotation(rest_local[:, :, 2], cur_local)
            R[group] = P @ swing @ rest_local
        q = quaternions(R)
        if self.prev_q is not None:
            flip = np.einsum("ij,ij->i", q, self.prev_q) < 0
            q[flip] *= -1.0
        self.prev_q = q
        return (pose[self.a] + pose[self.b]) * 0.5, q, R, length
