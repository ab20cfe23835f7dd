"""Look inside a video folder: what it holds, how fast it replays, how close it is to the studio.

    python -m kagami.capture.probe out/tea                       # cameras, frames, codec, replay rate
    python -m kagami.capture.probe out/tea --studio tea --seed 0  # + error against a fresh render

The studio comparison renders the same frames again and reports the mean absolute difference in
grey levels per frame (raw, and after a 9x9 Gaussian blur of both, which removes the studio's
per-pixel sensor noise that lossy codecs do not keep).
"""
from __future__ import annotations

import argparse
import logging
import sys
import time

import cv2
import numpy as np

from kagami.runtime.errors import KagamiError

from .video import VideoFolderSource

log = logging.getLogger(__name__)


def _fourcc(path) -> str:
    cap = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
    code = int(cap.get(cv2.CAP_PROP_FOURCC))
    cap.release()
    return "".join(chr((code >> (8 * k)) & 0xFF) for k in range(4)).strip() or "?"


def probe(folder, studio: str | None = None, seed: int = 0, limit: int | None = None) -> dict:
    """Summary of a video folder; with ``studio`` (a scenario) also the error against a render."""
    t0 = time.perf_counter()
    src = VideoFolderSource(folder)
    open_s = time.perf_counter() - t0
    out = {"folder": str(folder), "frames": src.n_frames, "fps": src.fps, "truth_frames": len(src.truth),
           "open_verify_ms": round(1e3 * open_s, 1),
           "cameras": {c.name: {"file": src.paths[c.name].name, "codec": _fourcc(src.paths[c.name]),
                                "size": list(c.image_size)} for c in src.rig}}
    ref = None
    if studio:
        from kagami.studio.studio import Studio
        ref = Studio(src.rig, scenario=studio, seed=seed, fps=src.fps)
    errors, blurred, n, t_read = [], [], 0, 0.0
    while limit is None or n < limit:
        t1 = time.perf_counter()
        tick = src.read()
        t_read += time.perf_counter() - t1
        if tick is None:
            break
        n += 1
        if ref is not None:
            want = ref.frame(tick.frame_index).images
            for cam, img in tick.images.items():
                errors.append(np.abs(img.astype(np.int16) - want[cam]).mean())
                blurred.append(np.abs(cv2.GaussianBlur(img, (9, 9), 2).astype(np.int16)
                                      - cv2.GaussianBlur(want[cam], (9, 9), 2)).mean())
    src.close()
    out["replay_ticks_per_s"] = round(n / t_read, 1) if t_read > 0 else None
    if errors:
        out["mean_abs_error"] = {"mean": round(float(np.mean(errors)), 3), "max": round(float(np.max(errors)), 3)}
        out["blurred_mean_abs_error"] = {"mean": round(float(np.mean(blurred)), 3),
                                         "max": round(float(np.max(blurred)), 3)}
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m kagami.capture.probe", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("folder", help="a video folder (cameras.yaml + one video per camera)")
    p.add_argument("--studio", metavar="SCENARIO", help="compare with a fresh render of this scenario")
    p.add_argument("--seed", type=int, default=0, help="the seed the folder was exported with")
    p.add_argument("--frames", type=int, default=None, help="read at most this many frames")
    args = p.parse_args(argv)
    try:
        out = probe(args.folder, args.studio, args.seed, args.frames)
    except KagamiError as exc:
        log.error("%s", exc)
        return 2
    print(f"{out['folder']}: {out['frames']} frames at {out['fps']:.3f} fps, truth for "
          f"{out['truth_frames']}; opened and verified in {out['open_verify_ms']} ms")
    for name, cam in out["cameras"].items():
        print(f"  {name}: {cam['file']} ({cam['codec']}, {cam['size'][0]}x{cam['size'][1]})")
    print(f"replay: {out['replay_ticks_per_s']} ticks/s (all cameras decoded)")
    if "mean_abs_error" in out:
        e, b = out["mean_abs_error"], out["blurred_mean_abs_error"]
        print(f"against the studio: mean abs error {e['mean']:.2f} (max {e['max']:.2f}) grey levels; "
              f"blurred {b['mean']:.2f} (max {b['max']:.2f})")
    return 0


if __name__ == "__main__":
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    sys.exit(main())
