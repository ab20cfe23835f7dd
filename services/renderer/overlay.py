"""Camera images with what the tracker saw drawn on them: blobs, labels, tracks, markers.

Pure numpy/OpenCV: ``CameraOverlay.draw(image, blobs, markers)`` returns a new BGR image
(H, W, 3) uint8.  Tracks are the last ``trail`` centroids of each label in that camera.
"""
from __future__ import annotations

import collections

import cv2
import numpy as np

from kagami.runtime.body import EFFECTORS

COLOURS = {"face": (60, 200, 255), "left_hand": (80, 220, 80), "right_hand": (255, 120, 60)}  # BGR
MARKER = (255, 0, 255)


def _point(p) -> tuple[int, int] | None:
    try:
        u, v = float(p[0]), float(p[1])
    except (TypeError, ValueError, IndexError):
        return None
    if not (np.isfinite(u) and np.isfinite(v)):
        return None
    return int(round(u)), int(round(v))


class CameraOverlay:
    """Draws one camera's blobs and markers; remembers each label's recent centroids (the track).

    Args:
        trail: how many centroids a track shows.
    """

    def __init__(self, trail: int = 20):
        self.tracks: dict[str, collections.deque] = {k: collections.deque(maxlen=trail) for k in EFFECTORS}
        self.last_seq = -1

    def remember(self, seq: int, blobs: dict | None) -> None:
        """Add this tick's centroids to the tracks (called once per ``blobs`` message)."""
        if seq <= self.last_seq:
            return
        self.last_seq = seq
        for label, blob in ((blobs or {}).get("blobs") or {}).items():
            if label in self.tracks:
                p = _point(blob.get("centroid")) if isinstance(blob, dict) else None
                if p is not None:
                    self.tracks[label].append(p)
                elif self.tracks[label]:
                    self.tracks[label].clear()

    def draw(self, image: np.ndarray, blobs: dict | None, markers: dict | None,
             stale: bool = False, tracks: dict | None = None, width: int = 0) -> np.ndarray:
        """``image`` (BGR, not modified) with the overlays drawn on a copy; ``blobs``/``markers`` may
        be None (not seen).  ``tracks``: a copy of :attr:`tracks` to draw (another thread may be
        adding to them).  ``width`` > 0: the picture is first scaled to that width (pixels)."""
        h0, w0 = image.shape[:2]
        k = width / w0 if 0 < width < w0 else 1.0
        # bilinear: at the live view's 0.75x a fifth of INTER_AREA's cost (which was a tenth of the
        # renderer process's time), and the overlays are drawn after it, sharp
        out = (cv2.resize(image, (width, max(1, round(h0 * k))), interpolation=cv2.INTER_LINEAR) if k != 1.0
               else np.array(image, copy=True))
        h, w = out.shape[:2]
        scale = max(0.35, w / 1000.0)

        def at(p):
            q = _point(p)
            return None if q is None else (int(round(q[0] * k)), int(round(q[1] * k)))

        for label, track in (tracks if tracks is not None else self.tracks).items():
            if len(track) > 1:
                pts = np.array([(x * k, y * k) for x, y in track], np.int32)
                cv2.polylines(out, [pts], False, COLOURS[label], 1, cv2.LINE_AA)
        for label, blob in ((blobs or {}).get("blobs") or {}).items():
            if not isinstance(blob, dict) or label not in COLOURS:
                continue
            colour = COLOURS[label]
            bbox = blob.get("bbox")
            if isinstance(bbox, (list, tuple)) and len(bbox) == 4:
                x, y, bw, bh = (int(round(float(v) * k)) for v in bbox)
                cv2.rectangle(out, (x, y), (x + bw, y + bh), colour, 2 if blob.get("confidence", 1) > 0.5 else 1)
            c = at(blob.get("centroid"))
            if c is not None:
                cv2.drawMarker(out, c, colour, cv2.MARKER_CROSS, max(6, int(14 * k)), 2)
                text = f"{label} #{blob.get('track_id', '?')} {float(blob.get('confidence', 0)):.2f}"
                if blob.get("source") not in (None, "blob"):
                    text += f" ({blob['source']})"
                org = (c[0] + 6, max(10, c[1] - 6))
                cv2.putText(out, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), 3, cv2.LINE_AA)
                cv2.putText(out, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, colour, 1, cv2.LINE_AA)
        for marker in (markers or {}).get("markers") or []:
            corners = marker.get("corners") if isinstance(marker, dict) else None
            pts = [p for p in (at(q) for q in (corners or [])) if p is not None]
            if len(pts) == 4:
                cv2.polylines(out, [np.array(pts, np.int32)], True, MARKER, 2, cv2.LINE_AA)
                cv2.putText(out, f"id {marker.get('id')}", pts[0], cv2.FONT_HERSHEY_SIMPLEX, scale, MARKER, 1)
        missing = (blobs or {}).get("missing") or []
        banner = ("no tracker output" if blobs is None else
                  f"missing: {', '.join(map(str, missing))}" if missing else "")
        if stale:
            banner = ("image stale; " + banner).strip("; ")
        if banner:
            cv2.putText(out, banner, (6, h - 8), cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 255), 1, cv2.LINE_AA)
        return out


def encode_jpeg(bgr: np.ndarray, quality: int = 80) -> bytes:
    """JPEG bytes of a BGR (H, W, 3) uint8 image."""
    ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise ValueError("OpenCV could not encode the image as JPEG")
    return buf.tobytes()
