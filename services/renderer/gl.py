"""Offscreen OpenGL for pyrender, set up before anything imports OpenGL.

- ``PYOPENGL_PLATFORM`` must be set before the first OpenGL import: ``osmesa`` (Mesa's software
  renderer, Debian ``libosmesa6``; the default here) or ``egl``; an existing value is kept.
- With OSMesa, PyOpenGL returns a new pointer object for the current context on every call, so
  pyrender's shader cache (keyed by context) never hits and every frame recompiles its shaders;
  a ``c_void_p`` return type makes the pointer compare equal.
- numpy 2 removed ``np.infty``, which pyrender uses for scene bounds: an alias restores it.

Call :func:`pyrender_module` instead of ``import pyrender``.
"""
from __future__ import annotations

import ctypes
import logging
import os
import sys

import numpy as np

from kagami.runtime.errors import ConfigError

log = logging.getLogger(__name__)

_PYRENDER = None


def pyrender_module(platform: str | None = None, threads: int | None = None):
    """The ``pyrender`` module, imported once with the offscreen fixes applied.

    Args:
        platform: ``osmesa`` or ``egl`` (None: ``$PYOPENGL_PLATFORM``, else osmesa).
        threads: llvmpipe's rasteriser threads (``LP_NUM_THREADS``; 0: draw in the calling thread,
            which waits for no other thread when the machine is busy; None: Mesa's default, one per
            core).  Only the first call decides.
    Raises:
        ConfigError when the GL libraries are missing (with the packages to install).
    """
    global _PYRENDER
    if _PYRENDER is not None:
        return _PYRENDER
    if threads is not None:
        os.environ.setdefault("LP_NUM_THREADS", str(int(threads)))
    chosen = os.environ.setdefault("PYOPENGL_PLATFORM", platform or "osmesa")
    loaded = sys.modules.get("OpenGL.platform")
    if loaded is not None and chosen == "osmesa" and not hasattr(getattr(loaded, "PLATFORM", None), "OSMesa"):
        raise ConfigError("OpenGL was imported before kagami.renderer.gl chose the offscreen platform, so it "
                          f"uses {type(loaded.PLATFORM).__name__}; import kagami.renderer first, or set "
                          "PYOPENGL_PLATFORM=osmesa in the environment")
    if not hasattr(np, "infty"):
        np.infty = np.inf
    try:
        import OpenGL.platform
        import pyrender
    except (ImportError, OSError) as exc:
        raise ConfigError(f"pyrender cannot load offscreen OpenGL ({exc}); install Debian's libosmesa6, "
                          "libgl1 and libxrender1 (bash scripts/setup.sh does)") from exc
    if os.environ["PYOPENGL_PLATFORM"] == "osmesa":
        getter = getattr(OpenGL.platform.PLATFORM, "GetCurrentContext", None)
        if getter is not None and hasattr(getter, "restype"):
            getter.restype = ctypes.c_void_p  # the shader cache hits (see the module doc)
    _PYRENDER = pyrender
    return pyrender
