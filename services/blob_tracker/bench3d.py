"""``kagami bench tracker --motion FILE | --place X,Y | --enter S | --video DIR``: the whole chain in 3D.

Runs the tracker and the triangulator's core (:mod:`.evaluate3d`) on captured motion, a moved or
late performer, or a video folder (a lossy replay), and prints per label the share of the frames
where the truth is visible in two views that the effector is reported, label accuracy, 3D RMS and
the frames until the first reported face, beside the same figures for the scripted scenes
(``--scenario``, default tea) on the same rig over the same number of frames, measured in the same run.
A video folder exported from a scripted scene is compared with that scene rendered live (the
replay should give the live figures; its ``truth.jsonl`` names the scene).
With three cameras or more, each run also shows its figures over the frames the first two cameras
both see (the frames ``--n-cameras 2`` counts): adding a camera compared on the same frames.
"""
from __future__ import annotations

import time

from kagami.runtime.body import EFFECTORS
from kagami.runtime.cameras import CameraRig
from kagami.runtime.options import parse_assignments

from .evaluate3d import FrameSourceAdapter, run_chain

GOALS = {"reported": 0.95, "label": 0.99, "rms_cm": 1.5, "first_face": 15}


def chain_rig(spec: str, n: int | None) -> CameraRig:
    """A rig by name or path, cut to its first ``n`` cameras."""
    from kagami.studio.export import rig_path
    rig = CameraRig.load(rig_path(spec))
    if n is not None:
        if not 2 <= n <= len(rig):
            from kagami.runtime.errors import ConfigError
            raise ConfigError(f"--n-cameras {n}: {rig.source} has {len(rig)} cameras; give 2..{len(rig)}")
        rig = CameraRig(rig.cameras[:n], f"{rig.source} (first {n})")
    return rig


def _line(name: str, st, out, goals: bool = True) -> list[str]:
    missed = []
    for lab in EFFECTORS:
        share, acc, rms = st.share(lab), st.label_acc(lab), st.rms_cm(lab)
        print(f"{name:<28} {lab:<11} {st.visible2[lab]:>6} {100 * share:>9.1f} {100 * acc:>8.2f} "
              f"{rms:>7.2f} {st.rms_cm(lab, True):>8.2f}", file=out)
        if goals and st.visible2[lab] and not (share >= GOALS["reported"] and acc >= GOALS["label"]
                                               and rms <= GOALS["rms_cm"]):
            missed.append(f"{name}/{lab}")
    if not goals:
        return missed
    delay = st.face_delay
    print(f"{name:<28} first face {delay if delay is not None else 'never'} frames after it is "
          f"visible in two views (frame {st.first_face_visible}); {st.frames} frames", file=out)
    if delay is None or delay > GOALS["first_face"]:
        missed.append(f"{name}/first_face")
    return missed


def main(args, out) -> int:
    """The 3D report for parsed ``kagami bench tracker`` arguments (see bench.py)."""
    from kagami.studio.captured import Placement
    from kagami.studio.studio import SCENARIOS, Studio
    runs = []
    scenarios = args.scenario or ["tea"]
    if args.video:
        src = FrameSourceAdapter(args.video)
        runs.append((f"video {src.src.folder.name}", src, src.rig))
        rig = src.rig
        if not args.scenario and src.scenario in SCENARIOS:
            scenarios = [src.scenario]    # the replay beside its scene live
    else:
        rig = chain_rig(args.cameras, args.n_cameras)
        place = Placement.parse(args.place, args.enter)
        what = f"motion {args.motion}" if args.motion else f"{scenarios[0]} placed"
        st = Studio(rig, scenarios[0], seed=args.seed, motion=args.motion, place=place)
        runs.append((what.split("/")[-1][:28], st, rig))
    n_max = args.frames or min(s.n_frames for _, s, _ in runs)
    options = parse_assignments(args.set, "--set")      # tracker option overrides (they were ignored here)
    for scen in scenarios:
        runs.append((f"{scen} (scripted)", Studio(rig, scen, seed=args.seed), rig))
    print(f"whole chain (tracker -> triangulator core) on {len(rig)} cameras ({rig.source}); goals: "
          f"reported >= 95 % of the frames visible in two views, label >= 99 %, RMS <= 1.5 cm, first "
          f"face within 15 frames", file=out)
    print(f"{'run':<28} {'label':<11} {'vis2':>6} {'reported%':>9} {'label%':>8} {'RMS cm':>7} "
          f"{'all cm':>8}", file=out)
    missed = []
    for name, src, r in runs:
        t0 = time.perf_counter()
        st = run_chain(src, r, frames=range(min(n_max, src.n_frames)), options=options)
        missed += _line(name, st, out)
        if st.pair is not None:        # the frames a run with only the first two cameras counts
            _line(f"  frames {'+'.join(r.names[:2])} see", st.pair, out, goals=False)
        print(f"{name:<28} {time.perf_counter() - t0:.0f} s", file=out)
    print("goals met" if not missed else f"goals missed: {', '.join(missed)}", file=out)
    return 1 if missed and args.check else 0
