"""Small geometry helpers of the renderer: quaternions, frames, unit primitive meshes.

Quaternions in kagami messages are ``[w, x, y, z]`` (local -> world); pyrender wants ``[x, y, z, w]``.
Unit meshes (built once, scaled per node): a box of extents 1, a cylinder of radius 1 and height 1
along local +Z centred at the origin, a sphere of radius 1 (semi-axes come from the node's scale).
"""
from __future__ import annotations

import math

import numpy as np

_EPS = 1e-9


def quat_wxyz_to_matrix(q) -> np.ndarray:
    """``[w, x, y, z]`` (any norm) -> (3, 3) rotation matrix; a zero or bad quaternion -> identity."""
    w, x, y, z = (float(v) for v in q)
    n = w * w + x * x + y * y + z * z
    if not np.isfinite(n) or n < _EPS:
        return np.eye(3)
    s = 2.0 / n
    return np.array([
        [1 - s * (y * y + z * z), s * (x * y - z * w), s * (x * z + y * w)],
        [s * (x * y + z * w), 1 - s * (x * x + z * z), s * (y * z - x * w)],
        [s * (x * z - y * w), s * (y * z + x * w), 1 - s * (x * x + y * y)]])


def matrix_to_quat_xyzw(R: np.ndarray) -> np.ndarray:
    """(3, 3) rotation -> unit quaternion ``[x, y, z, w]`` (pyrender's order)."""
    m = np.asarray(R, dtype=np.float64)
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = np.sqrt(tr + 1.0) * 2
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2]) * 2
        q = [0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif m[1, 1] > m[2, 2]:
        s = np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2]) * 2
        q = [(m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1]) * 2
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s, (m[1, 0] - m[0, 1]) / s]
    q = np.asarray(q)
    return q / np.linalg.norm(q)


def cross3(a, b) -> np.ndarray:
    """``a`` x ``b`` for two 3-vectors.  The avatar is placed from ~100 of these a skeleton; on one
    pair ``np.cross``'s general machinery costs several times the arithmetic."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def unit(v, fallback=(0.0, 0.0, 1.0)) -> np.ndarray:
    """``v`` normalised; ``fallback`` when it is (nearly) zero or not finite."""
    v = np.asarray(v, dtype=np.float64)
    n = math.sqrt(float(v @ v))
    if not math.isfinite(n) or n < _EPS:
        return np.asarray(fallback, dtype=np.float64)
    return v / n


def frame_z(z, x_hint) -> np.ndarray:
    """(3, 3) rotation whose columns are x, y, z with z along ``z`` and x as close to ``x_hint``
    as orthogonality allows (local +Z of a node onto ``z``)."""
    z = unit(z)
    hint = np.asarray(x_hint, dtype=np.float64)
    x = hint - float(hint @ z) * z
    if float(x @ x) < 1e-12:
        x = cross3(z, (0.0, 0.0, 1.0)) if abs(z[2]) < 0.9 else cross3(z, (1.0, 0.0, 0.0))
    x = unit(x)
    return np.array((x, cross3(z, x), z)).T


def rotate(v: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    """``v`` rotated by ``angle`` radians about the unit ``axis`` (Rodrigues)."""
    c, s = math.cos(angle), math.sin(angle)
    return v * c + cross3(axis, v) * s + axis * (float(axis @ v) * (1 - c))


def unit_meshes() -> dict:
    """``{"box", "cylinder", "sphere"}`` -> trimesh.Trimesh of the unit primitive (see module doc)."""
    import trimesh

    return {"box": trimesh.creation.box(extents=(1.0, 1.0, 1.0)),
            "cylinder": trimesh.creation.cylinder(radius=1.0, height=1.0, sections=20),
            "sphere": trimesh.creation.icosphere(subdivisions=2, radius=1.0)}
