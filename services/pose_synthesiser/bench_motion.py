"""``kagami bench pose --motion FILE``: the pose synthesiser on captured motion (BVH or ASF/AMC).

The clip is read with :mod:`kagami.mocap`, resampled (default 30 fps) and rooted: its pelvis held
at kagami's seat facing -Y in every frame (a seated user; the upper body's motion relative to the
pelvis kept).  Its face point and both palm centres are fed exactly, frame by frame, to:

- ``paper``: the paper's relaxation alone (every addition of config/skeleton.yaml's ``synthesis``
  switched off), warm-started;
- ``ours``: the relaxation with every addition on (:data:`~.synthesis.SWITCHES`: the swivel model, its
  continuity, the shoulder's reach; options given with ``--option`` still override, e.g.
  ``--option swivel=false --option continuity=false`` for the reach alone);
- ``fabrik``: FABRIK on the same pins.

Each solver gets the clip's own link lengths (:meth:`kagami.mocap.Motion.skeleton`).  Printed:
elbow and shoulder errors against the clip (median, 90th percentile, cm), µs per frame (median
wall and CPU), the largest link-length error (mm) and whether any output was NaN.
"""
from __future__ import annotations

import dataclasses
import logging
import time
from pathlib import Path

import numpy as np

from .fabrik import FabrikSolver
from .synthesis import SWITCHES, PoseSynthesiser

log = logging.getLogger(__name__)

ELBOWS = ("left_elbow", "right_elbow")
SHOULDERS = ("left_shoulder", "right_shoulder")
PAPER = {k: False for k in SWITCHES}
OURS = {k: True for k in SWITCHES}
SOLVERS = ("paper", "ours", "fabrik")
FACE_Z_M = 1.15            # with --source tracker the clip's median face height, m (the studio's desk view)


@dataclasses.dataclass
class MotionRun:
    """Per-frame figures of one solver on one clip (errors m, times µs)."""
    elbow: list = dataclasses.field(default_factory=list)       # per frame (left, right)
    shoulder: list = dataclasses.field(default_factory=list)
    us: list = dataclasses.field(default_factory=list)
    cpu_us: list = dataclasses.field(default_factory=list)
    link_err: float = 0.0
    nan: int = 0
    poses: list = dataclasses.field(default_factory=list)

    def add(self, pose, truth, ix, us, cpu_us, link_err):
        if not np.all(np.isfinite(pose)):
            self.nan += 1
        self.elbow.append([float(np.linalg.norm(pose[ix[j]] - truth[j])) for j in ELBOWS])
        self.shoulder.append([float(np.linalg.norm(pose[ix[j]] - truth[j])) for j in SHOULDERS])
        self.us.append(us)
        self.cpu_us.append(cpu_us)
        self.link_err = max(self.link_err, float(link_err))
        self.poses.append(pose)

    def summary(self) -> dict:
        e, s = np.ravel(self.elbow) * 100, np.ravel(self.shoulder) * 100
        return {"elbow_cm": float(np.median(e)), "elbow_p90_cm": float(np.percentile(e, 90)),
                "shoulder_cm": float(np.median(s)), "shoulder_p90_cm": float(np.percentile(s, 90)),
                "us": float(np.median(self.us)), "cpu_us": float(np.median(self.cpu_us)),
                "link_err_mm": self.link_err * 1000, "nan": self.nan, "frames": len(self.us)}


def motion_frames(path: str, fps: float = 30.0, amc: str | None = None, start_s: float = 0.0,
                  seconds: float = 0.0, tracker: bool = False, seed: int = 0):
    """(frames [(t_s, truth dict)], skeleton) of a clip: resampled to ``fps``, rooted at the seat.
    ``tracker``: the studio plays the clip (raised or lowered so its median face is at
    ``FACE_Z_M``, where the desk cameras look) and each frame also carries ``"measured"``, the
    points its images give through the blob tracker and the triangulator (slow: ~20 frames/s)."""
    from kagami.mocap import load
    m = load(path, amc)
    if start_s or seconds:
        m = m.segment(start_s, start_s + seconds if seconds else None)
    m = m.resample(fps) if abs(m.fps - fps) > 1e-6 else m
    sk = m.skeleton()
    seat = sk.rest[sk.index["pelvis"]]
    if tracker:      # the studio's cameras frame a seated face at about FACE_Z_M: sit the clip there
        lift = FACE_Z_M - float(np.median(m.rooted(seat).face[:, 2]))
        sk.rest = sk.rest + [0.0, 0.0, lift]
        seat = sk.rest[sk.index["pelvis"]]
    m = m.rooted(seat)
    if tracker:
        from kagami.runtime.cameras import CameraRig
        from kagami.runtime.paths import config_dir
        from kagami.studio.studio import Studio
        from .bench import through_tracker
        rig = CameraRig.load(config_dir() / "cameras" / "studio.yaml")
        return through_tracker(Studio(rig, seed=seed, fps=fps, motion=m), rig), sk
    return [(i / fps, m.frame(i)) for i in range(m.n_frames)], sk


def evaluate_motion(frames, sk, options: dict | None = None, solvers=SOLVERS) -> dict[str, MotionRun]:
    """Run ``solvers`` over ``frames`` (see :func:`motion_frames`) with the face and hands exact."""
    base = {"height_m": sk.height_m, **(options or {})}
    synths = {}
    if "paper" in solvers:
        synths["paper"] = PoseSynthesiser({**base, **PAPER}, skeleton=sk)
    if "ours" in solvers:
        synths["ours"] = PoseSynthesiser({**OURS, **base}, skeleton=sk)
    fab = FabrikSolver(synths[next(iter(synths))].sk) if "fabrik" in solvers and synths else None
    runs = {k: MotionRun() for k in solvers}
    clock, cpu = time.perf_counter, time.process_time
    for t, truth in frames:
        pts = (dict(truth["measured"]) if "measured" in truth
               else {p: truth[p] for p in ("face", "left_hand", "right_hand")})
        for name, synth in synths.items():
            t0, c0 = clock(), cpu()
            res, _, _ = synth.solve(pts, t, warm=True)
            runs[name].add(res.pose, truth, synth.ix, (clock() - t0) * 1e6, (cpu() - c0) * 1e6, res.residual_m)
        if fab is not None:
            pins = synths[next(iter(synths))].pins
            t0, c0 = clock(), cpu()
            P, _ = fab.solve(pins["head"], {h: pins.get(h) for h in ("left_hand", "right_hand")}, warm=True)
            runs["fabrik"].add(P, truth, synths[next(iter(synths))].ix, (clock() - t0) * 1e6, (cpu() - c0) * 1e6,
                               np.abs(fab.sk.link_errors(P)).max())
    return runs


def report(name: str, runs: dict[str, MotionRun], out) -> None:
    n = len(next(iter(runs.values())).us)
    print(f"\n{name}: {n} frames", file=out)
    print(f"  {'solver':<8} {'elbow cm':>8} {'p90':>6}  {'shoulder cm':>11} {'p90':>6}  {'us/frame':>8} "
          f"{'cpu us':>7}  {'link err mm':>11}  NaN", file=out)
    for solver, r in runs.items():
        s = r.summary()
        print(f"  {solver:<8} {s['elbow_cm']:8.2f} {s['elbow_p90_cm']:6.2f}  {s['shoulder_cm']:11.2f} "
              f"{s['shoulder_p90_cm']:6.2f}  {s['us']:8.0f} {s['cpu_us']:7.0f}  {s['link_err_mm']:11.4f}  "
              f"{s['nan']}", file=out)


def _split(spec: str) -> tuple[str, str | None]:
    """``skel.asf:clip.amc`` -> (asf, amc); anything else -> (path, None)."""
    if ":" in spec and spec.lower().endswith(".amc"):
        asf, amc = spec.rsplit(":", 1)
        return asf, amc
    return spec, None


def fit_swivel(paths: list[str], fps: float = 30.0) -> str:
    """The swivel model fitted on these clips (rooted, at ``fps``), as a YAML flow list."""
    from kagami.mocap import load
    from . import swivel
    Xs, phis = [], []
    for spec in paths:
        path, amc = _split(spec)
        m = load(path, amc)
        X, phi = swivel.samples(m.resample(fps).rooted())
        Xs.append(X)
        phis.append(phi)
    W = swivel.fit(np.concatenate(Xs), np.concatenate(phis))
    return "[" + ", ".join(f"[{a:.4g}, {b:.4g}]" for a, b in W) + "]"


def run_files(paths: list[str], options: dict, fps: float, seconds: float, draw: str | None, out,
              tracker: bool = False, seed: int = 0) -> int:
    """The bench over clip files (``a.asf:b.amc`` or ``x.amc`` for ASF/AMC); prints the tables.
    ``tracker``: the points come from the studio's images through the tracker and triangulator."""
    results = {}
    for spec in paths:
        path, amc = _split(spec)
        frames, sk = motion_frames(path, fps, amc, seconds=seconds, tracker=tracker, seed=seed)
        runs = evaluate_motion(frames, sk, options)
        label = Path(amc or path).name
        report(label, runs, out)
        results[label] = (frames, sk, runs)
    if len(results) > 1:
        print("\nall clips (frames pooled):", file=out)
        for solver in SOLVERS:
            pooled = MotionRun()
            for _, _, runs in results.values():
                r = runs[solver]
                pooled.elbow += r.elbow
                pooled.shoulder += r.shoulder
                pooled.us += r.us
                pooled.cpu_us += r.cpu_us
                pooled.link_err = max(pooled.link_err, r.link_err)
                pooled.nan += r.nan
            s = pooled.summary()
            print(f"  {solver:<8} elbow {s['elbow_cm']:.2f} cm (p90 {s['elbow_p90_cm']:.2f}), shoulder "
                  f"{s['shoulder_cm']:.2f} cm (p90 {s['shoulder_p90_cm']:.2f}), {s['us']:.0f} us/frame, "
                  f"links within {s['link_err_mm']:.3f} mm, NaN frames {s['nan']}", file=out)
    if draw:
        from .plots import draw_motion
        print(f"poses: {draw_motion(results, Path(draw))}", file=out)
    return 0
