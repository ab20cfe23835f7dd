"""The static room of the synthetic studio, ray-cast once per camera (numpy, vectorised).

The room (``config/studio/scene.yaml``, ``room:``) is a back wall, side walls and a floor (planes),
axis-aligned boxes (desk, shelf, clutter, a poster) and vertical cylinders (mug, plant pot), each
with a BGR colour and a texture (``plain``, ``wood``, ``cardboard``).  Every pixel centre (integer
coordinates, lens distortion included) is cast as a ray; the nearest hit gives the pixel's colour,
Lambert-shaded from one directional light, and its depth (camera z, metres), which the performer
is depth-tested against (so the desk hides what is below its top, clutter hides what is behind it).
"""
from __future__ import annotations

import dataclasses
import logging

import cv2
import numpy as np

from kagami.runtime.cameras import Camera
from kagami.runtime.errors import ConfigError

log = logging.getLogger(__name__)

_FAR = np.float32(1e6)


@dataclasses.dataclass
class RoomView:
    """One camera's view of the empty room.

    Attributes:
        image: uint8 (H, W, 3) BGR, shaded, without noise.
        depth: float32 (H, W) camera-frame z of the nearest room surface, metres (1e6 = nothing).
        rays: float32 (H, W, 2) normalised image coordinates (x/z, y/z) of every pixel centre.
        object_ids: int16 (H, W) index into ``names`` of the object each pixel shows (-1 = none).
        names: the room's object names.
    """

    image: np.ndarray
    depth: np.ndarray
    rays: np.ndarray
    object_ids: np.ndarray
    names: list[str]


def pixel_rays(cam: Camera) -> np.ndarray:
    """float32 (H, W, 2) normalised, undistorted coordinates (x/z, y/z) of every pixel centre."""
    w, h = cam.image_size
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    pts = np.stack([u.ravel(), v.ravel()], axis=1).reshape(-1, 1, 2)
    norm = cv2.undistortPoints(pts, cam.K, cam.dist, None, None, None,
                               (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-9))
    return norm.reshape(h, w, 2).astype(np.float32)


def _texture(kind: str, hit: np.ndarray, normal_axis: np.ndarray, seed: int) -> np.ndarray:
    """(N,) brightness factor of a texture at world points ``hit`` (N, 3)."""
    x, y, z = hit[:, 0], hit[:, 1], hit[:, 2]
    ph = (seed * 0.6180339) % 1.0 * 2 * np.pi
    if kind == "wood":          # grain along x (or z on vertical faces), wavy rings
        along = np.where(normal_axis == 0, z, x)
        across = np.where(normal_axis == 2, y, np.where(normal_axis == 0, y, z))
        rings = np.sin(2 * np.pi * (across * 55 + 0.35 * np.sin(along * 9 + ph)) + ph)
        return 1.0 + 0.07 * rings + 0.03 * np.sin(along * 140 + across * 30)
    if kind == "cardboard":     # faint corrugation
        return 1.0 + 0.03 * np.sin(2 * np.pi * (x + z) * 80 + ph)
    # plain: very low-frequency unevenness, so walls are not flat
    return 1.0 + 0.025 * np.sin(x * 3.1 + ph) * np.sin(z * 2.3 + 1.7 * ph) + 0.01 * np.sin(y * 5 + x * 4)


def _hit_plane(o, d, axis: int, value: float):
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (value - o[axis]) / d[:, axis]
    t = np.where(t > 1e-6, t, np.inf)
    return t


def _hit_box(o, d, lo, hi):
    """Slab test: (t (N,), hit-face axis (N,) int) of rays o + t d against an axis-aligned box."""
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        t1 = (lo - o) * inv
        t2 = (hi - o) * inv
    tmin = np.minimum(t1, t2)
    tmax = np.maximum(t1, t2)
    tmin = np.nan_to_num(tmin, nan=-np.inf)
    tmax = np.nan_to_num(tmax, nan=np.inf)
    axis = np.argmax(tmin, axis=1)
    tn = tmin.max(axis=1)
    tf = tmax.min(axis=1)
    ok = (tn <= tf) & (tn > 1e-6)
    return np.where(ok, tn, np.inf), axis


def _hit_cylinder(o, d, base, radius, height):
    """Vertical cylinder (side + top cap): (t (N,), normals (N, 3))."""
    ox, oy = o[0] - base[0], o[1] - base[1]
    a = d[:, 0] ** 2 + d[:, 1] ** 2
    b = 2 * (ox * d[:, 0] + oy * d[:, 1])
    c = ox ** 2 + oy ** 2 - radius ** 2
    disc = b * b - 4 * a * c
    with np.errstate(invalid="ignore", divide="ignore"):
        ts = (-b - np.sqrt(disc)) / (2 * a)
    zs = o[2] + ts * d[:, 2]
    side = (disc >= 0) & (ts > 1e-6) & (zs >= base[2]) & (zs <= base[2] + height)
    ts = np.where(side, ts, np.inf)
    tc = _hit_plane(o, d, 2, base[2] + height)
    hx = o[0] + tc * d[:, 0] - base[0]
    hy = o[1] + tc * d[:, 1] - base[1]
    with np.errstate(invalid="ignore"):
        cap = np.isfinite(tc) & (hx ** 2 + hy ** 2 <= radius ** 2)
    tc = np.where(cap, tc, np.inf)
    t = np.minimum(ts, tc)
    hit = o + np.where(np.isfinite(t), t, 0)[:, None] * d
    n = np.zeros_like(d)
    n[:, 0] = (hit[:, 0] - base[0]) / radius
    n[:, 1] = (hit[:, 1] - base[1]) / radius
    n[tc <= ts] = (0.0, 0.0, 1.0)
    return t, n


def _pixels_under(cam: Camera, corners: np.ndarray) -> np.ndarray:
    """Flat indices of the pixels inside the image bounding box of ``corners`` (N, 3), with a
    margin for lens distortion; every pixel when a corner is behind the camera."""
    w, h = cam.image_size
    px = cam.project(corners)
    if not np.isfinite(px).all():
        return np.arange(w * h)
    x0, y0 = np.floor(px.min(axis=0)).astype(int) - 3
    x1, y1 = np.ceil(px.max(axis=0)).astype(int) + 4
    x0, x1, y0, y1 = max(0, x0), min(w, x1), max(0, y0), min(h, y1)
    if x0 >= x1 or y0 >= y1:
        return np.zeros(0, dtype=np.int64)
    return (np.arange(y0, y1)[:, None] * w + np.arange(x0, x1)[None, :]).ravel()


def render_room(cam: Camera, room: dict, light: dict) -> RoomView:
    """Ray-cast the room from ``cam``.

    Args:
        cam: the camera (its distortion is honoured per pixel).
        room: the ``room:`` mapping of scene.yaml (planes, boxes, cylinders).
        light: {direction: [x, y, z] toward the light, ambient, diffuse}.
    Returns:
        a :class:`RoomView`.
    """
    w, h = cam.image_size
    rays = pixel_rays(cam)
    dc = np.concatenate([rays.reshape(-1, 2).astype(np.float64), np.ones((w * h, 1))], axis=1)
    d = dc @ cam.R            # world directions (R.T @ dc per row), not normalised: t = camera z
    o = cam.center
    L = np.asarray(light["direction"], float)
    L /= np.linalg.norm(L)
    n_pix = w * h
    best_t = np.full(n_pix, np.inf)
    colour = np.zeros((n_pix, 3))
    ids = np.full(n_pix, -1, np.int16)
    names: list[str] = []
    everything = np.arange(n_pix)
    try:
        for k, spec in enumerate(list(room.get("planes", [])) + list(room.get("boxes", []))
                                 + list(room.get("cylinders", []))):
            names.append(str(spec.get("name", f"object{k}")))
            if "axis" in spec:                          # an infinite plane
                sel = everything
                axis_i = "xyz".index(spec["axis"])
                t = _hit_plane(o, d, axis_i, float(spec["value"]))
                nrm = np.zeros((1, 3))
                nrm[0, axis_i] = -np.sign(float(spec["value"]) - o[axis_i]) or 1.0
                axis = np.full(1, axis_i)
            elif "min" in spec:                         # an axis-aligned box
                lo, hi = np.asarray(spec["min"], float), np.asarray(spec["max"], float)
                corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                                    for z in (lo[2], hi[2])])
                sel = _pixels_under(cam, corners)
                t, axis = _hit_box(o, d[sel], lo, hi)
                nrm = np.zeros((len(sel), 3))
                nrm[np.arange(len(sel)), axis] = -np.sign(d[sel, axis])
            else:                                       # a vertical cylinder
                base, rad, hgt = np.asarray(spec["base"], float), float(spec["radius"]), float(spec["height"])
                corners = np.array([base + [x, y, z] for x in (-rad, rad) for y in (-rad, rad)
                                    for z in (0.0, hgt)])
                sel = _pixels_under(cam, corners)
                t, nrm = _hit_cylinder(o, d[sel], base, rad, hgt)
                axis = np.argmax(np.abs(nrm), axis=1)
            closer = t < best_t[sel]
            if not closer.any():
                continue
            where = np.flatnonzero(closer) if sel is everything else sel[closer]
            best_t[where] = t[where] if sel is everything else t[closer]
            ids[where] = k
            hit = o + best_t[where, None] * d[where]
            if len(nrm) == 1:                          # a plane: one normal for all its pixels
                lam = np.clip(nrm[0] @ L, 0.0, 1.0)
                face_axis = np.broadcast_to(axis, len(where))
            else:
                lam = np.clip(nrm[closer] @ L, 0.0, 1.0)
                face_axis = axis[closer]
            shade = float(light["ambient"]) + float(light["diffuse"]) * lam
            tex = _texture(str(spec.get("texture", "plain")), hit, face_axis, k)
            colour[where] = np.asarray(spec["colour"], float)[None, :] * (shade * tex)[:, None]
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError(f"studio scene: malformed room entry ({exc}); planes need axis/value/"
                          "colour, boxes min/max/colour, cylinders base/radius/height/colour") from exc
    image = np.clip(colour, 0, 255).astype(np.uint8).reshape(h, w, 3)
    depth = np.where(np.isfinite(best_t), best_t, _FAR).astype(np.float32).reshape(h, w)
    return RoomView(np.ascontiguousarray(image), depth, rays, ids.reshape(h, w), names)
