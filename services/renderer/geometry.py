"""Small geometry helpers of the renderer: quaternions, frames, unit primitive meshes.

Quaternions in kagami messages are ``[w, x, y, z]`` (local -> world); pyrender wants ``[x, y, z, w]``.
Unit meshes (built once, scaled per node): a box of extents 1, a cylinder of radius 1 and height 1
along local +Z centred at the origin, a sphere of radius 1 (semi-axes come from the node's scale).
"""
from __future__ import annotations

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


def unit(v, fallback=(0.0, 0.0, 1.0)) -> np.ndarray:
    """``v`` normalised; ``fallback`` when it is (nearly) zero or not finite."""
    v = np.asarray(v, dtype=np.float64)
    n = np.linalg.norm(v)
    if not np.isfinite(n) or n < _EPS:
        return np.asarray(fallback, dtype=np.float64)
    return v / n


def frame_z(z, x_hint) -> np.ndarray:
    """(3, 3) rotation whose columns are x, y, z with z along ``z`` and x as close to ``x_hint``
    as orthogonality allows (local +Z of a node onto ``z``)."""
    z = unit(z)
    x = np.asarray(x_hint, dtype=np.float64) - np.dot(x_hint, z) * z
    if np.linalg.norm(x) < 1e-6:
        x = np.cross(z, [0.0, 0.0, 1.0]) if abs(z[2]) < 0.9 else np.cross(z, [1.0, 0.0, 0.0])
    x = unit(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


def rotate(v: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    """``v`` rotated by ``angle`` radians about the unit ``axis`` (Rodrigues)."""
    c, s = np.cos(angle), np.sin(angle)
    return v * c + np.cross(axis, v) * s + axis * np.dot(axis, v) * (1 - c)


def unit_meshes() -> dict:
    """``{"box", "cylinder", "sphere"}`` -> trimesh.Trimesh of the unit primitive (see module doc)."""
    import trimesh

    return {"box": trimesh.creation.box(extents=(1.0, 1.0, 1.0)),
            "cylinder": trimesh.creation.cylinder(radius=1.0, height=1.0, sections=20),
            "sphere": trimesh.creation.icosphere(subdivisions=2, radius=1.0)}
