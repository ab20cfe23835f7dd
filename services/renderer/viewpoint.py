"""The virtual viewpoint: a kagami camera (OpenCV pinhole, ``x_cam = R x_world + t``) as a
pyrender camera and pose.

OpenCV's camera looks along +Z with image y down; OpenGL's looks along -Z with y up, so the
camera-to-world pose is ``[R^T | C] @ diag(1, -1, -1, 1)`` with ``C = -R^T t``.  pyrender's
``IntrinsicsCamera`` maps a point to the continuous window coordinate ``fx X/Z + cx`` where pixel
``i`` spans ``[i, i + 1)``; kagami puts pixel centres at integers, so ``cx`` and ``cy`` get +0.5.
Lens distortion is not rendered (a virtual view is an ideal pinhole): compare with
``Camera.project(points, distort=False)``.
"""
from __future__ import annotations

import numpy as np

from kagami.runtime.cameras import Camera
from kagami.runtime.errors import ConfigError

_GL_FROM_CV = np.diag([1.0, -1.0, -1.0, 1.0])


def gl_pose(camera: Camera) -> np.ndarray:
    """(4, 4) camera-to-world pose in OpenGL's camera convention."""
    pose = np.eye(4)
    pose[:3, :3] = camera.R.T
    pose[:3, 3] = camera.center
    return pose @ _GL_FROM_CV


def gl_camera(pr, camera: Camera, znear: float = 0.05, zfar: float = 30.0):
    """A pyrender ``IntrinsicsCamera`` with ``camera``'s K (pixel centres at integers)."""
    K = camera.K
    return pr.IntrinsicsCamera(fx=K[0, 0], fy=K[1, 1], cx=K[0, 2] + 0.5, cy=K[1, 2] + 0.5,
                               znear=znear, zfar=zfar)


def viewpoint(width: int, height: int, eye=(-1.3, -2.0, 1.9), target=(0.0, -0.25, 0.95),
              focal: float = 1.0, rig=None, name: str | None = None) -> Camera:
    """The renderer's camera.

    Args:
        width, height: image size in pixels.
        eye, target: world points (metres) the virtual camera sits at and looks at.
        focal: focal length as a fraction of the image width (1.0: about 53 degrees across).
        rig, name: with ``name``, use that camera of ``rig`` instead (its pose and K, rescaled to
            ``width`` x ``height``), so the room is seen exactly as that camera sees the person.
    Raises:
        ConfigError for an unknown camera name or a degenerate eye/target.
    """
    if name:
        if rig is None or name not in rig.names:
            raise ConfigError(f"renderer viewpoint {name!r} is not a camera of the rig "
                              f"({', '.join(rig.names) if rig else 'no rig'}); give a camera name or 'free'")
        cam = rig[name]
        sx, sy = width / cam.image_size[0], height / cam.image_size[1]
        K = np.array(cam.K, dtype=np.float64)
        K[0] *= sx
        K[1] *= sy
        K[0, 2] = (cam.K[0, 2] + 0.5) * sx - 0.5
        K[1, 2] = (cam.K[1, 2] + 0.5) * sy - 0.5
        return Camera(name=f"view:{name}", image_size=(width, height), K=K, dist=[0] * 5, R=cam.R, t=cam.t)
    eye, target = np.asarray(eye, dtype=np.float64), np.asarray(target, dtype=np.float64)
    if eye.shape != (3,) or target.shape != (3,) or np.linalg.norm(target - eye) < 1e-3:
        raise ConfigError(f"renderer eye {eye.tolist()} and target {target.tolist()} must be two distinct "
                          "world points [x, y, z] in metres")
    return Camera.look_at("view", eye, target, image_size=(width, height), focal_px=focal * width)
