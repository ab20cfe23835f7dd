"""The elbow's swivel angle about the shoulder-hand line, predicted from where the hand is.

With the shoulder S and the hand H fixed, an arm of links l1, l2 leaves the elbow one free
parameter: the swivel angle φ of the elbow about the line S -> H (Tolani & Badler; Kim & Rosen,
"swivel angle prediction for redundant human arms").  Measured in the body frame (x: outward from
the body's midline, i.e. the person's left for the left arm and their right for the right arm,
y: forward, z: up), φ = 0 puts the elbow straight "down" from the line (the direction of -z made
orthogonal to it; when the line is vertical, "back" instead) and φ < 0 turns it outward.

The model is a regression of (cos φ, sin φ) on quadratic features of u = (H - S) / (l1 + l2) in
that frame (:func:`features`, 11 terms), fitted by ridge least squares on captured motion
(:func:`fit`; ``kagami bench pose --fit-swivel CLIP ...`` refits and prints the coefficients that
config/skeleton.yaml ``synthesis.swivel_model`` holds).  Predicting is a few dozen flops, written
on plain floats for the solver's inner loop.
"""
from __future__ import annotations

import math

import numpy as np

N_FEATURES = 11


def features(u) -> list[float]:
    """The 11 regression terms of one u (3,) (hand - shoulder over arm length, body frame mirrored)."""
    x, y, z = u
    return [1.0, x, y, z, x * x, y * y, z * z, x * y, x * z, y * z, math.sqrt(x * x + y * y + z * z)]


def basis(a) -> tuple:
    """(d, b): the swivel's zero direction and its quarter turn (a x d) for a unit line ``a`` (3,)."""
    ax, ay, az = a
    dx, dy, dz = az * ax, az * ay, -1.0 + az * az          # -z minus its part along a
    n = math.sqrt(dx * dx + dy * dy + dz * dz)
    if n < 0.2:                                          # line near vertical: "back" instead
        dx, dy, dz = ay * ax, -1.0 + ay * ay, ay * az
        n = math.sqrt(dx * dx + dy * dy + dz * dz)
    d = (dx / n, dy / n, dz / n)
    return d, (ay * d[2] - az * d[1], az * d[0] - ax * d[2], ax * d[1] - ay * d[0])


def predict(W, u) -> float:
    """φ (radians) for u (3,) with coefficients ``W`` ((11, 2) nested lists)."""
    f = features(u)
    c = sum(fi * w[0] for fi, w in zip(f, W))
    s = sum(fi * w[1] for fi, w in zip(f, W))
    return math.atan2(s, c)


def angle(u_shoulder, u_elbow, u_hand) -> float:
    """The measured φ of an elbow, all three points (3,) in the mirrored body frame."""
    a = np.asarray(u_hand, float) - u_shoulder
    a = a / max(float(np.linalg.norm(a)), 1e-12)
    d, b = basis(tuple(a))
    o = np.asarray(u_elbow, float) - u_shoulder
    return math.atan2(float(o @ b), float(o @ d))


def elbow(S, H, l1: float, l2: float, frame, sign: float, W, phi: float | None = None) -> tuple:
    """The predicted elbow (3-list, world) and φ for shoulder S and hand H (world 3-sequences),
    links l1, l2, the body ``frame`` rows (left, forward, up) and the arm's side ``sign`` (+1 left,
    -1 right).  ``phi`` given: that angle instead of the model's."""
    left, fwd, up = frame
    vx, vy, vz = H[0] - S[0], H[1] - S[1], H[2] - S[2]
    dist = math.sqrt(vx * vx + vy * vy + vz * vz)
    if dist < 1e-9:
        return None, 0.0
    loc = (sign * (vx * left[0] + vy * left[1] + vz * left[2]),
           vx * fwd[0] + vy * fwd[1] + vz * fwd[2], vx * up[0] + vy * up[1] + vz * up[2])
    reach = l1 + l2
    if phi is None:
        phi = predict(W, (loc[0] / reach, loc[1] / reach, loc[2] / reach))
    a = (loc[0] / dist, loc[1] / dist, loc[2] / dist)
    d, b = basis(a)
    c, s = math.cos(phi), math.sin(phi)
    ox, oy, oz = c * d[0] + s * b[0], c * d[1] + s * b[1], c * d[2] + s * b[2]
    D = min(max(dist, abs(l1 - l2) + 1e-9), reach * (1.0 - 1e-12))
    x = (D * D + l1 * l1 - l2 * l2) / (2.0 * D)
    r = math.sqrt(max(l1 * l1 - x * x, 0.0))
    px, py, pz = x * a[0] + r * ox, x * a[1] + r * oy, x * a[2] + r * oz     # mirrored body frame
    px *= sign
    return [S[0] + px * left[0] + py * fwd[0] + pz * up[0], S[1] + px * left[1] + py * fwd[1] + pz * up[1],
            S[2] + px * left[2] + py * fwd[2] + pz * up[2]], phi


def samples(motion) -> tuple[np.ndarray, np.ndarray]:
    """(X (2F, 11) features, phi (2F,)) of both arms of a :class:`kagami.mocap.Motion`, in the body
    frame of its true torso (left from the shoulder line, up from the pelvis to the head, as the solver's)."""
    J = motion.joint
    up = J("head") - J("pelvis")                     # the solver's torso axis
    up /= np.linalg.norm(up, axis=1, keepdims=True)
    left = J("left_shoulder") - J("right_shoulder")
    left -= np.sum(left * up, axis=1, keepdims=True) * up
    left /= np.linalg.norm(left, axis=1, keepdims=True)
    B = np.stack([left, np.cross(left, up), up], axis=1)
    X, phi = [], []
    for side, sign in (("left", 1.0), ("right", -1.0)):
        S, E, H = (np.einsum("fij,fj->fi", B, J(f"{side}_{j}")) * [sign, 1.0, 1.0]
                   for j in ("shoulder", "elbow", "hand"))
        reach = np.median(np.linalg.norm(E - S, axis=1) + np.linalg.norm(H - E, axis=1))
        for s, e, h in zip(S, E, H):
            X.append(features((h - s) / reach))
            phi.append(angle(s, e, h))
    return np.array(X), np.array(phi)


def fit(X: np.ndarray, phi: np.ndarray, ridge: float = 1e-2) -> np.ndarray:
    """(11, 2) coefficients: ridge least squares of (cos φ, sin φ) on X (n, 11); ``ridge`` is per
    sample (scale-free)."""
    Y = np.stack([np.cos(phi), np.sin(phi)], axis=1)
    A = X.T @ X + ridge * len(X) * np.eye(X.shape[1])
    return np.linalg.solve(A, X.T @ Y)
