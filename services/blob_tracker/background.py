"""Background model: a per-pixel running mean that tells moving things from static clutter.

The scene behind the user (wall, desk, shelf) is static apart from a slow drift of brightness and
sensor noise.  The model keeps a float32 running mean of the (reduced-resolution) BGR image and
marks a pixel *foreground* when its largest channel difference from the mean, after compensating the
global brightness gain, exceeds ``threshold`` grey levels.  The mean is updated everywhere with a
small rate **except inside tracked regions** (the caller passes that mask), so a hand held still for
seconds is not absorbed, while a ghost left where a hand used to be fades in ~1/rate frames.
"""
from __future__ import annotations

import cv2
import numpy as np


YOUNG_FRAMES = 3     # a model this old already tells what moved since the first frames (``young``)


class BackgroundModel:
    """Running-mean background of one camera.

    Args:
        threshold: colour distance (max over channels, grey levels 0..255) above which a pixel is
            foreground.
        rate: update rate per frame (0..1); 1/rate frames is the memory.
        warmup: frames after the first during which nothing is called static (the model is young).
    """

    def __init__(self, threshold: float = 22.0, rate: float = 0.02, warmup: int = 10):
        self.threshold = float(threshold)
        self.rate = float(rate)
        self.warmup = int(warmup)
        self.mean: np.ndarray | None = None
        self.frames = 0
        self._cache: np.ndarray | None = None

    def reset(self) -> None:
        self.mean = None
        self.frames = 0
        self._cache = None

    @property
    def ready(self) -> bool:
        """True once the model is old enough for its foreground to be trusted."""
        return self.mean is not None and self.frames > self.warmup

    @property
    def young_ready(self) -> bool:
        """True once the model is old enough (``YOUNG_FRAMES``) to say what moved since its first
        frames: not to call a still hand static, but to tell a live user from furniture."""
        return self.mean is not None and (self.ready or self.frames >= YOUNG_FRAMES)

    def foreground(self, bgr: np.ndarray, young: bool = False) -> np.ndarray:
        """(H, W) uint8 0/255 foreground mask of an (H, W, 3) uint8 image (all 255 until ready;
        with ``young``, until :attr:`young_ready`).

        A new image size restarts the model.
        """
        if self.mean is None or self.mean.shape != bgr.shape:
            self.mean = bgr.astype(np.float32)
            self.frames = 0
            self._cache = None
        if not (self.young_ready if young else self.ready):
            return np.full(bgr.shape[:2], 255, np.uint8)
        mean8 = self._mean8() if self._gain_ok(bgr) else self._gained(bgr)
        diff = cv2.absdiff(bgr, mean8)
        d = cv2.max(cv2.max(diff[..., 0], diff[..., 1]), diff[..., 2])
        return cv2.threshold(d, self.threshold, 255, cv2.THRESH_BINARY)[1]

    def _mean8(self) -> np.ndarray:
        """The mean as uint8, converted once per update."""
        if self._cache is None:
            self._cache = cv2.convertScaleAbs(self.mean)
        return self._cache

    def _gain(self, bgr: np.ndarray) -> float:
        """Global brightness ratio image / model, from a sparse grid of pixels (robust median)."""
        a = bgr[::8, ::8].astype(np.float32).sum(axis=2).ravel()
        b = self.mean[::8, ::8].sum(axis=2).ravel()
        ok = b > 30
        if ok.sum() < 16:
            return 1.0
        return float(np.median(a[ok] / b[ok]))

    def _gain_ok(self, bgr: np.ndarray) -> bool:
        self._last_gain = self._gain(bgr)
        return abs(self._last_gain - 1.0) < 0.02

    def _gained(self, bgr: np.ndarray) -> np.ndarray:
        return cv2.convertScaleAbs(self.mean, alpha=self._last_gain)

    def update(self, bgr: np.ndarray, frozen: np.ndarray | None = None) -> None:
        """Blend the image into the mean, except where ``frozen`` (uint8 mask) is non-zero."""
        self._cache = None
        if self.mean is None or self.mean.shape != bgr.shape:
            self.mean = bgr.astype(np.float32)
            self.frames = 0
            return
        self.frames += 1
        rate = self.rate if self.ready else max(self.rate, 1.0 / (self.frames + 1))
        if frozen is None:
            cv2.accumulateWeighted(bgr, self.mean, rate)
        else:
            cv2.accumulateWeighted(bgr, self.mean, rate, mask=cv2.bitwise_not(frozen))
