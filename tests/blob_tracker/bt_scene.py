"""A tiny synthetic scene for the blob tracker's unit tests (independent of the studio).

A beige wall, a wooden desk and a shelf (skin-like clutter), a face ellipse and two hand ellipses
moving on scripted paths, sensor noise.  Skin and clutter colours are chosen so a fixed YCrCb rule
fires on the clutter too.
"""
import cv2
import numpy as np

from kagami.runtime.cameras import Camera

SKIN = (120, 150, 205)       # BGR
WOOD = (95, 140, 185)
WALL = (170, 195, 215)


def scene_camera(name="cam0"):
    """A camera in front of the person (person's left appears on image right)."""
    return Camera.look_at(name, eye=(0.0, -1.3, 1.1), target=(0.0, 0.0, 0.95))


class MiniScene:
    """frame(i) -> (BGR image, {label: (u, v) true centre or None}).

    ``path`` per hand: callable i -> (u, v) or None (out of view); the face sits still.
    """

    def __init__(self, n=60, seed=0, face=(320.0, 150.0), left=None, right=None, size=(640, 480)):
        self.n, self.size, self.face = n, size, face
        self.rng = np.random.default_rng(seed)
        w, h = size
        bg = np.empty((h, w, 3), np.uint8)
        bg[:] = WALL
        bg[330:, :] = WOOD                       # desk
        cv2.rectangle(bg, (20, 60), (120, 200), WOOD, -1)   # shelf
        self.bg = bg
        self.left = left or (lambda i: (420.0 + 2 * i, 330.0 - i))
        self.right = right or (lambda i: (220.0 - 2 * i, 330.0 - i))

    def frame(self, i):
        img = self.bg.copy()
        truth = {"face": self.face, "left_hand": self.left(i), "right_hand": self.right(i)}
        cv2.ellipse(img, (int(self.face[0] * 16), int(self.face[1] * 16)), (40 * 16, 52 * 16), 0, 0, 360,
                    SKIN, -1, cv2.LINE_AA, shift=4)
        for lab in ("left_hand", "right_hand"):
            p = truth[lab]
            if p is not None:
                cv2.ellipse(img, (int(p[0] * 16), int(p[1] * 16)), (18 * 16, 24 * 16), 0, 0, 360,
                            SKIN, -1, cv2.LINE_AA, shift=4)
        noise = self.rng.normal(0, 2.0, img.shape)
        img = np.clip(img + noise, 0, 255).astype(np.uint8)
        return img, truth


def round_blobs(blobs, size=(640, 480)):
    """A :class:`~kagami.blob_tracker.segment.Segmentation` of round blobs [(u, v, radius px)]
    (full-resolution pixels, half-resolution labels): a label tracker's input without an image."""
    from kagami.blob_tracker.segment import Candidate, Segmentation
    w, h = size
    labels = np.zeros((h // 2, w // 2), np.int32)
    yy, xx = np.mgrid[0:h // 2, 0:w // 2]
    cands = []
    for k, (u, v, r) in enumerate(blobs, start=1):
        inside = (xx - u / 2) ** 2 + (yy - v / 2) ** 2 <= (r / 2) ** 2
        labels[inside] = k
        cands.append(Candidate(k, np.array([u, v], float), float(inside.sum() * 4),
                               (int(u - r), int(v - r), int(2 * r), int(2 * r)), 0.0, 1.1, 1.0, 0.9, False))
    empty = np.zeros((h // 2, w // 2), np.uint8)
    return Segmentation(cands, labels, empty, np.zeros((h // 2, w // 2, 3), np.uint8), 0.5)


def hold(tracker, track, uv, area: float, size_px: float) -> None:
    """Make ``track`` of the label ``tracker`` a track followed for a second, seen this frame at
    ``uv`` (full-res px) with ``area`` px and a ``size_px`` square size."""
    track.pos, track.area, track.size = np.asarray(uv, float), float(area), np.array([size_px, size_px])
    track.missing, track.track_id, track.frames_tracked = 0, tracker.new_track_id(), 30
