"""The synthetic studio: a scripted performer at a desk, seen by N calibrated virtual cameras.

``Studio(rig, scenario, seed, fps).frame(i)`` draws frame ``i`` of the scenario's script for every
camera of the rig and returns the images with the ground truth (the body of the ``truth`` message,
docs/contracts.md).  Frames are deterministic for (seed, i); the script loops
(``t = (i / fps) % duration_s``).

Truth conventions (world frame, metres): ``joints`` every skeleton joint; ``points`` the measured
points (``face`` = centre of the drawn face ellipsoid, hands = palm centres); ``panel.rotation``
maps panel-frame coordinates to the world (columns: panel x, y, normal); ``panel.markers`` the four
corners of each marker (ArUco order TL, TR, BR, BL, config/panel.yaml); ``visible[camera][part]``
is True when the part's projected point lies in the image, the pixel there shows that part, and at
least ``VISIBLE_FRACTION`` of the part's own skin area is unoccluded and inside the image.
"""
from __future__ import annotations

import dataclasses
import json
import logging
import re
import time
from pathlib import Path

import cv2
import numpy as np

from kagami.runtime.panel import PanelModel
from kagami.runtime.cameras import Camera, CameraRig
from kagami.runtime.errors import ConfigError
from kagami.runtime.paths import config_dir
from kagami.runtime.body import EFFECTORS

from .draw import LABELS, ViewRenderer, body_primitives
from .draw_room import RoomView, render_room
from .captured import CapturedPerformer, Placement, clip_height_m, load_motion
from .performer import Performer, Skeleton
from .script import Script
from .tour import is_tour, tour_script
from kagami.runtime.yamlfile import load_yaml

log = logging.getLogger(__name__)

SCENARIOS = ("tea", "handshake", "door", "turntable")
PARTS = EFFECTORS
VISIBLE_FRACTION = 0.30
PANEL_PX_PER_M = 1200.0
NOISE_MARGIN = 16            # px of extra noise field, for per-frame shifted crops

_BLUR_TAPS = np.float32([0.25, 0.5, 0.25])
_ROOM_CACHE: dict[str, RoomView] = {}


@dataclasses.dataclass
class Frame:
    """One tick of the studio.

    Attributes:
        index: frame index (>= 0).
        t_s: script time, seconds.
        images: camera name -> uint8 (H, W, 3) BGR, C-contiguous.
        truth: the ``truth`` message body (plain Python types).
    """

    index: int
    t_s: float
    images: dict[str, np.ndarray]
    truth: dict


def load_scene(path: str | Path | None = None) -> dict:
    """The studio's look (``config/studio/scene.yaml``)."""
    path = Path(path) if path else config_dir() / "studio" / "scene.yaml"
    return load_yaml(path, "the studio's look", required=("light", "sensor", "performer", "room"))


def load_panel(path: str | Path | None = None) -> dict:
    """The marker panel (:class:`kagami.runtime.panel.PanelModel`) with its drawn texture:
    {size, markers: [{id, center, side}], texture}."""
    model = PanelModel.load(path)
    markers = [{"id": i, "center": [float(c[:, 0].mean()), float(c[:, 1].mean())], "side": model.sides[i]}
               for i, c in model.corners.items()]
    return {"size": model.size, "markers": markers, "texture": model.texture(PANEL_PX_PER_M)}


def _room_view(cam: Camera, scene: dict) -> RoomView:
    key = json.dumps([cam.to_dict(), scene["room"], scene["light"]], sort_keys=True, default=str)
    if key not in _ROOM_CACHE:
        if len(_ROOM_CACHE) > 16:
            _ROOM_CACHE.clear()
        _ROOM_CACHE[key] = render_room(cam, scene["room"], scene["light"])
    return _ROOM_CACHE[key]


class Studio:
    """The synthetic studio.

    Args:
        rig: the virtual cameras (any number, any sizes).
        scenario: one of :data:`SCENARIOS` (or any scene file in config/scenes/).
        seed: seeds the idle sway and the sensor noise.
        fps: frames per second of the script clock.
        height_m: performer height (default: scene.yaml's, the skeleton's reference 1.70 m).
        noise: False draws clean images (no sensor noise, no blur, no brightness drift).
        motion: captured motion in place of the script: a clip path (.bvh, .amc beside its .asf,
            or SKELETON.asf:CLIP.amc) or a :class:`kagami.mocap.Motion`; the performer takes the
            clip's proportions (kagami.studio.captured).
        place: a :class:`~kagami.studio.captured.Placement` (where the performer sits or stands,
            when they enter).
    """

    def __init__(self, rig: CameraRig, scenario: str = "tea", seed: int = 0, fps: float = 30.0,
                 height_m: float | None = None, noise: bool = True, motion=None,
                 place: Placement | None = None):
        if not isinstance(rig, CameraRig) or len(rig) == 0:
            raise ConfigError("Studio needs a CameraRig with at least one camera "
                              "(e.g. CameraRig.load('config/cameras/studio.yaml'))")
        try:
            fps, seed = float(fps), int(seed)
        except (TypeError, ValueError):
            raise ConfigError(f"studio fps and seed must be numbers, got {fps!r} and {seed!r}") from None
        if not fps > 0:
            raise ConfigError(f"studio fps must be positive, got {fps}")
        self.rig, self.scenario, self.seed, self.fps = rig, str(scenario), seed, fps
        self.placement = place or Placement()
        if motion is not None:             # captured motion in place of a script (captured.py)
            clip = load_motion(motion) if isinstance(motion, (str, Path)) else motion
            self.scenario = f"motion:{Path(str(clip.source).split(',')[-1].strip()).stem}"
            height_m = height_m or clip_height_m(clip)
        if motion is None and self.scenario not in SCENARIOS and not is_tour(self.scenario) and not (
                re.fullmatch(r"[A-Za-z0-9_-]+", self.scenario)
                and (config_dir() / "scenes" / f"{self.scenario}.yaml").is_file()):
            raise ConfigError(f"unknown studio scenario {scenario!r}; pick one of {', '.join(SCENARIOS)} "
                              "(or add a scene file config/scenes/<name>.yaml)")
        self.scene = load_scene()
        look = self.scene["performer"]
        self.skeleton = Skeleton.load(height_m or look.get("height_m"))
        if motion is None:
            self.script = tour_script(self.scenario) if is_tour(self.scenario) else Script.load(self.scenario)
            self.performer = Performer(self.script, self.skeleton, seed=self.seed)
        else:
            self.script = None
            self.performer = CapturedPerformer(clip, self.fps, self.placement)
        self.objects = self.script.objects if self.script is not None else {}
        self.duration_s = float(self.performer.duration_s if self.script is None else self.script.duration_s)
        self.n_frames = max(1, int(round(self.duration_s * self.fps)))
        self.panel = load_panel()
        sensor = self.scene["sensor"]
        self.noise = bool(noise)
        self._blur = self.noise and bool(sensor.get("blur", True))
        self._drift = float(sensor.get("drift", 0.0)) if self.noise else 0.0
        rng = np.random.default_rng([self.seed, 0xC0FFEE])
        self._drift_phase = float(rng.uniform(0, 2 * np.pi))
        self._views: dict[str, ViewRenderer] = {}
        self._noise: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
        for cam in rig:
            self._views[cam.name] = ViewRenderer(cam, _room_view(cam, self.scene), self.scene["light"])
            if self.noise:
                self._noise[cam.name] = self._noise_bank(cam, rng, float(sensor["noise_sigma"]),
                                                         int(sensor.get("noise_bank", 8)))
        self._last: tuple[int, dict[str, np.ndarray]] | None = None
        self.timings_ms: dict[str, float] = {}      # camera -> wall ms its last frame took to draw
        self.cpu_ms: dict[str, float] = {}          # camera -> CPU ms of this thread for it
        self.last_areas: dict[str, dict] = {}       # camera -> {label: full analytic area, px}
        log.info("studio %s: %d cameras, %.1f s script (%d frames at %.1f fps), seed %d",
                 self.scenario, len(rig), self.duration_s, self.n_frames, self.fps, self.seed)

    # --- public API ----------------------------------------------------------------------------
    def t_of(self, i: int) -> float:
        """Script time (s) of frame ``i``."""
        return (int(i) / self.fps) % self.duration_s

    def pose_at(self, t_s: float) -> dict[str, np.ndarray]:
        """joint -> (3,) world position at script time ``t_s``, plus ``face`` (the face point)."""
        pose = self._placed(self.performer.pose_at(t_s), t_s)
        out = {k: v.copy() for k, v in pose.joints.items()}
        out["face"] = pose.points["face"].copy()
        return out

    def frame(self, i: int) -> Frame:
        """Frame ``i`` (>= 0) of every camera, with its truth."""
        try:
            i = int(i)
        except (TypeError, ValueError):
            raise ConfigError(f"studio frame index must be an integer >= 0, got {i!r}") from None
        if i < 0:
            raise ConfigError(f"studio frame index must be >= 0, got {i}")
        t = self.t_of(i)
        pose = self._placed(self.performer.pose_at(t), t)
        prims = body_primitives(pose, self.skeleton.body, self.scene["performer"], self.skeleton.scale)
        panel = self._panel_geometry(pose)
        images, labels, visible = {}, {}, {}
        gain = 1.0 + self._drift * np.sin(2 * np.pi * t / self.duration_s + self._drift_phase)
        for cam in self.rig:
            t0, c0 = time.perf_counter(), time.thread_time()
            img, lab, areas, centres = self._views[cam.name].render(
                prims, panel, self.panel["texture"] if panel else None)
            images[cam.name] = self._sensor(img, cam.name, i, gain)
            labels[cam.name] = lab
            visible[cam.name] = self._visibility(cam, lab, areas, centres)
            self.last_areas[cam.name] = areas
            self.timings_ms[cam.name] = (time.perf_counter() - t0) * 1e3
            self.cpu_ms[cam.name] = (time.thread_time() - c0) * 1e3
        self._last = (i, labels)
        return Frame(i, t, images, self._truth(t, pose, panel, visible))

    def part_masks(self, i: int) -> dict[str, np.ndarray]:
        """camera -> uint8 (H, W) labels of frame ``i`` after occlusion: 0 none, 1 face,
        2 left hand, 3 right hand (the true drawn skin of each part)."""
        if self._last is None or self._last[0] != int(i):
            self.frame(i)
        return {k: v.copy() for k, v in self._last[1].items()}

    def skin_masks(self, i: int) -> dict[str, np.ndarray]:
        """camera -> bool (H, W): the drawn skin pixels of face and hands in frame ``i``."""
        return {k: v > 0 for k, v in self.part_masks(i).items()}

    # --- internals -----------------------------------------------------------------------------
    def _placed(self, pose, t_s: float):
        """The scripted performer moved by ``place`` (a captured clip is placed when loaded)."""
        if not self.placement.moved:
            return pose
        return self.placement.apply(pose, t_s) if self.script is not None else pose

    def _noise_bank(self, cam: Camera, rng, sigma: float, n: int):
        """``n`` pairs (positive part, negative part) of Gaussian noise images, uint8, each
        ``NOISE_MARGIN`` px larger than the image so a frame can take a shifted crop."""
        w, h = cam.image_size
        bank = []
        for _ in range(max(1, n)):
            z = np.rint(rng.standard_normal(size=(h + NOISE_MARGIN, w + NOISE_MARGIN, 3),
                                            dtype=np.float32) * np.float32(sigma)).astype(np.int16)
            bank.append((np.clip(z, 0, 255).astype(np.uint8), np.clip(-z, 0, 255).astype(np.uint8)))
        return bank

    def _sensor(self, img: np.ndarray, cam: str, i: int, gain: float) -> np.ndarray:
        if not self.noise:
            return img
        if self._blur:             # optics: a 3x3 Gaussian, with the brightness gain folded in
            img = cv2.sepFilter2D(img, -1, _BLUR_TAPS * np.float32(gain), _BLUR_TAPS,
                                  borderType=cv2.BORDER_REPLICATE)
        elif gain != 1.0:
            img = cv2.convertScaleAbs(img, alpha=gain)
        bank = self._noise[cam]
        # a per-frame choice of noise image and crop offset (8 x 17 x 17 distinct fields)
        k = (i * 2654435761 + self.seed * 40503 + 12345) & 0xFFFFFFFF
        pos, neg = bank[(i * 5 + self.seed) % len(bank)]
        dx, dy = (k >> 8) % (NOISE_MARGIN + 1), (k >> 20) % (NOISE_MARGIN + 1)
        h, w = img.shape[:2]
        cv2.add(img, pos[dy:dy + h, dx:dx + w], dst=img)
        cv2.subtract(img, neg[dy:dy + h, dx:dx + w], dst=img)
        return img

    def _visibility(self, cam: Camera, labels: np.ndarray, areas: dict, centres: dict) -> dict:
        counts = cv2.calcHist([labels], [0], None, [4], [0, 4]).ravel()
        w, h = cam.image_size
        out = {}
        for part in PARTS:
            lab = LABELS[part]
            c = centres.get(lab)
            ok = False
            if c is not None and areas.get(lab, 0) > 0 and bool(cam.in_image(c[None])[0]):
                u, v = min(w - 1, max(0, int(round(c[0])))), min(h - 1, max(0, int(round(c[1]))))
                ok = labels[v, u] == lab and counts[lab] >= VISIBLE_FRACTION * areas[lab]
            out[part] = bool(ok)
        return out

    def _panel_geometry(self, pose) -> dict | None:
        if pose.panel is None:
            return None
        (w, h), R, p = self.panel["size"], pose.panel["rotation"], pose.panel["position"]
        local = np.array([[-w / 2, h / 2, 0], [w / 2, h / 2, 0], [w / 2, -h / 2, 0], [-w / 2, -h / 2, 0]])
        markers = {}
        for m in self.panel["markers"]:
            cx, cy, s = float(m["center"][0]), float(m["center"][1]), float(m["side"]) / 2
            ml = np.array([[cx - s, cy + s, 0], [cx + s, cy + s, 0], [cx + s, cy - s, 0], [cx - s, cy - s, 0]])
            markers[str(m["id"])] = p + ml @ R.T
        return {"corners": p + local @ R.T, "normal": R[:, 2], "markers": markers,
                "position": p, "rotation": R, "angle_deg": float(pose.panel["angle_deg"])}

    def _truth(self, t: float, pose, panel: dict | None, visible: dict) -> dict:
        def vec(v):
            return [float(x) for x in v]

        truth_panel = None
        if panel is not None:
            truth_panel = {"position": vec(panel["position"]),
                           "rotation": [vec(r) for r in panel["rotation"]],
                           "angle_deg": float(panel["angle_deg"]),
                           "markers": {k: [vec(c) for c in v] for k, v in panel["markers"].items()}}
        return {"scenario": self.scenario, "t_s": float(t), "phase": str(pose.phase),
                "joints": {k: vec(v) for k, v in pose.joints.items()},
                "points": {k: vec(pose.points[k]) for k in PARTS},
                "panel": truth_panel, "visible": visible}


__all__ = ["Studio", "Frame", "SCENARIOS", "PARTS", "VISIBLE_FRACTION", "load_scene", "load_panel"]
