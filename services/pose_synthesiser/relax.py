"""The spring-and-gravity relaxation of paper §2.2 (equations 1 and 2), with its extra constraints.

Every link ``(i, j)`` of rest length ``r_ij`` is a stiff spring.  One sweep:

1. gravity (equation 2): every free joint moves ``p_k += g * Δg`` (``g = (0, 0, -1)``; an elbow's
   weight leans a little outward and back, so a relaxed arm hangs slightly abducted);
2. springs (equation 1, with the corrected signs of docs/design.md §1.3): ``d = p_i - p_j``,
   ``f = d/|d| * (|d| - r_ij) * K``, ``p_i -= f*Δf``, ``p_j += f*Δf`` — all links at once (Jacobi:
   each joint takes the mean of its links' corrections, over-relaxed; torso joints are heavy);
3. the other constraints of the same loop: a soft pull toward targets given as soft; the torso as
   a solid body (its joints re-placed rigidly each sweep, hinged at the pinned pelvis or hanging
   from the head, its yaw drawn toward the way the user faces, ``facing_stiffness``); the torso
   as a solid the elbows and free hands cannot enter; an elbow that does not bend backwards nor
   fold straight across the body; beyond the paper (config/skeleton.yaml ``synthesis``), the elbow at
   the swivel model's angle and a shoulder turned about the neck toward a hand beyond reach;
4. pinned joints (the measured ones) keep their measurement: their inverse mass is zero.

Sweeps repeat until the pose has settled (the largest joint motion of a sweep is under
``settle_m``) or a cap (iterations or CPU time).  A final projection without gravity then sets every
link to its length (the torso placed rigidly, each elbow onto the nearest point of the circle its
two links allow), so no link is ever off by more than ``tolerance_m``.

Arrays: a pose is (N, 3) float64, metres, world frame (+Z up); joint order is the skeleton's.
The constraints touch 2-6 joints each, so they are written on plain floats: for so few points,
scalar Python is several times faster than numpy calls on tiny arrays (call overhead dominates).
"""
from __future__ import annotations

import dataclasses
import logging
import math
import time

import numpy as np

from kagami.runtime.body import Skeleton

from . import swivel as swivel_mod

log = logging.getLogger(__name__)

GRAVITY = np.array([0.0, 0.0, -1.0])
TORSO = ("pelvis", "spine", "neck", "head", "left_shoulder", "right_shoulder")


@dataclasses.dataclass
class RelaxParams:
    """Solver settings (lengths in metres, steps per sweep).

    gravity_step: Δg, how far gravity moves a free joint per sweep.
    stiffness: K·Δf as the fraction of a link's length error corrected per sweep, (0, 1].
    over_relax: factor on the averaged Jacobi correction (1 = plain averaging; < 2).
    torso_inverse_mass: how far the arms' springs move torso joints, relative to arm joints.
    facing_stiffness: fraction per sweep by which the torso's yaw returns to ``forward_ref`` (1: the
        yaw is the reference's, the synthesiser's estimate from the face; below 1 the arms' pull on
        the shoulders turns the torso too; on the studio both give the same accuracy).
    elbow_out, elbow_back: the elbow's weight direction leans this much outward and back.
    elbow_cone, inward_cone: cosines beyond which an elbow bending toward forward-up (backwards)
        or straight inward across the body is turned back to the edge of the natural side.
    soft_pull: fraction per sweep by which a soft (unreachable) target pulls its joint.
    settle_m: the loop stops once no joint moved more than this in a sweep.
    time_cap_s: the loop also stops after this much CPU time of the solving thread (seconds; CPU,
        not wall time, so a machine busy with other work does not cut solves short).
    final_projection: set every length exactly at the end (off only to test the loop alone).
    swivel_model: (11, 2) coefficients of the swivel-angle model (:mod:`.swivel`), or None (the
        paper: the elbow goes where gravity and the links put it).  With a model, an elbow whose
        hand is pinned is placed each sweep at the model's angle about the shoulder-hand line.
    swivel_follow: motion continuity, (0, 1]: the fraction by which the swivel angle moves from the
        previous frame's toward the model's each frame (1: no smoothing).
    reach_fraction: the clavicle (beyond the paper; None: off).  A pinned hand farther from its
        shoulder than this fraction of the arm's length turns the shoulder about the neck toward it
        (a person reaching far moves the shoulder, not only the arm), by at most ``reach_max_rad``
        from where the rigid torso puts it; the neck-shoulder link keeps its length.
    """

    max_iterations: int = 200
    tolerance_m: float = 0.001
    settle_m: float = 0.0005
    gravity_step: float = 0.01
    stiffness: float = 1.0
    over_relax: float = 1.7
    torso_inverse_mass: float = 0.25
    facing_stiffness: float = 1.0
    elbow_out: float = 0.2
    elbow_back: float = 0.15
    elbow_cone: float = 0.5
    inward_cone: float = 0.85
    soft_pull: float = 0.5
    time_cap_s: float = 0.02
    final_projection: bool = True
    swivel_model: tuple | None = None
    swivel_follow: float = 1.0
    reach_fraction: float | None = None
    reach_max_rad: float = 0.35


@dataclasses.dataclass
class RelaxResult:
    pose: np.ndarray          # (N, 3) metres
    iterations: int           # gravity sweeps used
    residual_m: float         # largest |link length - r| after the final projection
    converged: bool           # settled before the caps and within tolerance
    settled: bool


# --- three-vector helpers on plain floats ------------------------------------------------------
def _sub(u, v):
    return (u[0] - v[0], u[1] - v[1], u[2] - v[2])


def _dot(u, v):
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]


def _norm(u):
    n = math.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2])
    return (u[0] / n, u[1] / n, u[2] / n) if n > 1e-12 else (0.0, 0.0, 0.0)


def _perp(v, axis):
    t = _dot(v, axis)
    return (v[0] - t * axis[0], v[1] - t * axis[1], v[2] - t * axis[2])


def _comb(o, *terms):
    """o + sum(k * v for k, v in terms), a 3-list."""
    x, y, z = o
    for k, v in terms:
        x, y, z = x + k * v[0], y + k * v[1], z + k * v[2]
    return [x, y, z]


def body_frame(pelvis, top, forward_ref, left_hint=None, k_ref: float = 1.0) -> tuple:
    """Rows (left, forward = left x up, up) of a torso whose axis runs ``pelvis`` -> ``top``.

    Its left is ``left_hint`` (e.g. the shoulder line) made orthogonal to the axis, blended by
    ``k_ref`` with the left of a user facing ``forward_ref``; unit 3-tuples.
    """
    ux, uy, uz = top[0] - pelvis[0], top[1] - pelvis[1], top[2] - pelvis[2]
    n = math.sqrt(ux * ux + uy * uy + uz * uz)
    ux, uy, uz = (ux / n, uy / n, uz / n) if n > 1e-12 else (0.0, 0.0, 1.0)
    fx, fy, fz = forward_ref
    lx, ly, lz = uy * fz - uz * fy, uz * fx - ux * fz, ux * fy - uy * fx        # up x forward
    n = math.sqrt(lx * lx + ly * ly + lz * lz)
    if n < 1e-9:                                    # facing straight up or down: any left will do
        return body_frame(pelvis, top, (0.0, -1.0, 0.0) if abs(uy) < 0.9 else (1.0, 0.0, 0.0), left_hint, k_ref)
    lx, ly, lz = lx / n, ly / n, lz / n
    if left_hint is not None and k_ref < 1.0:
        hx, hy, hz = left_hint
        t = hx * ux + hy * uy + hz * uz
        hx, hy, hz = hx - t * ux, hy - t * uy, hz - t * uz
        n = math.sqrt(hx * hx + hy * hy + hz * hz)
        if n > 1e-9:
            a, b = (1.0 - k_ref) / n, k_ref
            mx, my, mz = a * hx + b * lx, a * hy + b * ly, a * hz + b * lz
            n = math.sqrt(mx * mx + my * my + mz * mz)
            if n > 1e-9:
                lx, ly, lz = mx / n, my / n, mz / n
    left, up = (lx, ly, lz), (ux, uy, uz)
    return left, (ly * uz - lz * uy, lz * ux - lx * uz, lx * uy - ly * ux), up


class Relaxer:
    """The relaxation for one skeleton; :meth:`solve` is called once per frame, warm-started."""

    def __init__(self, skeleton: Skeleton, params: RelaxParams | None = None):
        self.sk = sk = skeleton
        self.p = params or RelaxParams()
        self.ix = ix = sk.index
        n = sk.n_joints
        self.a, self.b, self.r = sk.link_a, sk.link_b, sk.lengths
        self.D = np.zeros((len(self.a), n))
        self.D[np.arange(len(self.a)), self.a] = 1.0
        self.D[np.arange(len(self.a)), self.b] = -1.0
        self.inv_mass = np.ones(n)
        self.torso = [ix[j] for j in TORSO]
        self.inv_mass[self.torso] = self.p.torso_inverse_mass
        self._pel, self._head, self._neck = ix["pelvis"], ix["head"], ix["neck"]
        self._ls, self._rs = ix["left_shoulder"], ix["right_shoulder"]
        link = {name: i for i, name in enumerate(sk.links)}
        self.arms = []
        for side, sign in (("left", 1.0), ("right", -1.0)):
            s, e, h = (ix[f"{side}_{j}"] for j in ("shoulder", "elbow", "hand"))
            l1 = float(sk.lengths[link[f"{side}_shoulder-{side}_elbow"]])
            l2 = float(sk.lengths[link[f"{side}_elbow-{side}_hand"]])
            self.arms.append((s, e, h, l1, l2, sign))
        self.elbows = [arm[1] for arm in self.arms]
        body = sk.body
        self.torso_ab = (float(body.get("torso_half_width", 0.17 * sk.scale)),
                         float(body.get("torso_half_depth", 0.11 * sk.scale)))
        rest = sk.rest.tolist()
        self.torso_height = math.dist(rest[self._head], rest[self._pel])
        f0 = body_frame(rest[self._pel], rest[self._head], (0.0, -1.0, 0.0), _sub(rest[self._ls], rest[self._rs]), 0.0)
        self.torso_off = {j: tuple(_dot(_sub(rest[j], rest[self._pel]), f) for f in f0) for j in self.torso}
        self._torso_all = [(j, *o) for j, o in self.torso_off.items()]
        self._colliders = [(j, arm[5]) for arm in self.arms for j in (arm[1], arm[2])]
        self._written = sorted({j for j, *_ in self._torso_all} | {j for j, _ in self._colliders})
        self._cache: dict = {}
        self.prev_phi: dict[int, float] = {}          # elbow -> last frame's swivel angle (radians)

    def _matrices(self, key: tuple) -> tuple:
        """For the pinned joints ``key`` (sorted indices): (N, L) correction matrix G (link vectors
        -> joint moves), (N, 3) gravity step, free flags and pinned flags (lists of N bools)."""
        hit = self._cache.get(key)
        if hit is None:
            pinned = np.zeros(self.sk.n_joints, dtype=bool)
            pinned[list(key)] = True
            w = np.where(pinned, 0.0, self.inv_mass)
            wa, wb = w[self.a], w[self.b]
            tot = np.maximum(wa + wb, 1e-12)
            count = np.zeros(len(w))
            np.add.at(count, self.a, wa > 0)
            np.add.at(count, self.b, wb > 0)
            scale = self.p.over_relax / np.maximum(count, 1.0)
            m = np.arange(len(self.a))
            G = np.zeros((len(w), len(self.a)))
            G[self.a, m] -= self.p.stiffness * wa / tot * scale[self.a]
            G[self.b, m] += self.p.stiffness * wb / tot * scale[self.b]
            grav = GRAVITY[None, :] * (self.p.gravity_step * (~pinned))[:, None]
            hit = self._cache[key] = (G, grav, (~pinned).tolist(), pinned.tolist())
        return hit

    # --- constraints (on Q, P as nested lists; the caller writes Q back) -----------------------
    def _place_torso(self, Q, fwd, k_ref: float, pinned) -> tuple:
        """Re-place the torso joints rigidly: axis pelvis -> head, yaw from the shoulder line
        (blended by ``k_ref`` toward facing ``fwd``); hinged at the pelvis when it is pinned (or
        the head is not), else hanging from the head.  Returns the body frame (left, forward, up)."""
        frame = body_frame(Q[self._pel], Q[self._head], fwd, _sub(Q[self._ls], Q[self._rs]), k_ref)
        (l0, l1, l2), (f0, f1, f2), (u0, u1, u2) = frame
        if pinned[self._pel] or not pinned[self._head]:
            o0, o1, o2 = Q[self._pel]
        else:
            h, H = Q[self._head], self.torso_height
            o0, o1, o2 = h[0] - H * u0, h[1] - H * u1, h[2] - H * u2
        for j, x, y, z in self._torso_all:
            if pinned[j]:
                continue
            Q[j] = [o0 + x * l0 + y * f0 + z * u0, o1 + x * l1 + y * f1 + z * u1, o2 + x * l2 + y * f2 + z * u2]
        return frame

    def _collide_torso(self, Q, frame, free) -> None:
        """Push elbows and free hands out of the torso: an elliptic cylinder from pelvis to neck,
        semi-axes (torso_half_width, torso_half_depth) across the body."""
        left, fwd, up = frame
        pel = Q[self._pel]
        height = _dot(_sub(Q[self._neck], pel), up)
        A, B = self.torso_ab
        for j, sign in self._colliders:
            if not free[j]:
                continue
            rel = _sub(Q[j], pel)
            z = _dot(rel, up)
            if not 0.0 < z < height:
                continue
            x, y = _dot(rel, left), _dot(rel, fwd)
            e2 = (x / A) ** 2 + (y / B) ** 2
            if e2 >= 1.0:
                continue
            if e2 < 1e-8:                            # on the axis: out to its own side
                x, y, e2 = sign * 1e-3, 0.0, (1e-3 / A) ** 2
            f = 1.0 / math.sqrt(e2)
            Q[j] = _comb(pel, (x * f, left), (y * f, fwd), (z, up))

    def _elbow_hinge(self, Q, frame, free) -> None:
        """An elbow may not bend backwards: its offset from the shoulder-hand line may not point
        toward the body's forward-up beyond ``elbow_cone`` (cosine), nor straight inward across
        the body beyond ``inward_cone``; such an offset is turned about the line onto the cone's
        edge (link lengths unchanged), where gravity then holds it."""
        left, fwd, up = frame
        n = _norm((fwd[0] + up[0], fwd[1] + up[1], fwd[2] + up[2]))
        cone, inward_cone = self.p.elbow_cone, self.p.inward_cone
        for s, e, h, _, _, sign in self.arms:
            if not free[e]:
                continue
            S, E, H = Q[s], Q[e], Q[h]
            ax, ay, az = H[0] - S[0], H[1] - S[1], H[2] - S[2]
            na = math.sqrt(ax * ax + ay * ay + az * az)
            if na < 1e-9:
                continue
            ax, ay, az = ax / na, ay / na, az / na
            ox, oy, oz = E[0] - S[0], E[1] - S[1], E[2] - S[2]
            t = ox * ax + oy * ay + oz * az
            px, py, pz = ox - t * ax, oy - t * ay, oz - t * az           # elbow offset off the line
            plen = math.sqrt(px * px + py * py + pz * pz)
            moved = False
            for d, c in ((n, cone), ((-sign * left[0], -sign * left[1], -sign * left[2]), inward_cone)):
                da = d[0] * ax + d[1] * ay + d[2] * az
                dx, dy, dz = d[0] - da * ax, d[1] - da * ay, d[2] - da * az     # d off the line
                dn = math.sqrt(dx * dx + dy * dy + dz * dz)
                if dn < 1e-9 or plen < 1e-9:
                    continue
                dx, dy, dz = dx / dn, dy / dn, dz / dn
                along = px * dx + py * dy + pz * dz
                if along <= c * plen:
                    continue
                # onto the cone's edge: keep the offset's length and its side, turn it about the line
                wx, wy, wz = px - along * dx, py - along * dy, pz - along * dz
                wn = math.sqrt(wx * wx + wy * wy + wz * wz)
                if wn < 1e-9:                                            # straight at d: any side
                    wx, wy, wz = ay * dz - az * dy, az * dx - ax * dz, ax * dy - ay * dx
                    wn = 1.0
                s_ = math.sqrt(max(1.0 - c * c, 0.0)) * plen / wn
                px, py, pz = c * plen * dx + s_ * wx, c * plen * dy + s_ * wy, c * plen * dz + s_ * wz
                moved = True
            if moved:
                Q[e] = [S[0] + t * ax + px, S[1] + t * ay + py, S[2] + t * az + pz]

    def _swivel(self, Q, frame, pinned, free, phis: dict) -> None:
        """Each free elbow of a pinned hand onto the swivel model's angle (continuity: moved from the
        previous frame's angle by ``swivel_follow``); the angles used are left in ``phis``."""
        W, k = self.p.swivel_model, self.p.swivel_follow
        for s, e, h, l1, l2, sign in self.arms:
            if not (pinned[h] and free[e]):
                continue
            phi = None
            prev = self.prev_phi.get(e)
            if prev is not None and k < 1.0:
                _, target = swivel_mod.elbow(Q[s], Q[h], l1, l2, frame, sign, W)
                phi = prev + k * math.remainder(target - prev, math.tau)
            E, phi = swivel_mod.elbow(Q[s], Q[h], l1, l2, frame, sign, W, phi)
            if E is not None:
                Q[e] = E
                phis[e] = phi

    def _reach(self, Q, pinned) -> None:
        """Each shoulder of a pinned hand beyond ``reach_fraction`` of its arm turned about the neck
        toward the hand (a few projected steps on the sphere the neck-shoulder link allows), at most
        ``reach_max_rad`` from the rigid torso's shoulder."""
        f, cap = self.p.reach_fraction, math.cos(self.p.reach_max_rad)
        N = Q[self._neck]
        for s, _, h, l1, l2, _ in self.arms:
            if not pinned[h]:
                continue
            S0, H = Q[s], Q[h]
            c0 = _sub(S0, N)
            lc = math.sqrt(_dot(c0, c0))
            if lc < 1e-9:
                continue
            u0 = (c0[0] / lc, c0[1] / lc, c0[2] / lc)
            reach, S = f * (l1 + l2), S0
            for _ in range(3):
                v = _sub(H, S)
                d = math.sqrt(_dot(v, v))
                if d <= reach:
                    break
                c = _norm(_sub(S, N))
                k = (d - reach) / d
                step = _perp((v[0] * k, v[1] * k, v[2] * k), c)
                u = _norm(_sub(_comb(S, (1.0, step)), N))
                if _dot(u, u0) < cap:                   # no farther than reach_max_rad: the edge of that cone
                    w = _norm(_perp(u, u0))
                    u = _comb((0.0, 0.0, 0.0), (cap, u0), (math.sqrt(1.0 - cap * cap), w))
                S = _comb(N, (lc, u))
            Q[s] = S

    def _clamp_reach(self, Q, pinned) -> None:
        """A pinned hand its arm cannot reach from the (placed) shoulder — too far, or too close to
        fold onto — is moved to the nearest point the arm reaches on the shoulder -> hand line: the
        arm stretches toward the target (the caller flags it not reached)."""
        for s, _, h, l1, l2, _ in self.arms:
            if not pinned[h]:
                continue
            S, H = Q[s], Q[h]
            v = _sub(H, S)
            d = math.sqrt(_dot(v, v))
            lo, hi = abs(l1 - l2) + 0.01 * (l1 + l2), 0.995 * (l1 + l2)
            if lo <= d <= hi:
                continue
            u = (v[0] / d, v[1] / d, v[2] / d) if d > 1e-9 else (0.0, -1.0, 0.0)
            Q[h] = _comb(S, (min(max(d, lo), hi), u))

    def _elbow_gravity(self, grav: np.ndarray, frame, free) -> np.ndarray:
        """The gravity step with each free elbow's weight leaning outward and back."""
        grav = grav.copy()
        for _, e, _, _, _, sign in self.arms:
            if free[e]:
                g = _comb(tuple(GRAVITY), (self.p.elbow_out * sign, frame[0]), (-self.p.elbow_back, frame[1]))
                k = self.p.gravity_step / math.sqrt(_dot(g, g))
                grav[e] = (g[0] * k, g[1] * k, g[2] * k)
        return grav

    # --- the solve ---------------------------------------------------------------------------
    def solve(self, init: np.ndarray, pins: dict[int, np.ndarray], soft: dict[int, np.ndarray] | None = None,
              forward_ref=None) -> RelaxResult:
        """Relax from ``init`` (N, 3) with ``pins`` {joint index: (3,)} held, ``soft`` targets pulled.

        ``forward_ref`` (3,): the way the user faces (default -Y).  A pinned head of a seated user
        (pinned pelvis) is first moved onto the sphere the rigid torso allows around the pelvis;
        with neither pinned, the pelvis stays where ``init`` has it (the body cannot fall away).
        A pinned hand out of its arm's reach is moved to the nearest point it reaches.
        """
        p = self.p
        t_end = time.thread_time() + p.time_cap_s         # CPU time: waiting for a core does not count
        fwd = (0.0, -1.0, 0.0) if forward_ref is None else tuple(float(v) for v in forward_ref)
        Q = init.tolist()
        if self._pel not in pins and self._head not in pins:     # nothing holds the body up
            pins = {**pins, self._pel: init[self._pel]}
        for j, x in pins.items():
            Q[j] = [float(x[0]), float(x[1]), float(x[2])]
        G, grav0, free_l, pinned = self._matrices(tuple(sorted(pins)))
        if pinned[self._pel] and pinned[self._head]:      # the head where the rigid torso reaches
            pel, head = Q[self._pel], Q[self._head]
            d = _norm(_sub(head, pel))
            if d == (0.0, 0.0, 0.0):
                d = (0.0, 0.0, 1.0)
            Q[self._head] = _comb(pel, (self.torso_height, d))
        if soft:
            s_idx = np.array(list(soft), dtype=int)
            s_pos = np.array([soft[j] for j in s_idx], dtype=np.float64).reshape(-1, 3)
        else:
            s_idx = s_pos = None
        D, r = self.D, self.r
        frame = self._place_torso(Q, fwd, p.facing_stiffness, pinned)
        if p.reach_fraction is not None:
            self._reach(Q, pinned)
        self._clamp_reach(Q, pinned)
        P = np.array(Q)
        grav = self._elbow_gravity(grav0, frame, free_l)     # the body turns little within a frame
        rows = self._written
        if p.swivel_model is not None:
            rows = sorted(set(rows) | set(self.elbows))
        phis: dict[int, float] = {}
        settled = False
        it = 0
        while it < p.max_iterations:
            it += 1
            prev = P.copy()
            P += grav
            if s_idx is not None:
                P[s_idx] += p.soft_pull * (s_pos - P[s_idx])
            d = D @ P
            length = np.sqrt(np.einsum("ij,ij->i", d, d))
            P += G @ (d * ((length - r) / np.maximum(length, 1e-12))[:, None])
            Q = P.tolist()
            frame = self._place_torso(Q, fwd, p.facing_stiffness, pinned)
            if p.reach_fraction is not None:
                self._reach(Q, pinned)
            self._collide_torso(Q, frame, free_l)
            self._elbow_hinge(Q, frame, free_l)
            if p.swivel_model is not None:
                self._swivel(Q, frame, pinned, free_l, phis)
            P[rows] = [Q[j] for j in rows]
            if np.abs(P - prev).max() < p.settle_m:
                settled = True
                break
            if (it & 7) == 0 and time.thread_time() > t_end:
                break
        if p.final_projection:
            P = self.project(P, pinned, fwd)
        residual = float(np.abs(self.sk.link_errors(P)).max())
        self.prev_phi = phis
        return RelaxResult(P, it, residual, settled and residual <= p.tolerance_m, settled)

    def project(self, P: np.ndarray, pinned, fwd=(0.0, -1.0, 0.0)) -> np.ndarray:
        """The final projection (no gravity): the torso placed rigidly, each elbow moved to the
        nearest point of the circle its two links allow between shoulder and a pinned hand (a free
        hand follows its forearm).  Every link then has its length to rounding error."""
        if not np.isfinite(P).all():
            P = np.where(np.isfinite(P), P, self.sk.rest)
        Q = P.tolist()
        if self.p.reach_fraction is None:
            frame = self._place_torso(Q, fwd, 0.0, pinned)
        else:              # the turned shoulders are not the torso's yaw: place it by the facing, reach again
            frame = self._place_torso(Q, fwd, self.p.facing_stiffness, pinned)
            self._reach(Q, pinned)
        for s, e, h, l1, l2, sign in self.arms:
            S, E, H = Q[s], Q[e], Q[h]
            v = _sub(H, S)
            dist = math.sqrt(_dot(v, v))
            hint = _comb((0.0, 0.0, -1.0), (self.p.elbow_out * sign, frame[0]), (-self.p.elbow_back, frame[1]))
            if not pinned[h] or dist < 1e-9:
                u = _norm(_sub(E, S)) if _sub(E, S) != (0.0, 0.0, 0.0) else _norm(hint)
                E = _comb(S, (l1, u))
                w = _norm(_sub(H, E)) if _sub(H, E) != (0.0, 0.0, 0.0) else _norm(hint)
                H = _comb(E, (l2, w))
            else:
                axis = (v[0] / dist, v[1] / dist, v[2] / dist)
                d = min(max(dist, abs(l1 - l2) + 1e-9), (l1 + l2) * (1.0 - 1e-12))
                H = _comb(S, (d, axis))                    # moved only if it was out of reach
                x = (d * d + l1 * l1 - l2 * l2) / (2.0 * d)
                rad = math.sqrt(max(l1 * l1 - x * x, 0.0))
                w = _norm(_perp(_sub(E, S), axis))
                for alt in (hint, (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)):
                    if w != (0.0, 0.0, 0.0):
                        break
                    w = _norm(_perp(alt, axis))
                E = _comb(S, (x, axis), (rad, w))
            Q[e], Q[h] = E, H
        return np.array(Q)
