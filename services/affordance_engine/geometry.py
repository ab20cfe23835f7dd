"""Small geometry shared by the affordances: rotations, drawable parts, and the hands' recent past.

Conventions (docs/contracts.md): world frame, metres, +Z up; quaternions ``[w, x, y, z]`` map local
to world; a rotation matrix (3, 3) has the local axes as its columns.
"""
from __future__ import annotations

import collections
import math

import numpy as np

UP = np.array([0.0, 0.0, 1.0])
APPROACH_M = 0.02      # how much closer a vanishing hand must have come to count as approaching, m


def rot_z(angle_deg: float) -> np.ndarray:
    """(3, 3) rotation by ``angle_deg`` about world +Z (counter-clockwise seen from above)."""
    a = math.radians(angle_deg)
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_axis(axis: np.ndarray, angle_rad: float) -> np.ndarray:
    """(3, 3) rotation by ``angle_rad`` about the unit ``axis`` (Rodrigues)."""
    a = np.asarray(axis, float)
    a = a / max(np.linalg.norm(a), 1e-12)
    k = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + math.sin(angle_rad) * k + (1.0 - math.cos(angle_rad)) * (k @ k)


def quat_from_matrix(r: np.ndarray) -> list[float]:
    """``[w, x, y, z]`` (unit, w >= 0) of a (3, 3) rotation matrix."""
    m = np.asarray(r, float)
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2]) * 2
        q = [(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s]
    elif m[1, 1] > m[2, 2]:
        s = math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2]) * 2
        q = [(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s]
    else:
        s = math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1]) * 2
        q = [(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s]
    q = np.asarray(q) / np.linalg.norm(q)
    if q[0] < 0:
        q = -q
    return [float(v) for v in q]


def matrix_from_quat(q) -> np.ndarray:
    """(3, 3) rotation of a quaternion ``[w, x, y, z]`` (normalised first)."""
    w, x, y, z = np.asarray(q, float) / max(np.linalg.norm(q), 1e-12)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def frame_from_axes(x_axis, z_axis) -> np.ndarray:
    """(3, 3) right-handed frame with local +Z along ``z_axis`` and local +X as close to ``x_axis``
    as orthogonality allows (columns x, y, z)."""
    z = np.asarray(z_axis, float)
    z = z / max(np.linalg.norm(z), 1e-12)
    x = np.asarray(x_axis, float) - np.dot(x_axis, z) * z
    if np.linalg.norm(x) < 1e-9:
        x = np.cross([0.0, 1.0, 0.0] if abs(z[1]) < 0.9 else [1.0, 0.0, 0.0], z)
    x = x / np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


def place_parts(parts: list[dict], position: np.ndarray, rotation: np.ndarray,
                overrides: dict | None = None) -> list[dict]:
    """World-placed copies of an object's local parts (the ``scene`` body's ``parts``).

    Args:
        parts: local parts ``{name, shape, size: [3], at: [3] local centre, rotation: [w,x,y,z]
            local, colour: [r, g, b, a]}``.
        position: (3,) the object's origin, world metres.
        rotation: (3, 3) the object's rotation (local -> world).
        overrides: part name -> fields to replace (e.g. the tea level's ``size`` and ``at``).
    Returns: ``[{name, shape, size, position, rotation, colour}]``, plain floats.
    """
    out = []
    for part in parts:
        p = {**part, **((overrides or {}).get(part["name"], {}))}
        r_local = matrix_from_quat(p.get("rotation", [1.0, 0.0, 0.0, 0.0]))
        centre = position + rotation @ np.asarray(p.get("at", (0.0, 0.0, 0.0)), float)
        out.append({"name": str(p["name"]), "shape": str(p["shape"]),
                    "size": [float(v) for v in p["size"]],
                    "position": [float(v) for v in centre],
                    "rotation": quat_from_matrix(rotation @ r_local),
                    "colour": [float(v) for v in p["colour"]]})
    return out


def segment_part(name: str, a: np.ndarray, b: np.ndarray, radius: float, colour) -> dict:
    """A cylinder part from point ``a`` to ``b`` (world, metres) of ``radius``."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    axis = b - a
    length = float(np.linalg.norm(axis))
    rot = frame_from_axes([1.0, 0.0, 0.0], axis if length > 1e-9 else UP)
    return {"name": name, "shape": "cylinder", "size": [radius, radius, max(length, 1e-4)],
            "position": [float(v) for v in (a + b) / 2], "rotation": quat_from_matrix(rot),
            "colour": [float(v) for v in colour]}


class HandHistory:
    """The recent positions of one hand: what the dwell and stillness rules look at.

    Keeps ``(t_s, (3,) position)`` for the last ``span_s`` seconds; a tick with the hand lost clears
    nothing but is remembered as the time the hand was last lost.
    """

    def __init__(self, span_s: float = 2.0):
        self.span_s = float(span_s)
        self.samples: collections.deque = collections.deque()
        self.last_seen_s: float | None = None

    def add(self, t_s: float, position: np.ndarray | None) -> None:
        if position is not None:
            self.samples.append((float(t_s), np.asarray(position, float)))
            self.last_seen_s = float(t_s)
        while self.samples and self.samples[0][0] < t_s - self.span_s:
            self.samples.popleft()

    def window(self, t_s: float, dwell_s: float) -> np.ndarray | None:
        """(K, 3) the positions of the last ``dwell_s`` seconds, or None when they do not cover it
        (the hand was lost in between for more than a frame or two)."""
        pts = [p for (t, p) in self.samples if t >= t_s - dwell_s - 1e-9]
        times = [t for (t, _) in self.samples if t >= t_s - dwell_s - 1e-9]
        if not pts or times[0] > t_s - 0.8 * dwell_s or t_s - times[-1] > 0.1:
            return None
        return np.stack(pts)

    def mean_within(self, t_s: float, dwell_s: float, centre: np.ndarray, radius: float) -> bool:
        """The hand's mean over the last ``dwell_s`` lies within ``radius`` of ``centre``."""
        w = self.window(t_s, dwell_s)
        return w is not None and float(np.linalg.norm(w.mean(axis=0) - centre)) <= radius

    def still(self, t_s: float, dwell_s: float, spread_m: float) -> np.ndarray | None:
        """The window's mean (3,) when the hand kept still (RMS distance to that mean under
        ``spread_m``) for the last ``dwell_s`` seconds, else None."""
        w = self.window(t_s, dwell_s)
        if w is None:
            return None
        mean = w.mean(axis=0)
        rms = float(np.sqrt(np.mean(np.sum((w - mean) ** 2, axis=1))))
        return mean if rms <= spread_m else None

    def lost_for(self, t_s: float) -> float:
        """Seconds since the hand was last seen (0 while it is seen; inf if never seen)."""
        return float("inf") if self.last_seen_s is None else max(0.0, t_s - self.last_seen_s)

    def vanished_near(self, t_s: float, target: np.ndarray, within_m: float, window_s: float) -> bool:
        """The hand is unseen now, and was last seen within ``within_m`` of ``target`` (3,), having
        come at least ``APPROACH_M`` closer to it over its last ``window_s`` seconds of sight (it
        went out of sight on its way there; a still hand that drops out is not taken to move)."""
        if self.last_seen_s is None or self.lost_for(t_s) <= 0.0 or not self.samples:
            return False
        last = self.samples[-1][1]
        d_last = float(np.linalg.norm(last - target))
        before = [p for (t, p) in self.samples if t >= self.last_seen_s - window_s]
        d_first = float(np.linalg.norm(before[0] - target))
        return d_last <= within_m and d_first - d_last >= APPROACH_M
