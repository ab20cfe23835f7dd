"""Body-part fitting (paper §2.2, last step): a translation and a rotation for every link.

Each link's body part is a model whose local **+Z runs from the link's ``from`` joint to its ``to``
joint**, centred at the link's midpoint (so a trimesh capsule, which lies along +Z about its
origin, is placed by ``position`` and ``rotation`` alone).  The twist about +Z is consistent: a
link's rest frame (local X = the body's left, as far as the rest direction allows) is carried to
its current direction by the smallest rotation that does so, measured in its parent's frame: the
torso's frame (left from the shoulder line, up from pelvis to neck) for torso, head, shoulder and
upper-arm links; the upper arm's frame for the forearm (the elbow is a hinge).  The result moves
continuously with the pose, and quaternion signs are kept continuous from frame to frame.  (Only a
link turned exactly opposite its rest direction — an upper arm pointing straight up — has no
smallest rotation; it takes a half turn about an axis across it, where the twist may jump.)

Quaternions are ``[w, x, y, z]``, unit, rotating the part's local frame into the world.
"""
from __future__ import annotations

import math

import numpy as np

from kagami.runtime.body import Skeleton


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, 1e-12)


def torso_frame(pose: np.ndarray, ix: dict[str, int]) -> np.ndarray:
    """(3, 3) columns: the torso's left, forward, up axes in the world (a left-handed triple, as the
    contracts' body frame is; negate the forward column for a rotation).

    Up runs pelvis -> neck; left is the shoulder line (right -> left shoulder) made orthogonal.
    """
    up = _unit(pose[ix["neck"]] - pose[ix["pelvis"]])
    left = pose[ix["left_shoulder"]] - pose[ix["right_shoulder"]]
    left = left - (left @ up) * up
    if left @ left < 1e-18:
        left = np.array([1.0, 0.0, 0.0]) - up[0] * up
    left = _unit(left)
    fwd = left[[1, 2, 0]] * up[[2, 0, 1]] - left[[2, 0, 1]] * up[[1, 2, 0]]      # left x up
    return np.stack([left, fwd, up], axis=1)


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


def _qmul(a, b):
    """Hamilton product of quaternions a, b ([w, x, y, z] sequences)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


def _qrot_inv(q, v):
    """v rotated by the inverse of unit quaternion q."""
    w, x, y, z = q[0], -q[1], -q[2], -q[3]
    tx, ty, tz = 2 * (y * v[2] - z * v[1]), 2 * (z * v[0] - x * v[2]), 2 * (x * v[1] - y * v[0])
    return (v[0] + w * tx + y * tz - z * ty, v[1] + w * ty + z * tx - x * tz, v[2] + w * tz + x * ty - y * tx)


def _qswing(u, v):
    """Smallest rotation (quaternion) taking unit u onto unit v; a half turn about an axis
    perpendicular to u when they are opposite."""
    c = u[0] * v[0] + u[1] * v[1] + u[2] * v[2]
    if c < -1.0 + 1e-9:
        ax = (0.0, -u[2], u[1]) if abs(u[0]) < 0.9 else (-u[2], 0.0, u[0])
        n = math.sqrt(ax[0] ** 2 + ax[1] ** 2 + ax[2] ** 2)
        return (0.0, ax[0] / n, ax[1] / n, ax[2] / n)
    q = (1.0 + c, u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])
    n = math.sqrt(q[0] ** 2 + q[1] ** 2 + q[2] ** 2 + q[3] ** 2)
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


class Fitter:
    """Fits every link of a skeleton; keeps the previous quaternions for sign continuity.

    The arithmetic is on plain floats: nine links are too few for numpy calls to pay off.
    """

    def __init__(self, skeleton: Skeleton):
        self.sk = skeleton
        ix = skeleton.index
        self.ix = ix
        rest = skeleton.rest
        self.a, self.b = skeleton.link_a, skeleton.link_b
        body0 = _right_handed(torso_frame(rest, ix))
        names = skeleton.links
        self.parent = np.full(len(self.a), -1)
        for side in ("left", "right"):
            fore, upper = f"{side}_elbow-{side}_hand", f"{side}_shoulder-{side}_elbow"
            if fore in names and upper in names:
                self.parent[names.index(fore)] = names.index(upper)
        # each link's rest frame: local Z along the link, local X the body's left made orthogonal
        dirs = _unit(rest[self.b] - rest[self.a])
        self.rest_frames = np.empty((len(self.a), 3, 3))
        for i, z in enumerate(dirs):
            x = body0[:, 0] - (body0[:, 0] @ z) * z
            if np.linalg.norm(x) < 1e-6:
                x = body0[:, 1] - (body0[:, 1] @ z) * z
            x = _unit(x)
            self.rest_frames[i] = np.stack([x, np.cross(z, x), z], axis=1)
        # ... expressed in its parent's rest frame (the body frame for roots), as quaternions
        local = np.empty_like(self.rest_frames)
        for i, p in enumerate(self.parent):
            parent = body0 if p < 0 else self.rest_frames[p]
            local[i] = parent.T @ self.rest_frames[i]
        self.rest_local = [tuple(q) for q in quaternions(local)]
        self.rest_local_z = [tuple(m[:, 2]) for m in local]
        self.order = [i for i in range(len(self.a)) if self.parent[i] < 0] + \
                     [i for i in range(len(self.a)) if self.parent[i] >= 0]
        self._ab = list(zip(self.a.tolist(), self.b.tolist(), self.parent.tolist()))
        self.prev_q: list | None = None

    def fit(self, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Body parts of ``pose`` (N, 3): (L, 3) positions (link midpoints, metres), (L, 4) unit
        quaternions [w, x, y, z] (local +Z along the link), (L,) lengths (metres)."""
        P = pose.tolist()
        qb = self._body_quat(P)
        L = len(self._ab)
        q: list = [None] * L
        pos: list = [None] * L
        length: list = [0.0] * L
        for i in self.order:
            a, b, parent = self._ab[i]
            A, B = P[a], P[b]
            d = (B[0] - A[0], B[1] - A[1], B[2] - A[2])
            n = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
            qp = qb if parent < 0 else q[parent]
            z = (d[0] / n, d[1] / n, d[2] / n) if n > 1e-9 else _qrot_inv(_conj(qp), self.rest_local_z[i])
            cur = _qrot_inv(qp, z)
            qi = _qmul(_qmul(qp, _qswing(self.rest_local_z[i], cur)), self.rest_local[i])
            if self.prev_q is not None:
                pq = self.prev_q[i]
                if qi[0] * pq[0] + qi[1] * pq[1] + qi[2] * pq[2] + qi[3] * pq[3] < 0:
                    qi = (-qi[0], -qi[1], -qi[2], -qi[3])
            q[i] = qi
            pos[i] = ((A[0] + B[0]) * 0.5, (A[1] + B[1]) * 0.5, (A[2] + B[2]) * 0.5)
            length[i] = n
        self.prev_q = q
        return np.array(pos), np.array(q), np.array(length)


    def _body_quat(self, P: list) -> tuple:
        """Quaternion of the torso's (left, back, up) rotation, as :func:`torso_frame` builds it."""
        ix = self.ix
        pel, neck, ls, rs = P[ix["pelvis"]], P[ix["neck"]], P[ix["left_shoulder"]], P[ix["right_shoulder"]]
        u = (neck[0] - pel[0], neck[1] - pel[1], neck[2] - pel[2])
        n = math.sqrt(u[0] ** 2 + u[1] ** 2 + u[2] ** 2) or 1.0
        u = (u[0] / n, u[1] / n, u[2] / n)
        l = (ls[0] - rs[0], ls[1] - rs[1], ls[2] - rs[2])
        t = l[0] * u[0] + l[1] * u[1] + l[2] * u[2]
        l = (l[0] - t * u[0], l[1] - t * u[1], l[2] - t * u[2])
        n = math.sqrt(l[0] ** 2 + l[1] ** 2 + l[2] ** 2)
        if n < 1e-9:
            return tuple(quaternions(_right_handed(torso_frame(np.array(P), ix))[None])[0])
        l = (l[0] / n, l[1] / n, l[2] / n)
        b = (u[1] * l[2] - u[2] * l[1], u[2] * l[0] - u[0] * l[2], u[0] * l[1] - u[1] * l[0])  # up x left
        m00, m01, m02, m10, m11, m12, m20, m21, m22 = l[0], b[0], u[0], l[1], b[1], u[1], l[2], b[2], u[2]
        tr = m00 + m11 + m22
        if tr > 0:
            s = math.sqrt(tr + 1.0) * 2
            q = (0.25 * s, (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s)
        elif m00 > m11 and m00 > m22:
            s = math.sqrt(1.0 + m00 - m11 - m22) * 2
            q = ((m21 - m12) / s, 0.25 * s, (m01 + m10) / s, (m02 + m20) / s)
        elif m11 > m22:
            s = math.sqrt(1.0 + m11 - m00 - m22) * 2
            q = ((m02 - m20) / s, (m01 + m10) / s, 0.25 * s, (m12 + m21) / s)
        else:
            s = math.sqrt(1.0 + m22 - m00 - m11) * 2
            q = ((m10 - m01) / s, (m02 + m20) / s, (m12 + m21) / s, 0.25 * s)
        return q


def _right_handed(frame: np.ndarray) -> np.ndarray:
    """(3, 3) columns left, back, up: the torso frame (left, forward, up) as a rotation."""
    out = frame.copy()
    out[:, 1] *= -1.0
    return out


def _conj(q):
    return (q[0], -q[1], -q[2], -q[3])
