"""A cheaper fragment shader for pyrender: Lambert diffuse under the same lights, no specular.

pyrender's own ``mesh.frag`` is a full metallic-roughness PBR shader; on Mesa's software
rasteriser its per-pixel cost is most of a frame.  This one keeps pyrender's uniforms, vertex
shader, material colour, vertex colours, ambient light and gamma (colours are linear, the output is
raised to 1/2.2, as pyrender does) and drops the specular term, so a matte scene looks the same
but for highlights.  Uniforms it does not declare are skipped by pyrender without complaint.
"""
from __future__ import annotations

import hashlib
import os
import pathlib
import shutil
import tempfile

LAMBERT_FRAG = r"""#version 330 core
struct DirectionalLight { vec3 color; float intensity; vec3 direction; };
struct Material {
    vec3 emissive_factor;
#ifdef USE_METALLIC_MATERIAL
    vec4 base_color_factor;
    float metallic_factor;
    float roughness_factor;
#endif
#ifdef USE_GLOSSY_MATERIAL
    vec4 diffuse_factor;
    vec3 specular_factor;
    float glossiness_factor;
#endif
};
uniform Material material;
uniform DirectionalLight directional_lights[MAX_DIRECTIONAL_LIGHTS];
uniform int n_directional_lights;
uniform vec3 ambient_light;
in vec3 frag_position;
#ifdef NORMAL_LOC
in vec3 frag_normal;
#endif
#ifdef COLOR_0_LOC
in vec4 color_multiplier;
#endif
out vec4 frag_color;

void main()
{
    vec4 base_color = vec4(1.0);
#ifdef USE_METALLIC_MATERIAL
    base_color = material.base_color_factor;
#endif
#ifdef USE_GLOSSY_MATERIAL
    base_color = material.diffuse_factor;
#endif
    vec3 light = ambient_light;
#ifdef NORMAL_LOC
    vec3 n = normalize(frag_normal);
    for (int i = 0; i < n_directional_lights; i++) {
        vec3 l = normalize(-directional_lights[i].direction);
        light += (0.96 / 3.14159265) * max(dot(n, l), 0.0) *
                 directional_lights[i].color * directional_lights[i].intensity;
    }
#else
    light = vec3(1.0);
#endif
    vec4 color = vec4(base_color.rgb * light, 1.0);
#ifdef COLOR_0_LOC
    color *= color_multiplier;
#endif
    frag_color = clamp(vec4(pow(color.rgb, vec3(1.0 / 2.2)), base_color.a), 0.0, 1.0);
}
"""


def lambert_shader_dir() -> str:
    """A folder holding pyrender's shaders with ``mesh.frag`` replaced by :data:`LAMBERT_FRAG`.

    One folder per user and content (pyrender's shaders and this one, hashed), in the temp folder:
    every renderer process of every run shares it, so none leaves a folder behind (it used to be
    one new folder per process).  Built under a private name and renamed into place, so processes
    starting together never read a half-written folder.
    """
    global _DIR
    if _DIR is None:
        import pyrender

        source = os.path.join(os.path.dirname(pyrender.__file__), "shaders")
        files = {name: pathlib.Path(source, name).read_bytes() for name in sorted(os.listdir(source))}
        files["mesh.frag"] = LAMBERT_FRAG.encode()
        digest = hashlib.sha256(b"".join(n.encode() + b"\0" + data for n, data in files.items())).hexdigest()[:16]
        folder = os.path.join(tempfile.gettempdir(), f"kagami-shaders-{os.getuid()}-{digest}")
        if not os.path.isfile(os.path.join(folder, "mesh.frag")):
            building = tempfile.mkdtemp(prefix="kagami-shaders-building-")
            for name, data in files.items():
                with open(os.path.join(building, name), "wb") as f:
                    f.write(data)
            try:
                os.rename(building, folder)
            except OSError:              # another process put it there first: theirs is the same
                if os.path.isfile(os.path.join(folder, "mesh.frag")):
                    shutil.rmtree(building, ignore_errors=True)
                else:                    # something else holds the name: use this process's own
                    folder = building
        _DIR = folder
    return _DIR


_DIR: str | None = None


def use_lambert(offscreen_renderer) -> bool:
    """Make ``offscreen_renderer`` (a pyrender.OffscreenRenderer) draw meshes with the Lambert
    shader; False when its internals are not what this pyrender version is known to have."""
    from pyrender.shader_program import ShaderProgramCache

    inner = getattr(offscreen_renderer, "_renderer", None)
    if inner is None or not hasattr(inner, "_program_cache"):
        return False
    inner._program_cache = ShaderProgramCache(shader_dir=lambert_shader_dir())
    return True
