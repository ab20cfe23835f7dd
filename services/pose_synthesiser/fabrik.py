"""A FABRIK baseline (Aristidou & Lasenby 2011) on the same skeleton and inputs, for the benchmark.

Forward And Backward Reaching IK moves the joints of a chain along straight lines: backward from
the end effector (put on its target) to the root, then forward from the root (put back on its
base), until the end is within tolerance.  It knows nothing of gravity: the unseen elbow stays
wherever the start pose put it, which is why the paper's relaxation is compared with it.

Here: the spine chain pelvis -> spine -> neck -> head reaches the head (from the face); the
shoulders sit on the torso as in the rest pose (yaw facing -Y); each arm shoulder -> elbow -> hand
reaches its hand.  Poses are (N, 3) metres in the skeleton's joint order.
"""
from __future__ import annotations

import numpy as np

from kagami.runtime.body import Skeleton


def fabrik_chain(joints: np.ndarray, lengths: np.ndarray, target: np.ndarray, tol: float = 1e-3,
                 max_iterations: int = 30) -> tuple[np.ndarray, int]:
    """Solve one chain. ``joints`` (k+1, 3) from root to end, ``lengths`` (k,), ``target`` (3,).

    Returns the new joints (k+1, 3) and the iterations used.  An unreachable target gets the chain
    stretched straight toward it (no iterations).
    """
    p = [np.array(j, dtype=np.float64) for j in joints]
    root = p[0].copy()
    total = float(lengths.sum())
    d = target - root
    dist = float(np.linalg.norm(d))
    if dist >= total:
        u = d / max(dist, 1e-12)
        for i, length in enumerate(lengths):
            p[i + 1] = p[i] + u * length
        return np.array(p), 0
    it = 0
    while it < max_iterations and (it == 0 or np.linalg.norm(p[-1] - target) > tol):
        it += 1
        p[-1] = target.copy()
        for i in range(len(lengths) - 1, -1, -1):           # backward
            v = p[i] - p[i + 1]
            p[i] = p[i + 1] + v * (lengths[i] / max(np.linalg.norm(v), 1e-12))
        p[0] = root.copy()
        for i in range(len(lengths)):                        # forward
            v = p[i + 1] - p[i]
            p[i + 1] = p[i] + v * (lengths[i] / max(np.linalg.norm(v), 1e-12))
    return np.array(p), it


class FabrikSolver:
    """The whole upper body by FABRIK, warm-started from the previous pose when ``warm``."""

    def __init__(self, skeleton: Skeleton, tol: float = 1e-3, max_iterations: int = 30):
        self.sk, self.tol, self.max_iterations = skeleton, tol, max_iterations
        ix = skeleton.index
        self.ix = ix
        link = {name: i for i, name in enumerate(skeleton.links)}
        self.spine = [ix[j] for j in ("pelvis", "spine", "neck", "head")]
        self.spine_len = np.array([skeleton.lengths[link[n]] for n in ("pelvis-spine", "spine-neck", "neck-head")])
        self.arms = {}
        for s in ("left", "right"):
            names = (f"{s}_shoulder", f"{s}_elbow", f"{s}_hand")
            lens = [skeleton.lengths[link[f"{names[0]}-{names[1]}"]], skeleton.lengths[link[f"{names[1]}-{names[2]}"]]]
            self.arms[f"{s}_hand"] = ([ix[n] for n in names], np.array(lens))
        rest = skeleton.rest
        self.shoulder_off = {h: rest[idx[0]] - rest[ix["neck"]] for h, (idx, _) in self.arms.items()}
        self.pose: np.ndarray | None = None

    def solve(self, head: np.ndarray, hands: dict[str, np.ndarray | None], warm: bool = True
              ) -> tuple[np.ndarray, int]:
        """Pose (N, 3) reaching ``head`` (3,) and the given hands; returns it and the iterations."""
        P = (self.pose if warm and self.pose is not None else self.sk.rest).copy()
        chain, it = fabrik_chain(P[self.spine], self.spine_len, head, self.tol, self.max_iterations)
        P[self.spine] = chain
        # shoulders ride on the torso: rest offsets turned by the pelvis->neck tilt
        up0 = self.sk.rest[self.ix["neck"]] - self.sk.rest[self.ix["pelvis"]]
        up = P[self.ix["neck"]] - P[self.ix["pelvis"]]
        R = _rotation_between(up0 / np.linalg.norm(up0), up / np.linalg.norm(up))
        for hand, (idx, lens) in self.arms.items():
            P[idx[0]] = P[self.ix["neck"]] + R @ self.shoulder_off[hand]
            target = hands.get(hand)
            if target is None:
                target = P[idx[0]] + np.array([0.0, 0.0, -lens.sum() * 0.999])   # hang straight down
            arm, k = fabrik_chain(P[idx], lens, target, self.tol, self.max_iterations)
            P[idx] = arm
            it += k
        self.pose = P
        return P, it


def _rotation_between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(3, 3) smallest rotation taking unit u onto unit v (not for opposite vectors)."""
    axis = np.cross(u, v)
    c = float(u @ v)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + k + k @ k / (1.0 + c) if c > -1 + 1e-9 else np.eye(3)
