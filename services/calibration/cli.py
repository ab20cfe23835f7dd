"""``kagami calibrate cameras``: calibrate a rig from pictures or videos of a board.

    kagami calibrate cameras --board charuco:9x6:0.04:0.03 \\
        --images 'cam0=shots/cam0/*.png' --images 'cam1=shots/cam1/*.png' \\
        --world-from-board-image cam0=table/cam0.png --world-from-board-image cam1=table/cam1.png \\
        --world-origin 0,-0.55,0.72 -o cameras.yaml

    kagami calibrate cameras --board chessboard:9x6:0.025 --video-dir calib/ --world-frame 000120 -o cameras.yaml

Pictures taken at the same moment by different cameras must share a file stem (``cam0/0007.png``
and ``cam1/0007.png``): those are the views that fix the extrinsics.  A video folder holds one video
per camera (``<camera>.mp4|avi|mkv``) whose frames of one index were taken together; every
``--every``-th frame is used.  The world frame comes from the board lying flat on the table: pictures
of it (``--world-from-board-image``) or a moment of the data (``--world-frame KEY``); its plane is
z = the third coordinate of ``--world-origin``, +Z up.

Writes the cameras file, prints the RMS reprojection error of every camera, saves the residual
picture (``<output>.residuals.png``).  Bad input is refused with the reason (exit code 2).
"""
from __future__ import annotations

import argparse
import glob
import logging
import sys
from pathlib import Path

import cv2
import numpy as np

from kagami.runtime.errors import CalibrationError, KagamiError

from . import report
from .board import Board
from .calibrate import MIN_VIEWS, calibrate_rig, write_rig

log = logging.getLogger(__name__)

VIDEO_EXTENSIONS = (".mp4", ".avi", ".mkv")


class Progress:
    """Per-camera progress on stderr: a bar on a terminal, a log line every 25 % otherwise."""

    def __init__(self, stream=sys.stderr):
        self.stream = stream
        self.tty = hasattr(stream, "isatty") and stream.isatty()
        self._last = -1

    def update(self, cam: str, done: int, total: int, found: int) -> None:
        if self.tty:
            width = 30
            fill = int(width * done / max(total, 1))
            self.stream.write(f"\r{cam:>8} [{'#' * fill}{'.' * (width - fill)}] {done}/{total}, board in {found}")
            if done == total:
                self.stream.write("\n")
            self.stream.flush()
        else:
            quarter = 4 * done // max(total, 1)
            if quarter != self._last or done == total:
                log.info("%s: %d/%d images read, board found in %d", cam, done, total, found)
                self._last = quarter

    def say(self, text: str) -> None:
        log.info("%s", text)


def _pairs(items: list[str], flag: str) -> dict[str, str]:
    out = {}
    for item in items or []:
        if "=" not in item:
            raise CalibrationError(f"{flag} {item!r}: expected CAMERA=PATH (e.g. {flag} 'cam0=shots/cam0/*.png')")
        cam, path = item.split("=", 1)
        if not cam or cam in out:
            raise CalibrationError(f"{flag}: camera {cam!r} given twice or empty")
        out[cam] = path
    return out


def _read(path: str) -> np.ndarray:
    img = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise CalibrationError(f"{path}: cannot read this image (missing, not an image, or unsupported format)")
    return img


def detect_images(board: Board, cam: str, paths: list[str], progress: Progress):
    """{file stem: Detection | None} and the image size of one camera's pictures."""
    if not paths:
        raise CalibrationError(f"{cam}: no images matched; check the --images pattern (quote it so the "
                               "shell does not expand it)")
    dets, size, first = {}, None, None
    for i, path in enumerate(paths):
        img = _read(path)
        here = (img.shape[1], img.shape[0])
        if size is None:
            size, first = here, path
        elif here != size:
            raise CalibrationError(f"{cam}: images of different sizes: {first} is {size[0]}x{size[1]} but "
                                   f"{path} is {here[0]}x{here[1]}; one camera's pictures must all have "
                                   "its resolution")
        key = Path(path).stem
        if key in dets:
            raise CalibrationError(f"{cam}: two images share the name {key!r}; names mark the moment a "
                                   "picture was taken and must be unique per camera")
        dets[key], why = board.find(img)
        log.info("%s %s: %s", cam, Path(path).name, why)
        progress.update(cam, i + 1, len(paths), sum(d is not None for d in dets.values()))
    return dets, size


def detect_video(board: Board, cam: str, path: Path, every: int, progress: Progress):
    """{frame index as %06d: Detection | None} and the frame size of one camera's video."""
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        raise CalibrationError(f"{path}: cannot open this video")
    total = int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) or 0
    dets, size, idx = {}, None, 0
    try:
        while True:
            ok = cap.grab()
            if not ok:
                break
            if idx % every == 0:
                ok, frame = cap.retrieve()
                if not ok:
                    break
                size = size or (frame.shape[1], frame.shape[0])
                dets[f"{idx:06d}"] = board.detect(frame)
                progress.update(cam, idx + 1, max(total, idx + 1), sum(d is not None for d in dets.values()))
            idx += 1
    finally:
        cap.release()
    if size is None:
        raise CalibrationError(f"{path}: no frames could be read from this video")
    progress.update(cam, max(total, idx), max(total, idx), sum(d is not None for d in dets.values()))
    return dets, size


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="kagami calibrate cameras", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--board", required=True,
                   help="charuco:COLSxROWS:SQUARE_M:MARKER_M[:DICT] or chessboard:COLSxROWS:SQUARE_M (inner corners)")
    p.add_argument("--images", action="append", metavar="CAM=GLOB", help="one camera's pictures (repeat per camera)")
    p.add_argument("--video-dir", help="folder with one video per camera (<camera>.mp4|avi|mkv)")
    p.add_argument("--every", type=int, default=10, help="video: use every N-th frame (default 10)")
    p.add_argument("--world-from-board-image", action="append", metavar="CAM=PATH",
                   help="a camera's picture of the board lying on the table (repeat per camera that sees it)")
    p.add_argument("--world-frame", metavar="KEY",
                   help="the moment (file stem / frame index) at which the board lay on the table")
    p.add_argument("--world-origin", default="0,0,0", metavar="X,Y,Z",
                   help="world position of the board's origin corner on the table, metres (default 0,0,0; "
                        "write --world-origin=-0.2,0,0.72 when X is negative)")
    p.add_argument("--min-views", type=int, default=MIN_VIEWS,
                   help=f"fewest views with the board a camera needs (default {MIN_VIEWS})")
    p.add_argument("--k3", action="store_true", help="also fit the k3 distortion coefficient")
    p.add_argument("--no-bundle", action="store_true", help="skip the final joint refinement")
    p.add_argument("--residuals", help="residual picture (default <output>.residuals.png)")
    p.add_argument("-o", "--output", required=True, help="cameras.yaml to write")
    return p


def run(args) -> int:
    board = Board(args.board)
    progress = Progress()
    try:
        origin = [float(v) for v in args.world_origin.split(",")]
        assert len(origin) == 3
    except (ValueError, AssertionError):
        raise CalibrationError(f"--world-origin {args.world_origin!r}: expected X,Y,Z in metres") from None
    detections, sizes = {}, {}
    if args.images and args.video_dir:
        raise CalibrationError("give either --images or --video-dir, not both")
    if args.images:
        for cam, pattern in _pairs(args.images, "--images").items():
            paths = sorted(glob.glob(pattern))
            detections[cam], sizes[cam] = detect_images(board, cam, paths, progress)
    elif args.video_dir:
        folder = Path(args.video_dir)
        videos = sorted(p for p in folder.glob("*") if p.suffix.lower() in VIDEO_EXTENSIONS) if folder.is_dir() else []
        if not videos:
            raise CalibrationError(f"{folder}: no videos (<camera>.mp4|avi|mkv) in this folder")
        if args.every < 1:
            raise CalibrationError("--every must be at least 1")
        for path in videos:
            detections[path.stem], sizes[path.stem] = detect_video(board, path.stem, path, args.every, progress)
    else:
        raise CalibrationError("no input: give --images CAM=GLOB for every camera, or --video-dir DIR")
    world = None
    if args.world_from_board_image:
        world = {}
        for cam, path in _pairs(args.world_from_board_image, "--world-from-board-image").items():
            img = _read(path)
            if cam in sizes and (img.shape[1], img.shape[0]) != tuple(sizes[cam]):
                raise CalibrationError(f"{path}: {img.shape[1]}x{img.shape[0]}, but {cam}'s other images are "
                                       f"{sizes[cam][0]}x{sizes[cam][1]}")
            world[cam] = board.detect(img)
    elif args.world_frame:
        world = {cam: d[args.world_frame] for cam, d in detections.items()
                 if d.get(args.world_frame) is not None}
        if not world:
            raise CalibrationError(f"--world-frame {args.world_frame!r}: no camera found the board at that moment")
    result = calibrate_rig(detections, sizes, world=world, world_origin=origin, min_views=args.min_views,
                           fix_k3=not args.k3, bundle=not args.no_bundle, progress=progress.say)
    out = Path(args.output)
    write_rig(result, out)
    pic = report.save(result, args.residuals or out.with_suffix(".residuals.png"))
    for cam, dets in detections.items():
        found = [d for d in dets.values() if d is not None]
        by = {k: sum(d.detector == k for d in found) for k in sorted({d.detector for d in found})}
        print(f"{cam}: board found in {len(found)} of {len(dets)} picture(s)"
              + (f" ({', '.join(f'{n} {k}' for k, n in by.items())})" if by else ""))
    print(f"{'camera':<10}{'views':>6}{'RMS px':>9}{'fx':>9}{'fy':>9}{'cx':>8}{'cy':>8}")
    for cam in result.rig:
        cal = result.intrinsics[cam.name]
        print(f"{cam.name:<10}{len(cal.poses):>6}{cal.rms_px:>9.3f}{cam.K[0, 0]:>9.1f}{cam.K[1, 1]:>9.1f}"
              f"{cam.K[0, 2]:>8.1f}{cam.K[1, 2]:>8.1f}")
    for (a, b), rms in result.pair_rms.items():
        base = np.linalg.norm(result.rig[a].center - result.rig[b].center)
        print(f"{a} -> {b}: stereo RMS {rms:.3f} px, baseline {base:.3f} m")
    print(f"world frame: {result.world_from}")
    print(f"wrote {out} and {pic}")
    return 0


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if not logging.getLogger().handlers:
        logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    try:
        return run(args)
    except KagamiError as exc:
        log.error("%s", exc)
        print(f"kagami calibrate cameras: {exc}", file=sys.stderr)
        return 2
