"""The avatar's motion as BVH (Biovision hierarchy): Y up, centimetres, the skeleton of
config/skeleton.yaml.

World (+Z up, user facing -Y) to BVH (+Y up, user facing +Z): ``(x, y, z) -> (x, z, -y)``.  Every
joint of the skeleton is a BVH joint at its rest offset from its parent; a joint with several
children (the neck: head and both shoulders) gets one zero-offset joint per child link
(``neck_to_head``, ...), so that every link has its own rotation and the BVH places every joint
exactly where the skeleton message put it.  A link's rotation is the shortest turn from its rest
direction to its direction in the frame (no twist about the bone).  Channels: the root
``Xposition Yposition Zposition Zrotation Xrotation Yrotation``, every other joint the three
rotations, degrees, ``R = Rz Rx Ry``.
"""
from __future__ import annotations

import dataclasses

import numpy as np
from scipy.spatial.transform import Rotation

from kagami.runtime import body

M = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])  # world -> BVH axes
CM = 100.0


@dataclasses.dataclass
class _Node:
    name: str
    parent: int
    offset: np.ndarray            # (3,) world metres from the parent node
    link: tuple[int, int] | None  # the link (a, b) joint indices this node turns, or None
    end: np.ndarray | None = None  # End Site offset (world metres) for a leaf


def _shortest(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """3x3 rotation turning direction ``u`` onto ``v`` by the shortest way."""
    u = u / max(np.linalg.norm(u), 1e-12)
    v = v / max(np.linalg.norm(v), 1e-12)
    axis = np.cross(u, v)
    s, c = np.linalg.norm(axis), float(np.dot(u, v))
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        perp = np.cross(u, [1.0, 0.0, 0.0] if abs(u[0]) < 0.9 else [0.0, 1.0, 0.0])
        return Rotation.from_rotvec(np.pi * perp / np.linalg.norm(perp)).as_matrix()
    return Rotation.from_rotvec(axis / s * np.arctan2(s, c)).as_matrix()


class BvhWriter:
    """Build the hierarchy from a skeleton, then turn (N, 3) poses into BVH motion lines."""

    def __init__(self, skeleton: body.Skeleton):
        self.sk = skeleton
        names, rest = skeleton.names, skeleton.rest
        children: dict[int, list[int]] = {i: [] for i in range(len(names))}
        for a, b in zip(skeleton.link_a, skeleton.link_b):
            children[int(a)].append(int(b))
        root = int(skeleton.link_a[0])
        self.nodes: list[_Node] = []

        def add(j: int, parent: int, offset: np.ndarray) -> None:
            kids = children[j]
            if len(kids) <= 1:
                idx = len(self.nodes)
                self.nodes.append(_Node(names[j], parent, offset, (j, kids[0]) if kids else None))
                if not kids:
                    p = self.nodes[parent].link
                    d = rest[j] - rest[p[0]] if p else np.array([0.0, 0.0, 1.0])
                    self.nodes[idx].end = 0.05 * d / max(np.linalg.norm(d), 1e-12)
                for k in kids:
                    add(k, idx, rest[k] - rest[j])
                return
            idx = len(self.nodes)
            self.nodes.append(_Node(names[j], parent, offset, None))
            for k in kids:
                mid = len(self.nodes)
                self.nodes.append(_Node(f"{names[j]}_to_{names[k]}", idx, np.zeros(3), (j, k)))
                add(k, mid, rest[k] - rest[j])

        add(root, -1, np.zeros(3))
        self.root_joint = root

    def hierarchy(self) -> str:
        lines = ["HIERARCHY"]

        def emit(i: int, depth: int) -> None:
            n, pad = self.nodes[i], "  " * depth
            off = M @ n.offset * CM
            lines.append(f"{pad}{'ROOT' if n.parent < 0 else 'JOINT'} {n.name}")
            lines.append(f"{pad}{{")
            lines.append(f"{pad}  OFFSET {off[0]:.6f} {off[1]:.6f} {off[2]:.6f}")
            lines.append(f"{pad}  CHANNELS " + ("6 Xposition Yposition Zposition " if n.parent < 0 else "3 ")
                         + "Zrotation Xrotation Yrotation")
            kids = [k for k, c in enumerate(self.nodes) if c.parent == i]
            for k in kids:
                emit(k, depth + 1)
            if not kids:
                e = M @ (n.end if n.end is not None else np.array([0.0, 0.0, 0.05])) * CM
                lines.extend([f"{pad}  End Site", f"{pad}  {{", f"{pad}    OFFSET {e[0]:.6f} {e[1]:.6f} {e[2]:.6f}",
                              f"{pad}  }}"])
            lines.append(f"{pad}}}")

        emit(0, 0)
        return "\n".join(lines)

    def frame(self, pose: np.ndarray) -> str:
        """One MOTION line for a (N, 3) world pose in metres."""
        rest = self.sk.rest
        globals_: list[np.ndarray] = []
        values: list[float] = list(M @ pose[self.root_joint] * CM)
        for n in self.nodes:
            parent_g = globals_[n.parent] if n.parent >= 0 else np.eye(3)
            if n.link is None:
                g = parent_g
            else:
                a, b = n.link
                g = _shortest(rest[b] - rest[a], pose[b] - pose[a])
            globals_.append(g)
            local = M @ (parent_g.T @ g) @ M.T
            values += list(Rotation.from_matrix(local).as_euler("ZXY", degrees=True))
        return " ".join(f"{v:.6f}" for v in values)


def write_bvh(path, poses: list[np.ndarray], frame_time_s: float, skeleton: body.Skeleton) -> None:
    """Write ``poses`` ((N, 3) world metres each) as a BVH file."""
    w = BvhWriter(skeleton)
    with open(path, "w") as f:
        f.write(w.hierarchy() + "\nMOTION\n")
        f.write(f"Frames: {len(poses)}\nFrame Time: {frame_time_s:.6f}\n")
        for pose in poses:
            f.write(w.frame(pose) + "\n")
