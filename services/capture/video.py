"""Video folders: a replay source in place of cameras, and the writer that makes them.

A video folder holds::

    DIR/cameras.yaml      the rig (docs/design.md §4)
    DIR/<camera>.mp4      one video per camera of cameras.yaml (or .avi, .mkv), equal frame counts,
                          each at its camera's calibrated image_size
    DIR/truth.jsonl       optional: one JSON object per line, the `truth` body plus "frame_index"

Frames of the same index are one tick (one ``seq``).  Every problem raises a
:class:`~kagami.runtime.errors.SourceError` (or ``CalibrationError`` for cameras.yaml) naming the
file and what is wrong.
"""
from __future__ import annotations

import json
import logging
import math
import time
from pathlib import Path
from typing import Callable

import cv2
import numpy as np

from kagami.runtime.cameras import CameraRig
from kagami.runtime.errors import SourceError

from kagami.runtime.rates import RateMeter

from .sources import FrameSource, Tick

log = logging.getLogger(__name__)

VIDEO_EXTENSIONS = (".mp4", ".avi", ".mkv")
TRUTH_FILE = "truth.jsonl"
CAMERAS_FILE = "cameras.yaml"

#: codec name -> (FourCC, file extension, description).  All four are written and read back by
#: the opencv-python wheel's bundled FFmpeg (checked on 5.1).
CODECS = {
    "mp4v": ("mp4v", ".mp4", "MPEG-4 part 2, lossy, small (default)"),
    "mjpg": ("MJPG", ".avi", "Motion JPEG, lossy, fast to seek"),
    "png": ("png ", ".avi", "PNG frames, lossless"),
    "ffv1": ("FFV1", ".mkv", "FFV1, lossless, slow to decode"),
}


def default_capture_factory(path: str):
    return cv2.VideoCapture(path, cv2.CAP_FFMPEG)


def find_video(folder: Path, name: str) -> Path:
    """The one video of camera ``name`` in ``folder`` (``<name>.mp4|.avi|.mkv``)."""
    found = [folder / f"{name}{ext}" for ext in VIDEO_EXTENSIONS if (folder / f"{name}{ext}").is_file()]
    if not found:
        present = sorted(p.name for p in folder.iterdir() if p.suffix.lower() in VIDEO_EXTENSIONS)
        raise SourceError(
            f"{folder / (name + '.mp4')}: no video for camera {name!r} (looked for "
            f"{', '.join(name + e for e in VIDEO_EXTENSIONS)}; videos present: "
            f"{', '.join(present) or 'none'}); a video folder needs one video per camera of "
            f"{CAMERAS_FILE}, named after the camera")
    if len(found) > 1:
        raise SourceError(f"{folder}: camera {name!r} has {len(found)} videos "
                          f"({', '.join(p.name for p in found)}); keep exactly one")
    return found[0]


def load_truth(path: Path) -> dict[int, dict]:
    """Read ``truth.jsonl``: frame_index -> truth body (without ``frame_index``)."""
    truth: dict[int, dict] = {}
    with open(path, encoding="utf-8") as fh:
        for lineno, line in enumerate(fh, 1):
            if not line.strip():
                continue
            try:
                obj = json.loads(line)
            except json.JSONDecodeError as exc:
                raise SourceError(f"{path}:{lineno}: not valid JSON ({exc}); each line must be one "
                                  "truth object with a frame_index (or delete the file)") from exc
            if not isinstance(obj, dict) or not isinstance(obj.get("frame_index"), int):
                raise SourceError(f"{path}:{lineno}: expected a JSON object with an integer "
                                  "'frame_index' (the truth body of that frame)")
            index = obj.pop("frame_index")
            if index in truth:
                raise SourceError(f"{path}:{lineno}: frame_index {index} appears twice")
            truth[index] = obj
    return truth


class VideoFolderSource(FrameSource):
    """Replay a video folder, tick by tick.

    Args:
        folder: the video folder.
        rig: a calibration to use instead of ``folder/cameras.yaml`` (None: load that file).
        loop: restart at the end (``index`` keeps increasing, ``frame_index`` restarts).
        verify: decode every video once at open, so a truncated or corrupt file is reported before
            the first tick (about 1 ms a frame for 640x480 mp4v studio footage).
        capture_factory: ``path -> VideoCapture-like`` (tests).
    Raises:
        SourceError / CalibrationError naming the file and the problem.
    """

    live = False

    def __init__(self, folder: str | Path, rig: CameraRig | None = None, loop: bool = False,
                 verify: bool = True, capture_factory: Callable | None = None):
        self.folder = Path(folder)
        if not self.folder.is_dir():
            raise SourceError(f"{self.folder}: video folder not found; give video:<dir> with a folder "
                              f"holding {CAMERAS_FILE} and one video per camera")
        self.rig = rig if rig is not None else CameraRig.load(self.folder / CAMERAS_FILE)
        self.loop = bool(loop)
        self._factory = capture_factory or default_capture_factory
        self.paths = {cam.name: find_video(self.folder, cam.name) for cam in self.rig}
        self._caps: dict[str, object] = {}
        try:
            counts, rates = self._probe()
            self.n_frames = self._agree(counts)
            self.fps = self._rate(rates)
            if verify:
                self._verify()
            self._open_all()
        except Exception:
            self.close()
            raise
        truth_path = self.folder / TRUTH_FILE
        self.truth = load_truth(truth_path) if truth_path.is_file() else {}
        if self.truth and len(self.truth) != self.n_frames:
            log.warning("%s: truth for %d frames, videos have %d; frames without truth carry none",
                        truth_path, len(self.truth), self.n_frames)
        self._index = 0
        self._pos = 0
        self._loops = 0
        self._meter = RateMeter()
        log.info("video folder %s: %d camera(s), %d frames at %.2f fps, truth: %s", self.folder,
                 len(self.rig), self.n_frames, self.fps, "yes" if self.truth else "no")

    # --- opening and checking -----------------------------------------------------------------
    def _capture(self, name: str):
        path = self.paths[name]
        if path.stat().st_size == 0:
            raise SourceError(f"{path}: empty file (0 bytes); re-export or copy the video again")
        cap = self._factory(str(path))
        if cap is None or not cap.isOpened():
            raise SourceError(f"{path}: cannot be opened as a video (truncated, corrupt, or a codec "
                              "this OpenCV cannot decode); re-export it (`kagami studio export`) or "
                              "re-encode it as mp4v/MJPG")
        return cap

    def _probe(self) -> tuple[dict[str, int], dict[str, float]]:
        counts, rates = {}, {}
        for cam in self.rig:
            path, cap = self.paths[cam.name], self._capture(cam.name)
            try:
                size = (int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)))
                if size != tuple(cam.image_size):
                    raise SourceError(
                        f"{path}: frames are {size[0]}x{size[1]} but {self.rig.source} calibrates "
                        f"{cam.name} at {cam.image_size[0]}x{cam.image_size[1]}; use the calibration "
                        "made for these videos")
                counts[cam.name] = int(round(cap.get(cv2.CAP_PROP_FRAME_COUNT)))
                rates[cam.name] = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
            finally:
                cap.release()
        return counts, rates

    def _agree(self, counts: dict[str, int]) -> int:
        bad = {n: c for n, c in counts.items() if c <= 0}
        if bad:
            name = next(iter(bad))
            raise SourceError(f"{self.paths[name]}: reports no frame count (a stream without an "
                              "index, or truncated); re-encode it into mp4/avi/mkv")
        if len(set(counts.values())) > 1:
            listing = ", ".join(f"{self.paths[n].name}: {c}" for n, c in counts.items())
            raise SourceError(f"{self.folder}: the videos have different frame counts ({listing}); "
                              "every camera's video must hold the same frames (cut them to one range)")
        return next(iter(counts.values()))

    def _rate(self, rates: dict[str, float]) -> float:
        good = [r for r in rates.values() if r > 0 and math.isfinite(r)]
        if not good:
            log.warning("%s: the videos report no frame rate; assuming 30 fps", self.folder)
            return 30.0
        if max(good) - min(good) > 1e-3 * max(good):
            log.warning("%s: the videos report different frame rates (%s); pacing at %.3f fps",
                        self.folder, ", ".join(f"{n}: {r:.3f}" for n, r in rates.items()), good[0])
        return good[0]

    def _verify(self) -> None:
        """Decode (grab) every frame of every video: the announced count must be readable."""
        for cam in self.rig:
            cap = self._capture(cam.name)
            try:
                for k in range(self.n_frames):
                    if not cap.grab():
                        raise self._short(cam.name, k)
            finally:
                cap.release()

    def _short(self, name: str, k: int) -> SourceError:
        return SourceError(f"{self.paths[name]}: truncated or corrupt: frame {k} of {self.n_frames} "
                           "cannot be read; re-export or re-copy the file")

    def _open_all(self) -> None:
        self.close()
        self._caps = {cam.name: self._capture(cam.name) for cam in self.rig}

    # --- FrameSource ------------------------------------------------------------------------------
    def read(self) -> Tick | None:
        if self._pos >= self.n_frames:
            if not self.loop:
                return None
            self._open_all()
            self._pos = 0
            self._loops += 1
        images = {}
        for name, cap in self._caps.items():
            ok, img = cap.read()
            if not ok or img is None:
                raise self._short(name, self._pos)
            images[name] = img
        tick = Tick(index=self._index, frame_index=self._pos, stamp_ns=time.time_ns(), images=images,
                    truth=self.truth.get(self._pos))
        self._index += 1
        self._pos += 1
        self._meter.tick(time.monotonic())
        return tick

    def close(self) -> None:
        for cap in self._caps.values():
            cap.release()
        self._caps = {}

    def stats(self) -> dict:
        return {"fps": self._meter.rate(), "read_failures": 0, "reconnects": 0,
                "frames_read": self._index, "loops": self._loops}


def _jsonable(obj):
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"{type(obj).__name__} is not JSON serialisable")


class VideoFolderWriter:
    """Write a video folder: ``cameras.yaml`` now, one video per camera and ``truth.jsonl`` per tick.

    Args:
        folder: the output folder (created; existing files of the same names are replaced).
        rig: the cameras (their names name the videos, their image_size the frame size).
        fps: the videos' frame rate.
        codec: a key of :data:`CODECS`.
    """

    def __init__(self, folder: str | Path, rig: CameraRig, fps: float, codec: str = "mp4v"):
        if codec not in CODECS:
            raise SourceError(f"codec {codec!r} unknown; choose one of {', '.join(CODECS)}")
        fourcc, ext, _ = CODECS[codec]
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.rig = rig
        self.frames = 0
        rig.save(self.folder / CAMERAS_FILE)
        self.paths = {cam.name: self.folder / f"{cam.name}{ext}" for cam in rig}
        self._writers = {}
        for cam in rig:
            w = cv2.VideoWriter(str(self.paths[cam.name]), cv2.VideoWriter_fourcc(*fourcc), float(fps),
                                tuple(cam.image_size))
            if not w.isOpened():
                self.close()
                raise SourceError(f"{self.paths[cam.name]}: OpenCV cannot write {codec} video here; "
                                  f"try another --codec ({', '.join(CODECS)})")
            self._writers[cam.name] = w
        self._truth = open(self.folder / TRUTH_FILE, "w", encoding="utf-8")

    def write(self, images: dict[str, np.ndarray], truth: dict | None = None) -> None:
        """Append one tick: every camera's (H, W, 3) uint8 BGR image, and its truth if any."""
        for cam in self.rig:
            img = images.get(cam.name)
            w, h = cam.image_size
            if img is None or img.shape != (h, w, 3) or img.dtype != np.uint8:
                raise SourceError(f"{self.paths[cam.name]}: frame {self.frames} is "
                                  f"{None if img is None else (img.dtype, img.shape)}, expected uint8 "
                                  f"({h}, {w}, 3)")
            self._writers[cam.name].write(np.ascontiguousarray(img))
        if truth is not None:
            self._truth.write(json.dumps({**truth, "frame_index": self.frames}, default=_jsonable) + "\n")
        self.frames += 1

    def close(self) -> None:
        for w in self._writers.values():
            w.release()
        self._writers = {}
        if getattr(self, "_truth", None) is not None:
            self._truth.close()
            self._truth = None

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()
