"""Renderer tests: offscreen OpenGL is chosen before anything imports OpenGL (see kagami.renderer.gl)."""
import sys
from pathlib import Path

from kagami.renderer.gl import pyrender_module

pyrender_module()
sys.path.insert(0, str(Path(__file__).resolve().parent))  # the browser helper


def pose_synthesiser():
    """The real pose synthesiser's core (skeleton messages as the pipeline makes them)."""
    from kagami.pose_synthesiser import service as pose

    return pose.build(pose.OPTIONS() if isinstance(pose.OPTIONS, type) else pose.OPTIONS)
