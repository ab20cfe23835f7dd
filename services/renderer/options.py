"""The typed options of the renderer and of the live view (resolved by the runtime from the graph
and ``--set``)."""
from __future__ import annotations

import dataclasses
from typing import ClassVar

from kagami.runtime.errors import ConfigError


@dataclasses.dataclass(frozen=True)
class Options:
    width: int = 640                        # rendered picture width (pixels)
    height: int = 480                       # rendered picture height (pixels)
    viewpoint: str = "free"                 # "free" (eye/target/focal below) or a camera name of the rig
    eye: list = dataclasses.field(default_factory=lambda: [-1.3, -2.0, 1.9])   # free viewpoint: where (m)
    target: list = dataclasses.field(default_factory=lambda: [0.0, -0.25, 0.95])  # ... looking at (m)
    focal: float = 1.0                      # free viewpoint focal length, as a fraction of the width
    room: bool = True                       # draw the static room (floor, back wall, chair)
    platform: str | None = None             # OpenGL offscreen platform: osmesa | egl (None: osmesa)
    gl_threads: int | None = 0              # llvmpipe rasteriser threads (0: in the renderer's own thread,
                                            #   best beside the busy pipeline; None: one per core)
    shading: str = "lambert"                # lambert (diffuse, cheaper per pixel) | pbr (pyrender's own)
    jpeg_quality: int = 80                  # JPEG quality of `view` (1..100)
    video: str | None = None                # write every rendered picture to this video file (.mp4, .avi)
    video_fps: float = 30.0                 # the video's frame rate (frames per second)
    idle_s: float = 1.0                     # a skeleton (else a scene, else frames) seen this recently
                                            #   decides when to render (seconds)
    stale_s: float = 2.0                    # no skeleton this long: the room is drawn without the avatar (s)

    # options the live view took with it when it left the renderer: named in the error for an old config
    MOVED: ClassVar[dict] = {"web": "live-view", "web_host": "live-view", "web_port": "live-view",
                             "camera_fps": "live-view", "camera_width": "live-view"}

    def __post_init__(self):
        if self.width < 16 or self.height < 16 or self.width > 4096 or self.height > 4096:
            raise ConfigError(f"renderer width x height {self.width}x{self.height}: give 16..4096 pixels each")
        if not 1 <= self.jpeg_quality <= 100:
            raise ConfigError(f"renderer jpeg_quality {self.jpeg_quality}: give 1..100")
        for name in ("eye", "target"):
            value = getattr(self, name)
            if len(value) != 3 or not all(isinstance(v, (int, float)) for v in value):
                raise ConfigError(f"renderer {name} {value!r}: give [x, y, z] in metres")
        if self.video_fps <= 0 or self.idle_s <= 0 or self.stale_s <= 0:
            raise ConfigError("renderer video_fps, idle_s and stale_s must be positive")


@dataclasses.dataclass(frozen=True)
class LiveOptions:
    """The live view's (service ``live-view``: the web page)."""

    web_host: str = "127.0.0.1"             # where the live view listens
    web_port: int = 8080                    # its port (0: any free port, logged)
    camera_fps: float = 15.0                # at most this many pictures/s per camera per browser
    camera_width: int = 480                 # camera pictures scaled to this width (0: as captured)
    jpeg_quality: int = 80                  # JPEG quality of the camera pictures (1..100)
    stale_s: float = 2.0                    # an input silent this long is reported missing (seconds)

    def __post_init__(self):
        if not 0 <= self.web_port <= 65535:
            raise ConfigError(f"live-view web_port {self.web_port}: give 0..65535 (0: any free port)")
        if not 1 <= self.jpeg_quality <= 100:
            raise ConfigError(f"live-view jpeg_quality {self.jpeg_quality}: give 1..100")
        if self.stale_s <= 0 or self.camera_width < 0:
            raise ConfigError("live-view stale_s must be positive and camera_width >= 0")
