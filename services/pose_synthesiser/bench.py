"""``kagami bench pose``: the pose synthesiser on the synthetic studio, against the truth and FABRIK.

For every scenario, the performer's true measured points (face, hands; optionally with seeded
noise like the triangulator's) drive the paper's relaxation frame by frame, warm-started from the
previous frame and cold (from the rest pose every frame), and a FABRIK solver on the same pins.
Printed per scenario and solver: µs per frame (median wall time, p90, and median CPU time of the
process: on a loaded machine wall time includes waiting for a core) and iterations per frame, warm
and cold; elbow and shoulder errors against the truth (median, p90, cm); the largest link-length error
(mm); and the fitting's µs per frame.  ``--plot`` draws the elbow error over time,
``--draw`` a few poses (front and side views, truth beside the result).
"""
from __future__ import annotations

import argparse
import dataclasses
import logging
import sys
import time
from pathlib import Path

import numpy as np

from kagami.runtime.errors import KagamiError
from kagami.runtime.body import EFFECTORS
from kagami.runtime.options import parse_assignments

from .fabrik import FabrikSolver
from .synthesis import PoseSynthesiser

log = logging.getLogger(__name__)

SCENARIOS = ("tea", "handshake", "door", "turntable")
POINTS = EFFECTORS
ELBOWS = ("left_elbow", "right_elbow")
SHOULDERS = ("left_shoulder", "right_shoulder")


def studio_frames(scenario: str, fps: float, seed: int, frames: int | None = None) -> list[tuple[float, dict]]:
    """[(t_s, {joint: (3,), "face": (3,)})] of the studio's script at its frame times."""
    from kagami.studio.studio import Studio
    from kagami.runtime.cameras import CameraRig
    from kagami.runtime.paths import config_dir
    rig = CameraRig.load(config_dir() / "cameras" / "studio.yaml")
    studio = Studio(rig, scenario=scenario, seed=seed, fps=fps, noise=False)
    n = studio.n_frames if not frames else min(frames, studio.n_frames)
    return [(i / fps, studio.pose_at(studio.t_of(i))) for i in range(n)]


def tracker_frames(scenario: str, fps: float, seed: int, frames: int | None = None) -> list[tuple[float, dict]]:
    """Like :func:`studio_frames`, with ``"measured"``: the points as the real chain sees them —
    the studio's images through the blob tracker (per camera) and the triangulator's core
    (``null`` where a point was not triangulated)."""
    from kagami.studio.studio import Studio
    from kagami.runtime.cameras import CameraRig
    from kagami.runtime.paths import config_dir
    rig = CameraRig.load(config_dir() / "cameras" / "studio.yaml")
    studio = Studio(rig, scenario=scenario, seed=seed, fps=fps)
    return through_tracker(studio, rig, frames)


def through_tracker(studio, rig, frames: int | None = None) -> list[tuple[float, dict]]:
    """[(t_s, truth + ``"measured"``)] of a :class:`~kagami.studio.studio.Studio`: its images
    through the blob tracker (per camera) and the triangulator's core, frame by frame."""
    from kagami.blob_tracker.core import CameraTracker
    from kagami.triangulator.core import PARTS, EffectorsCore
    from kagami.triangulator.service import GATE_DEFAULTS
    fps = studio.fps
    core = EffectorsCore(rig, motion_gate=GATE_DEFAULTS)
    trackers = {c.name: CameraTracker(c) for c in rig}
    out = []
    n = studio.n_frames if not frames else min(frames, studio.n_frames)
    for i in range(n):
        fr = studio.frame(i)
        blobs = {}
        for name, img in fr.images.items():
            found = trackers[name].step(img)["blobs"]
            px, conf = np.full((len(PARTS), 2), np.nan), np.zeros(len(PARTS))
            for k, p in enumerate(PARTS):
                if found.get(p) is not None:
                    px[k], conf[k] = found[p]["centroid"], found[p].get("confidence", 1.0)
            blobs[name] = (px, conf)
        body = core.step(blobs, {}, int(i * 1e9 / fps), list(blobs), [])
        truth = studio.pose_at(studio.t_of(i))
        truth["measured"] = {p: None if body["points"][p] is None else np.asarray(body["points"][p]["position"])
                             for p in POINTS}
        out.append((i / fps, truth))
        if n >= 50 and (i + 1) % max(n // 10, 1) == 0:
            print(f"through the tracker: {i + 1}/{n} frames", file=sys.stderr)
    return out


@dataclasses.dataclass
class Run:
    """Per-frame figures of one solver on one scenario (times µs, errors m)."""
    us: list = dataclasses.field(default_factory=list)
    cpu_us: list = dataclasses.field(default_factory=list)
    iterations: list = dataclasses.field(default_factory=list)
    elbow: list = dataclasses.field(default_factory=list)       # per frame: (left, right)
    shoulder: list = dataclasses.field(default_factory=list)
    link_err: float = 0.0
    fit_us: list = dataclasses.field(default_factory=list)
    poses: list = dataclasses.field(default_factory=list)

    def add(self, us, it, pose, ix, truth, link_err, cpu_us=float("nan")):
        self.us.append(us)
        self.cpu_us.append(cpu_us)
        self.iterations.append(it)
        self.elbow.append([np.linalg.norm(pose[ix[j]] - truth[j]) for j in ELBOWS])
        self.shoulder.append([np.linalg.norm(pose[ix[j]] - truth[j]) for j in SHOULDERS])
        self.link_err = max(self.link_err, link_err)
        self.poses.append(pose)


def noisy_points(truth: dict, rng, noise_m: float) -> dict[str, np.ndarray | None]:
    """The measured points of a frame: the chain's (``truth["measured"]``) when given, else the
    true points with seeded Gaussian noise (``noise_m`` per axis)."""
    if "measured" in truth:
        return dict(truth["measured"])
    return {p: np.asarray(truth[p], float) + rng.normal(0.0, noise_m, 3) for p in POINTS}


def evaluate(frames: list, options: dict, noise_m: float, seed: int) -> dict[str, Run]:
    """Run the relaxation (warm, cold) and FABRIK (warm, cold) over ``frames``."""
    synth = PoseSynthesiser(options)
    cold = PoseSynthesiser(options)
    fab_w, fab_c = FabrikSolver(synth.sk), FabrikSolver(synth.sk)
    rng = np.random.default_rng(seed)
    runs = {k: Run() for k in ("relax warm", "relax cold", "fabrik warm", "fabrik cold")}
    sk, ix = synth.sk, synth.ix
    clock, cpu = time.perf_counter, time.process_time
    for t, truth in frames:
        pts = noisy_points(truth, rng, noise_m)
        t0, c0 = clock(), cpu()
        res, _, _ = synth.solve(pts, t, warm=True)
        t1, c1 = clock(), cpu()
        synth.fitter.fit(res.pose)
        t2 = clock()
        runs["relax warm"].add((t1 - t0) * 1e6, res.iterations, res.pose, ix, truth, res.residual_m, (c1 - c0) * 1e6)
        runs["relax warm"].fit_us.append((t2 - t1) * 1e6)
        t0, c0 = clock(), cpu()
        rc, _, _ = cold.solve(pts, t, warm=False)
        runs["relax cold"].add((clock() - t0) * 1e6, rc.iterations, rc.pose, ix, truth, rc.residual_m,
                               (cpu() - c0) * 1e6)
        pins = synth.pins                                   # FABRIK gets the very same pins
        hands = {h: pins.get(h) for h in ("left_hand", "right_hand")}
        for name, solver, warm in (("fabrik warm", fab_w, True), ("fabrik cold", fab_c, False)):
            t0, c0 = clock(), cpu()
            P, it = solver.solve(pins["head"], hands, warm=warm)
            us, cpu_us = (clock() - t0) * 1e6, (cpu() - c0) * 1e6
            runs[name].add(us, it, P, ix, truth, float(np.abs(sk.link_errors(P)).max()), cpu_us)
    return runs


def _pct(values, q) -> float:
    return float(np.percentile(np.asarray(values, float), q)) if len(values) else float("nan")


def report(scenario: str, runs: dict[str, Run], out=sys.stdout) -> None:
    print(f"\n{scenario}: {len(runs['relax warm'].us)} frames", file=out)
    print(f"  {'solver':<12} {'us/frame':>9} {'p90':>7} {'cpu us':>7} {'iter':>5} {'p90':>4}  "
          f"{'elbow cm':>8} {'p90':>5}"
          f"  {'shoulder cm':>11} {'p90':>5}  {'link err mm':>11}", file=out)
    for name, r in runs.items():
        e, s = np.ravel(r.elbow) * 100, np.ravel(r.shoulder) * 100
        print(f"  {name:<12} {np.median(r.us):9.0f} {_pct(r.us, 90):7.0f} {np.median(r.cpu_us):7.0f} "
              f"{np.median(r.iterations):5.0f} "
              f"{_pct(r.iterations, 90):4.0f}  {np.median(e):8.2f} {_pct(e, 90):5.2f}  {np.median(s):11.2f} "
              f"{_pct(s, 90):5.2f}  {r.link_err * 1000:11.4f}", file=out)
    fit = runs["relax warm"].fit_us
    print(f"  body-part fitting: {np.median(fit):.0f} us/frame (p90 {_pct(fit, 90):.0f})", file=out)


def _load() -> str:
    try:
        import os
        return " ".join(f"{v:.1f}" for v in os.getloadavg()) + f" on {os.cpu_count()} cores"
    except OSError:
        return "unknown"


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="kagami bench pose", description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", action="append", choices=SCENARIOS,
                   help="scenario to run (repeatable; default: all four)")
    p.add_argument("--frames", type=int, default=0, help="frames per scenario (default 0: the whole script)")
    p.add_argument("--fps", type=float, default=30.0)
    p.add_argument("--noise-mm", type=float, default=5.0,
                   help="seeded Gaussian noise on the measured points, mm per axis (default 5)")
    p.add_argument("--source", choices=("truth", "tracker"), default="truth",
                   help="truth: the true points plus noise (default); tracker: the studio's images "
                        "through the blob tracker and the triangulator (slow: use --frames)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--height-m", type=float, default=1.70,
                   help="user height given to the synthesiser (default 1.70, the studio's); 0 = estimate")
    p.add_argument("--option", action="append", default=[], metavar="KEY=VALUE",
                   help="a pose-synthesiser option for this run (repeatable), e.g. elbow_out=0")
    p.add_argument("--plot", metavar="PNG", help="draw the elbow error over time of every scenario")
    p.add_argument("--draw", metavar="PNG", help="draw a few poses (front and side, truth vs result)")
    p.add_argument("--motion", action="append", metavar="FILE",
                   help="captured motion instead of the studio (repeatable): a .bvh, or an ASF/AMC pair as "
                        "skel.asf:clip.amc (or clip.amc with one .asf beside it); compares paper / ours / FABRIK")
    p.add_argument("--seconds", type=float, default=0.0,
                   help="with --motion: the first this many seconds of each clip (default 0: all)")
    p.add_argument("--fit-swivel", action="append", metavar="FILE",
                   help="fit the swivel-angle model on these clips (as --motion) and print it for "
                        "config/skeleton.yaml's synthesis.swivel_model")
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    if args.frames < 0 or args.noise_mm < 0 or args.fps <= 0:
        log.error("--frames and --noise-mm must be >= 0 and --fps > 0")
        return 2
    try:
        options = {"height_m": args.height_m or None, **parse_assignments(args.option, "--option")}
    except KagamiError as exc:
        log.error("%s", exc)
        return 2
    if args.fit_swivel or args.motion:
        return _captured(args, options)
    scenarios = args.scenario or list(SCENARIOS)
    inputs = "tracker + triangulator" if args.source == "tracker" else f"truth + {args.noise_mm:g} mm noise"
    print(f"pose synthesiser vs FABRIK on the synthetic studio: {', '.join(scenarios)}; points from "
          f"{inputs}, seed {args.seed}, height {args.height_m or 'estimated'}"
          + (f", options {', '.join(args.option)}" if args.option else ""))
    results = {}
    try:
        for sc in scenarios:
            source = tracker_frames if args.source == "tracker" else studio_frames
            frames = source(sc, args.fps, args.seed, args.frames)
            runs = evaluate(frames, options, args.noise_mm / 1000.0, args.seed)
            report(sc, runs)
            results[sc] = (frames, runs)
        every = {k: [r for _, runs in results.values() for n, r in runs.items() if n == k] for k in
                 ("relax warm", "relax cold", "fabrik warm", "fabrik cold")}
        print("\nall scenarios:")
        for name, rs in every.items():
            us = np.concatenate([r.us for r in rs])
            cpu = np.concatenate([r.cpu_us for r in rs])
            e = np.concatenate([np.ravel(r.elbow) for r in rs]) * 100
            its = np.concatenate([r.iterations for r in rs])
            print(f"  {name:<12} {np.median(us):6.0f} us/frame (p90 {_pct(us, 90):.0f}; cpu {np.median(cpu):.0f}), "
                  f"{np.median(its):.0f} iterations/frame (p90 {_pct(its, 90):.0f}), elbow error median "
                  f"{np.median(e):.2f} cm, p90 {_pct(e, 90):.2f} cm")
        warm = np.concatenate([r.us for r in every["relax warm"]])
        cpu = np.concatenate([r.cpu_us for r in every["relax warm"]])
        print(f"goal: under 500 us per frame warm -> {'met' if np.median(warm) < 500 else 'NOT met'} "
              f"(median {np.median(warm):.0f} us wall, {np.median(cpu):.0f} us cpu; load average "
              f"{_load()})")
        if args.plot or args.draw:
            from .plots import draw_poses, plot_errors
            if args.plot:
                print(f"elbow error plot: {plot_errors(results, Path(args.plot))}")
            if args.draw:
                print(f"poses: {draw_poses(results, Path(args.draw))}")
    except KagamiError as exc:
        log.error("%s", exc)
        return 1
    return 0


def _captured(args, options: dict) -> int:
    """``--fit-swivel`` / ``--motion``: the captured-motion modes (:mod:`.bench_motion`)."""
    from .bench_motion import fit_swivel, run_files
    options = {k: v for k, v in options.items() if k != "height_m"}
    try:
        if args.fit_swivel:
            print(fit_swivel(args.fit_swivel, args.fps))
            return 0
        how = ("the studio playing it, points through the blob tracker and the triangulator"
               if args.source == "tracker" else "face and hands exact")
        print(f"pose synthesiser on captured motion: {', '.join(args.motion)}; {how}, "
              f"{args.fps:g} fps, the clip's own link lengths, pelvis held at the seat facing -Y"
              + (f", options {', '.join(args.option)}" if args.option else ""))
        return run_files(args.motion, options, args.fps, args.seconds, args.draw, sys.stdout,
                         tracker=args.source == "tracker", seed=args.seed)
    except KagamiError as exc:
        log.error("%s", exc)
        return 1


if __name__ == "__main__":
    sys.exit(main())
