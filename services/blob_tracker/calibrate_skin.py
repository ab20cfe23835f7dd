"""``kagami calibrate skin``: learn the user's skin colour model and write it for ``skin_model: <path>``.

The tracker is run with ``skin_model: auto`` over the given frames (the face is found and the Cr-Cb
ratio histogram seeded from it, then refreshed from the tracked blobs); the learned model of the
camera that saw the face longest is written.  Sources:

- ``--video DIR``: a video folder (one video per camera plus its ``cameras.yaml``);
- ``--images GLOB``: still images of one camera (``--cameras``/``--camera`` give its calibration,
  otherwise a typical desk camera in front of the user is assumed for the start-up priors);
- ``--synthetic``: a few seconds of the synthetic studio (``--scenario``).
"""
from __future__ import annotations

import argparse
import glob
import logging
from pathlib import Path

import cv2

from kagami.runtime.cameras import Camera, CameraRig
from kagami.runtime.errors import KagamiError

from .core import CameraTracker, check_frame
from .errors import SkinModelError

log = logging.getLogger(__name__)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="kagami calibrate skin", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--video", metavar="DIR", help="video folder (one video per camera + cameras.yaml)")
    src.add_argument("--images", metavar="GLOB", help="still images of one camera, e.g. 'shots/*.png'")
    src.add_argument("--synthetic", action="store_true", help="frames of the synthetic studio")
    p.add_argument("-o", "--output", default="config/skin.yaml", help="model file to write (default %(default)s)")
    p.add_argument("--cameras", help="cameras.yaml (default: config/cameras/studio.yaml for --synthetic)")
    p.add_argument("--camera", help="with --images: the camera of the rig the images come from")
    p.add_argument("--scenario", default="tea", help="with --synthetic: the scenario (default %(default)s)")
    p.add_argument("--frames", type=int, default=90, help="frames to learn from per camera (default %(default)s)")
    return p


def _frames(args):
    """Yield (camera, image) pairs from the chosen source, at most --frames per camera."""
    if args.images:
        paths = sorted(glob.glob(args.images))
        if not paths:
            raise SkinModelError(f"--images {args.images!r} matches no file; check the pattern (quote it)")
        first = cv2.imread(paths[0])
        if first is None:
            raise SkinModelError(f"{paths[0]}: not an image OpenCV can read")
        h, w = first.shape[:2]
        if args.cameras:
            rig = CameraRig.load(args.cameras)
            cam = rig[args.camera] if args.camera else rig.cameras[0]
        else:
            cam = Camera.look_at("images", eye=(0.0, -1.3, 1.1), target=(0.0, 0.0, 0.95), image_size=(w, h))
        for p in paths[: args.frames]:
            img = cv2.imread(p)
            if img is None:
                raise SkinModelError(f"{p}: not an image OpenCV can read")
            yield cam, img
        return
    from kagami.capture.sources import open_source
    if args.video:
        source = open_source(f"video:{args.video}", {"cameras": args.cameras, "verify": False})
    else:
        from kagami.runtime.paths import config_dir
        cams = args.cameras or str(config_dir() / "cameras" / "studio.yaml")
        source = open_source("synthetic", {"scenario": args.scenario}, rig=CameraRig.load(cams))
    with source:
        for _ in range(args.frames):
            tick = source.read()
            if tick is None:
                break
            for name, img in tick.images.items():
                yield source.rig[name], img


def learn(frames, options: dict | None = None):
    """Run the auto-seeding tracker over (camera, image) pairs; the best camera's skin model.

    Raises:
        SkinModelError if no camera found a face to learn from.
    """
    states: dict[str, CameraTracker] = {}
    face_frames: dict[str, int] = {}
    for cam, img in frames:
        st = states.setdefault(cam.name, CameraTracker(cam, dict(options or {}, markers=False)))
        out = st.step(check_frame(img, cam))
        if st.seeding == "final" and out["blobs"]["face"] is not None:
            face_frames[cam.name] = face_frames.get(cam.name, 0) + 1
    if not face_frames:
        raise SkinModelError("no face was found to learn the skin colour from; make sure the user "
                             "sits in view, face lit, and give more frames (--frames)")
    best = max(face_frames, key=face_frames.get)
    log.info("learned from %s (face tracked in %d frames)", best, face_frames[best])
    return states[best].skin, best, face_frames[best]


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    try:
        model, cam, n = learn(_frames(args))
        model.save(args.output)
    except KagamiError as exc:
        log.error("%s", exc)
        return 1
    print(f"skin model learned from {cam} ({n} frames with the face) -> {Path(args.output)}")
    return 0
