"""Skin colour model in hue-saturation, learned from the user (paper §2.1).

Hue and saturation (OpenCV's ``HSV_FULL``: both 0..255) do not change when a Lambertian surface is
lit more or less brightly, so the lit and the shaded side of a hand, and the face under a slow change
of light, share one colour.  Two histograms over (H, S) (``BINS`` x ``BINS``): one of skin pixels
(seeded from the user's face, refreshed slowly from confidently tracked blobs), one of the scene.
The skin probability is Bayes' rule with the skin prior ``prior``::

    p(skin | c) = prior * s(c) / (prior * s(c) + (1 - prior) * b(c))

so a colour common in the scene and only near the face's colour (cardboard, wood, beige walls)
scores low even where a fixed YCrCb rule calls it skin.  Dark pixels (V < ``DARK``), whose hue is
noise, are never skin.  Applied with ``cv2.calcBackProject``: ~0.2 ms on a 320x240 frame.

Until a model is seeded, :func:`permissive_mask` (the classic Chai & Ngan rule Cr in [133, 173],
Cb in [77, 127] of YCrCb) finds candidate regions.
"""
from __future__ import annotations

import logging
from pathlib import Path

import cv2
import numpy as np
import yaml

from .errors import SkinModelError
from kagami.runtime.yamlfile import load_yaml

log = logging.getLogger(__name__)

BINS = 64                      # histogram bins per axis (H and S, 4 code values each)
_RANGES = [0, 256, 0, 256]
DARK = 40                      # V below this: hue and saturation are noise, never skin
PERMISSIVE_LO = (0, 133, 77)   # (Y, Cr, Cb) lower bound of the permissive rule
PERMISSIVE_HI = (255, 173, 127)


def permissive_mask(ycrcb: np.ndarray) -> np.ndarray:
    """(H, W) uint8 0/255 mask of the fixed Cr-Cb skin rule on an (H, W, 3) uint8 YCrCb image."""
    return cv2.inRange(ycrcb, PERMISSIVE_LO, PERMISSIVE_HI)


def to_hsv(bgr: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8 BGR -> HSV_FULL (hue 0..255)."""
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV_FULL)


def hs_histogram(bgr: np.ndarray, mask: np.ndarray | None = None, hsv: np.ndarray | None = None):
    """(BINS, BINS) float32 (H, S) histogram normalised to sum 1, and its pixel count.

    Args:
        bgr: (H, W, 3) uint8 image (or None when ``hsv`` is given).
        mask: optional (H, W) uint8; non-zero pixels are counted (dark ones never).
        hsv: its HSV_FULL conversion, if already computed.
    """
    hsv = to_hsv(bgr) if hsv is None else hsv
    bright = cv2.inRange(hsv[..., 2], DARK, 255)
    m = bright if mask is None else cv2.bitwise_and(bright, mask)
    h = cv2.calcHist([hsv], [0, 1], m, [BINS, BINS], _RANGES)
    n = int(h.sum())
    return (h / n if n else h), n


class SkinModel:
    """The learned colour model: skin and scene (H, S) histograms and their ratio table.

    Args:
        skin_hist: (BINS, BINS) skin histogram (any scale; normalised here), or None (unseeded).
        scene_hist: (BINS, BINS) scene histogram, or None (uniform).
        threshold: probability in (0, 1) above which a pixel is skin.
        prior: prior probability of skin in (0, 1) (the share of skin pixels in a view).
        smooth: Gaussian sigma in bins applied to the skin histogram (generalises a histogram
            learned from a few thousand pixels to nearby chromaticities).
    """

    def __init__(self, skin_hist=None, scene_hist=None, threshold: float = 0.5, prior: float = 0.05,
                 smooth: float = 1.0):
        if not 0.0 < threshold < 1.0:
            raise SkinModelError(f"skin threshold must lie in (0, 1), got {threshold}; 0.5 is usual")
        if not 0.0 < prior < 1.0:
            raise SkinModelError(f"skin prior must lie in (0, 1), got {prior}; 0.05 is usual")
        self.threshold, self.prior, self.smooth = float(threshold), float(prior), float(smooth)
        self.skin = None if skin_hist is None else self._check(skin_hist, "skin")
        self.scene = (np.full((BINS, BINS), 1.0 / BINS**2, np.float32) if scene_hist is None
                      else self._check(scene_hist, "scene"))
        self.n_updates = 0
        self._lut = None
        self.ratio = None
        if self.skin is not None:
            self._rebuild()

    @staticmethod
    def _check(hist, what: str) -> np.ndarray:
        h = np.asarray(hist, dtype=np.float32)
        if h.shape != (BINS, BINS) or not np.isfinite(h).all() or (h < 0).any() or h.sum() <= 0:
            raise SkinModelError(f"{what} histogram must be a non-negative, non-empty {BINS}x{BINS} "
                                 f"array, got shape {h.shape}; re-run `kagami calibrate skin`")
        return h / h.sum()

    def copy(self) -> "SkinModel":
        m = SkinModel(threshold=self.threshold, prior=self.prior, smooth=self.smooth)
        if self.skin is not None:
            m.take(self)
        return m

    def take(self, donor: "SkinModel") -> None:
        """Use ``donor``'s learned skin and scene histograms (copies), keeping this model's
        threshold and prior (another camera's model, shared at start-up)."""
        self.skin, self.scene = donor.skin.copy(), donor.scene.copy()
        self._rebuild()

    def reset(self) -> None:
        """Forget the learned skin histogram (back to the permissive rule)."""
        self.skin = None
        self._lut = None
        self.ratio = None

    @property
    def seeded(self) -> bool:
        return self.skin is not None

    def _rebuild(self) -> None:
        skin = self.skin
        if self.smooth > 0:
            skin = cv2.GaussianBlur(skin, (0, 0), self.smooth, borderType=cv2.BORDER_CONSTANT)
            skin = skin / max(float(skin.sum()), 1e-12)
        scene = cv2.GaussianBlur(self.scene, (0, 0), 0.7, borderType=cv2.BORDER_CONSTANT)
        scene = scene / max(float(scene.sum()), 1e-12) + 1e-5
        num = self.prior * skin
        self.ratio = (num / (num + (1 - self.prior) * scene)).astype(np.float32)
        self.ratio[skin < 1e-6] = 0.0
        self._lut = self.ratio

    # --- learning -----------------------------------------------------------------------
    def seed(self, bgr: np.ndarray, skin_mask: np.ndarray, scene_mask: np.ndarray | None = None) -> None:
        """Learn the model afresh: skin from ``skin_mask`` pixels, scene from ``scene_mask`` ones.

        Args:
            bgr: (H, W, 3) uint8 BGR image.
            skin_mask: (H, W) uint8 mask of known skin pixels (e.g. the face blob).
            scene_mask: (H, W) uint8 mask of the scene pixels (None: the whole image).
        """
        skin, n = hs_histogram(bgr, skin_mask)
        if n < 20:
            raise SkinModelError("cannot seed the skin model from fewer than 20 pixels; "
                                 "make sure the face is in view and lit")
        self.skin = skin
        self.scene = hs_histogram(bgr, scene_mask)[0]
        self.n_updates = 0
        self._rebuild()
        log.info("skin model seeded from %d pixels", n)

    def update(self, bgr: np.ndarray, skin_mask: np.ndarray | None, scene_mask: np.ndarray | None = None,
               rate_skin: float = 0.02, rate_scene: float = 0.01) -> None:
        """Blend new evidence in slowly (exponential forgetting), following a change of light.

        Args:
            bgr: (H, W, 3) uint8 BGR image.
            skin_mask: (H, W) uint8 mask of confidently tracked skin pixels, or None (scene only).
            scene_mask: (H, W) uint8 mask of scene (non-skin) pixels, or None (the whole image).
            rate_skin, rate_scene: blend rates per call, in [0, 1].
        """
        if self.skin is None:
            return
        if skin_mask is not None:
            h, n = hs_histogram(bgr, skin_mask)
            if n >= 20:
                self.skin = (1 - rate_skin) * self.skin + rate_skin * h
        h, n = hs_histogram(bgr, scene_mask)
        if n:
            self.scene = (1 - rate_scene) * self.scene + rate_scene * h
        self.n_updates += 1
        self._rebuild()

    # --- use ------------------------------------------------------------------------------
    def probability(self, bgr: np.ndarray) -> np.ndarray:
        """(H, W) uint8 skin probability x 255 of an (H, W, 3) uint8 BGR image."""
        if self._lut is None:
            raise SkinModelError("the skin model is not seeded yet; seed it from the face or load "
                                 "one written by `kagami calibrate skin`")
        hsv = to_hsv(bgr)
        prob = cv2.calcBackProject([hsv], [0, 1], self._lut, _RANGES, 255.0)
        dark = cv2.inRange(hsv[..., 2], 0, DARK - 1)
        prob[dark > 0] = 0
        return prob

    def mask(self, bgr: np.ndarray, blur: int = 3) -> np.ndarray:
        """(H, W) uint8 0/255 skin mask of a BGR image: the learned model when seeded, else the
        permissive YCrCb rule.

        Args:
            blur: box filter size applied to the probability before the threshold (sensor noise
                scatters single pixels across bins); 1 for none.
        """
        if self._lut is None:
            return permissive_mask(cv2.cvtColor(bgr, cv2.COLOR_BGR2YCrCb))
        return self.threshold_mask(self.probability(bgr), blur)

    def threshold_mask(self, prob: np.ndarray, blur: int = 3) -> np.ndarray:
        """(H, W) uint8 0/255 mask from a :meth:`probability` image (box blur, then threshold)."""
        if blur > 1:
            prob = cv2.blur(prob, (blur, blur))
        return cv2.threshold(prob, int(self.threshold * 255), 255, cv2.THRESH_BINARY)[1]

    # --- files ----------------------------------------------------------------------------
    def to_dict(self) -> dict:
        if self.skin is None:
            raise SkinModelError("an unseeded skin model cannot be saved; learn it first")
        return {"kind": "hs_bayes_histogram", "bins": BINS, "threshold": self.threshold,
                "prior": self.prior, "smooth": self.smooth,
                "skin": np.round(self.skin, 7).tolist(), "scene": np.round(self.scene, 7).tolist()}

    def save(self, path: str | Path) -> None:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(
            "# Skin colour model written by `kagami calibrate skin` (kagami.blob_tracker.skin):\n"
            "# hue-saturation histograms of skin and scene; the tracker loads it with skin_model: <path>.\n"
            + yaml.safe_dump(self.to_dict(), default_flow_style=None, sort_keys=False))

    @classmethod
    def from_dict(cls, d: dict, where: str = "<memory>") -> "SkinModel":
        if not isinstance(d, dict) or d.get("kind") != "hs_bayes_histogram":
            raise SkinModelError(f"{where}: not a kagami skin model (kind: hs_bayes_histogram); "
                                 "write one with `kagami calibrate skin`")
        if int(d.get("bins", -1)) != BINS:
            raise SkinModelError(f"{where}: model has {d.get('bins')} bins, this build uses {BINS}; "
                                 "re-run `kagami calibrate skin`")
        try:
            return cls(d["skin"], d.get("scene"), threshold=float(d.get("threshold", 0.5)),
                       prior=float(d.get("prior", 0.05)), smooth=float(d.get("smooth", 1.0)))
        except (KeyError, TypeError, ValueError) as exc:
            raise SkinModelError(f"{where}: malformed skin model ({exc}); re-run `kagami calibrate skin`") from exc

    @classmethod
    def load(cls, path: str | Path) -> "SkinModel":
        path = Path(path)
        doc = load_yaml(path, "skin model", error=SkinModelError,
                        hint=f"write one with `kagami calibrate skin -o {path}` or use skin_model: auto")
        return cls.from_dict(doc, where=str(path))
