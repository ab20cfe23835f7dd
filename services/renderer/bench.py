"""``kagami bench render``: frames per second of the renderer beside bare pyrender, same run.

Both draw the same meshes at the same poses every frame: the room, the avatar (moving: a cycle of
skeletons from the real pose synthesiser) and a scene of parts (a table, a door turning, a cup, a
teapot).
*bare* is what a first pyrender program does: one node per piece, ``OffscreenRenderer.render``
(colour and depth), poses set per frame, pyrender's PBR shader.  *kagami* is
:class:`~kagami.renderer.core.RoomRenderer` (instanced avatar pieces, the static room drawn once per
viewpoint, the Lambert shader of :mod:`kagami.renderer.shading`); *+jpeg* adds the encoding the
service publishes; *pyrender pass* is kagami drawing with pyrender's own forward pass instead of
:mod:`kagami.renderer.lean` (the same picture); *pbr* is kagami with pyrender's shader, whose
picture equals bare's.  Blocks of frames alternate between them so a busy machine slows all alike.
"""
from __future__ import annotations

import argparse
import logging
import math
import time

import numpy as np

from kagami.runtime import body

from .core import RoomRenderer, _room_mesh
from .drawing import wxyz_about_z
from .gl import pyrender_module
from .overlay import encode_jpeg
from .viewpoint import viewpoint

log = logging.getLogger(__name__)


def _skeletons(n: int) -> list[dict]:
    from kagami.pose_synthesiser import service as pose

    core = pose.build(pose.OPTIONS() if isinstance(pose.OPTIONS, type) else pose.OPTIONS)
    out = []
    for i in range(n):
        a = 2 * math.pi * i / n
        points = {"face": {"position": [0.02 * math.sin(a), -0.09, 1.21]},
                  "left_hand": {"position": [0.22 + 0.08 * math.cos(a), -0.32 + 0.08 * math.sin(a), 0.90]},
                  "right_hand": {"position": [-0.25, -0.30 + 0.1 * math.cos(a), 0.85 + 0.1 * math.sin(a)]}}
        out.append(core.step({"points": points}, i / 30.0))
    return out


def scene_at(i: int) -> dict:
    """A scene of the contract's parts: a table, a door turning, a cup, a teapot."""
    a = math.radians(40 + 30 * math.sin(i / 15.0))
    hinge = np.array([0.55, -0.75, 0.74])
    centre = hinge + [math.cos(a) * 0.25, math.sin(a) * 0.25, 0.3]
    parts = {
        "table": [{"name": "top", "shape": "box", "size": [1.6, 0.8, 0.04], "position": [0.0, -0.70, 0.70],
                   "rotation": [1, 0, 0, 0], "colour": [0.55, 0.40, 0.28, 1.0]}],
        "door": [{"name": "panel", "shape": "box", "size": [0.5, 0.03, 0.6], "position": centre.tolist(),
                  "rotation": wxyz_about_z(a), "colour": [0.55, 0.35, 0.2, 1.0]}],
        "cup": [{"name": "body", "shape": "cylinder", "size": [0.04, 0.04, 0.09], "position": [-0.2, -0.5, 0.785],
                 "rotation": [1, 0, 0, 0], "colour": [0.9, 0.9, 0.95, 1.0]}],
        "teapot": [{"name": "body", "shape": "sphere", "size": [0.09, 0.09, 0.07], "position": [0.1, -0.55, 0.79],
                    "rotation": [1, 0, 0, 0], "colour": [0.3, 0.5, 0.3, 1.0]},
                   {"name": "spout", "shape": "cylinder", "size": [0.012, 0.012, 0.08], "position": [0.2, -0.55, 0.82],
                    "rotation": [0.92, 0.0, 0.38, 0.0], "colour": [0.3, 0.5, 0.3, 1.0]}],
    }
    return {"name": "bench", "t_s": i / 30.0, "objects": {k: {"kind": k, "parts": p} for k, p in parts.items()}}


class BarePyrender:
    """The same pieces as ``room`` shows, one pyrender node each, rendered the plain way."""

    def __init__(self, room: RoomRenderer):
        pr = self.pr = room.pr
        self.room = room
        self.scene = pr.Scene(bg_color=room.scene.bg_color, ambient_light=room.scene.ambient_light)
        units = room.pool.units
        self.scene.add(pr.Mesh.from_trimesh(_room_mesh(), smooth=False))
        self.avatar_nodes = []
        for group in room.avatar.groups:
            material = group.mesh.primitives[0].material
            shape = [k for k, tm in units.items() if len(tm.faces) == len(group.mesh.primitives[0].indices)][0]
            for i in range(len(group.poses)):
                mesh = pr.Mesh.from_trimesh(units[shape], material=material, smooth=shape != "box")
                self.avatar_nodes.append((self.scene.add(mesh), group, i))
        self.part_nodes = {}
        for key, node in room.pool.nodes.items():
            mesh = pr.Mesh(primitives=[pr.Primitive(positions=p.positions, normals=p.normals, indices=p.indices,
                                                    material=p.material) for p in node.mesh.primitives])
            self.part_nodes[key] = (self.scene.add(mesh), node)
        for node in room.scene.camera_nodes | room.scene.light_nodes:
            self.scene.add(node.camera if node.camera is not None else node.light, pose=room.scene.get_pose(node))
        w, h = room.camera.image_size
        self.renderer = pr.OffscreenRenderer(w, h)

    def render(self) -> np.ndarray:
        for node, group, i in self.avatar_nodes:
            self.scene.set_pose(node, group.poses[i])
        for node, source in self.part_nodes.values():
            self.scene.set_pose(node, source.matrix)
            node.mesh.is_visible = source.mesh.is_visible
        color, _ = self.renderer.render(self.scene)
        return color

    def close(self) -> None:
        self.renderer.delete()


def measure(width: int, height: int, frames: int, skeletons: list[dict]) -> dict:
    rooms = {"kagami": RoomRenderer(viewpoint(width, height), body.load()),
             "kagami pbr": RoomRenderer(viewpoint(width, height), body.load(), shading="pbr"),
             "pyrender pass": RoomRenderer(viewpoint(width, height), body.load(), lean=False)}
    for room in rooms.values():
        room.set_skeleton(skeletons[0])
        room.set_scene(scene_at(0))
    bare = BarePyrender(rooms["kagami pbr"])
    times = {"kagami": [], "kagami+jpeg": [], "pyrender pass": [], "kagami pbr": [], "bare": []}
    block = 10
    for b in range(2 + frames // block):
        for name in times:
            room = rooms["kagami pbr" if name in ("kagami pbr", "bare") else name.replace("+jpeg", "")]
            for k in range(block):
                i = b * block + k
                t0 = time.perf_counter()
                room.set_skeleton(skeletons[i % len(skeletons)])
                room.set_scene(scene_at(i))
                if name == "bare":
                    bare.render()
                elif name == "kagami+jpeg":
                    encode_jpeg(room.render(bgr=True))    # as the service publishes it
                else:
                    room.render()
                if b >= 1:  # the first block warms up (shader compilation, buffers)
                    times[name].append(time.perf_counter() - t0)
    same = np.abs(rooms["kagami pbr"].render().astype(int) - bare.render().astype(int))
    bare.close()
    for room in rooms.values():
        room.close()
    out = {name: 1.0 / float(np.median(t)) for name, t in times.items()}
    out["differing_px"] = int((same.max(axis=-1) > 24).sum())
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="kagami bench render", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--frames", type=int, default=60, help="frames measured per renderer and size")
    p.add_argument("--sizes", default="640x480,320x240", help="comma-separated WxH")
    p.add_argument("--gl-threads", type=int, default=0,
                   help="llvmpipe rasteriser threads for both (0, the service's default: the calling thread)")
    args = p.parse_args(argv)
    pyrender_module(None, args.gl_threads)
    skeletons = _skeletons(30)
    print(f"{'size':>9}  {'kagami fps':>10}  {'+jpeg fps':>9}  {'pyrender pass fps':>17}  {'pbr fps':>8}  "
          f"{'bare fps':>8}  {'kagami/bare':>11}  {'pbr/bare':>8}  pbr vs bare: differing px")
    for size in args.sizes.split(","):
        w, h = (int(v) for v in size.lower().split("x"))
        r = measure(w, h, args.frames, skeletons)
        print(f"{size:>9}  {r['kagami']:10.1f}  {r['kagami+jpeg']:9.1f}  {r['pyrender pass']:17.1f}  "
              f"{r['kagami pbr']:8.1f}  {r['bare']:8.1f}  "
              f"{r['kagami'] / r['bare']:10.2f}x  {r['kagami pbr'] / r['bare']:7.2f}x  {r['differing_px']}", flush=True)
    print("fps from the median frame time (pose updates included), blocks interleaved in one run; "
          "kagami/bare > 1 is faster than bare.\ngoal: >= 30 fps at 640x480, no slower than bare pyrender / 1.3")
    return 0
