"""What the renderer draws: mesh nodes built once, then only moved, scaled, shown or hidden.

:class:`MeshPool` owns the pyrender nodes; :class:`InstancedGroup` draws many copies of one unit
primitive in one colour with one draw call (pyrender costs the better part of a millisecond per
node here, so the avatar's 50-odd pieces are five groups); :class:`SceneParts` draws the ``scene`` message's
drawable parts (docs/contracts.md: box / cylinder / sphere with size, world position, rotation
``[w, x, y, z]`` and rgba in 0..1) knowing nothing of object kinds.  The avatar is
:mod:`kagami.renderer.avatar`.
"""
from __future__ import annotations

import math

import numpy as np

from .geometry import matrix_to_quat_xyzw, quat_wxyz_to_matrix, unit_meshes

SHAPES = ("box", "cylinder", "sphere")


class MeshPool:
    """Nodes of a pyrender scene, each with its own mesh built once from a shared unit primitive.

    Args:
        pr: the pyrender module; scene: the pyrender.Scene to add nodes to.
    """

    def __init__(self, pr, scene):
        self.pr = pr
        self.scene = scene
        self.units = unit_meshes()
        self.nodes: dict[str, object] = {}
        self.meshes_built = 0

    def add(self, key: str, shape: str, rgba, smooth: bool = True):
        """A new hidden node ``key`` drawing the unit ``shape`` in colour ``rgba`` (floats 0..1)."""
        rgba = [float(c) for c in rgba] + [1.0] * (4 - len(rgba))
        material = self.pr.MetallicRoughnessMaterial(
            baseColorFactor=rgba, metallicFactor=0.0, roughnessFactor=0.8,
            alphaMode="BLEND" if rgba[3] < 0.999 else "OPAQUE")
        mesh = self.pr.Mesh.from_trimesh(self.units[shape], material=material,
                                         smooth=smooth and shape != "box")
        mesh.is_visible = False
        node = self.pr.Node(name=key, mesh=mesh)
        self.scene.add_node(node)
        self.nodes[key] = node
        self.meshes_built += 1
        return node

    @staticmethod
    def place(node, position, rotation: np.ndarray, scale) -> None:
        """Show ``node`` at ``position`` (3,) metres, turned by ``rotation`` (3, 3) local -> world,
        its unit primitive scaled by ``scale`` (3,) along its local axes."""
        node.translation = np.asarray(position, dtype=np.float64)
        node.rotation = matrix_to_quat_xyzw(rotation)
        node.scale = np.maximum(np.asarray(scale, dtype=np.float64), 1e-6)
        node.mesh.is_visible = True

    @staticmethod
    def hide(node) -> None:
        node.mesh.is_visible = False

    @staticmethod
    def set_colour(node, rgba) -> None:
        """Change a node's colour in place (the mesh stays)."""
        rgba = [float(c) for c in rgba] + [1.0] * (4 - len(rgba))
        for prim in node.mesh.primitives:
            prim.material.baseColorFactor = np.asarray(rgba)


HIDDEN = np.diag([0.0, 0.0, 0.0, 1.0])  # an instance scaled to a point: no fragment is drawn


class InstancedGroup:
    """``n`` instances of one unit primitive in one colour: one pyrender node, one draw call.

    Each instance's (4, 4) model matrix is kept here; :meth:`upload` (with the GL context current)
    copies changed ones into the mesh's instance buffer (pyrender's buffer 1 of the primitive;
    before the first draw pyrender uploads them itself).
    """

    def __init__(self, pool: MeshPool, key: str, shape: str, rgba, n: int):
        rgba = [float(c) for c in rgba] + [1.0] * (4 - len(rgba))
        pr = pool.pr
        material = pr.MetallicRoughnessMaterial(baseColorFactor=rgba, metallicFactor=0.0, roughnessFactor=0.8)
        self.poses = np.repeat(HIDDEN[None], n, axis=0)
        self.mesh = pr.Mesh.from_trimesh(pool.units[shape], material=material, smooth=shape != "box",
                                         poses=self.poses.copy())
        self.node = pr.Node(name=key, mesh=self.mesh)
        pool.scene.add_node(self.node)
        pool.meshes_built += 1
        self.hidden = np.zeros(n, dtype=bool)
        self.dirty = True

    def place(self, i: int, position, rotation: np.ndarray, scale) -> None:
        """Instance ``i`` at ``position`` (3,) m, turned by ``rotation`` (3, 3), scaled by ``scale`` (3,)."""
        m = self.poses[i]
        m[:3, :3] = np.asarray(rotation, dtype=np.float64) * np.maximum(np.asarray(scale, dtype=np.float64), 1e-6)
        m[:3, 3] = position
        m[3] = (0.0, 0.0, 0.0, 1.0)
        self.dirty = True

    def hide(self, i: int) -> None:
        self.poses[i] = HIDDEN
        self.dirty = True

    def upload(self) -> None:
        """Send changed instance matrices to the GPU (call with the GL context current)."""
        if not self.dirty:
            return
        prim = self.mesh.primitives[0]
        data = np.ascontiguousarray(np.transpose(self.poses, (0, 2, 1)), dtype=np.float32)
        buffers = getattr(prim, "_buffers", None)
        if buffers and len(buffers) > 1:
            from OpenGL.GL import GL_ARRAY_BUFFER, glBindBuffer, glBufferSubData

            glBindBuffer(GL_ARRAY_BUFFER, buffers[1])
            glBufferSubData(GL_ARRAY_BUFFER, 0, data.nbytes, data)
            glBindBuffer(GL_ARRAY_BUFFER, 0)
        else:  # not in the context yet: pyrender uploads these on the first draw
            prim.poses = self.poses
        self.dirty = False


def _vector(value, n: int, what: str) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64).reshape(-1)
    if arr.size != n or not np.isfinite(arr).all():
        raise ValueError(f"{what} must be {n} finite numbers, got {value!r}")
    return arr


def _part_geometry(part: dict) -> tuple[str, np.ndarray, np.ndarray, np.ndarray, list]:
    """(shape, position, rotation 3x3, node scale, rgba) of one part; ValueError naming the field."""
    if not isinstance(part, dict):
        raise ValueError(f"a part must be a map, got {type(part).__name__}")
    shape = part.get("shape")
    if shape not in SHAPES:
        raise ValueError(f"shape {shape!r} is none of {', '.join(SHAPES)}")
    size = _vector(part.get("size"), 3, "size")
    if (size < 0).any():
        raise ValueError(f"size {size.tolist()} has a negative extent")
    position = _vector(part.get("position"), 3, "position")
    rotation = quat_wxyz_to_matrix(_vector(part.get("rotation", [1, 0, 0, 0]), 4, "rotation"))
    colour = np.asarray(part.get("colour", [0.7, 0.7, 0.7, 1.0]), dtype=np.float64).reshape(-1)
    if colour.size not in (3, 4) or not np.isfinite(colour).all():
        raise ValueError(f"colour must be [r, g, b] or [r, g, b, a] in 0..1, got {part.get('colour')!r}")
    # the unit primitives (extents 1; radius 1 and height 1; radius 1) scale by ``size`` directly:
    # box full extents, cylinder [radius, radius, height], sphere semi-axes (docs/contracts.md)
    return shape, position, rotation, size, np.clip(colour, 0.0, 1.0).tolist()


def scene_parts(scene) -> tuple[list[tuple[str, tuple]], list[str]]:
    """The drawable parts of a ``scene`` body and what is wrong with the rest (no GL: the renderer
    draws the parts, the live view only counts the problems).

    Returns:
        ``[(key "<object>/<part>", (shape, position (3,), rotation (3, 3), scale (3,), rgba))]``,
        and one problem per object or part that was skipped.
    """
    objects = (scene.get("objects") if isinstance(scene, dict) else None) or {}
    if not isinstance(objects, dict):
        return [], [f"scene objects must be a map of id -> object, got {type(objects).__name__}"]
    out, problems = [], []
    for oid, obj in objects.items():
        if not isinstance(obj, dict):
            problems.append(f"object {oid!r} must be a map {{kind, state, parts, ...}}, got {type(obj).__name__}")
            continue
        parts = obj.get("parts") or []
        if not isinstance(parts, list):
            problems.append(f"object {oid!r}: parts must be a list, got {type(parts).__name__}")
            continue
        for i, part in enumerate(parts):
            name = part.get("name", str(i)) if isinstance(part, dict) else str(i)
            try:
                out.append((f"{oid}/{name}", _part_geometry(part)))
            except (ValueError, TypeError) as exc:
                problems.append(f"object {oid!r} part {name!r}: {exc}")
    return out, problems


class SceneParts:
    """The ``scene`` message's objects, drawn part by part (one node per ``<object>/<part>``)."""

    def __init__(self, pool: MeshPool):
        self.pool = pool
        self.keys: dict[str, tuple[str, tuple]] = {}   # key -> (shape, colour) it was built with
        self.shown: set[str] = set()

    def update(self, scene: dict | None) -> list[str]:
        """Place every part of ``scene`` (None: hide all); parts gone since the last call are hidden.
        Returns the problems found (a bad part is skipped, the rest is drawn)."""
        parts, problems = scene_parts(scene)
        seen = set()
        for key, (shape, position, rotation, scale, rgba) in parts:
            node = self.pool.nodes.get(key)
            built = self.keys.get(key)
            if node is None or built[0] != shape:
                if node is not None:
                    self.pool.scene.remove_node(node)
                node = self.pool.add(key, shape, rgba)
                self.keys[key] = (shape, tuple(rgba))
            elif built[1] != tuple(rgba):
                self.pool.set_colour(node, rgba)
                self.keys[key] = (shape, tuple(rgba))
            self.pool.place(node, position, rotation, scale)
            seen.add(key)
        for key in self.shown - seen:
            self.pool.hide(self.pool.nodes[key])
        self.shown = seen
        return problems

    def nodes_of(self, prefix: str) -> list:
        """The shown nodes whose key starts with ``prefix`` (``door/`` for every part of ``door``)."""
        return [self.pool.nodes[k] for k in sorted(self.shown) if k.startswith(prefix)]


def box_corners(size, position, rotation_wxyz) -> np.ndarray:
    """(8, 3) world corners of a box part (for tests and overlays)."""
    half = np.asarray(size, dtype=np.float64) / 2
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    return (signs * half) @ quat_wxyz_to_matrix(rotation_wxyz).T + np.asarray(position, dtype=np.float64)


def wxyz_about_z(angle_rad: float) -> list[float]:
    """The quaternion ``[w, x, y, z]`` of a turn of ``angle_rad`` about world +Z."""
    return [math.cos(angle_rad / 2), 0.0, 0.0, math.sin(angle_rad / 2)]
