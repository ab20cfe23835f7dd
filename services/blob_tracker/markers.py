"""ArUco markers of the turntable panel (paper §3.3), found in the same frame pass as the blobs.

OpenCV 5 API: ``cv2.aruco.ArucoDetector(dictionary, parameters).detectMarkers(gray)``, on the
full-resolution grey image (corner precision matters for the panel's pose) with sub-pixel corner
refinement.  A full-frame search costs 1-2 ms at 640x480 here, so it is rationed:

- while markers are seen, only a region around the last detection (its box grown by ``margin``
  times its size, at least 40 px) is searched; a full-frame search runs every ``full_every`` frames
  anyway, or at once when the region finds fewer markers than before;
- while none is seen, a full-frame search runs every ``idle_every`` frames with *one* of the
  detector's adaptive-threshold window sizes (3, 13 and 23 px by default), the next one each time:
  a third of the cost of all three, and every size has looked within ``3 * idle_every`` frames (the
  most it takes to find a panel that comes into view).  Each size alone misses markers the others
  find (3 px: small, far markers; 13-23 px: near ones), so the region and periodic searches keep all
  of them, and so does the idle search for ``RECENT_FRAMES`` after a marker was last seen (a far
  panel's markers come and go from frame to frame); the frames in between report no markers.
"""
from __future__ import annotations

import cv2
import numpy as np

from kagami.runtime.errors import ConfigError

RECENT_FRAMES = 30   # a marker seen this recently (frames) is searched for with every window size


class MarkerDetector:
    """ArUco detection of one camera.

    Args:
        dictionary: an OpenCV predefined dictionary name, e.g. ``DICT_4X4_50`` (config/panel.yaml).
        idle_every: full-frame search period (frames) while no marker is seen (1 = every frame),
            each with the next one of the threshold window sizes.
        full_every: full-frame search period while markers are tracked in a region.
        margin: region growth around the last detection, in units of its size.
    """

    def __init__(self, dictionary: str = "DICT_4X4_50", idle_every: int = 2, full_every: int = 15,
                 margin: float = 0.6):
        code = getattr(cv2.aruco, str(dictionary), None)
        if not isinstance(code, int):
            raise ConfigError(f"unknown ArUco dictionary {dictionary!r}; use a cv2.aruco name such "
                              "as DICT_4X4_50 (config/panel.yaml)")
        vocabulary = cv2.aruco.getPredefinedDictionary(code)
        params = _parameters()
        self.detector = cv2.aruco.ArucoDetector(vocabulary, params)
        self._idle_detectors = [cv2.aruco.ArucoDetector(vocabulary, _parameters(size))
                                for size in _window_sizes(params)]
        self._idle_turn = 0
        self._seen_at = -RECENT_FRAMES - 1   # the frame a marker was last found
        self.idle_every = max(1, int(idle_every))
        self.full_every = max(1, int(full_every))
        self.margin = float(margin)
        self._frame = 0
        self._since_full = 0
        self._last: list[dict] = []
        self.searched = "none"        # what the last call did: none | idle | roi | full (tests, stats)

    def _detect(self, gray: np.ndarray, x0: int = 0, y0: int = 0, detector=None) -> list[dict]:
        corners, ids, _ = (detector or self.detector).detectMarkers(gray)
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
        if not self._last and (self._frame - 1) % self.idle_every:
            self.searched = "none"            # an idle frame between searches: not even the grey image
            return []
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
                self._seen_at = self._frame
                return found
        elif not self._last:
            if self._frame - self._seen_at > RECENT_FRAMES:
                detector = self._idle_detectors[self._idle_turn % len(self._idle_detectors)]
                self._idle_turn += 1
                return self._full(gray, detector, "idle")
        return self._full(gray, self.detector, "full")

    def _full(self, gray: np.ndarray, detector, kind: str) -> list[dict]:
        self._last = self._detect(gray, detector=detector)
        self._since_full = 0
        self.searched = kind
        if self._last:
            self._seen_at = self._frame
        return self._last


def _window_sizes(params) -> list[int]:
    """The adaptive-threshold window sizes (px) ``params`` makes the detector try, in its order."""
    lo, hi = params.adaptiveThreshWinSizeMin, params.adaptiveThreshWinSizeMax
    return list(range(lo, hi + 1, max(1, params.adaptiveThreshWinSizeStep)))


def _parameters(window: int | None = None):
    """The detector's parameters: OpenCV's defaults with sub-pixel corners; with ``window``, the
    adaptive threshold uses that one window size (px) only."""
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    if window is not None:
        params.adaptiveThreshWinSizeMin = params.adaptiveThreshWinSizeMax = int(window)
    return params
