"""``kagami bench tracker``: speed and accuracy of the blob tracker on the synthetic studio.

Runs the four scenarios through the tracker core (no sockets) and prints, per scenario and label,
label accuracy over visible frames, median / p90 centroid error (px), the longest label swap in the
``cross`` / ``hand_over_face`` phases, and the median ms per frame beside the bare OpenCV baseline
(YCrCb inRange + open + connected components on the same frames, same run) with their ratio.
ArUco marker detection is timed separately (it runs in the same pass when ``markers: true``).
"""
from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

import numpy as np

from kagami.runtime.cameras import CameraRig
from kagami.runtime.config import Graph
from kagami.runtime.errors import KagamiError
from kagami.runtime.paths import config_dir
from kagami.runtime.options import parse_assignments
from kagami.runtime.service_main import use_opencv_threads

from .evaluate import draw, run_scenario
from .markers import MarkerDetector
from .tracker import LABELS

log = logging.getLogger(__name__)

SCENARIOS = ("tea", "handshake", "door", "turntable")
GOALS = {"accuracy": 0.99, "median_px": 1.5, "swap_frames": 3, "speed_ratio": 2.0}


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="kagami bench tracker", description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", action="append", choices=SCENARIOS,
                   help="scenario to run (repeatable; default: all four)")
    p.add_argument("--frames", type=int, default=None, help="first N frames of each scenario (default: all)")
    p.add_argument("--cameras", default="studio",
                   help="rig: studio, studio3, studio4, room3 or a cameras.yaml (default %(default)s)")
    p.add_argument("--seed", type=int, default=0, help="studio seed (default %(default)s)")
    p.add_argument("--shots", metavar="DIR", help="write a few annotated frames per scenario (tracker_*.png)")
    p.add_argument("--check", action="store_true", help="exit with 1 when a goal is missed")
    p.add_argument("--motion", metavar="FILE", help="captured motion (.bvh, .amc beside its .asf): the whole "
                   "chain in 3D (bench3d) beside the scripted scenes")
    p.add_argument("--place", metavar="X,Y[,YAW]", help="the performer moved there (3D report)")
    p.add_argument("--enter", type=float, default=0.0, metavar="S", help="the performer enters at S s (3D report)")
    p.add_argument("--video", metavar="DIR", help="a video folder, e.g. a lossy export (3D report)")
    p.add_argument("--n-cameras", type=int, default=None, metavar="N", help="the rig's first N cameras (3D report)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="tracker option override, e.g. --set scale=1.0 (repeatable)")
    return p


def _rig(spec: str) -> CameraRig:
    if (config_dir() / "cameras" / f"{spec}.yaml").is_file():
        return CameraRig.load(config_dir() / "cameras" / f"{spec}.yaml")
    return CameraRig.load(Path(spec))


def _options(pairs: list[str]) -> dict:
    return parse_assignments(pairs, "--set")


def marker_ms(images: list[np.ndarray]) -> tuple[float, float]:
    """Mean ms per frame of the rationed ArUco search (as the tracker runs it) and of a full-frame
    search on every frame, over consecutive ``images``."""
    out = []
    for det in (MarkerDetector(), MarkerDetector(idle_every=1, full_every=1)):
        t0 = time.perf_counter()
        for img in images:
            det.detect(img)
        out.append((time.perf_counter() - t0) * 1e3 / max(1, len(images)))
    return out[0], out[1]


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    try:
        from kagami.studio.studio import Studio
        rig = _rig(args.cameras)
        options = _options(args.set)
        threads = Graph.load().service("blob-tracker").opencv_threads
        use_opencv_threads(threads)     # as the service runs (config/pipeline.yaml's opencv_threads)
    except (KagamiError, ImportError) as exc:
        log.error("%s", exc)
        return 1
    out = sys.stdout
    if args.motion or args.place or args.enter or args.video:
        from .bench3d import main as chain_main
        try:
            return chain_main(args, out)
        except KagamiError as exc:
            log.error("%s", exc)
            return 1
    failed = []
    all_t, all_b, mk = [], [], []
    print(f"blob tracker on the synthetic studio ({len(rig)} cameras, "
          f"{rig.cameras[0].image_size[0]}x{rig.cameras[0].image_size[1]}, OpenCV threads "
          f"{threads or 'default'} as in config/pipeline.yaml), goals: label >= 99 %, "
          f"median <= 1.5 px, swap <= 3 frames, speed <= 2x baseline", file=out)
    print(f"{'scenario':<10} {'label':<11} {'visible':>7} {'label %':>8} {'invented':>8} "
          f"{'med px':>7} {'p90 px':>7} {'swap':>5}", file=out)
    for scen in args.scenario or SCENARIOS:
        studio = Studio(rig, scen, seed=args.seed, fps=30.0)
        n = studio.n_frames if args.frames is None else min(args.frames, studio.n_frames)
        t0 = time.perf_counter()
        res = run_scenario(studio, rig, scen, frames=range(n), options=options,
                           shots_at=set(np.linspace(0, n - 1, 6).astype(int)[1:]) if args.shots else ())
        wall = time.perf_counter() - t0
        for lab in LABELS:
            st = res.labels[lab]
            print(f"{scen:<10} {lab:<11} {st.visible:>7} {100 * st.accuracy:>8.2f} {st.invented:>8} "
                  f"{st.median():>7.2f} {st.p90():>7.2f} {st.longest_swap:>5}", file=out)
            if st.visible and (st.accuracy < GOALS["accuracy"] or st.median() > GOALS["median_px"]
                               or st.longest_swap > GOALS["swap_frames"]):
                failed.append(f"{scen}/{lab}")
        tm, bm = res.ms()
        all_t += res.tracker_ms
        all_b += res.baseline_ms
        stages = ", ".join(f"{k} {v:.2f}" for k, v in res.stage_ms.items())
        print(f"{scen:<10} {n} frames in {wall:.1f} s; tracker {tm:.2f} ms/frame ({stages}), "
              f"baseline {bm:.2f} ms/frame, ratio {tm / bm:.2f}", file=out)
        mk.append(marker_ms([studio.frame(i).images[rig.names[0]] for i in range(min(n, 60))]))
        if args.shots:
            _write_shots(Path(args.shots), scen, res)
    tm, bm = float(np.median(all_t)), float(np.median(all_b))
    mk = np.array(mk)
    print(f"overall: tracker {tm:.2f} ms per 640x480 frame, bare OpenCV baseline {bm:.2f} ms, "
          f"ratio {tm / bm:.2f} (goal <= {GOALS['speed_ratio']:.0f}); ArUco markers (markers: true) "
          f"{mk[:, 0].mean():.2f} ms per frame more (a full-frame search every frame: "
          f"{mk[:, 1].mean():.2f} ms)", file=out)
    if tm / bm > GOALS["speed_ratio"]:
        failed.append("speed")
    print("goals met" if not failed else f"goals missed: {', '.join(failed)}", file=out)
    return 1 if failed and args.check else 0


def _write_shots(folder: Path, scen: str, res) -> None:
    import cv2
    folder.mkdir(parents=True, exist_ok=True)
    by_frame = {}
    for name, i, img, blobs, truth_px in res.shots:
        by_frame.setdefault(i, []).append(draw(img, blobs, truth_px))
    for i, views in by_frame.items():
        path = folder / f"tracker_{scen}_{i:04d}.png"
        cv2.imwrite(str(path), np.hstack(views))
        log.info("wrote %s", path)
