"""Synthetic calibration views: a board rendered through known cameras (for tests and benchmarks).

Every output pixel is traced back through the lens (undistorted), onto the board plane and into
the board's picture, sampled at ``supersample``× and averaged down (so edges are anti-aliased), then
blurred and noised.  Pixel centres sit at integer coordinates throughout (the picture's texture
homography says where the board's corners are in its pixels, :meth:`Board.render`), so no half-pixel
bias enters the corners a detector finds.
"""
from __future__ import annotations

import logging
from typing import Sequence

import cv2
import numpy as np

from kagami.runtime.cameras import Camera

from .board import Board

log = logging.getLogger(__name__)


def _undistorted_grid(cam: Camera, ss: int) -> np.ndarray:
    """(h*ss, w*ss, 2) normalised undistorted coordinates of every supersampled pixel."""
    w, h = cam.image_size
    xs = (np.arange(w * ss) + 0.5) / ss - 0.5
    ys = (np.arange(h * ss) + 0.5) / ss - 0.5
    grid = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 1, 2)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 20, 1e-9)
    norm = cv2.undistortPoints(grid, cam.K, cam.dist, None, None, None, crit)
    return norm.reshape(h * ss, w * ss, 2)


class ViewRenderer:
    """Renders ``board`` as seen by ``camera`` at given board poses.

    Args:
        board: the calibration target.
        camera: intrinsics, distortion and image size of the view (its R, t are not used).
        supersample: samples per pixel along each axis.
    """

    def __init__(self, board: Board, camera: Camera, supersample: int = 2):
        self.board, self.camera, self.ss = board, camera, int(supersample)
        self.texture, self.H_tex = board.render()
        self.texture = cv2.GaussianBlur(self.texture, (0, 0), 1.0)  # the picture is finer than a view
        self._norm = _undistorted_grid(camera, self.ss)

    def render(self, R_board: np.ndarray, t_board: np.ndarray, rng: np.random.Generator,
               noise: float = 2.0, blur_sigma: float = 0.6, background: int = 110) -> np.ndarray:
        """Grey (h, w) uint8 view of the board at pose board -> camera ``x_c = R x_b + t``."""
        Hn = np.column_stack([R_board[:, 0], R_board[:, 1], t_board])   # board plane -> normalised
        M = self.H_tex @ np.linalg.inv(Hn)                               # normalised -> texture px
        n = self._norm
        den = M[2, 0] * n[..., 0] + M[2, 1] * n[..., 1] + M[2, 2]
        mx = (M[0, 0] * n[..., 0] + M[0, 1] * n[..., 1] + M[0, 2]) / den
        my = (M[1, 0] * n[..., 0] + M[1, 1] * n[..., 1] + M[1, 2]) / den
        behind = den <= 0  # rays that meet the board plane behind the camera
        mx[behind] = -1e6
        big = cv2.remap(self.texture, mx.astype(np.float32), my.astype(np.float32), cv2.INTER_LINEAR,
                        borderMode=cv2.BORDER_CONSTANT, borderValue=background)
        w, h = self.camera.image_size
        img = cv2.resize(big, (w, h), interpolation=cv2.INTER_AREA).astype(np.float64)
        if blur_sigma > 0:
            img = cv2.GaussianBlur(img, (0, 0), blur_sigma)
        img += rng.normal(0.0, noise, img.shape)
        return np.clip(np.round(img), 0, 255).astype(np.uint8)


def look_at_board(eye: np.ndarray, target: np.ndarray, roll_deg: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """A board pose in the world: centred at ``target``, its face (-z) toward ``eye``, rolled.

    Returns:
        R (3, 3) board -> world, and the world position of the board's centre.
    """
    z = np.asarray(target, float) - np.asarray(eye, float)
    z /= np.linalg.norm(z)                      # board z points away from the viewer
    up = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(up, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    a = np.radians(roll_deg)
    x, y = np.cos(a) * x + np.sin(a) * y, -np.sin(a) * x + np.cos(a) * y
    return np.stack([x, y, z], axis=1), np.asarray(target, float)


def board_pose_in_camera(cam: Camera, board: Board, R_bw: np.ndarray, centre_w: np.ndarray):
    """Board -> camera pose (R, t) of a board whose centre is at ``centre_w`` with rotation R_bw."""
    sx, sy = board.size_m
    offset = np.array([sx / 2, sy / 2, 0.0])      # board origin -> centre, board frame
    origin_w = centre_w - R_bw @ offset
    return cam.R @ R_bw, cam.R @ origin_w + cam.t


def visible_fraction(cam: Camera, board: Board, R: np.ndarray, t: np.ndarray, margin: float = 8.0) -> float:
    """Fraction of the board's corners that fall inside the image (by ``margin`` px) and in front."""
    pts = board.corners @ R.T + t
    if (pts[:, 2] <= 0.05).any():
        return 0.0
    px, _ = cv2.projectPoints(board.corners, cv2.Rodrigues(R)[0], t, cam.K, cam.dist)
    return float(cam.in_image(px.reshape(-1, 2), margin=margin).mean())


def random_board_poses(cams: Sequence[Camera], board: Board, n: int, rng: np.random.Generator,
                       centre: Sequence[float], spread: float = 0.25, max_tilt_deg: float = 40.0,
                       min_visible: float = 1.0, tries: int = 2000) -> list[tuple[np.ndarray, np.ndarray]]:
    """``n`` world board poses (R board -> world, centre) around ``centre`` that every camera sees.

    The board faces the cameras' mean centre, tilted by up to ``max_tilt_deg`` and rolled freely.
    """
    eye = np.mean([c.center for c in cams], axis=0)
    poses = []
    for _ in range(tries):
        if len(poses) == n:
            break
        c = np.asarray(centre, float) + rng.uniform(-spread, spread, 3)
        tilt = rng.uniform(-max_tilt_deg, max_tilt_deg, 2)
        view_dir = eye - c
        dist = np.linalg.norm(view_dir)
        side = np.cross(view_dir, [0, 0, 1.0])
        side /= np.linalg.norm(side)
        up = np.cross(side, view_dir / dist)
        fake_eye = c + view_dir + dist * (np.tan(np.radians(tilt[0])) * side + np.tan(np.radians(tilt[1])) * up)
        R_bw, centre_w = look_at_board(fake_eye, c, roll_deg=rng.uniform(-30, 30))
        if all(visible_fraction(cam, board, *board_pose_in_camera(cam, board, R_bw, centre_w)) >= min_visible
               for cam in cams):
            poses.append((R_bw, centre_w))
    return poses
