"""``kagami studio export``: write a synthetic studio run as a video folder, to replay it from files.

    kagami studio export --scenario tea -o out/tea --seconds 5
    kagami up --source video:out/tea

The folder gets one video per camera (``<camera>.mp4`` by default), ``cameras.yaml`` and
``truth.jsonl`` (the ``truth`` body of every frame plus its ``frame_index``), the layout
:class:`kagami.capture.video.VideoFolderSource` reads.
"""
from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

from kagami.runtime.cameras import CameraRig
from kagami.runtime.errors import ConfigError, KagamiError
from kagami.runtime.paths import config_dir

from kagami.capture.video import CAMERAS_FILE, CODECS, TRUTH_FILE, VIDEO_EXTENSIONS, VideoFolderWriter

log = logging.getLogger(__name__)


def _scenarios() -> tuple[str, ...]:
    try:
        from kagami.studio.studio import SCENARIOS
    except ImportError:  # the studio module is missing: argparse then accepts any name
        return ()
    return tuple(SCENARIOS)


def build_parser() -> argparse.ArgumentParser:
    scenarios = _scenarios()
    p = argparse.ArgumentParser(
        prog="kagami studio export",
        description="Render a synthetic studio scenario into a video folder (one video per camera, "
                    "cameras.yaml, truth.jsonl) that `kagami up --source video:DIR` replays.")
    p.add_argument("--scenario", default="tea", choices=scenarios or None,
                   help="scripted scenario to render (default: tea)")
    p.add_argument("-o", "--output", required=True, type=Path, metavar="DIR",
                   help="output folder (created; must be empty unless --force)")
    p.add_argument("--cameras", default=None, metavar="PATH",
                   help="camera rig to render from: a cameras.yaml or a name in config/cameras/ "
                        "(studio, studio3, studio4, room3; default: studio)")
    length = p.add_mutually_exclusive_group()
    length.add_argument("--seconds", type=float, default=None, metavar="S",
                        help="length to export (default: the whole scenario)")
    length.add_argument("--frames", type=int, default=None, metavar="N", help="number of frames to export")
    p.add_argument("--seed", type=int, default=0, help="studio randomness seed (default: 0)")
    p.add_argument("--fps", type=float, default=30.0, help="frame rate (default: 30)")
    p.add_argument("--codec", default="mp4v", choices=sorted(CODECS),
                   help="; ".join(f"{k}: {v[1]}, {v[2]}" for k, v in CODECS.items()))
    p.add_argument("--force", action="store_true", help="write into a non-empty folder, replacing files")
    p.add_argument("--motion", default=None, metavar="FILE",
                   help="captured motion in place of the script: a .bvh, an .amc beside its .asf, or "
                        "SKELETON.asf:CLIP.amc (the performer takes the clip's proportions)")
    p.add_argument("--place", default=None, metavar="X,Y[,YAW]",
                   help="put the performer's seat (or a clip's first pelvis) at X,Y metres, turned YAW "
                        "degrees (default: the scripted seat at the origin / where the clip puts it)")
    p.add_argument("--enter", type=float, default=0.0, metavar="S",
                   help="the performer is out of view until S seconds, then slides in (default 0)")
    return p


def rig_path(spec) -> Path:
    """A rig file: a path, or the name of one in config/cameras/ (studio, studio3, studio4, room3)."""
    if spec is None:
        return config_dir() / "cameras" / "studio.yaml"
    path = Path(spec)
    named = config_dir() / "cameras" / f"{spec}.yaml"
    return named if not path.suffix and not path.exists() and named.is_file() else path


def _prepare(out: Path, rig: CameraRig, force: bool) -> None:
    """Refuse a non-empty folder without --force; with it, remove what would confuse a replay."""
    if out.exists() and not out.is_dir():
        raise ConfigError(f"{out}: exists and is not a folder; choose another -o")
    if out.is_dir() and any(out.iterdir()):
        if not force:
            raise ConfigError(f"{out}: folder is not empty; choose an empty or new folder, or add --force "
                              "to replace its videos, cameras.yaml and truth.jsonl")
        stale = [out / f"{cam.name}{ext}" for cam in rig for ext in VIDEO_EXTENSIONS]
        for path in [*stale, out / TRUTH_FILE, out / CAMERAS_FILE]:
            if path.is_file():
                path.unlink()


class _Progress:
    """A one-line progress bar on a terminal's stderr; log lines every 10% otherwise."""

    def __init__(self, total: int):
        self.total = max(1, total)
        self.tty = sys.stderr.isatty()
        self.t0 = time.monotonic()
        self._last_decile = -1

    def update(self, done: int) -> None:
        frac = done / self.total
        rate = done / max(1e-9, time.monotonic() - self.t0)
        if self.tty:
            bar = "#" * int(30 * frac)
            sys.stderr.write(f"\rexport [{bar:<30}] {done}/{self.total} frames {rate:5.1f} fps")
            if done >= self.total:
                sys.stderr.write("\n")
            sys.stderr.flush()
        elif int(frac * 10) > self._last_decile:
            self._last_decile = int(frac * 10)
            log.info("export: %d/%d frames (%.0f%%), %.1f fps", done, self.total, 100 * frac, rate)


def export(scenario: str, out: Path, rig: CameraRig, n_frames: int | None = None,
           seconds: float | None = None, seed: int = 0, fps: float = 30.0, codec: str = "mp4v",
           force: bool = False, studio_factory=None, motion: str | None = None,
           place: str | None = None, enter_s: float = 0.0) -> dict:
    """Render ``scenario`` into the video folder ``out``; returns a summary dict.

    ``n_frames`` / ``seconds`` bound the length (None: the whole scenario, which is also the
    maximum).  ``studio_factory`` replaces :class:`kagami.studio.studio.Studio` in tests.
    ``motion``, ``place`` and ``enter_s``: see :mod:`kagami.studio.captured`.
    """
    if fps <= 0:
        raise ConfigError(f"--fps {fps}: give a positive frame rate")
    extra = {}
    if motion is not None or place or enter_s:
        from kagami.studio.captured import Placement
        extra = {"motion": motion, "place": Placement.parse(place, enter_s)}
    _prepare(out, rig, force)
    if studio_factory is None:
        from kagami.studio.studio import Studio as studio_factory  # noqa: N813
    studio = studio_factory(rig, scenario=scenario, seed=seed, fps=fps, **extra)
    scenario = getattr(studio, "scenario", scenario)
    total = int(studio.n_frames)
    if seconds is not None:
        n_frames = int(round(seconds * fps))
    if n_frames is not None:
        if n_frames <= 0:
            raise ConfigError(f"export length {n_frames} frames: give --frames/--seconds > 0")
        if n_frames > total:
            log.warning("scenario %s has %d frames (%.1f s); exporting all of them", scenario, total,
                        total / fps)
        total = min(total, n_frames)
    progress = _Progress(total)
    t0 = time.monotonic()
    with VideoFolderWriter(out, rig, fps=fps, codec=codec) as writer:
        for i in range(total):
            frame = studio.frame(i)
            writer.write(frame.images, frame.truth)
            progress.update(i + 1)
        paths = dict(writer.paths)
    return {"folder": str(out), "scenario": scenario, "frames": total, "fps": fps, "codec": codec,
            "cameras": rig.names, "videos": {k: str(v) for k, v in paths.items()},
            "seconds": round(time.monotonic() - t0, 2)}


def main(argv: list[str] | None = None) -> int:
    """``kagami studio export``: 0 on success, 2 on a user error (the message says what to do)."""
    args = build_parser().parse_args(argv)
    try:
        rig = CameraRig.load(rig_path(args.cameras))
        summary = export(args.scenario, args.output, rig, n_frames=args.frames, seconds=args.seconds,
                         seed=args.seed, fps=args.fps, codec=args.codec, force=args.force,
                         motion=args.motion, place=args.place, enter_s=args.enter)
    except KagamiError as exc:
        log.error("%s", exc)
        return 2
    print(f"exported {summary['frames']} frames of {summary['scenario']!r} ({len(summary['cameras'])} "
          f"cameras, {summary['codec']}) to {summary['folder']} in {summary['seconds']} s")
    print(f"replay it: kagami up --source video:{summary['folder']}")
    return 0


if __name__ == "__main__":
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    sys.exit(main())
