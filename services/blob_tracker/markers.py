"""ArUco markers of the turntable panel (paper §3.3), found in the same frame pass as the blobs.

OpenCV 5 API: ``cv2.aruco.ArucoDetector(dictionary, parameters).detectMarkers(gray)``, on the
full-resolution grey image (corner precision matters for the panel's pose) with sub-pixel corner
refinement.  A full-frame search costs 1-2 ms at 640x480 here, so it is rationed:

- while markers are seen, only a region around the last detection (its box grown by ``margin``
  times its size, at least 40 px) is searched; a full-frame search runs every ``full_every`` frames
  anyway, or at once when the region finds fewer markers than before;
- while none is seen, a full-frame search runs every ``idle_every`` frames (a panel that comes into
  view is found within that many frames); the frames in between report no markers.
"""
from __future__ import annotations

import cv2
import numpy as np

from kagami.runtime.errors import ConfigError


class MarkerDetector:
    """ArUco detection of one camera.

    Args:
        dictionary: an OpenCV predefined dictionary name, e.g. ``DICT_4X4_50`` (config/panel.yaml).
        idle_every: full-frame search period (frames) while no marker is seen (1 = every frame).
        full_every: full-frame search period while markers are tracked in a region.
        margin: region growth around the last detection, in units of its size.
    """

    def __init__(self, dictionary: str = "DICT_4X4_50", idle_every: int = 2, full_every: int = 15,
                 margin: float = 0.6):
        code = getattr(cv2.aruco, str(dictionary), None)
        if not isinstance(code, int):
            raise ConfigError(f"unknown ArUco dictionary {dictionary!r}; use a cv2.aruco name such "
                              "as DICT_4X4_50 (config/panel.yaml)")
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        self.detector = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(code), params)
        self.idle_every = max(1, int(idle_every))
        self.full_every = max(1, int(full_every))
        self.margin = float(margin)
        self._frame = 0
        self._since_full = 0
        self._last: list[dict] = []
        self.searched = "none"        # what the last call did: none | roi | full (for tests, stats)

    def _detect(self, gray: np.ndarray, x0: int = 0, y0: int = 0) -> list[dict]:
        corners, ids, _ = self.detector.detectMarkers(gray)
        out = []
        if ids is not None:
            for c, i in zip(corners, ids.ravel()):
                pts = np.asarray(c, float).reshape(4, 2) + (x0, y0)
                out.append({"id": int(i), "corners": pts.round(3).tolist()})
        out.sort(key=lambda m: m["id"])
        return out

    def detect(self, image: np.ndarray) -> list[dict]:
        """Markers of an (H, W, 3) BGR or (H, W) grey uint8 frame.

        Returns:
            [{"id": int, "corners": [[u, v] x 4]}] sorted by id; corners in ArUco order (top-left,
            top-right, bottom-right, bottom-left of the marker), full-res pixels.
        """
        self._frame += 1
        self._since_full += 1
        gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        if self._last and self._since_full < self.full_every:
            pts = np.array([m["corners"] for m in self._last]).reshape(-1, 2)
            lo, hi = pts.min(axis=0), pts.max(axis=0)
            grow = np.maximum(self.margin * (hi - lo), 40.0)
            h, w = gray.shape
            x0, y0 = (int(max(0, v)) for v in lo - grow)
            x1, y1 = int(min(w, hi[0] + grow[0] + 1)), int(min(h, hi[1] + grow[1] + 1))
            found = self._detect(np.ascontiguousarray(gray[y0:y1, x0:x1]), x0, y0)
            self.searched = "roi"
            if len(found) >= len(self._last):
                self._last = found
                return found
        elif not self._last and (self._frame - 1) % self.idle_every:
            self.searched = "none"
            return []
        self._last = self._detect(gray)
        self._since_full = 0
        self.searched = "full"
        return self._last
