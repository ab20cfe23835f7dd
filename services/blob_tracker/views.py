"""How a camera sees the seated user: which image side is the person's left, where the face is.

All from the calibration (docs/contracts.md: the user sits at the origin, faces -Y, their own left
is +X), never hard-coded per camera.
"""
from __future__ import annotations

import math

import numpy as np


def side_sign(camera) -> float:
    """+1 if the person's own left appears at larger u (image right) in this camera, else -1.

    Projects the world points (+0.2, 0, 1.0) (person's left) and (-0.2, 0, 1.0) (person's right);
    the person faces -Y and their left is +X (docs/contracts.md).
    """
    px = camera.project(np.array([[0.2, 0.0, 1.0], [-0.2, 0.0, 1.0]]))
    if not np.isfinite(px).all():
        return 1.0
    return 1.0 if px[0, 0] > px[1, 0] else -1.0


def face_prior(camera, face_point=(0.0, -0.12, 1.19), radii=(0.062, 0.082)):
    """Where and how big the face of a seated user in the rest pose appears in this camera.

    Returns:
        ((2,) pixel [u, v], expected area in px) or None if it does not project into the image.
    """
    p = np.asarray(face_point, float)[None]
    uv = camera.project(p)[0]
    if not np.isfinite(uv).all():
        return None
    depth = float(camera.world_to_camera(p)[0, 2])
    f = camera.focal_px
    area = math.pi * (f * radii[0] / depth) * (f * radii[1] / depth)
    return uv, area


def working_size(camera, scale: float, min_area_px: float, min_face_px: float) -> tuple[float, float]:
    """(scale, min_area_px) for this camera: the configured ones, unless the calibration says a
    face at the seat (:func:`face_prior`) would cover fewer than ``min_face_px`` working pixels
    (a far or low-resolution camera, e.g. a room rig 5 m from the user: a face of 260 px, a hand
    edge-on of 30-40 px).  Then the segmentation works at full resolution (a reduced image blends a
    small hand into its surroundings until its colour is no longer skin) and the smallest blob is
    4 % of that face (a hand seen edge-on there), so the size rule scales with the rig, not with
    one rig's pixels."""
    prior = face_prior(camera)
    if prior is None or min_face_px <= 0:
        return scale, min_area_px
    area = float(prior[1])
    if area * scale * scale >= min_face_px:
        return scale, min_area_px
    return 1.0, min(min_area_px, max(8.0, 0.04 * area))


def lateral_fn(camera, plane_y: float = -0.3, centre_x: float = 0.0):
    """pixels (K, 2) -> (K,) the person-left coordinate X - ``centre_x`` (metres, +X = the person's
    own left) where each pixel's ray meets the frontal plane ``y = plane_y`` (the working space in
    front of a seated user, docs/contracts.md; a user found elsewhere moves both, see
    :mod:`.face_search`); NaN where the ray runs parallel to it or away from it.

    Works for oblique views too, where both hands can lie on one side of the face in the image.
    """
    def lateral(pixels: np.ndarray) -> np.ndarray:
        o, d = camera.rays(np.asarray(pixels, float).reshape(-1, 2))
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (plane_y - o[:, 1]) / d[:, 1]
            x = o[:, 0] + t * d[:, 0]
        return np.where(np.isfinite(t) & (t > 0), x - centre_x, np.nan)
    return lateral
