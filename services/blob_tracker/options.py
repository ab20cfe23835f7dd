"""The blob tracker's typed options (resolved by the runtime from the graph and ``--set``).

The per-camera core (:class:`~kagami.blob_tracker.core.CameraTracker`) takes the instance; benches
and tests may give it a dict of a few per-camera fields (:data:`~kagami.blob_tracker.core.DEFAULTS`),
which it resolves into one, checked and converted.
"""
from __future__ import annotations

import dataclasses

from kagami.runtime.errors import ConfigError

#: fields only the service shell reads (not the per-camera core)
SHELL_FIELDS = ("cameras", "skin_model", "no_face_warn_s")


@dataclasses.dataclass(frozen=True)
class Options:
    cameras: str | list = "all"     # "all" | [camera names] served by this process
    skin_model: str = "auto"        # "auto" (learn from the face at start-up) | path of `kagami calibrate skin` output
    no_face_warn_s: float = 2.0     # a camera without a face this long (s, capture time) is reported
    scale: float = 0.5              # working resolution of the segmentation (reduced / full)
    min_area_px: float = 120.0      # smallest blob, full-res pixels
    min_face_px: float = 200.0      # a face at the seat smaller than this (working px): full res, smaller blobs
    max_candidates: int = 6         # largest blobs considered per frame
    refine: bool = True             # full-res centroid refinement inside each blob's box
    bg_threshold: float = 22.0      # background colour distance (grey levels 0..255)
    bg_rate: float = 0.02           # background update rate per frame (0..1)
    seed_after: int = 5             # frames of a stable face before the skin model is seeded (auto)
    refresh_every: int = 15         # frames between skin-model refreshes (0: never)
    refresh_rate: float = 0.05      # blend rate of a refresh (0..1)
    skin_threshold: float = 0.5     # skin probability threshold of the learned model (0..1)
    share_skin: bool = True         # cameras of one process share the first learned skin model
    agree_hands: bool = True        # cameras of one process check their hand labels against each other
    relink_hands: bool = True       # a faceless camera's hand tracks follow the face-seeing cameras' rays (relink.py)
    guide_hands: bool = True        # a hand one camera misses is looked for along another's ray (guided.py)
    face_search_every: int = 3      # frames between whole-image face searches while a camera has no face
    lost_after: int = 8             # frames missing before a label is re-acquired from priors
    markers: bool = True            # detect ArUco markers in the same pass
    marker_idle_every: int = 2      # full-frame marker search period (frames) while none is seen (one
    #                                 threshold window each, in turn: a panel is found within 3x this)
    marker_full_every: int = 15     # full-frame search period (frames) while markers are followed
    marker_dictionary: str = "DICT_4X4_50"   # OpenCV ArUco dictionary name

    def __post_init__(self):
        cams = self.cameras
        if not (cams == "all" or isinstance(cams, str)
                or (isinstance(cams, (list, tuple)) and all(isinstance(c, str) for c in cams))):
            raise ConfigError(f"blob-tracker option cameras={cams!r}: give 'all' or a list of camera names")
        if not 0.0 < self.scale <= 1.0:
            raise ConfigError(f"blob-tracker option scale={self.scale}: must lie in (0, 1]; 0.5 is usual")
        if not 0.0 < self.skin_threshold < 1.0:
            raise ConfigError(f"blob-tracker option skin_threshold={self.skin_threshold}: must lie in (0, 1)")


def tracker_defaults() -> dict:
    """Defaults of the per-camera core's fields."""
    return {f.name: f.default for f in dataclasses.fields(Options) if f.name not in SHELL_FIELDS}
