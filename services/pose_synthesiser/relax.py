"""The spring-and-gravity relaxation of paper §2.2 (equations 1 and 2), with its extra constraints.

Every link ``(i, j)`` of rest length ``r_ij`` is a stiff spring.  One sweep:

1. gravity: every free joint moves ``p_k += g * Δg`` (``g = (0, 0, -1)``, equation 2);
2. springs: ``d = p_i - p_j``, ``f = d/|d| * (|d| - r_ij) * K``, ``p_i -= f*Δf``, ``p_j += f*Δf``
   (equation 1 with the corrected signs of DESIGN §1.3), for all links at once (Jacobi, averaged
   over the constraints meeting at a joint, over-relaxed);
3. the other constraints of the same loop: braces that keep the shoulder girdle and the torso
   roughly rigid and upright (soft springs between torso joints), the torso as a solid the elbows
   and free hands cannot enter, an elbow that does not bend backwards, a soft pull toward
   unreachable targets, and a weak prior facing the user toward the reference direction;
4. pinned joints (the measured ones: head from the face, the hands, the pelvis of a seated user)
   keep their measurement: their inverse mass is zero, so no spring moves them.

Sweeps repeat until the pose has settled (the largest joint motion in a sweep is under
``settle_m``) or a cap (iterations or time).  A final projection without gravity then brings every
link within ``tolerance_m``; should it fail (inconsistent pins), a tree pass from the pelvis sets
every length exactly, so no link is ever off by more than the tolerance.

Arrays: a pose is (N, 3) float64, metres, world frame (+Z up); joint order is the skeleton's.
"""
from __future__ import annotations

import dataclasses
import logging
import math
import time

import numpy as np

from .skeleton import Skeleton

log = logging.getLogger(__name__)

GRAVITY = np.array([0.0, 0.0, -1.0])
_TORSO = ("pelvis", "spine", "neck", "head", "left_shoulder", "right_shoulder")
# Soft braces between torso joints, with the stiffness group they belong to.
_GIRDLE = (("left_shoulder", "right_shoulder"), ("left_shoulder", "spine"), ("right_shoulder", "spine"),
           ("left_shoulder", "head"), ("right_shoulder", "head"))
_BEND = (("pelvis", "neck"), ("spine", "head"))


@dataclasses.dataclass
class RelaxParams:
    """Solver settings (lengths in metres, steps per sweep).

    gravity_step: Δg, how far gravity moves a free arm joint per sweep (torso joints move
        ``torso_gravity`` times that).
    stiffness: K·Δf as the fraction of a link's length error corrected per sweep (0, 1].
    over_relax: factor on the averaged Jacobi correction (1 = plain averaging, < 2).
    """

    max_iterations: int = 200
    tolerance_m: float = 0.001
    settle_m: float = 0.0003
    gravity_step: float = 0.01
    stiffness: float = 1.0
    over_relax: float = 1.6
    girdle_stiffness: float = 0.8
    bend_stiffness: float = 0.3
    torso_gravity: float = 0.2
    torso_inverse_mass: float = 0.25
    facing_stiffness: float = 0.05
    soft_pull: float = 0.5
    elbow_cone: float = 0.5
    projection_iterations: int = 60
    constraint_every: int = 1
    time_cap_s: float = 0.02


@dataclasses.dataclass
class RelaxResult:
    pose: np.ndarray          # (N, 3) metres
    iterations: int           # sweeps used, gravity loop + final projection
    residual_m: float         # largest |link length - r| after the solve
    converged: bool           # settled and within tolerance without the tree fallback
    settled: bool


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.sqrt(np.einsum("...i,...i->...", v, v))[..., None]
    return v / np.maximum(n, 1e-12)


# Three-vector helpers on plain floats: for the 2-4 points the constraints touch, scalar Python is
# several times faster than numpy calls on tiny arrays (the hot loop's cost is call overhead).
def _sub(u, v):
    return (u[0] - v[0], u[1] - v[1], u[2] - v[2])


def _dot(u, v):
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]


def _cross(u, v):
    return (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])


def _norm(u):
    n = math.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2])
    return (u[0] / n, u[1] / n, u[2] / n) if n > 1e-12 else (0.0, 0.0, 0.0)


def body_frame(pelvis, neck, forward_ref) -> tuple:
    """Rows (left, forward = left x up, up) of a torso from ``pelvis`` to ``neck`` (3-sequences, metres),
    its yaw from ``forward_ref`` (the way the user faces, 3-sequence); unit 3-tuples."""
    up = _norm(_sub(neck, pelvis))
    left = _norm(_cross(up, forward_ref))
    if left == (0.0, 0.0, 0.0):                    # facing straight up or down: any left will do
        left = _norm(_cross(up, (0.0, -1.0, 0.0) if abs(up[1]) < 0.9 else (1.0, 0.0, 0.0)))
    return left, _cross(left, up), up


class Relaxer:
    """The relaxation for one skeleton; :meth:`solve` is called once per frame, warm-started."""

    def __init__(self, skeleton: Skeleton, params: RelaxParams | None = None):
        self.sk = skeleton
        self.p = params or RelaxParams()
        ix = skeleton.index
        self.ix = ix
        n = skeleton.n_joints
        rest = skeleton.rest
        pairs = [(int(a), int(b)) for a, b in zip(skeleton.link_a, skeleton.link_b)]
        k = [self.p.stiffness] * len(pairs)
        for group, stiff in ((_GIRDLE, self.p.girdle_stiffness), (_BEND, self.p.bend_stiffness)):
            for a, b in group:
                pairs.append((ix[a], ix[b]))
                k.append(stiff)
        self.a = np.array([p[0] for p in pairs])
        self.b = np.array([p[1] for p in pairs])
        self.r = np.linalg.norm(rest[self.a] - rest[self.b], axis=1)
        self.r[: len(skeleton.lengths)] = skeleton.lengths
        self.k = np.array(k)
        self.n_links = len(skeleton.lengths)
        self.D = np.zeros((len(pairs), n))
        self.D[np.arange(len(pairs)), self.a] = 1.0
        self.D[np.arange(len(pairs)), self.b] = -1.0
        self.torso = np.array([ix[j] for j in _TORSO])
        self.inv_mass = np.ones(n)
        self.inv_mass[self.torso] = self.p.torso_inverse_mass
        self.grav_w = np.ones(n)
        self.grav_w[self.torso] = self.p.torso_gravity
        self.sides = {s: (ix[f"{s}_shoulder"], ix[f"{s}_elbow"], ix[f"{s}_hand"]) for s in ("left", "right")}
        self.shoulders = np.array([v[0] for v in self.sides.values()])
        self.elbows = np.array([v[1] for v in self.sides.values()])
        self.hands = np.array([v[2] for v in self.sides.values()])
        self.colliders = np.concatenate([self.elbows, self.hands])
        self._side_sign = np.array([1.0, -1.0, 1.0, -1.0])       # left is +x in the body frame
        body = skeleton.body
        self.torso_ab = np.array([body.get("torso_half_width", 0.17 * skeleton.scale),
                                  body.get("torso_half_depth", 0.11 * skeleton.scale)])
        # rest shoulder offsets from the neck in the rest body frame (left, forward, up)
        f0 = np.array(body_frame(rest[ix["pelvis"]], rest[ix["neck"]], (0.0, -1.0, 0.0)))
        self.shoulder_rest = (rest[self.shoulders] - rest[ix["neck"]]) @ f0.T
        self._pel, self._neck = ix["pelvis"], ix["neck"]
        self._cache: dict = {}

    # --- per-pin-mask matrices ---------------------------------------------------------------
    def _matrices(self, pinned: np.ndarray, links_only: bool = False
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(N, M) correction matrix G (d -> joint moves), (N, 3) gravity step, (N,) free mask."""
        key = (pinned.tobytes(), links_only)
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        m = self.n_links if links_only else len(self.a)
        a, b, k = self.a[:m], self.b[:m], self.k[:m]
        w = np.where(pinned, 0.0, self.inv_mass)
        wa, wb = w[a], w[b]
        tot = np.maximum(wa + wb, 1e-12)
        ca, cb = -k * wa / tot, k * wb / tot
        count = np.zeros(len(w))
        np.add.at(count, a, wa > 0)
        np.add.at(count, b, wb > 0)
        scale = self.p.over_relax / np.maximum(count, 1.0)
        G = np.zeros((len(w), m))
        G[a, np.arange(m)] += ca * scale[a]
        G[b, np.arange(m)] += cb * scale[b]
        grav = (GRAVITY[None, :] * (self.p.gravity_step * self.grav_w * (~pinned))[:, None])
        hit = (G, grav, w > 0)
        self._cache[key] = hit
        return hit

    # --- constraints (scalar code on the few joints they touch; P is modified in place) -------
    def _constraints(self, P: np.ndarray, fwd, free: np.ndarray) -> None:
        """Torso collision, elbow hinge and the facing prior, on the current pose."""
        Q = P.tolist()
        frame = body_frame(Q[self._pel], Q[self._neck], fwd)
        self._collide_torso(P, Q, frame, free)
        self._elbow_hinge(P, Q, frame, free)
        self._facing(P, Q, frame, free)

    def _collide_torso(self, P, Q, frame, free) -> None:
        """Push elbows and free hands out of the torso: an elliptic cylinder from pelvis to neck,
        semi-axes (torso_half_width, torso_half_depth) across the body."""
        left, fwd, up = frame
        pel = Q[self._pel]
        height = _dot(_sub(Q[self._neck], pel), up)
        A, B = self.torso_ab
        for j, sign in zip(self.colliders.tolist(), self._side_sign.tolist()):
            if not free[j]:
                continue
            rel = _sub(Q[j], pel)
            x, y, z = _dot(rel, left), _dot(rel, fwd), _dot(rel, up)
            if not 0.0 < z < height:
                continue
            e = (x / A) ** 2 + (y / B) ** 2
            if e >= 1.0:
                continue
            if e < 1e-8:                              # on the axis: out to its own side
                x, y, e = sign * 1e-3, 0.0, (1e-3 / A) ** 2
            f = 1.0 / math.sqrt(e)
            x, y = x * f, y * f
            Q[j] = [pel[i] + x * left[i] + y * fwd[i] + z * up[i] for i in range(3)]
            P[j] = Q[j]

    def _elbow_hinge(self, P, Q, frame, free) -> None:
        """An elbow may not bend backwards: its offset from the shoulder-hand line may not point
        toward the body's forward-up beyond ``elbow_cone`` (cosine); if it does, it is reflected
        about the plane through that line (lengths unchanged)."""
        n = _norm(tuple(frame[1][i] + frame[2][i] for i in range(3)))
        for s, e, h in self.sides.values():
            if not free[e]:
                continue
            axis = _norm(_sub(Q[h], Q[s]))
            off = _sub(Q[e], Q[s])
            t = _dot(off, axis)
            perp = tuple(off[i] - t * axis[i] for i in range(3))
            un = _dot(n, axis)
            n_p = _norm(tuple(n[i] - un * axis[i] for i in range(3)))
            along = _dot(perp, n_p)
            if along > self.p.elbow_cone * math.sqrt(_dot(perp, perp)):
                Q[e] = [Q[e][i] - 2.0 * along * n_p[i] for i in range(3)]
                P[e] = Q[e]

    def _facing(self, P, Q, frame, free) -> None:
        """Pull the shoulders weakly toward their rest place in the body frame (yaw and shrug prior)."""
        k = self.p.facing_stiffness
        neck = Q[self._neck]
        for j, (a, b, c) in zip(self.shoulders.tolist(), self.shoulder_rest.tolist()):
            if free[j]:
                want = [neck[i] + a * frame[0][i] + b * frame[1][i] + c * frame[2][i] for i in range(3)]
                P[j] = [Q[j][i] + k * (want[i] - Q[j][i]) for i in range(3)]

    # --- the solve ---------------------------------------------------------------------------
    def solve(self, init: np.ndarray, pins: dict[int, np.ndarray], soft: dict[int, np.ndarray] | None = None,
              forward_ref: np.ndarray | None = None) -> RelaxResult:
        """Relax from ``init`` (N, 3) with ``pins`` {joint index: (3,)} held and ``soft`` targets pulled.

        ``forward_ref`` (3,): the direction the user faces (default -Y).
        """
        p = self.p
        t_end = time.perf_counter() + p.time_cap_s
        fwd = (0.0, -1.0, 0.0) if forward_ref is None else tuple(float(v) for v in forward_ref)
        P = np.array(init, dtype=np.float64, copy=True)
        pinned = np.zeros(len(P), dtype=bool)
        for j, x in pins.items():
            P[j] = x
            pinned[j] = True
        soft = soft or {}
        s_idx = np.array(list(soft), dtype=int)
        s_pos = np.array([soft[j] for j in s_idx]).reshape(-1, 3)
        G, grav, free = self._matrices(pinned)
        D, r = self.D, self.r
        settled = False
        it = 0
        while it < p.max_iterations:
            it += 1
            prev = P.copy()
            P += grav
            if len(s_idx):
                P[s_idx] += p.soft_pull * (s_pos - P[s_idx])
            d = D @ P
            length = np.sqrt(np.einsum("ij,ij->i", d, d))
            P += G @ (d * ((length - r) / np.maximum(length, 1e-12))[:, None])
            if (it % p.constraint_every) == 0:
                self._constraints(P, fwd, free)
            motion = np.abs(P - prev).max()
            if motion < p.settle_m:
                settled = True
                break
            if (it & 7) == 0 and time.perf_counter() > t_end:
                break
        P, extra, residual = self.project(P, pinned, t_end)
        it += extra
        converged = settled and residual <= p.tolerance_m
        if residual > p.tolerance_m or not np.all(np.isfinite(P)):
            P = self.tree_fix(P)
            residual = float(np.abs(self.sk.link_errors(P)).max())
        return RelaxResult(P, it, residual, converged, settled)

    def project(self, P: np.ndarray, pinned: np.ndarray, t_end: float) -> tuple[np.ndarray, int, float]:
        """Spring sweeps on the links only (no gravity, no braces) until every link is within tolerance."""
        Gl, _, free = self._matrices(pinned, links_only=True)
        n = self.n_links
        D, r = self.D[:n], self.r[:n]
        for i in range(self.p.projection_iterations + 1):
            d = D @ P
            length = np.sqrt(np.einsum("ij,ij->i", d, d))
            err = length - r
            residual = float(np.abs(err).max())
            if residual <= self.p.tolerance_m * 0.5 or i == self.p.projection_iterations:
                break
            if (i & 7) == 7 and time.perf_counter() > t_end:
                break
            P += Gl @ (d * (err / np.maximum(length, 1e-12))[:, None])
        return P, i, residual

    def tree_fix(self, P: np.ndarray) -> np.ndarray:
        """Set every link to its exact length, walking the tree from the root (links are parent-first)."""
        P = np.where(np.isfinite(P), P, self.sk.rest)
        for a, b, r in zip(self.sk.link_a, self.sk.link_b, self.sk.lengths):
            d = P[b] - P[a]
            n = float(np.sqrt(d @ d))
            if n < 1e-9:
                d, n = self.sk.rest[b] - self.sk.rest[a], float(r)
            P[b] = P[a] + d * (r / n)
        return P
