"""The residual picture of a calibration, drawn with OpenCV (no matplotlib).

One panel per camera, side by side: the image area with every detected corner (green) and its
residual vector to the reprojected corner (red, magnified ``gain`` times), the camera's RMS, and
under it a histogram of the residual lengths.
"""
from __future__ import annotations

import logging
from pathlib import Path

import cv2
import numpy as np

from .calibrate import RigCalibration

log = logging.getLogger(__name__)

PANEL_W = 480
HIST_H = 140


def residuals(result: RigCalibration, name: str) -> tuple[np.ndarray, np.ndarray]:
    """Detected corners (N, 2) and their residuals (N, 2) = reprojected - detected, pixels."""
    cal = result.intrinsics[name]
    pts, res = [], []
    for key, (R, t) in cal.poses.items():
        det = cal.detections[key]
        proj, _ = cv2.projectPoints(det.object, cv2.Rodrigues(R)[0], t, cal.K, cal.dist)
        pts.append(det.image)
        res.append(proj.reshape(-1, 2) - det.image)
    if not pts:
        return np.zeros((0, 2)), np.zeros((0, 2))
    return np.concatenate(pts), np.concatenate(res)


def _histogram(lengths: np.ndarray, width: int, top: float) -> np.ndarray:
    img = np.full((HIST_H, width, 3), 255, np.uint8)
    bins = 30
    counts, edges = np.histogram(lengths, bins=bins, range=(0.0, top))
    peak = max(int(counts.max()) if counts.size else 1, 1)
    bw = (width - 20) / bins
    for i, c in enumerate(counts):
        h = int(round((HIST_H - 40) * c / peak))
        x0 = int(10 + i * bw)
        cv2.rectangle(img, (x0, HIST_H - 20 - h), (int(x0 + bw) - 1, HIST_H - 20), (90, 90, 200), -1)
    cv2.line(img, (10, HIST_H - 20), (width - 10, HIST_H - 20), (0, 0, 0), 1)
    cv2.putText(img, "0", (6, HIST_H - 5), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(img, f"{top:.2f} px", (width - 70, HIST_H - 5), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1,
                cv2.LINE_AA)
    cv2.putText(img, "residual length", (width // 2 - 50, 15), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1,
                cv2.LINE_AA)
    return img


def draw(result: RigCalibration, gain: float = 50.0) -> np.ndarray:
    """The whole picture (H, W, 3) uint8 BGR."""
    panels = []
    for cam in result.rig:
        w, h = cam.image_size
        s = PANEL_W / w
        ph = int(round(h * s))
        img = np.full((ph, PANEL_W, 3), 235, np.uint8)
        pts, res = residuals(result, cam.name)
        lengths = np.linalg.norm(res, axis=1)
        for p, r in zip(pts * s, res * s * gain):
            a = (int(round(p[0])), int(round(p[1])))
            b = (int(round(p[0] + r[0])), int(round(p[1] + r[1])))
            cv2.line(img, a, b, (40, 40, 220), 1, cv2.LINE_AA)
            cv2.circle(img, a, 1, (40, 160, 40), -1)
        cal = result.intrinsics[cam.name]
        label = f"{cam.name}: RMS {cal.rms_px:.3f} px, {len(cal.poses)} views, vectors x{gain:g}"
        cv2.rectangle(img, (0, 0), (PANEL_W, 22), (255, 255, 255), -1)
        cv2.putText(img, label, (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
        top = float(max(np.percentile(lengths, 99.5), 0.05)) if len(lengths) else 1.0
        panel = np.vstack([img, _histogram(lengths, PANEL_W, top)])
        panels.append(cv2.copyMakeBorder(panel, 4, 4, 4, 4, cv2.BORDER_CONSTANT, value=(255, 255, 255)))
    height = max(p.shape[0] for p in panels)
    panels = [cv2.copyMakeBorder(p, 0, height - p.shape[0], 0, 0, cv2.BORDER_CONSTANT, value=(255, 255, 255))
              for p in panels]
    return np.hstack(panels)


def save(result: RigCalibration, path: str | Path, gain: float = 50.0) -> Path:
    path = Path(path)
    cv2.imwrite(str(path), draw(result, gain))
    log.info("residual picture: %s", path)
    return path
