"""Drawing the performer into one camera's view (numpy, vectorised per primitive bounding box).

The performer is a handful of primitives (:func:`body_primitives`): shaded ellipsoids (torso, head,
face, hands) and tapered capsules (neck, sleeves).  Each is drawn inside its own bounding box with
a per-pixel depth test against a z-buffer that starts as the room's depth (so the desk top hides
what is below it and clutter hides what is behind it), and Lambert shading from one light.

Ellipsoids are projected to first order: the image region is the ellipse ``d^T M^-1 d <= 1`` with
``M = A A^T``, ``A`` the image of the semi-axes through the Jacobian of ``Camera.project`` (lens
distortion included) at the centre.  So an unoccluded face or hand region is centred on the
projected true point (the perspective bias of an exact silhouette, up to ~0.5 px for the face, is
deliberately left out).  Pixel centres are at integer coordinates, as in ``Camera.project``.

The marker panel (turntable) is a textured quad warped with ``cv2.warpPerspective`` from its four
distorted corner projections, depth-tested per pixel against its exact plane depth.
"""
from __future__ import annotations

import dataclasses

import cv2
import numpy as np

from kagami.runtime.cameras import Camera
from kagami.runtime.body import EFFECTORS

from .draw_room import RoomView

LABELS = {name: i + 1 for i, name in enumerate(EFFECTORS)}  # mask values


@dataclasses.dataclass
class Ellipsoid:
    """centre (3,) world metres; axes (3, 3) columns = semi-axis vectors (metres); BGR colour."""

    centre: np.ndarray
    axes: np.ndarray
    colour: np.ndarray
    label: int = 0
    bias: float = 0.0          # metres added to the depth (negative wins ties with neighbours)


@dataclasses.dataclass
class Capsule:
    """A tapered capsule p0 -> p1 (world, metres) with radii r0, r1; round or flat ends."""

    p0: np.ndarray
    p1: np.ndarray
    r0: float
    r1: float
    colour: np.ndarray
    cap0: bool = True
    cap1: bool = True
    label: int = 0
    bias: float = 0.0


def body_primitives(pose, body: dict, look: dict, scale: float = 1.0) -> list:
    """The performer's primitives for one pose (see :class:`kagami.studio.performer.Pose`).

    Args:
        pose: the pose.
        body: the skeleton's ``body`` radii (already scaled to the performer).
        look: scene.yaml's ``performer`` mapping (colours, face/sleeve/torso radii at 1.70 m).
        scale: performer height / reference height (scales the look's radii).
    """
    c = {k: np.asarray(v, np.float32) for k, v in look["colours"].items()}
    j, tor, head = pose.joints, pose.torso, pose.head
    sr = {k: float(v) * scale for k, v in look["sleeve_radii"].items()}
    prims: list = [
        Ellipsoid(0.5 * (j["pelvis"] + j["spine"]), tor * (np.asarray(look["belly_radii"]) * scale),
                  c["shirt"]),
        Ellipsoid(j["spine"] + 0.55 * (j["neck"] - j["spine"]),
                  tor * (np.asarray(look["chest_radii"]) * scale), c["shirt"]),
        Capsule(j["neck"] - 0.02 * scale * tor[:, 2], j["neck"] + 0.6 * (j["head"] - j["neck"]),
                float(body["neck_radius"]), float(body["neck_radius"]) * 0.9, c["collar"]),
        Ellipsoid(j["head"], head * np.asarray(body["head_radii"]), c["hair"]),
        Ellipsoid(pose.points["face"], head * (np.asarray(look["face_radii"]) * scale), c["skin"],
                  LABELS["face"], bias=-0.04),
    ]
    yoke = float(sr["shoulder"]) * 1.05
    prims.append(Capsule(j["left_shoulder"], j["right_shoulder"], yoke, yoke, c["shirt"]))
    hand_r = np.asarray(body["hand_radii"])
    for s in ("left", "right"):
        sh, el, hd = j[f"{s}_shoulder"], j[f"{s}_elbow"], j[f"{s}_hand"]
        frame = pose.hands[s]
        wrist = hd - frame[:, 2] * hand_r[2] * 0.92
        prims += [
            Capsule(sh, el, sr["shoulder"], sr["elbow"], c["shirt"]),
            Capsule(el, wrist, sr["elbow"], sr["wrist"], c["shirt"], cap0=True, cap1=False),
            Ellipsoid(pose.points[f"{s}_hand"], frame * hand_r, c["skin"], LABELS[f"{s}_hand"],
                      bias=-0.03),
        ]
    return prims


class ViewRenderer:
    """Draws primitives into one camera's view of the room.

    Args:
        cam: the camera.
        room: its :class:`RoomView` (image, depth, per-pixel rays).
        light: {direction (world, toward the light), ambient, diffuse}.
    """

    def __init__(self, cam: Camera, room: RoomView, light: dict):
        self.cam = cam
        self.room = room
        w, h = cam.image_size
        self.size = (w, h)
        L = np.asarray(light["direction"], float)
        self.L_world = L / np.linalg.norm(L)
        self.L = (cam.R @ self.L_world).astype(np.float32)
        self.ambient = np.float32(light["ambient"])
        self.diffuse = np.float32(light["diffuse"])
        self.xs = np.arange(w, dtype=np.float32)[None, :]
        self.ys = np.arange(h, dtype=np.float32)[:, None]
        self.fx = float(cam.K[0, 0])
        self._label_planes = {k: np.full((h, w), k, np.uint8) for k in (0, *LABELS.values())}

    def render(self, prims: list, panel: dict | None = None, panel_texture: np.ndarray | None = None
               ) -> tuple[np.ndarray, np.ndarray, dict, dict]:
        """Draw the performer (and the panel) over the room.

        Args:
            prims: ellipsoids and capsules, world frame.
            panel: None or {corners: (4, 3) world TL TR BR BL, normal: (3,) front-face normal}.
            panel_texture: uint8 (h, w, 3) BGR texture of the panel's front face.
        Returns:
            image uint8 (H, W, 3) (no noise), labels uint8 (H, W) (0 none, 1 face, 2 left hand,
            3 right hand, after occlusion), areas {label: analytic full area, px}, centres
            {label: (2,) projected centre, px}.
        """
        img = self.room.image.copy()
        zbuf = self.room.depth.copy()
        labels = np.zeros(zbuf.shape, np.uint8)
        pts, idx = [], []
        for p in prims:
            idx.append(len(pts))
            if isinstance(p, Ellipsoid):
                h = 0.01
                pts += [p.centre] + [p.centre + s * h * p.axes[:, k] for k in range(3) for s in (1, -1)]
            else:
                pts += [p.p0, p.p1]
        npanel = len(pts)
        if panel is not None:
            pts += list(panel["corners"])
        pts = np.asarray(pts, float)
        px = self.cam.project(pts)
        cz = self.cam.world_to_camera(pts)[:, 2]
        areas, centres = {}, {}
        if panel is not None and np.isfinite(px[npanel:]).all() and (cz[npanel:] > 0.05).all():
            self._panel(img, zbuf, labels, panel, panel_texture, px[npanel:])
        for p, i in zip(prims, idx):
            n = 7 if isinstance(p, Ellipsoid) else 2
            if not np.isfinite(px[i:i + n]).all() or (cz[i:i + n] < 0.05).any():
                continue                       # (partly) behind the camera: not drawn
            if isinstance(p, Ellipsoid):
                area = self._ellipsoid(img, zbuf, labels, p, px[i:i + 7], cz[i])
                if p.label:
                    areas[p.label] = area
                    centres[p.label] = px[i].copy()
            else:
                self._capsule(img, zbuf, labels, p, px[i:i + 2], cz[i:i + 2])
        return img, labels, areas, centres

    # --- primitives --------------------------------------------------------------------------
    def _box(self, cx, cy, ex, ey):
        w, h = self.size
        x0, x1 = max(0, int(np.ceil(cx - ex))), min(w, int(np.floor(cx + ex)) + 1)
        y0, y1 = max(0, int(np.ceil(cy - ey))), min(h, int(np.floor(cy + ey)) + 1)
        return x0, x1, y0, y1

    def _write(self, img, zbuf, labels, box, inside, depth, shade, colour, label):
        """Depth-test and write one primitive's pixels (cv2 masked copies: fast, in place)."""
        x0, x1, y0, y1 = box
        zs = zbuf[y0:y1, x0:x1]
        m = (inside & (depth < zs)).view(np.uint8)
        if not m.any():
            return
        col = cv2.cvtColor(cv2.convertScaleAbs(shade, alpha=255.0), cv2.COLOR_GRAY2BGR)
        col = cv2.multiply(col, (float(colour[0]), float(colour[1]), float(colour[2]), 0.0),
                           scale=1.0 / 255.0)
        cv2.copyTo(col, m, img[y0:y1, x0:x1])
        cv2.copyTo(depth, m, zs)
        cv2.copyTo(self._label_planes[label][y0:y1, x0:x1], m, labels[y0:y1, x0:x1])

    def _ellipsoid(self, img, zbuf, labels, e: Ellipsoid, px: np.ndarray, zc: float) -> float:
        m = px[0]
        A = np.stack([(px[1 + 2 * k] - px[2 + 2 * k]) / 0.02 for k in range(3)], axis=1)  # (2, 3)
        M = A @ A.T
        det = float(np.linalg.det(M))
        if not np.isfinite(det) or det <= 1e-9:
            return 0.0
        area = float(np.pi * np.sqrt(det))
        box = self._box(m[0], m[1], np.sqrt(M[0, 0]), np.sqrt(M[1, 1]))
        x0, x1, y0, y1 = box
        if x0 >= x1 or y0 >= y1:
            return area
        Mi = np.linalg.inv(M)
        ev, V = np.linalg.eigh(Mi)
        S = (V * np.sqrt(ev)) @ V.T                       # Mi^(1/2): pixel offset -> unit disc
        dx = self.xs[:, x0:x1] - np.float32(m[0])
        dy = self.ys[y0:y1] - np.float32(m[1])
        wx = np.float32(S[0, 0]) * dx + np.float32(S[0, 1]) * dy
        wy = np.float32(S[1, 0]) * dx + np.float32(S[1, 1]) * dy
        q = wx * wx + wy * wy
        inside = q < 1.0
        nz = np.sqrt(np.maximum(1.0 - q, 0.0))
        ray = e.centre - self.cam.center
        ray /= np.linalg.norm(ray)
        rz = np.float32(np.linalg.norm(e.axes.T @ ray))   # half-extent along the view ray
        depth = np.float32(zc + e.bias) - nz * rz
        lam = np.clip(wx * self.L[0] + wy * self.L[1] - nz * self.L[2], 0.0, 1.0)
        shade = self.ambient + self.diffuse * lam
        self._write(img, zbuf, labels, box, inside, depth, shade, e.colour, e.label)
        return area

    def _capsule(self, img, zbuf, labels, c: Capsule, px: np.ndarray, z: np.ndarray) -> None:
        a, b = px[0], px[1]
        ra, rb = c.r0 * self.fx / z[0], c.r1 * self.fx / z[1]
        r = max(ra, rb)
        box = self._box(0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]),
                        0.5 * abs(a[0] - b[0]) + r, 0.5 * abs(a[1] - b[1]) + r)
        x0, x1, y0, y1 = box
        if x0 >= x1 or y0 >= y1:
            return
        ab = (b - a).astype(np.float32)
        L2 = max(float(ab @ ab), 1e-6)
        pxx = self.xs[:, x0:x1] - np.float32(a[0])
        pyy = self.ys[y0:y1] - np.float32(a[1])
        t = (pxx * ab[0] + pyy * ab[1]) / np.float32(L2)
        tc = np.clip(t, 0.0, 1.0)
        cx = pxx - tc * ab[0]
        cy = pyy - tc * ab[1]
        rad = np.float32(ra) + tc * np.float32(rb - ra)
        d2 = cx * cx + cy * cy
        inside = d2 < rad * rad
        if not c.cap0:
            inside &= t >= 0
        if not c.cap1:
            inside &= t <= 1
        inv = 1.0 / np.maximum(rad, 1e-3)
        nx, ny = cx * inv, cy * inv
        nz = np.sqrt(np.maximum(1.0 - nx * nx - ny * ny, 0.0))
        rw = np.float32(c.r0) + tc * np.float32(c.r1 - c.r0)
        depth = np.float32(z[0] + c.bias) + tc * np.float32(z[1] - z[0]) - nz * rw
        lam = np.clip(nx * self.L[0] + ny * self.L[1] - nz * self.L[2], 0.0, 1.0)
        shade = self.ambient + self.diffuse * lam
        self._write(img, zbuf, labels, box, inside, depth, shade, c.colour, c.label)

    def _panel(self, img, zbuf, labels, panel: dict, texture: np.ndarray, px: np.ndarray) -> None:
        w, h = self.size
        x0, y0 = max(0, int(np.floor(px[:, 0].min()))), max(0, int(np.floor(px[:, 1].min())))
        x1, y1 = min(w, int(np.ceil(px[:, 0].max())) + 1), min(h, int(np.ceil(px[:, 1].max())) + 1)
        if x0 >= x1 or y0 >= y1:
            return
        normal = np.asarray(panel["normal"], float)
        if normal @ (self.cam.center - panel["corners"][0]) <= 0:
            return                                         # seen from behind: not drawn
        th, tw = texture.shape[:2]
        src = np.float32([[-0.5, -0.5], [tw - 0.5, -0.5], [tw - 0.5, th - 0.5], [-0.5, th - 0.5]])
        H = cv2.getPerspectiveTransform(src, np.float32(px - [x0, y0]))
        size = (x1 - x0, y1 - y0)
        warped = cv2.warpPerspective(texture, H, size, flags=cv2.INTER_LINEAR,
                                     borderMode=cv2.BORDER_REPLICATE)
        cover = cv2.warpPerspective(np.full((th, tw), 255, np.uint8), H, size,
                                    flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                                    borderValue=0) > 127
        n_c = self.cam.R @ normal
        p_c = self.cam.world_to_camera(panel["corners"][:1])[0]
        rays = self.room.rays[y0:y1, x0:x1]
        denom = rays[..., 0] * np.float32(n_c[0]) + rays[..., 1] * np.float32(n_c[1]) + np.float32(n_c[2])
        with np.errstate(divide="ignore", invalid="ignore"):
            depth = np.float32(n_c @ p_c) / denom
        zs = zbuf[y0:y1, x0:x1]
        m = cover & (depth > 0) & (depth < zs)
        shade = float(self.ambient + self.diffuse * max(0.0, float(normal @ self.L_world)))
        col = cv2.convertScaleAbs(warped, alpha=shade)
        np.copyto(img[y0:y1, x0:x1], col, where=m[..., None])
        np.copyto(zs, depth, where=m)
        labels[y0:y1, x0:x1][m] = 0
