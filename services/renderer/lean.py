"""A leaner forward pass for pyrender: the same draws and GL state, fewer calls from Python.

pyrender's ``Renderer._forward_pass`` sets every uniform of a program for every primitive (camera,
ambient light, each light's direction, colour and intensity, the material) and looks each uniform's
location up again each time: ~20 PyOpenGL calls a primitive, most of them repeating what the program
already holds.  On Mesa's software rasteriser that Python work is a third of a frame.  This pass
draws what pyrender would, in pyrender's order (opaque nodes then translucent ones, farthest first)
with pyrender's programs, buffers and per-draw GL state, but sets a program's frame-wide uniforms
(V, P, camera position, lights) once per frame and caches uniform locations per program.  Uniform
values are state of the program object, so the picture is the same (``tests/renderer`` compares them
pixel for pixel).

It covers what kagami draws: untextured metallic-roughness materials, directional lights, no shadow
maps, triangles.  :func:`lean_supported` says whether a scene is inside that; the caller falls back
to pyrender's own pass when it is not.  It uses pyrender 0.1.45's internals (``_update_context``,
``_configure_forward_pass_viewport``, ``_get_camera_matrices``, ``_compute_max_n_lights``,
``_get_primitive_program``, ``_sorted_mesh_nodes``); :func:`lean_available` checks they are there.
"""
from __future__ import annotations

import ctypes

import numpy as np

_INTERNALS = ("_update_context", "_configure_forward_pass_viewport", "_get_camera_matrices", "_compute_max_n_lights",
              "_get_primitive_program", "_sorted_mesh_nodes")


def lean_available(inner) -> bool:
    """True when ``inner`` (a ``pyrender.Renderer``) has the internals this pass uses."""
    return all(callable(getattr(inner, name, None)) for name in _INTERNALS)


def lean_supported(pr, scene) -> bool:
    """True when every visible primitive and light of ``scene`` is one this pass draws as pyrender does."""
    if scene.spot_light_nodes or scene.point_light_nodes:
        return False
    for node in scene.mesh_nodes:
        if not node.mesh.is_visible:
            continue
        for prim in node.mesh.primitives:
            material = prim.material
            if (not isinstance(material, pr.MetallicRoughnessMaterial) or material.tex_flags
                    or material.wireframe or prim.mode != pr.constants.GLTF.TRIANGLES):
                return False
    return True


class _Uniforms:
    """Uniform locations of one program, looked up once (-1: the program does not use it)."""

    def __init__(self, program_id: int):
        self.program_id = program_id
        self.locations: dict[str, int] = {}

    def __call__(self, name: str) -> int:
        loc = self.locations.get(name)
        if loc is None:
            from OpenGL.GL import glGetUniformLocation   # loaded by then (see LeanPass)

            loc = self.locations[name] = int(glGetUniformLocation(self.program_id, name))
        return loc


class LeanPass:
    """Draw a pyrender scene into the current framebuffer (see the module doc).

    Args:
        pr: the pyrender module; inner: the ``pyrender.Renderer`` whose programs and buffers it uses.
    """

    def __init__(self, pr, inner):
        from OpenGL import GL   # after kagami.renderer.gl chose the platform (pyrender is loaded)

        self.pr, self.inner, self.GL = pr, inner, GL
        self._uniforms: dict[int, _Uniforms] = {}

    def _matrix(self, loc: int, value) -> None:
        if loc >= 0:
            self.GL.glUniformMatrix4fv(loc, 1, self.GL.GL_TRUE, np.asarray(value, dtype=np.float32))

    def _vec(self, loc: int, value) -> None:
        if loc >= 0:
            v = np.asarray(value, dtype=np.float32).reshape(-1)
            (self.GL.glUniform3fv if v.size == 3 else self.GL.glUniform4fv)(loc, 1, v)

    def _float(self, loc: int, value) -> None:
        if loc >= 0:
            self.GL.glUniform1f(loc, float(value))

    def _int(self, loc: int, value) -> None:
        if loc >= 0:
            self.GL.glUniform1i(loc, int(value))

    def _locations(self, program) -> _Uniforms:
        u = self._uniforms.get(id(program))
        if u is None or u.program_id != program._program_id:
            u = self._uniforms[id(program)] = _Uniforms(program._program_id)
        return u

    def draw(self, scene) -> None:
        """Clear, draw every visible mesh node, flush (no read-back)."""
        pr, inner, GL = self.pr, self.inner, self.GL
        flags = pr.RenderFlags.NONE
        inner._update_context(scene, flags)
        inner._configure_forward_pass_viewport(flags)
        GL.glClearColor(*scene.bg_color)
        GL.glClear(GL.GL_COLOR_BUFFER_BIT | GL.GL_DEPTH_BUFFER_BIT)
        GL.glEnable(GL.GL_MULTISAMPLE)
        V, P = inner._get_camera_matrices(scene)
        cam_pos = scene.get_pose(scene.main_camera_node)[:3, 3]
        lights = [(-scene.get_pose(n)[:3, 2], n.light.color, float(n.light.intensity))
                  for n in scene.light_nodes][:inner._compute_max_n_lights(flags)[0]]
        frame_set: set[int] = set()
        program = None
        for node in inner._sorted_mesh_nodes(scene):
            mesh = node.mesh
            if not mesh.is_visible:
                continue
            M = scene.get_pose(node)
            for primitive in mesh.primitives:
                wanted = inner._get_primitive_program(primitive, flags, pr.constants.ProgramFlags.USE_MATERIAL)
                if wanted is not program:
                    wanted._bind()
                    program = wanted
                loc = self._locations(program)
                if id(program) not in frame_set:
                    frame_set.add(id(program))
                    self._matrix(loc("V"), V)
                    self._matrix(loc("P"), P)
                    self._vec(loc("cam_pos"), cam_pos)
                    self._vec(loc("ambient_light"), scene.ambient_light)
                    self._int(loc("n_directional_lights"), len(lights))
                    self._int(loc("n_spot_lights"), 0)
                    self._int(loc("n_point_lights"), 0)
                    for i, (direction, colour, intensity) in enumerate(lights):
                        b = f"directional_lights[{i}]."
                        self._vec(loc(b + "direction"), direction)
                        self._vec(loc(b + "color"), colour)
                        self._float(loc(b + "intensity"), intensity)
                self._draw_primitive(GL, primitive, M, loc)
        if program is not None:
            program._unbind()
        GL.glFlush()

    def _draw_primitive(self, GL, primitive, M: np.ndarray, loc: _Uniforms) -> None:
        """What pyrender's ``_bind_and_draw_primitive`` does for an untextured metallic-roughness
        primitive: model matrix, material, blending, fill, culling, the instanced draw."""
        material = primitive.material
        self._matrix(loc("M"), M)
        primitive._bind()
        self._vec(loc("material.emissive_factor"), material.emissiveFactor)
        self._vec(loc("material.base_color_factor"), material.baseColorFactor)
        self._float(loc("material.metallic_factor"), material.metallicFactor)
        self._float(loc("material.roughness_factor"), material.roughnessFactor)
        GL.glEnable(GL.GL_BLEND)
        if material.alphaMode == "BLEND":
            GL.glBlendFunc(GL.GL_SRC_ALPHA, GL.GL_ONE_MINUS_SRC_ALPHA)
        else:
            GL.glBlendFunc(GL.GL_ONE, GL.GL_ZERO)
        GL.glPolygonMode(GL.GL_FRONT_AND_BACK, GL.GL_FILL)
        if material.doubleSided:
            GL.glDisable(GL.GL_CULL_FACE)
        else:
            GL.glEnable(GL.GL_CULL_FACE)
            GL.glCullFace(GL.GL_BACK)
        GL.glDisable(GL.GL_PROGRAM_POINT_SIZE)
        n_instances = 1 if primitive.poses is None else len(primitive.poses)
        if primitive.indices is not None:
            GL.glDrawElementsInstanced(primitive.mode, primitive.indices.size, GL.GL_UNSIGNED_INT,
                                       ctypes.c_void_p(0), n_instances)
        else:
            GL.glDrawArraysInstanced(primitive.mode, 0, len(primitive.positions), n_instances)
        primitive._unbind()
