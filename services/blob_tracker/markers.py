"""ArUco markers of the turntable panel (paper §3.3), found in the same frame pass as the blobs.

OpenCV 5 API: ``cv2.aruco.ArucoDetector(dictionary, parameters).detectMarkers(gray)``.  Detection
runs on the full-resolution grey image (corner precision matters for the panel's pose) with
sub-pixel corner refinement.  ``every`` > 1 runs it on every n-th frame only and repeats the last
result in between (the panel moves slowly); 1 (default) runs it on every frame.
"""
from __future__ import annotations

import cv2
import numpy as np

from kagami.runtime.errors import ConfigError


class MarkerDetector:
    """ArUco detection of one camera.

    Args:
        dictionary: an OpenCV predefined dictionary name, e.g. ``DICT_4X4_50`` (config/panel.yaml).
        every: detect on every n-th call (>= 1), reuse the last result on the others.
    """

    def __init__(self, dictionary: str = "DICT_4X4_50", every: int = 1):
        code = getattr(cv2.aruco, str(dictionary), None)
        if not isinstance(code, int):
            raise ConfigError(f"unknown ArUco dictionary {dictionary!r}; use a cv2.aruco name such "
                                 "as DICT_4X4_50 (config/panel.yaml)")
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        self.detector = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(code), params)
        self.every = max(1, int(every))
        self._calls = 0
        self._last: list[dict] = []

    def detect(self, image: np.ndarray) -> list[dict]:
        """Markers of an (H, W, 3) BGR or (H, W) grey uint8 frame.

        Returns:
            [{"id": int, "corners": [[u, v] x 4]}] sorted by id; corners in ArUco order (top-left,
            top-right, bottom-right, bottom-left of the marker), full-res pixels.
        """
        self._calls += 1
        if (self._calls - 1) % self.every:
            return self._last
        gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        corners, ids, _ = self.detector.detectMarkers(gray)
        out = []
        if ids is not None:
            for c, i in zip(corners, ids.ravel()):
                out.append({"id": int(i), "corners": np.asarray(c, float).reshape(4, 2).round(3).tolist()})
        out.sort(key=lambda m: m["id"])
        self._last = out
        return out
