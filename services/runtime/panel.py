"""The marker panel (config/panel.yaml): the real object that drives the virtual turntable.

One home for its geometry. The triangulator fits it to marker corners; the studio draws it from
:meth:`PanelModel.texture`. Panel frame: origin at the panel's centre, x along its long side, y "up"
on its face, z the normal out of the marker face; metres. Marker corners in ArUco's order as seen
from the front: top-left, top-right, bottom-right, bottom-left (top = panel +y).
"""
from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Mapping

import numpy as np

from .errors import ConfigError
from .yamlfile import load_yaml


@dataclasses.dataclass
class PanelModel:
    """The panel's geometry.

    Attributes:
        dictionary: ArUco dictionary name (``DICT_4X4_50``).
        size: (width, height) of the panel, metres.
        corners: marker id -> (4, 3) corners in the panel frame (ArUco order TL TR BR BL), metres.
        sides: marker id -> side length, metres.
    """

    dictionary: str
    size: tuple[float, float]
    corners: dict[int, np.ndarray]
    sides: dict[int, float] = dataclasses.field(default_factory=dict)

    @classmethod
    def from_dict(cls, doc: Mapping, where: str = "panel") -> "PanelModel":
        try:
            corners, sides = {}, {}
            for m in doc["markers"]:
                cx, cy = (float(v) for v in m["center"])
                h = float(m["side"]) / 2
                corners[int(m["id"])] = np.array([[cx - h, cy + h, 0], [cx + h, cy + h, 0],
                                                  [cx + h, cy - h, 0], [cx - h, cy - h, 0]])
                sides[int(m["id"])] = 2 * h
            size = tuple(float(v) for v in doc.get("size", (0.0, 0.0)))
            return cls(dictionary=str(doc.get("dictionary", "DICT_4X4_50")), size=size,
                       corners=corners, sides=sides)
        except (KeyError, TypeError, ValueError) as exc:
            raise ConfigError(f"{where}: malformed panel definition ({exc}); it needs markers: "
                              "[{id, center: [x, y], side}] (see config/panel.yaml)") from exc

    @classmethod
    def load(cls, path: str | Path | None = None) -> "PanelModel":
        """Read a panel file (default ``config/panel.yaml``)."""
        if path is None:
            from .paths import config_dir
            path = config_dir() / "panel.yaml"
        return cls.from_dict(load_yaml(path, "the marker panel", required=("markers",)), where=str(path))

    def texture(self, px_per_m: float) -> np.ndarray:
        """The panel's face as a BGR image (H, W, 3) uint8, ``px_per_m`` pixels a metre: light
        background, each marker drawn at its place (row 0 is the panel's top edge, +y)."""
        import cv2

        width, height = self.size
        if not hasattr(cv2.aruco, self.dictionary):
            raise ConfigError(f"panel: unknown ArUco dictionary {self.dictionary!r} (e.g. DICT_4X4_50)")
        dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        tex = np.full((round(height * px_per_m), round(width * px_per_m)), 235, np.uint8)
        for marker_id, c in self.corners.items():
            side_m = self.sides[marker_id]
            side = round(side_m * px_per_m)
            img = cv2.aruco.generateImageMarker(dictionary, marker_id, side)
            img = np.where(img > 127, 235, 25).astype(np.uint8)
            c0 = round((c[0, 0] + width / 2) * px_per_m)      # top-left corner's x
            r0 = round((height / 2 - c[0, 1]) * px_per_m)     # top-left corner's y (down)
            tex[r0:r0 + side, c0:c0 + side] = img
        return cv2.cvtColor(tex, cv2.COLOR_GRAY2BGR)
