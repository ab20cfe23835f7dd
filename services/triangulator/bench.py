"""``kagami bench triangulator``: speed beside ``cv2.triangulatePoints``, and accuracy on the studio.

    kagami bench triangulator                      µs per frame group (3 points), 2 and 4 cameras
    kagami bench triangulator --accuracy           3D error against truth, through the real tracker
    kagami bench triangulator --accuracy --source projected --scenario all --rig studio4 --wrong cam2

Speed: the same seeded frame groups (face and hands, distorted pixels with 1 px noise) through

- ``ours``: :class:`Triangulator.solve` one group per call (undistortion, ray solve, the (f/z)²
  re-weighting, residuals), with and without the rejection loop, and with one view 40 px off;
- ``ours batched``: every group in one call (what a replay or an offline run can do);
- ``cv2.triangulatePoints``: ``undistortPoints`` per view + ``triangulatePoints`` on a pair (for 4
  cameras: the first pair only, and the mean over all 6 pairs), one group per call.

Accuracy (``--accuracy``), per scenario: RMS, median and p95 of the 3D error (cm) of face, left and
right hand against ``truth``, and the share of frames each point is present.  ``--source tracker``
(default) renders the studio and runs the real blob tracker core (kagami.blob_tracker) per camera;
``--source projected`` projects the truth points into every view where they lie in the image, adds
seeded centroid noise (``--noise-px``) and occasional wild blobs (``--outliers``) — the unit-level
proof.  ``--wrong CAM`` shifts that camera's blobs by 40 px (the rejection test).  The panel's angle
error (deg) is printed for scenarios with the panel (markers through the tracker's detector).
"""
from __future__ import annotations

import argparse
import logging
import time

import cv2
import numpy as np

from kagami.runtime.cameras import CameraRig
from kagami.runtime.paths import config_dir

from .core import PARTS, EffectorsCore, robust_scales
from .options import ROBUST_DEFAULTS
from .panel import PanelModel, parse_markers
from .triangulate import Triangulator

log = logging.getLogger(__name__)


def _rig(name: str) -> CameraRig:
    path = config_dir() / "cameras" / f"{name}.yaml"
    return CameraRig.load(path if path.is_file() else name)


def _groups(rig: CameraRig, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """n frame groups: truth (n, 3, 3) and distorted pixels (n, 3, V, 2) with 1 px noise."""
    rng = np.random.default_rng(seed)
    X = rng.uniform([-0.3, -0.45, 0.6], [0.3, -0.05, 1.3], (n, 3, 3))
    px = np.stack([c.project(X.reshape(-1, 3)).reshape(n, 3, 2) for c in rig], axis=2)
    return X, px + rng.normal(0, 1.0, px.shape)


def _time(fn, items, repeat: int) -> float:
    """Best-of-``repeat`` mean µs per item of ``fn(item)``."""
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        for it in items:
            fn(it)
        best = min(best, (time.perf_counter() - t0) / len(items))
    return best * 1e6


def _cv2_pair(c0, c1):
    P0, P1 = c0.K @ np.hstack([c0.R, c0.t[:, None]]), c1.K @ np.hstack([c1.R, c1.t[:, None]])

    def solve(px0, px1):
        u0 = cv2.undistortPoints(px0.reshape(-1, 1, 2), c0.K, c0.dist, P=c0.K).reshape(-1, 2)
        u1 = cv2.undistortPoints(px1.reshape(-1, 1, 2), c1.K, c1.dist, P=c1.K).reshape(-1, 2)
        h = cv2.triangulatePoints(P0, P1, u0.T, u1.T)
        return (h[:3] / h[3]).T
    return solve


def _rms_cm(est: np.ndarray, truth: np.ndarray) -> float:
    e = np.linalg.norm(est - truth, axis=-1)
    return 100 * float(np.sqrt(np.nanmean(e ** 2)))


def speed(n: int, repeat: int, seed: int) -> None:
    print(f"triangulation of one frame group (3 points), {n} groups, best of {repeat} runs; "
          "error = 3D RMS vs truth at 1 px noise")
    print(f"{'cameras':<8}{'method':<44}{'us/group':>10}{'x cv2':>8}{'error cm':>10}")
    for rig_name in ("studio", "studio4"):
        rig = _rig(rig_name)
        cams = list(rig)
        X, px = _groups(rig, n, seed)
        tri = Triangulator(cams)
        pair = _cv2_pair(cams[0], cams[1])
        rows = []
        t_cv = _time(lambda g: pair(g[:, 0], g[:, 1]), px, repeat)
        cv_pts = np.stack([pair(g[:, 0], g[:, 1]) for g in px])
        rows.append(("cv2.triangulatePoints (cam0, cam1)", t_cv, _rms_cm(cv_pts, X)))
        if len(cams) > 2:
            pairs = [(i, j) for i in range(len(cams)) for j in range(i + 1, len(cams))]
            solvers = {p: _cv2_pair(cams[p[0]], cams[p[1]]) for p in pairs}

            def all_pairs(g):
                return np.mean([solvers[(i, j)](g[:, i], g[:, j]) for i, j in pairs], axis=0)
            t_all = _time(all_pairs, px[: max(n // 4, 1)], repeat)
            rows.append((f"cv2.triangulatePoints, mean of {len(pairs)} pairs", t_all,
                         _rms_cm(np.stack([all_pairs(g) for g in px]), X)))
        polish = {"robust_px": robust_scales(ROBUST_DEFAULTS)}
        for label, kw in (("ours, rejection on", {}), ("ours, rejection off", {"reject": False}),
                          ("ours, rejection on and polish (3+ views)", polish)):
            t = _time(lambda g: tri.solve(g, **kw), px, repeat)
            rows.append((label, t, _rms_cm(np.stack([tri.solve(g, **kw).points for g in px]), X)))
        if len(cams) > 2:
            wrong = px.copy()
            wrong[:, :, 2, 0] += 40.0
            t = _time(tri.solve, wrong, repeat)
            rows.append(("ours, cam2 40 px off (rejected)", t,
                         _rms_cm(np.stack([tri.solve(g).points for g in wrong]), X)))
        flat = px.reshape(-1, len(cams), 2)
        t0 = time.perf_counter()
        for _ in range(repeat):
            batched = tri.solve(flat).points.reshape(n, 3, 3)
        t_b = (time.perf_counter() - t0) / repeat / n * 1e6
        rows.append(("ours batched, all groups in one call", t_b, _rms_cm(batched, X)))
        for label, t, err in rows:
            print(f"{len(cams):<8}{label:<44}{t:>10.1f}{t / t_cv:>8.1f}{err:>10.3f}")


# --- accuracy -----------------------------------------------------------------------------------
def _truth_points(truth: dict) -> np.ndarray:
    return np.array([truth["points"][p] if truth["points"].get(p) is not None else [np.nan] * 3
                     for p in PARTS], float)


def _projected_views(rig, pts, rng, noise_px, outliers):
    views = {}
    for cam in rig:
        px = cam.project(pts)
        inside = cam.in_image(px)
        px = px + rng.normal(0, noise_px, px.shape)
        wild = rng.random(len(px)) < outliers
        px[wild] += rng.normal(0, 40.0, (int(wild.sum()), 2))
        px[~inside] = np.nan
        views[cam.name] = (px, np.where(inside, 0.9, 0.0))
    return views


def accuracy(args) -> int:
    from kagami.studio.studio import SCENARIOS, Studio  # the studio is only needed here

    rig = _rig(args.rig)
    scenarios = list(SCENARIOS) if args.scenario == "all" else args.scenario.split(",")
    model = PanelModel.load(config_dir() / "panel.yaml")
    print(f"accuracy on the synthetic studio: rig {args.rig} ({len(rig)} cameras), source {args.source}"
          + (f" ({args.noise_px} px noise, {100 * args.outliers:.0f}% wild blobs)"
             if args.source == "projected" else "")
          + (f", {args.wrong} blobs 40 px off" if args.wrong else "")
          + (", no motion gate" if args.no_gate else ", motion gate on"))
    print(f"{'scenario':<11}{'point':<11}{'RMS cm':>8}{'median':>8}{'p95':>8}{'present':>9}{'frames':>8}")
    worst = 0.0
    for scen in scenarios:
        studio = Studio(rig, scen, seed=args.seed)
        from .service import GATE_DEFAULTS
        core = EffectorsCore(rig, max_reprojection_px=args.max_reprojection_px, panel=model,
                             motion_gate=None if args.no_gate else GATE_DEFAULTS)
        rng = np.random.default_rng(args.seed)
        trackers = None
        if args.source == "tracker":      # the cameras tracked as the tracker service does
            from kagami.blob_tracker.core import CameraTracker
            from kagami.blob_tracker.crossview import CrossView
            trackers = {c.name: CameraTracker(c) for c in rig}
            cross = CrossView(rig, next(iter(trackers.values())).o)
        frames = range(0, min(studio.n_frames, args.frames or studio.n_frames), args.stride)
        errs = {p: [] for p in PARTS}
        present = {p: 0 for p in PARTS}
        angle_err, n = [], 0
        t0 = time.perf_counter()
        for i in frames:
            # the tracker needs every frame (it tracks); the projected source needs no images
            if trackers is not None:
                fr = studio.frame(i)
                truth = fr.truth
                blobs, markers = {}, {}
                for name, img in fr.images.items():
                    out, _ = cross.step(name, i, img, trackers)
                    blobs[name] = _blob_arrays(out["blobs"])
                    markers[name] = parse_markers({"markers": out["markers"] or []}, [3, 7])
            else:
                pose = studio.pose_at(studio.t_of(i))
                truth = {"points": {p: pose[p].tolist() for p in PARTS}, "panel": None}
                blobs, markers = _projected_views(rig, _truth_points(truth), rng, args.noise_px, args.outliers), {}
            if args.wrong:
                px, conf = blobs[args.wrong]
                blobs[args.wrong] = (px + [40.0, 0.0], conf)
            body = core.step(blobs, markers, int(i * 1e9 / studio.fps), list(blobs), [])
            pts = _truth_points(truth)
            for k, p in enumerate(PARTS):
                got = body["points"][p]
                if got is not None and np.isfinite(pts[k]).all():
                    present[p] += 1
                    errs[p].append(100 * np.linalg.norm(np.subtract(got["position"], pts[k])))
            if truth.get("panel") and body["panel"]:
                d = (body["panel"]["angle_deg"] - truth["panel"]["angle_deg"] + 180) % 360 - 180
                angle_err.append(abs(d))
            n += 1
        for p in PARTS:
            e = np.asarray(errs[p])
            rms = float(np.sqrt(np.mean(e ** 2))) if len(e) else float("nan")
            worst = max(worst, rms) if len(e) else worst
            med, p95 = (np.median(e), np.percentile(e, 95)) if len(e) else (np.nan, np.nan)
            print(f"{scen:<11}{p:<11}{rms:>8.3f}{med:>8.3f}{p95:>8.3f}{present[p] / max(n, 1):>9.1%}{n:>8}")
        if angle_err:
            print(f"{scen:<11}{'panel':<11} angle error mean {np.mean(angle_err):.2f} deg, p95 "
                  f"{np.percentile(angle_err, 95):.2f} deg, present {len(angle_err) / n:.1%}")
        log.info("%s: %d frames in %.1f s", scen, n, time.perf_counter() - t0)
    print(f"worst RMS over scenarios and points: {worst:.3f} cm (goal <= 1.0 cm)")
    return 0


def _blob_arrays(blobs: dict) -> tuple[np.ndarray, np.ndarray]:
    px = np.full((len(PARTS), 2), np.nan)
    conf = np.zeros(len(PARTS))
    for k, p in enumerate(PARTS):
        b = blobs.get(p)
        if b is not None:
            px[k], conf[k] = b["centroid"], b.get("confidence", 1.0)
    return px, conf


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="kagami bench triangulator", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--groups", type=int, default=2000, help="speed: frame groups per run (default 2000)")
    p.add_argument("--repeat", type=int, default=3, help="speed: runs, the best is kept (default 3)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--accuracy", action="store_true", help="measure the 3D error on the studio instead")
    p.add_argument("--scenario", default="all", help="accuracy: tea, handshake, door, turntable, a comma list or all")
    p.add_argument("--rig", default="studio", help="accuracy: studio | studio4 | a cameras.yaml")
    p.add_argument("--source", choices=("tracker", "projected"), default="tracker")
    p.add_argument("--noise-px", type=float, default=1.0, help="projected: centroid noise, px (default 1.0)")
    p.add_argument("--outliers", type=float, default=0.02, help="projected: share of wild blobs (default 0.02)")
    p.add_argument("--wrong", metavar="CAM", help="shift this camera's blobs by 40 px")
    p.add_argument("--frames", type=int, help="accuracy: at most this many frames per scenario")
    p.add_argument("--stride", type=int, default=1, help="accuracy: every n-th frame (projected source only)")
    p.add_argument("--max-reprojection-px", type=float, default=3.0)
    p.add_argument("--no-gate", action="store_true", help="accuracy: without the motion gate")
    args = p.parse_args(argv)
    if not args.accuracy:
        speed(args.groups, args.repeat, args.seed)
        return 0
    if args.source == "tracker" and args.stride != 1:
        p.error("--stride needs --source projected (the tracker follows every frame)")
    return accuracy(args)
