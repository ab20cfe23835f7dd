"""The camera model shared by every service (docs/design.md §4): load, validate, project, undistort, rays.

Conventions: OpenCV pinhole model with distortion ``(k1, k2, p1, p2, k3)``; extrinsics map world to
camera, ``x_cam = R @ x_world + t``; world frame in metres, +Z up.  Pixel coordinates put the centre
of the top-left pixel at (0, 0).  NaN means "not seen" in every array.

A file holds all cameras of a rig::

    cameras:
      - name: cam0
        image_size: [640, 480]
        K: [[600, 0, 319.5], [0, 600, 239.5], [0, 0, 1]]
        dist: [-0.05, 0, 0, 0, 0]
        R: [[1, 0, 0], [0, 0, -1], [0, 1, 0]]
        t: [0.0, 1.4, 1.3]
"""
from __future__ import annotations

import dataclasses
import logging
import re
from pathlib import Path
from typing import Iterable, Sequence

import cv2
import numpy as np
import yaml

from .errors import CalibrationError
from .yamlfile import load_yaml

log = logging.getLogger(__name__)

_REQUIRED = ("name", "image_size", "K", "dist", "R", "t")


def _natural_key(name: str):
    """Sort ``cam2`` before ``cam10`` (names are not sorted as plain strings)."""
    return [int(p) if p.isdigit() else p for p in re.split(r"(\d+)", name)]


@dataclasses.dataclass
class Camera:
    """One calibrated view.

    Attributes:
        name: unique name, also the topic suffix (``frames/<name>``).
        image_size: (width, height) in pixels.
        K: (3, 3) intrinsic matrix.
        dist: (5,) distortion coefficients k1 k2 p1 p2 k3.
        R: (3, 3) rotation world -> camera.
        t: (3,) translation world -> camera, metres.
    """

    name: str
    image_size: tuple[int, int]
    K: np.ndarray
    dist: np.ndarray
    R: np.ndarray
    t: np.ndarray

    def __post_init__(self) -> None:
        self.K = np.asarray(self.K, dtype=np.float64).reshape(3, 3)
        self.dist = np.asarray(self.dist, dtype=np.float64).reshape(-1)
        if self.dist.size < 5:
            self.dist = np.concatenate([self.dist, np.zeros(5 - self.dist.size)])
        self.R = np.asarray(self.R, dtype=np.float64).reshape(3, 3)
        self.t = np.asarray(self.t, dtype=np.float64).reshape(3)
        self.image_size = (int(self.image_size[0]), int(self.image_size[1]))
        self._rvec = cv2.Rodrigues(self.R)[0]

    # --- geometry -------------------------------------------------------------------------
    @property
    def center(self) -> np.ndarray:
        """(3,) camera centre in the world frame, metres."""
        return -self.R.T @ self.t

    @property
    def forward(self) -> np.ndarray:
        """(3,) unit viewing direction (camera +Z) in the world frame."""
        return self.R[2].copy()

    @property
    def focal_px(self) -> float:
        """Mean focal length (fx + fy) / 2, pixels: a size of s metres at depth z is about
        ``focal_px * s / z`` pixels."""
        return float(self.K[0, 0] + self.K[1, 1]) / 2

    @property
    def projection_matrix(self) -> np.ndarray:
        """(3, 4) ``K [R | t]`` (ignores distortion)."""
        return self.K @ np.hstack([self.R, self.t[:, None]])

    def world_to_camera(self, points: np.ndarray) -> np.ndarray:
        """(N, 3) world points -> (N, 3) camera-frame points."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        return points @ self.R.T + self.t

    def project(self, points: np.ndarray, distort: bool = True) -> np.ndarray:
        """Project world points to pixels.

        Args:
            points: (N, 3) world points, metres (NaN rows stay NaN).
            distort: apply the lens distortion (True for real image coordinates).
        Returns:
            (N, 2) pixel coordinates; points behind the camera are NaN.
        """
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        out = np.full((len(points), 2), np.nan)
        cam = self.world_to_camera(points)
        ok = np.isfinite(cam).all(axis=1) & (cam[:, 2] > 1e-6)
        if not ok.any():
            return out
        if distort and np.any(self.dist):
            px, _ = cv2.projectPoints(points[ok], self._rvec, self.t, self.K, self.dist)
            out[ok] = px.reshape(-1, 2)
        else:
            uvw = cam[ok] @ self.K.T
            out[ok] = uvw[:, :2] / uvw[:, 2:3]
        return out

    def undistort(self, pixels: np.ndarray) -> np.ndarray:
        """(N, 2) distorted pixels -> (N, 2) normalised image coordinates (x/z, y/z), NaN kept."""
        pixels = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        out = np.full_like(pixels, np.nan)
        ok = np.isfinite(pixels).all(axis=1)
        if ok.any():
            out[ok] = cv2.undistortPoints(pixels[ok].reshape(-1, 1, 2), self.K, self.dist).reshape(-1, 2)
        return out

    def rays(self, pixels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Back-project pixels to world rays.

        Args:
            pixels: (N, 2) pixel coordinates (distorted, as seen in the image).
        Returns:
            origins (N, 3) (the camera centre) and unit directions (N, 3) in the world frame.
        """
        norm = self.undistort(pixels)
        dirs_cam = np.concatenate([norm, np.ones((len(norm), 1))], axis=1)
        dirs = dirs_cam @ self.R  # R.T @ d for each row
        dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
        origins = np.broadcast_to(self.center, dirs.shape).copy()
        return origins, dirs

    def in_image(self, pixels: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """(N,) bool: pixel lies inside the image (by ``margin`` px), False for NaN."""
        pixels = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        w, h = self.image_size
        with np.errstate(invalid="ignore"):
            return (
                (pixels[:, 0] >= -0.5 + margin) & (pixels[:, 0] <= w - 0.5 - margin)
                & (pixels[:, 1] >= -0.5 + margin) & (pixels[:, 1] <= h - 0.5 - margin)
            )

    # --- (de)serialisation ----------------------------------------------------------------
    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "image_size": list(self.image_size),
            "K": self.K.tolist(),
            "dist": self.dist.tolist(),
            "R": self.R.tolist(),
            "t": self.t.tolist(),
        }

    @classmethod
    def from_dict(cls, d: dict, where: str = "cameras") -> "Camera":
        missing = [k for k in _REQUIRED if k not in d]
        if missing:
            raise CalibrationError(
                f"{where}: camera {d.get('name', '?')!r} is missing {', '.join(missing)}; "
                f"every camera needs {', '.join(_REQUIRED)} (docs/design.md §4)")
        try:
            cam = cls(name=str(d["name"]), image_size=tuple(d["image_size"]), K=d["K"],
                      dist=d["dist"], R=d["R"], t=d["t"])
        except (ValueError, TypeError) as exc:
            raise CalibrationError(f"{where}: camera {d.get('name')!r} has a malformed value: {exc}") from exc
        if not np.allclose(cam.R @ cam.R.T, np.eye(3), atol=1e-4) or np.linalg.det(cam.R) < 0:
            raise CalibrationError(f"{where}: camera {cam.name!r}: R is not a rotation matrix")
        if cam.K[0, 0] <= 0 or cam.K[1, 1] <= 0:
            raise CalibrationError(f"{where}: camera {cam.name!r}: K has a non-positive focal length")
        return cam

    @classmethod
    def look_at(cls, name: str, eye: Sequence[float], target: Sequence[float],
                image_size=(640, 480), focal_px: float = 600.0,
                dist: Sequence[float] = (0, 0, 0, 0, 0), up=(0.0, 0.0, 1.0)) -> "Camera":
        """A camera at ``eye`` looking at ``target`` (world, metres), image +y pointing down."""
        eye, target, up = (np.asarray(v, dtype=np.float64) for v in (eye, target, up))
        z = target - eye
        z /= np.linalg.norm(z)
        x = np.cross(z, up)
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        R = np.stack([x, y, z])
        w, h = image_size
        K = [[focal_px, 0, (w - 1) / 2], [0, focal_px, (h - 1) / 2], [0, 0, 1]]
        return cls(name=name, image_size=(w, h), K=K, dist=dist, R=R, t=-R @ eye)


class CameraRig:
    """All cameras of one setup, in a stable natural order (``cam2`` before ``cam10``)."""

    def __init__(self, cameras: Iterable[Camera], source: str = "<memory>"):
        cams = list(cameras)
        names = [c.name for c in cams]
        if len(set(names)) != len(names):
            raise CalibrationError(f"{source}: camera names must be unique, got {names}")
        self.cameras = sorted(cams, key=lambda c: _natural_key(c.name))
        self.source = source

    def __iter__(self):
        return iter(self.cameras)

    def __len__(self) -> int:
        return len(self.cameras)

    def __getitem__(self, name: str) -> Camera:
        for c in self.cameras:
            if c.name == name:
                return c
        raise KeyError(f"no camera {name!r} in {self.source} (cameras: {self.names})")

    @property
    def names(self) -> list[str]:
        return [c.name for c in self.cameras]

    def to_dict(self) -> dict:
        return {"cameras": [c.to_dict() for c in self.cameras]}

    def save(self, path: str | Path) -> None:
        Path(path).write_text(yaml.safe_dump(self.to_dict(), sort_keys=False, default_flow_style=None))

    @classmethod
    def from_dict(cls, doc: dict, source: str = "<memory>") -> "CameraRig":
        if not isinstance(doc, dict) or not isinstance(doc.get("cameras"), list) or not doc["cameras"]:
            raise CalibrationError(f"{source}: expected a top-level 'cameras:' list with at least one camera")
        from .schemas import validate_document  # local import: schemas import nothing of ours
        validate_document("cameras", doc, where=source, error=CalibrationError)
        return cls([Camera.from_dict(d, where=source) for d in doc["cameras"]], source=source)

    @classmethod
    def load(cls, path: str | Path) -> "CameraRig":
        """Load and validate a cameras YAML file (raises CalibrationError naming the file)."""
        path = Path(path)
        doc = load_yaml(path, "camera calibration file", error=CalibrationError,
                        hint="run `kagami calibrate cameras` or point --cameras at a cameras.yaml")
        return cls.from_dict(doc, source=str(path))
