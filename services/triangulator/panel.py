"""The marker panel's pose from its markers' corners (paper §3.3, docs/design.md §1.4, config/panel.yaml).

The panel is a flat board carrying two ArUco markers.  Its frame: origin at the panel's centre,
x along its long side, y "up" on its face, z the normal out of the front (marker) face; metres.
Its pose is ``R`` (3×3, panel -> world: the columns are the panel's axes in the world) and
``position`` (3,), the panel's centre in the world.

Two estimators:

- ``method="triangulate"`` (default): every marker corner seen by two views or more is
  triangulated (the same rejecting :class:`~kagami.triangulator.triangulate.Triangulator` as the
  body points) and the panel model is fitted to those 3D corners by Kabsch (rigid, least squares).
  When only one view sees the panel, it falls back to that view's PnP pose.
- ``method="pnp"``: each view's pose from ``cv2.solvePnP`` (IPPE, all visible corners of the panel
  at once), fused over the views by the chordal mean of the rotations and the mean of positions.

Measured (tests/triangulator/test_panel.py, studio rig, 2 cameras, 0.3 px corner noise, 100 poses
turned ±90° and tilted 10-40°): triangulate + Kabsch 0.18° mean / 0.42° p95 angle error and 0.3 mm
position error; PnP fused 0.24° / 0.56° and 2.2 mm.  Hence the default.  The angle about the
normal follows config/panel.yaml:
counter-clockwise about the normal n, from h = normalise(Z_world × n) to the panel's x axis (h = world
+X projected onto the panel when n is near vertical).
"""
from __future__ import annotations

import dataclasses
import logging
from typing import Mapping, Sequence

import cv2
import numpy as np

from kagami.runtime.cameras import Camera
from kagami.runtime.errors import ConfigError, MessageError
from kagami.runtime.panel import PanelModel

from .triangulate import Triangulator

log = logging.getLogger(__name__)


@dataclasses.dataclass
class PanelPose:
    """position (3,) m, rotation (3, 3) panel -> world, residual_px RMS, views used, method."""

    position: np.ndarray
    rotation: np.ndarray
    residual_px: float
    views: list[str]
    method: str

    @property
    def normal(self) -> np.ndarray:
        return self.rotation[:, 2].copy()

    @property
    def angle_deg(self) -> float:
        return angle_about_normal(self.rotation)

    def to_body(self) -> dict:
        """The ``panel`` entry of an effectors message."""
        return {"position": self.position.tolist(), "rotation": self.rotation.tolist(),
                "normal": self.normal.tolist(), "angle_deg": float(self.angle_deg),
                "residual_px": float(self.residual_px), "views": list(self.views)}


def angle_about_normal(rotation: np.ndarray) -> float:
    """The panel's angle about its normal, degrees in (-180, 180] (config/panel.yaml's definition)."""
    x, n = rotation[:, 0], rotation[:, 2]
    h = np.cross([0.0, 0.0, 1.0], n)
    if np.linalg.norm(h) < 0.1:  # panel (nearly) flat: fall back to world +X in the panel plane
        h = np.array([1.0, 0.0, 0.0]) - n[0] * n
    h = h / np.linalg.norm(h)
    return float(np.degrees(np.arctan2(np.dot(np.cross(h, x), n), np.dot(h, x))))


def kabsch(model: np.ndarray, world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rigid fit ``world ≈ R @ model + p`` (least squares). (N, 3) each, N >= 3 -> R (3, 3), p (3,)."""
    mc, wc = model.mean(axis=0), world.mean(axis=0)
    H = (model - mc).T @ (world - wc)
    U, _, Vt = np.linalg.svd(H)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ D @ U.T
    return R, wc - R @ mc


def mean_rotation(rotations: Sequence[np.ndarray]) -> np.ndarray:
    """Chordal L2 mean of rotation matrices (the rotation nearest their sum)."""
    U, _, Vt = np.linalg.svd(np.sum(rotations, axis=0))
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    return U @ D @ Vt


def parse_markers(body: Mapping, ids: Sequence[int] | None) -> dict[int, np.ndarray]:
    """The panel's markers of one ``markers/<cam>`` body: {id: (4, 2) pixels}; other ids ignored
    (``ids`` None: every marker).

    Raises:
        MessageError: the body has no ``markers`` list or a marker's corners are not 4 [u, v] pairs.
    """
    markers = body.get("markers") if isinstance(body, Mapping) else None
    if not isinstance(markers, list):
        raise MessageError("markers message has no 'markers' list; expected {camera, markers: "
                           "[{id, corners: [[u, v] x4]}]} (docs/contracts.md)")
    out = {}
    for m in markers:
        try:
            mid = int(m["id"])
            if ids is not None and mid not in ids:
                continue
            c = np.asarray(m["corners"], dtype=np.float64)
        except (KeyError, TypeError, ValueError) as exc:
            raise MessageError(f"markers message: malformed marker {m!r:.80}: {exc}; each marker is "
                               "{id: int, corners: [[u, v] x4]}") from exc
        if c.shape != (4, 2) or not np.isfinite(c).all():
            raise MessageError(f"markers message: marker {mid} has corners of shape {c.shape}; "
                               "expected 4 finite [u, v] pairs")
        out[mid] = c
    return out


class PanelEstimator:
    """Panel pose from the marker corners seen by several cameras.

    Args:
        cameras: the rig's cameras (views are matched by name).
        model: the panel geometry.
        method: "triangulate" (corners triangulated, Kabsch fit) or "pnp" (per-view PnP, fused).
        max_reprojection_px: view rejection threshold for the triangulated corners.
    """

    def __init__(self, cameras: Sequence[Camera], model: PanelModel, method: str = "triangulate",
                 max_reprojection_px: float = 3.0):
        if method not in ("triangulate", "pnp"):
            raise ConfigError(f"panel method must be 'triangulate' or 'pnp', got {method!r}")
        self.cameras = {c.name: c for c in cameras}
        self.model = model
        self.method = method
        self.triangulator = Triangulator(list(cameras), max_reprojection_px=max_reprojection_px)
        self.ids = sorted(model.corners)

    def estimate(self, views: Mapping[str, Mapping[int, np.ndarray]]) -> PanelPose | None:
        """Pose from {camera: {marker id: (4, 2) pixels}}; None when no view sees the panel."""
        views = {c: m for c, m in views.items() if m and c in self.cameras}
        if not views:
            return None
        if self.method == "triangulate":
            pose = self._triangulated(views)
            if pose is not None:
                return pose
        return self._pnp_fused(views)

    # --- triangulated corners + Kabsch ----------------------------------------------------------
    def _triangulated(self, views) -> PanelPose | None:
        names = self.triangulator.names
        px = np.full((4 * len(self.ids), len(names), 2), np.nan)
        for v, name in enumerate(names):
            for i, mid in enumerate(self.ids):
                if mid in views.get(name, {}):
                    px[4 * i:4 * i + 4, v] = views[name][mid]
        tri = self.triangulator.solve(px)
        ok = tri.present
        if ok.sum() < 3:
            return None
        model = np.concatenate([self.model.corners[mid] for mid in self.ids])
        R, p = kabsch(model[ok], tri.points[ok])
        used = [names[v] for v in np.flatnonzero(tri.used.any(axis=0))]
        return PanelPose(position=p, rotation=R, residual_px=self._residual(R, p, views, used),
                         views=used, method="triangulate")

    # --- per-view PnP, fused --------------------------------------------------------------------
    def view_pose(self, camera: str, markers: Mapping[int, np.ndarray]) -> tuple[np.ndarray, np.ndarray] | None:
        """One view's panel pose by solvePnP: (R panel->world, position) or None if it fails."""
        cam = self.cameras[camera]
        obj = np.concatenate([self.model.corners[m] for m in sorted(markers)])
        img = np.concatenate([markers[m] for m in sorted(markers)])
        flag = cv2.SOLVEPNP_IPPE_SQUARE if len(markers) == 1 else cv2.SOLVEPNP_IPPE
        if len(markers) == 1:  # IPPE_SQUARE wants the marker centred at the origin, side along x/y
            centre = obj.mean(axis=0)
            obj = obj - centre
        else:
            centre = np.zeros(3)
        ok, rvec, tvec = cv2.solvePnP(obj, img, cam.K, cam.dist, flags=flag)
        if not ok:
            return None
        ok, rvec, tvec = cv2.solvePnP(obj, img, cam.K, cam.dist, rvec, tvec, True, cv2.SOLVEPNP_ITERATIVE)
        Rc = cv2.Rodrigues(rvec)[0]              # panel -> camera
        R = cam.R.T @ Rc                          # panel -> world
        origin_cam = tvec.reshape(3) - Rc @ centre
        return R, cam.R.T @ (origin_cam - cam.t)

    def _pnp_fused(self, views) -> PanelPose | None:
        poses = {c: self.view_pose(c, m) for c, m in views.items()}
        poses = {c: p for c, p in poses.items() if p is not None}
        if not poses:
            return None
        R = mean_rotation([p[0] for p in poses.values()])
        pos = np.mean([p[1] for p in poses.values()], axis=0)
        used = sorted(poses)
        return PanelPose(position=pos, rotation=R, residual_px=self._residual(R, pos, views, used),
                         views=used, method="pnp")

    def _residual(self, R, p, views, used) -> float:
        errs = []
        for name in used:
            for mid, px in views.get(name, {}).items():
                proj = self.cameras[name].project(self.model.corners[mid] @ R.T + p)
                errs.append(np.linalg.norm(proj - px, axis=1))
        return float(np.sqrt(np.mean(np.concatenate(errs) ** 2))) if errs else float("nan")
