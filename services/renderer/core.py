"""The renderer's core: newest skeleton + scene in, an RGB picture of the room out (numpy only).

    room = RoomRenderer(viewpoint(640, 480), skeleton_model)
    room.set_skeleton(skeleton_body); room.set_scene(scene_body)
    rgb = room.render()          # (480, 640, 3) uint8, RGB

Every mesh is built once (the avatar at start, a scene part when it first appears); a frame only
moves, scales, shows or hides nodes.  Offscreen through pyrender (OSMesa by default, see
:mod:`kagami.renderer.gl`).  The static room (floor, a wall, the user's chair) is drawn unless
``room=False``; the furniture that matters (the table, the cabinet) comes with the ``scene``.
"""
from __future__ import annotations

import contextlib
import logging

import cv2
import numpy as np

from kagami.runtime.body import Skeleton
from kagami.runtime.cameras import Camera
from kagami.runtime.errors import ConfigError

from .avatar import Avatar
from .drawing import MeshPool, SceneParts
from .gl import pyrender_module
from .lean import LeanPass, lean_available, lean_supported
from .shading import use_lambert
from .viewpoint import gl_camera, gl_pose

log = logging.getLogger(__name__)

BACKGROUND = (0.86, 0.88, 0.91, 1.0)
ROOM = {  # key -> (shape, size, position, colour): what every scene stands in (furniture is the scene's)
    "room/floor": ("box", (6.0, 6.0, 0.02), (0.0, -0.5, -0.01), (0.62, 0.60, 0.56, 1.0)),
    "room/back_wall": ("box", (6.0, 0.02, 3.0), (0.0, 1.6, 1.5), (0.80, 0.80, 0.78, 1.0)),
    "room/chair": ("box", (0.45, 0.45, 0.05), (0.0, 0.05, 0.46), (0.30, 0.30, 0.32, 1.0)),
    "room/chair_back": ("box", (0.45, 0.04, 0.50), (0.0, 0.26, 0.72), (0.30, 0.30, 0.32, 1.0)),
}


class RoomRenderer:
    """The room, the avatar and the scene's parts, rendered from one viewpoint.

    Args:
        camera: the viewpoint (K, R, t, image_size; distortion ignored).
        model: the skeleton model the avatar is built from.
        room: draw the static room (floor, back wall, chair).
        platform: ``osmesa`` | ``egl`` (None: ``$PYOPENGL_PLATFORM`` or osmesa).
        shading: ``lambert`` (:mod:`kagami.renderer.shading`: diffuse only, cheaper per pixel) or
            ``pbr`` (pyrender's own shader).
        threads: Mesa llvmpipe's rasteriser threads (see :func:`kagami.renderer.gl.pyrender_module`).
        lean: draw with :class:`~kagami.renderer.lean.LeanPass` (the same picture as pyrender's own
            forward pass, fewer GL calls from Python) where the scene is one it covers.
    """

    def __init__(self, camera: Camera, model: Skeleton, room: bool = True, platform: str | None = None,
                 shading: str = "lambert", threads: int | None = None, lean: bool = True):
        self.pr = pr = pyrender_module(platform, threads)
        self.camera = camera
        self.scene = pr.Scene(bg_color=BACKGROUND, ambient_light=(0.35, 0.35, 0.38))
        self.pool = MeshPool(pr, self.scene)
        self.avatar = Avatar(self.pool, model)
        self.parts = SceneParts(self.pool)
        self._room_node = (self.scene.add(pr.Mesh.from_trimesh(_room_mesh(), smooth=False), name="room")
                           if room else None)
        self._room_layers: dict[bool, tuple[np.ndarray, np.ndarray]] = {}   # bgr -> (colour, depth): the room alone
        self._cam_node = self.scene.add(gl_camera(pr, camera), pose=gl_pose(camera))
        key_light = np.eye(4)
        key_light[:3, :3] = _look_rotation(np.array([0.4, 0.7, -1.0]))
        self.scene.add(pr.DirectionalLight(color=np.ones(3), intensity=2.6), pose=key_light)
        fill = np.eye(4)
        fill[:3, :3] = _look_rotation(np.array([-0.6, 0.5, -0.3]))
        self.scene.add(pr.DirectionalLight(color=np.ones(3), intensity=1.0), pose=fill)
        w, h = camera.image_size
        self.renderer = pr.OffscreenRenderer(viewport_width=w, viewport_height=h)
        if shading == "lambert" and not use_lambert(self.renderer):
            log.warning("this pyrender has no program cache to replace; drawing with its own PBR shader")
        elif shading not in ("lambert", "pbr"):
            raise ConfigError(f"renderer shading {shading!r}: give lambert or pbr")
        inner = getattr(self.renderer, "_renderer", None)
        self._lean = LeanPass(pr, inner) if lean and inner is not None and lean_available(inner) else None
        self.frames = 0

    # --- state ------------------------------------------------------------------------------
    def set_skeleton(self, body: dict | None) -> None:
        """Place the avatar (None hides it).  Raises ValueError/KeyError/TypeError on a bad body."""
        if body is None:
            self.avatar.hide()
            return
        try:
            self.avatar.update(body)
        except (ValueError, KeyError, TypeError, AttributeError):
            self.avatar.hide()
            raise

    def set_scene(self, body: dict | None) -> list[str]:
        """Draw the scene's parts (None hides them); returns the problems with parts it skipped."""
        return self.parts.update(body)

    def set_camera(self, camera: Camera) -> None:
        """Move the viewpoint (same image size)."""
        if tuple(camera.image_size) != tuple(self.camera.image_size):
            raise ValueError("a new viewpoint must keep the image size")
        self.camera = camera
        self._room_layers = {}
        self._cam_node.camera = gl_camera(self.pr, camera)
        self.scene.set_pose(self._cam_node, gl_pose(camera))

    # --- pictures ---------------------------------------------------------------------------
    def render(self, bgr: bool = False) -> np.ndarray:
        """(H, W, 3) uint8 picture of the current state: RGB, or BGR (OpenCV's order) with ``bgr``.

        The static room is drawn once per viewpoint into a colour and depth layer; each frame draws
        only what moves and lays it over that layer where it is nearer (the same picture as drawing
        everything, for a fraction of the software rasteriser's per-pixel work: the floor and the
        wall cover most of the frame).  A translucent part is blended over the background colour,
        not over the room.
        """
        self.frames += 1
        if self._room_node is None:
            return self._draw(bgr)[0]
        layer = self._room_layers.get(bgr)
        if layer is None:  # the room alone: every other node hidden for this draw
            shown = [n for n in self.scene.mesh_nodes if n.mesh.is_visible and n is not self._room_node]
            for n in shown:
                n.mesh.is_visible = False
            self._room_node.mesh.is_visible = True
            try:
                layer = self._room_layers[bgr] = self._draw(bgr)
            finally:
                self._room_node.mesh.is_visible = False
                for n in shown:
                    n.mesh.is_visible = True
        room_colour, room_depth = layer
        colour, depth = self._draw(bgr)
        out = room_colour.copy()
        cv2.copyTo(colour, np.less(depth, room_depth).view(np.uint8), out)   # nearer than the room
        return out

    def _draw(self, bgr: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Draw the scene as it is: (H, W, 3) uint8 RGB (BGR with ``bgr``) and (H, W) float32 depth
        where larger is farther and nothing drawn is the largest (the depth buffer, not metres)."""
        inner, platform = getattr(self.renderer, "_renderer", None), getattr(self.renderer, "_platform", None)
        if inner is None or platform is None or platform.supports_framebuffers():
            if platform is not None:
                platform.make_current()
            self.avatar.upload()
            color, depth = self.renderer.render(self.scene)
            color = cv2.cvtColor(color, cv2.COLOR_RGB2BGR) if bgr else color
            return color, np.where(depth > 0, depth, np.float32(np.inf))
        # OSMesa draws into the default framebuffer: read colour and raw depth ourselves
        # (pyrender's render() also linearises the depth into metres, which nothing here needs)
        from OpenGL import GL

        platform.make_current()
        self.avatar.upload()
        w, h = self.camera.image_size
        inner.viewport_width, inner.viewport_height = w, h
        if self._lean is not None and lean_supported(self.pr, self.scene):
            self._lean.draw(self.scene)
        else:
            inner.render(self.scene, self.pr.RenderFlags.NONE, None)
        GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, 0)
        GL.glReadBuffer(GL.GL_FRONT)
        raw = GL.glReadPixels(0, 0, w, h, GL.GL_BGR if bgr else GL.GL_RGB, GL.GL_UNSIGNED_BYTE)
        color = cv2.flip(np.frombuffer(raw, np.uint8).reshape(h, w, 3), 0)     # GL's rows run bottom-up
        depth = np.frombuffer(GL.glReadPixels(0, 0, w, h, GL.GL_DEPTH_COMPONENT, GL.GL_FLOAT), np.float32)
        platform.make_uncurrent()
        return color, depth.reshape(h, w)[::-1]

    def masks(self, groups: dict[str, list], alone: bool = False) -> dict[str, np.ndarray]:
        """Where each group of pieces is drawn: ``{name: (H, W) bool}``.

        A piece is a scene part's node or an avatar slot ``(group, index)`` (from
        ``avatar.slots_of(prefix)`` / ``parts.nodes_of(prefix)``).  Found by comparing the picture
        with one where the group is hidden, so everything else occludes it as in the picture; with
        ``alone``, by drawing the group with nothing else (where it projects, occluded or not).
        """
        out = {}
        if alone:
            with self._only([]):
                empty = self.render().astype(np.int16)
        else:
            full = self.render().astype(np.int16)
        for name, pieces in groups.items():
            if alone:
                with self._only(pieces):
                    out[name] = np.abs(self.render().astype(np.int16) - empty).max(axis=-1) > 0
                continue
            with self._hidden(pieces):
                without = self.render().astype(np.int16)
            out[name] = np.abs(full - without).max(axis=-1) > 0
        return out

    @contextlib.contextmanager
    def _hidden(self, pieces: list):
        saved = []
        for piece in pieces:
            if isinstance(piece, tuple):
                group, i = piece
                saved.append((piece, group.poses[i].copy()))
                group.hide(i)
            else:
                saved.append((piece, piece.mesh.is_visible))
                piece.mesh.is_visible = False
        try:
            yield
        finally:
            for piece, state in saved:
                if isinstance(piece, tuple):
                    piece[0].poses[piece[1]] = state
                    piece[0].dirty = True
                else:
                    piece.mesh.is_visible = state

    @contextlib.contextmanager
    def _only(self, pieces: list):
        keep = {id(p) for p in pieces if not isinstance(p, tuple)}
        keep_slots = {(id(p[0]), p[1]) for p in pieces if isinstance(p, tuple)}
        others = [n for n in self.scene.mesh_nodes if n.mesh.is_visible and id(n) not in keep
                  and not any(n is g.node for g in self.avatar.groups)]
        others += [(g, i) for g in self.avatar.groups for i in range(len(g.poses)) if (id(g), i) not in keep_slots]
        with self._hidden(others):
            room, self._room_node = self._room_node, None   # no room layer either
            try:
                yield
            finally:
                self._room_node = room

    def close(self) -> None:
        self.renderer.delete()


def _room_mesh():
    """The static room (:data:`ROOM`) as one vertex-coloured mesh: one draw call."""
    import trimesh

    boxes = []
    for shape, size, position, colour in ROOM.values():
        box = trimesh.creation.box(extents=size)
        box.apply_translation(position)
        box.visual.vertex_colors = np.tile((np.asarray(colour) * 255).astype(np.uint8), (len(box.vertices), 1))
        boxes.append(box)
    return trimesh.util.concatenate(boxes)


def _look_rotation(direction: np.ndarray) -> np.ndarray:
    """(3, 3) rotation turning a light's local -Z onto ``direction``."""
    z = -direction / np.linalg.norm(direction)
    x = np.cross([0.0, 0.0, 1.0], z)
    x = x / np.linalg.norm(x) if np.linalg.norm(x) > 1e-6 else np.array([1.0, 0.0, 0.0])
    return np.stack([x, np.cross(z, x), z], axis=1)
