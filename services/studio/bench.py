"""``kagami bench studio``: how fast the synthetic studio draws, per camera, on one core.

Prints, per camera, frames per second and ms per camera frame (median, p90), the shared per-tick
cost (pose and truth), and the ratio to the real-time need (every camera at ``--fps``).  With
``--save-contact-sheet PATH`` it also writes a picture of a few frames of every scenario with the
projected true points drawn (filled: visible, hollow: not visible).
"""
from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

import cv2
import numpy as np

from kagami.runtime.cameras import CameraRig
from kagami.runtime.errors import KagamiError
from kagami.runtime.paths import config_dir

log = logging.getLogger(__name__)

POINT_COLOURS = {"face": (60, 220, 60), "left_hand": (40, 40, 255), "right_hand": (255, 120, 40)}
SHEET_PHASES = ("cross", "hand_over_face", "right_hand_out", "left_hand_out", "shake", "open_door",
                "turn_left", "turn_right")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="kagami bench studio", description=__doc__.split("\n\n")[0])
    p.add_argument("--cameras", default=str(config_dir() / "cameras" / "studio.yaml"),
                   help="cameras.yaml of the rig to draw (default: the 2-camera studio)")
    p.add_argument("--frames", type=int, default=150, help="frames to time (default 150)")
    p.add_argument("--scenario", default="tea", help="tea, handshake, door or turntable")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--fps", type=float, default=30.0, help="the real-time rate to compare with")
    p.add_argument("--threads", type=int, default=1,
                   help="OpenCV threads (default 1: the figure is for one core)")
    p.add_argument("--save-contact-sheet", metavar="PATH",
                   help="also write a contact sheet of every scenario (PNG)")
    p.add_argument("--honesty", action="store_true",
                   help="also check the truth against the drawn skin in every scenario and print it")
    p.add_argument("--step", type=int, default=5, help="frame step of --honesty (default 5)")
    return p


def measure(studio, frames: int) -> dict:
    """Time ``frames`` frames.

    Returns {"cameras": {camera: [wall ms per camera frame]}, "tick": [wall ms per tick],
    "cpu_cameras": {camera: [CPU ms]}, "cpu_tick": [CPU ms per tick]} (CPU time of this thread:
    what the frame costs one core, whatever else the machine is doing).
    """
    names = studio.rig.names
    per_cam = {n: [] for n in names}
    cpu_cam = {n: [] for n in names}
    ticks, cpu_ticks = [], []
    studio.frame(0)                                   # warm up (allocations, caches)
    for i in range(1, frames + 1):
        t0, c0 = time.perf_counter(), time.thread_time()
        studio.frame(i)
        ticks.append((time.perf_counter() - t0) * 1e3)
        cpu_ticks.append((time.thread_time() - c0) * 1e3)
        for n in names:
            per_cam[n].append(studio.timings_ms[n])
            cpu_cam[n].append(studio.cpu_ms[n])
    return {"cameras": per_cam, "tick": ticks, "cpu_cameras": cpu_cam, "cpu_tick": cpu_ticks}


def report(result: dict, fps: float, out=None) -> float:
    """Print the figures (to ``out``, default stdout); returns the real-time ratio (>= 1 keeps up)."""
    out = out or sys.stdout
    ticks, cpu_ticks = np.asarray(result["tick"]), np.asarray(result["cpu_tick"])
    cams, cpu = result["cameras"], result["cpu_cameras"]
    print(f"{'camera':<10} {'fps':>8} {'median ms':>10} {'p90 ms':>8} {'cpu median':>11} {'cpu p90':>8}",
          file=out)

    def row(name, ms, cms):
        ms, cms = np.asarray(ms), np.asarray(cms)
        print(f"{name:<10} {1e3 / np.median(ms):8.1f} {np.median(ms):10.2f} {np.percentile(ms, 90):8.2f} "
              f"{np.median(cms):11.2f} {np.percentile(cms, 90):8.2f}", file=out)

    for name in cams:
        row(name, cams[name], cpu[name])
    row("tick", ticks, cpu_ticks)
    shared = cpu_ticks - np.sum([np.asarray(v) for v in cpu.values()], axis=0)
    need_ms = 1e3 / fps
    ratio = need_ms / np.median(ticks)
    cpu_ratio = need_ms / np.median(cpu_ticks)
    print(f"(a tick = all {len(cams)} cameras + pose and truth, {np.median(shared):.2f} ms CPU)", file=out)
    print(f"real-time need: {len(cams)} cameras x {fps:g} fps = {need_ms:.1f} ms per tick on one core "
          f"({need_ms / len(cams):.1f} ms per camera frame); ratio {ratio:.2f}x wall, "
          f"{cpu_ratio:.2f}x CPU ({'keeps up' if ratio >= 1 else 'too slow'})", file=out)
    return ratio


def honesty(rig: CameraRig, seed: int = 0, step: int = 5, out=None) -> dict:
    """Check the truth against the drawn skin (noise-free frames, every ``step``-th frame).

    Prints per scenario: visible part-views, the share whose projected point lies in that part's
    own drawn region, the share outside all skin, and the centroid error (px) of complete
    (unoccluded, in-image) regions.  Returns {scenario: {...}}.
    """
    from kagami.studio.draw import LABELS
    from kagami.studio.studio import PARTS, SCENARIOS, Studio
    out = out or sys.stdout
    results = {}
    print(f"{'scenario':<10} {'visible':>8} {'in own':>8} {'no skin':>8} {'complete':>9} "
          f"{'centroid med px':>16} {'max px':>7}", file=out)
    for scenario in SCENARIOS:
        studio = Studio(rig, scenario=scenario, seed=seed, noise=False)
        n = own = none = 0
        errs = []
        for i in range(0, studio.n_frames, max(1, step)):
            frame = studio.frame(i)
            masks = studio.part_masks(i)
            for cam in rig:
                px = cam.project(np.array([frame.truth["points"][p] for p in PARTS]))
                for k, part in enumerate(PARTS):
                    lab = LABELS[part]
                    ys, xs = np.nonzero(masks[cam.name] == lab)
                    if frame.truth["visible"][cam.name][part]:
                        n += 1
                        u, v = np.rint(px[k]).astype(int)
                        own += masks[cam.name][v, u] == lab
                        none += masks[cam.name][v, u] == 0
                    area = studio.last_areas[cam.name].get(lab, 0.0)
                    if area > 30 and len(xs) >= 0.995 * area:
                        errs.append(float(np.hypot(xs.mean() - px[k, 0], ys.mean() - px[k, 1])))
        errs = np.asarray(errs) if errs else np.full(1, np.nan)
        results[scenario] = {"visible": n, "in_own": own / max(n, 1), "outside_skin": none / max(n, 1),
                             "complete": len(errs), "centroid_median_px": float(np.median(errs)),
                             "centroid_max_px": float(np.max(errs))}
        r = results[scenario]
        print(f"{scenario:<10} {n:8d} {100 * r['in_own']:7.2f}% {100 * r['outside_skin']:7.2f}% "
              f"{len(errs):9d} {r['centroid_median_px']:16.3f} {r['centroid_max_px']:7.3f}", file=out)
    return results


def contact_sheet(rig: CameraRig, seed: int = 0, per_scenario: int = 4, scale: float = 0.5) -> np.ndarray:
    """uint8 BGR image: rows = scenarios, columns = moments (all cameras side by side)."""
    from kagami.studio.studio import PARTS, SCENARIOS, Studio
    rows = []
    for scenario in SCENARIOS:
        studio = Studio(rig, scenario=scenario, seed=seed)
        first = {}
        for ph, a, b in studio.script.phase_intervals():
            first.setdefault(ph, 0.5 * (a + b))
        times = [first[ph] for ph in SHEET_PHASES if ph in first]
        for t in np.linspace(0.15, 0.85, per_scenario) * studio.duration_s:
            if all(abs(t - u) > 2.0 for u in times):
                times.append(float(t))
        times = sorted(times[:per_scenario])
        cells = []
        for t in times:
            i = int(round(t * studio.fps))
            frame = studio.frame(i)
            views = []
            for cam in rig:
                img = frame.images[cam.name].copy()
                pts = cam.project(np.array([frame.truth["points"][p] for p in PARTS]))
                for p, (u, v) in zip(PARTS, pts):
                    if np.isfinite(u) and abs(u) < 1e4 and abs(v) < 1e4:
                        vis = frame.truth["visible"][cam.name][p]
                        cv2.circle(img, (int(round(u)), int(round(v))), 6, POINT_COLOURS[p],
                                   -1 if vis else 2, cv2.LINE_AA)
                if frame.truth["panel"]:
                    for corners in frame.truth["panel"]["markers"].values():
                        for u, v in cam.project(np.array(corners)):
                            cv2.circle(img, (int(round(u)), int(round(v))), 3, (0, 255, 255), -1)
                img = cv2.resize(img, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
                views.append(img)
            cell = np.hstack(views)
            label = f"{scenario} t={frame.truth['t_s']:.1f}s {frame.truth['phase']}"
            (tw, th), _ = cv2.getTextSize(label, cv2.FONT_HERSHEY_SIMPLEX, 0.45, 1)
            cv2.rectangle(cell, (0, 0), (tw + 10, th + 10), (0, 0, 0), -1)
            cv2.putText(cell, label, (5, th + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1,
                        cv2.LINE_AA)
            cells.append(cv2.copyMakeBorder(cell, 2, 2, 2, 2, cv2.BORDER_CONSTANT, value=(0, 0, 0)))
        rows.append(np.hstack(cells))
    width = max(r.shape[1] for r in rows)
    rows = [cv2.copyMakeBorder(r, 0, 0, 0, width - r.shape[1], cv2.BORDER_CONSTANT) for r in rows]
    return np.vstack(rows)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    if args.frames < 1:
        log.error("--frames must be at least 1")
        return 2
    try:
        from kagami.studio.studio import Studio
        cv2.setNumThreads(max(1, args.threads))
        rig = CameraRig.load(Path(args.cameras))
        t0 = time.perf_counter()
        studio = Studio(rig, scenario=args.scenario, seed=args.seed, fps=args.fps)
        print(f"studio {args.scenario}: {len(rig)} cameras from {args.cameras}, built in "
              f"{time.perf_counter() - t0:.2f} s; timing {args.frames} frames, {args.threads} OpenCV thread(s)")
        report(measure(studio, args.frames), args.fps)
        if args.honesty:
            honesty(rig, seed=args.seed, step=args.step)
        if args.save_contact_sheet:
            out = Path(args.save_contact_sheet)
            out.parent.mkdir(parents=True, exist_ok=True)
            sheet = contact_sheet(rig, seed=args.seed)
            if not cv2.imwrite(str(out), sheet):
                log.error("could not write %s (is the extension .png or .jpg?)", out)
                return 1
            print(f"contact sheet: {out} ({sheet.shape[1]}x{sheet.shape[0]})")
    except KagamiError as exc:
        log.error("%s", exc)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
