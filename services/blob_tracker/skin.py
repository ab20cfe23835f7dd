"""Skin colour model in the Cr-Cb chrominance plane (paper §2.1, learned from the user).

Two 2D histograms over (Cr, Cb) of YCrCb (OpenCV's 8-bit YCrCb, luminance ignored so a change of
brightness hardly matters): one of skin pixels (seeded from the user's face, refreshed slowly from
confidently tracked blobs) and one of the scene (every pixel).  The back-projected value is the
Bayes ratio ``p(skin | c) = s(c) / (s(c) + b(c))`` with equal priors (Swain & Ballard's ratio
histogram), so a colour that is common in the scene but rare on the face (wood, beige walls) scores
low even when a fixed YCrCb rule would call it skin.

Until a model is seeded, :func:`permissive_mask` (the classic Chai & Ngan rule
Cr in [133, 173], Cb in [77, 127]) finds candidate regions.
"""
from __future__ import annotations

import logging
from pathlib import Path

import cv2
import numpy as np
import yaml

from .errors import SkinModelError

log = logging.getLogger(__name__)

BINS = 32                      # histogram bins per axis (8 code values per bin)
_RANGES = [0, 256, 0, 256]
_CHANNELS = [1, 2]             # Cr, Cb of YCrCb
PERMISSIVE_LO = (0, 133, 77)   # (Y, Cr, Cb) lower bound of the permissive rule
PERMISSIVE_HI = (255, 173, 127)


def permissive_mask(ycrcb: np.ndarray) -> np.ndarray:
    """(H, W) uint8 0/255 mask of the fixed Cr-Cb skin rule on an (H, W, 3) uint8 YCrCb image."""
    return cv2.inRange(ycrcb, PERMISSIVE_LO, PERMISSIVE_HI)


def crcb_histogram(ycrcb: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """(BINS, BINS) float32 histogram of (Cr, Cb), normalised to sum 1 (zeros if no pixel).

    Args:
        ycrcb: (H, W, 3) uint8 YCrCb image.
        mask: optional (H, W) uint8 mask; non-zero pixels are counted.
    """
    h = cv2.calcHist([ycrcb], _CHANNELS, mask, [BINS, BINS], _RANGES)
    total = float(h.sum())
    return h / total if total > 0 else h


class SkinModel:
    """The learned colour model: skin and scene histograms and their ratio lookup table.

    Args:
        skin_hist: (BINS, BINS) skin histogram (any scale; normalised here), or None (unseeded).
        scene_hist: (BINS, BINS) scene histogram, or None (uniform).
        threshold: probability in (0, 1) above which a pixel is skin.
        smooth: Gaussian sigma in bins applied to the skin histogram before use (generalises a
            histogram learned from few pixels to nearby chroma).
    """

    def __init__(self, skin_hist=None, scene_hist=None, threshold: float = 0.5, smooth: float = 0.8):
        if not 0.0 < threshold < 1.0:
            raise SkinModelError(f"skin threshold must lie in (0, 1), got {threshold}; 0.5 is usual")
        self.threshold = float(threshold)
        self.smooth = float(smooth)
        self.skin = None if skin_hist is None else self._check(skin_hist, "skin")
        self.scene = (np.full((BINS, BINS), 1.0 / BINS**2, np.float32) if scene_hist is None
                      else self._check(scene_hist, "scene"))
        self.n_updates = 0
        self._lut = None
        if self.skin is not None:
            self._rebuild()

    @staticmethod
    def _check(hist, what: str) -> np.ndarray:
        h = np.asarray(hist, dtype=np.float32)
        if h.shape != (BINS, BINS) or not np.isfinite(h).all() or (h < 0).any() or h.sum() <= 0:
            raise SkinModelError(f"{what} histogram must be a non-negative, non-empty {BINS}x{BINS} "
                                 f"array, got shape {h.shape}; re-run `kagami calibrate skin`")
        return h / h.sum()

    def reset(self) -> None:
        """Forget the learned skin histogram (back to the permissive rule)."""
        self.skin = None
        self._lut = None

    @property
    def seeded(self) -> bool:
        return self.skin is not None

    def _rebuild(self) -> None:
        skin = self.skin
        if self.smooth > 0:
            skin = cv2.GaussianBlur(skin, (0, 0), self.smooth, borderType=cv2.BORDER_CONSTANT)
            skin = skin / max(float(skin.sum()), 1e-12)
        scene = cv2.GaussianBlur(self.scene, (0, 0), 0.5, borderType=cv2.BORDER_CONSTANT)
        scene = scene / max(float(scene.sum()), 1e-12)
        eps = 1e-6
        self._lut = (skin / (skin + scene + eps)).astype(np.float32)
        self._lut[skin < 1e-5] = 0.0

    # --- learning -----------------------------------------------------------------------
    def seed(self, ycrcb: np.ndarray, skin_mask: np.ndarray, scene_mask: np.ndarray | None = None) -> None:
        """Learn the model afresh: skin from ``skin_mask`` pixels, scene from ``scene_mask`` ones.

        Args:
            ycrcb: (H, W, 3) uint8 YCrCb image.
            skin_mask: (H, W) uint8 mask of known skin pixels (e.g. the face blob).
            scene_mask: (H, W) uint8 mask of the scene pixels (None: the whole image).
        """
        if int(np.count_nonzero(skin_mask)) < 20:
            raise SkinModelError("cannot seed the skin model from fewer than 20 pixels; "
                                 "make sure the face is in view and lit")
        self.skin = crcb_histogram(ycrcb, skin_mask)
        self.scene = crcb_histogram(ycrcb, scene_mask)
        self.n_updates = 0
        self._rebuild()
        log.info("skin model seeded from %d pixels", int(np.count_nonzero(skin_mask)))

    def update(self, ycrcb: np.ndarray, skin_mask: np.ndarray | None, scene_mask: np.ndarray | None = None,
               rate_skin: float = 0.02, rate_scene: float = 0.01) -> None:
        """Blend new evidence in slowly (exponential forgetting), following a change of light.

        Args:
            ycrcb: (H, W, 3) uint8 YCrCb image.
            skin_mask: (H, W) uint8 mask of confidently tracked skin pixels, or None (scene only).
            scene_mask: (H, W) uint8 mask of scene (non-skin) pixels, or None (the whole image).
            rate_skin, rate_scene: blend rates per call, in [0, 1].
        """
        if self.skin is None:
            return
        if skin_mask is not None and np.count_nonzero(skin_mask) >= 20:
            self.skin = (1 - rate_skin) * self.skin + rate_skin * crcb_histogram(ycrcb, skin_mask)
        self.scene = (1 - rate_scene) * self.scene + rate_scene * crcb_histogram(ycrcb, scene_mask)
        self.n_updates += 1
        self._rebuild()

    # --- use ------------------------------------------------------------------------------
    def probability(self, ycrcb: np.ndarray) -> np.ndarray:
        """(H, W) uint8 skin probability x 255 of an (H, W, 3) uint8 YCrCb image."""
        if self._lut is None:
            raise SkinModelError("the skin model is not seeded yet; seed it from the face or load "
                                 "one written by `kagami calibrate skin`")
        return cv2.calcBackProject([ycrcb], _CHANNELS, self._lut, _RANGES, 255.0)

    def mask(self, ycrcb: np.ndarray, blur: int = 3) -> np.ndarray:
        """(H, W) uint8 0/255 skin mask: learned model when seeded, else the permissive rule.

        Args:
            blur: box filter size applied to the probability before the threshold (sensor noise
                scatters single pixels across histogram bins); 1 for none.
        """
        if self._lut is None:
            return permissive_mask(ycrcb)
        prob = self.probability(ycrcb)
        if blur > 1:
            prob = cv2.blur(prob, (blur, blur))
        return cv2.threshold(prob, int(self.threshold * 255), 255, cv2.THRESH_BINARY)[1]

    # --- files ----------------------------------------------------------------------------
    def to_dict(self) -> dict:
        if self.skin is None:
            raise SkinModelError("an unseeded skin model cannot be saved; learn it first")
        return {"kind": "crcb_ratio_histogram", "bins": BINS, "threshold": self.threshold,
                "smooth": self.smooth,
                "skin": np.round(self.skin, 7).tolist(), "scene": np.round(self.scene, 7).tolist()}

    def save(self, path: str | Path) -> None:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(
            "# Skin colour model written by `kagami calibrate skin` (kagami.blob_tracker.skin):\n"
            "# Cr-Cb histograms of skin and scene; the tracker loads it with skin_model: <path>.\n"
            + yaml.safe_dump(self.to_dict(), default_flow_style=None, sort_keys=False))

    @classmethod
    def from_dict(cls, d: dict, where: str = "<memory>") -> "SkinModel":
        if not isinstance(d, dict) or d.get("kind") != "crcb_ratio_histogram":
            raise SkinModelError(f"{where}: not a kagami skin model (kind: crcb_ratio_histogram); "
                                 "write one with `kagami calibrate skin`")
        if int(d.get("bins", -1)) != BINS:
            raise SkinModelError(f"{where}: model has {d.get('bins')} bins, this build uses {BINS}; "
                                 "re-run `kagami calibrate skin`")
        try:
            return cls(d["skin"], d.get("scene"), threshold=float(d.get("threshold", 0.5)),
                       smooth=float(d.get("smooth", 0.8)))
        except (KeyError, TypeError, ValueError) as exc:
            raise SkinModelError(f"{where}: malformed skin model ({exc}); re-run `kagami calibrate skin`") from exc

    @classmethod
    def load(cls, path: str | Path) -> "SkinModel":
        path = Path(path)
        if not path.is_file():
            raise SkinModelError(f"{path}: skin model not found; write one with `kagami calibrate skin "
                                 f"-o {path}` or use skin_model: auto")
        try:
            doc = yaml.safe_load(path.read_text())
        except yaml.YAMLError as exc:
            raise SkinModelError(f"{path}: not valid YAML ({exc})") from exc
        return cls.from_dict(doc, where=str(path))
