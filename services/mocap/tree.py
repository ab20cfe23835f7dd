"""A captured skeleton as a tree of nodes with per-frame world positions and rotations.

Both readers (:mod:`kagami.mocap.asf`, :mod:`kagami.mocap.bvh`) produce a :class:`Tree` in the
clip's own coordinates and units; :mod:`kagami.mocap.motion` maps it onto kagami's joints.

A node is a point of the captured skeleton: in BVH a joint's origin (and an ``End Site``), in
ASF/AMC a bone's far end (and the root).  Arrays: ``positions`` (F, J, 3) clip units,
``rotations`` (F, J, 3, 3) the node's frame (clip coordinates, identity in the rest pose),
``rest`` (J, 3) the node positions with every rotation zero and the root at the origin.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from kagami.runtime.errors import KagamiError


class MotionFileError(KagamiError):
    """A motion file (BVH, ASF, AMC) cannot be read; the message names the file and the line."""

    def __init__(self, path: str | Path, line: int | None, what: str):
        where = f"{path}:{line}" if line is not None else str(path)
        super().__init__(f"{where}: {what}")
        self.path, self.line = str(path), line


@dataclasses.dataclass
class Tree:
    """Nodes of a captured skeleton over F frames (clip coordinates and units).

    Attributes:
        names: node names, length J (End Sites are ``"<parent>/end"``).
        parents: (J,) parent index of each node, -1 for the root; parents come before children.
        positions: (F, J, 3) node positions, clip units.
        rotations: (F, J, 3, 3) each node's frame (rest pose = identity).
        rest: (J, 3) node positions in the rest pose (root at the origin).
        fps: frames per second.
        metres_per_unit: the clip's unit in metres (None: not stated by the file).
        source: the file read.
    """

    names: tuple[str, ...]
    parents: np.ndarray
    positions: np.ndarray
    rotations: np.ndarray
    rest: np.ndarray
    fps: float
    metres_per_unit: float | None
    source: str

    def index(self, name: str) -> int:
        return self.names.index(name)

    def children(self, j: int) -> list[int]:
        return [k for k, p in enumerate(self.parents) if p == j]

    def depth(self, j: int) -> int:
        d = 0
        while self.parents[j] >= 0:
            j, d = int(self.parents[j]), d + 1
        return d

    def ancestors(self, j: int) -> list[int]:
        """Indices from ``j``'s parent up to the root."""
        out = []
        while self.parents[j] >= 0:
            j = int(self.parents[j])
            out.append(j)
        return out


def axis_rotation(axis: str, angle_rad: np.ndarray) -> np.ndarray:
    """(F, 3, 3) rotations by ``angle_rad`` (F,) about the coordinate axis ``"x"``, ``"y"`` or ``"z"``."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    one, zero = np.ones_like(c), np.zeros_like(c)
    if axis == "x":
        rows = ((one, zero, zero), (zero, c, -s), (zero, s, c))
    elif axis == "y":
        rows = ((c, zero, s), (zero, one, zero), (-s, zero, c))
    else:
        rows = ((c, -s, zero), (s, c, zero), (zero, zero, one))
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def euler(order: str, angles_deg: np.ndarray) -> np.ndarray:
    """(F, 3, 3) product ``R_order[0] @ R_order[1] @ ...`` of axis rotations (intrinsic, in the
    listed order), ``angles_deg`` (F, len(order)) degrees, ``order`` e.g. ``"zxy"``."""
    angles = np.deg2rad(np.asarray(angles_deg, dtype=np.float64))
    out = np.broadcast_to(np.eye(3), (angles.shape[0], 3, 3)).copy()
    for k, axis in enumerate(order):
        out = out @ axis_rotation(axis, angles[:, k])
    return out
