"""The tracker through the triangulator's core against the truth: the figures a user sees in 3D.

:func:`run_chain` runs every camera's :class:`~kagami.blob_tracker.core.CameraTracker` (with the
process-wide skin sharing, hand agreement and face search the service uses) and the triangulator's
:class:`~kagami.triangulator.core.EffectorsCore` (the service's default motion gate) over a source
of frames with truth: the synthetic studio (scripted or captured motion) or a video folder.  Per
label it counts, over the frames where the truth is visible in at least two views:

- **reported**: the share in which the effector is published;
- **label %**: the share of the reported ones nearer to their own true point than to the other
  labels' (a swapped or mislabelled point is wrong);
- **3D RMS**: centimetres, over the reported, correctly labelled frames (and over all reported);
- **first face**: frames from the first frame where the face is visible in two views to the first
  reported face.

With three cameras or more the same figures are also kept over the frames where the truth is
visible in the first two cameras (:attr:`ChainStats.pair`): the frames a two-camera run of those
two counts, so that adding cameras can be compared on the same frames (over "two views of any",
the third camera adds frames only it and one other see, which are the hard ones).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from kagami.runtime.body import EFFECTORS

from .crossview import CrossView
from .core import CameraTracker


@dataclasses.dataclass
class ChainStats:
    """Per-label 3D figures of one run (see the module docstring)."""

    visible2: dict
    reported: dict
    correct: dict
    err_ok: dict
    err_all: dict
    first_face_visible: int | None = None
    first_face_reported: int | None = None
    frames: int = 0
    pair: "ChainStats | None" = None     # the same over the frames the first two cameras both see

    @classmethod
    def empty(cls) -> "ChainStats":
        """No frame scored yet."""
        counts = ({lab: 0 for lab in EFFECTORS} for _ in range(3))
        errors = ({lab: [] for lab in EFFECTORS} for _ in range(2))
        return cls(*counts, *errors)

    def share(self, lab: str) -> float:
        return self.reported[lab] / self.visible2[lab] if self.visible2[lab] else float("nan")

    def label_acc(self, lab: str) -> float:
        return self.correct[lab] / self.reported[lab] if self.reported[lab] else float("nan")

    def rms_cm(self, lab: str, all_reported: bool = False) -> float:
        e = self.err_all[lab] if all_reported else self.err_ok[lab]
        return float(np.sqrt(np.mean(np.square(e))) * 100) if e else float("nan")

    @property
    def face_delay(self) -> int | None:
        if self.first_face_visible is None or self.first_face_reported is None:
            return None
        return max(0, self.first_face_reported - self.first_face_visible)


class FrameSourceAdapter:
    """A video folder as ``frame(i) -> (images, truth)`` in order (what :func:`run_chain` reads)."""

    def __init__(self, folder):
        from kagami.capture.video import VideoFolderSource
        self.src = VideoFolderSource(folder, verify=False)
        self.rig, self.n_frames = self.src.rig, self.src.n_frames
        # the studio scenario its truth says it was rendered from (a `kagami studio export`), or None
        self.scenario = next(iter(self.src.truth.values()), {}).get("scenario")

    def frame(self, i: int):
        tick = self.src.read()
        return dataclasses.make_dataclass("F", ["images", "truth"])(tick.images, tick.truth or {})


def run_chain(source, rig, frames=None, options: dict | None = None, fps: float = 30.0,
              gate: bool = True) -> ChainStats:
    """Track and triangulate ``frames`` (indices, default all) of ``source`` (``frame(i)`` with
    ``images`` and ``truth``; a Studio or :class:`FrameSourceAdapter`)."""
    from kagami.triangulator.core import EffectorsCore
    from kagami.triangulator.service import GATE_DEFAULTS
    opts = dict(options or {}, markers=False)
    trackers = {cam.name: CameraTracker(cam, opts) for cam in rig}
    first = next(iter(trackers.values()))
    cross = CrossView(rig, first.o)
    core = EffectorsCore(rig, motion_gate=GATE_DEFAULTS if gate else None)
    st = ChainStats.empty()
    if len(rig) >= 3:
        st.pair = ChainStats.empty()
    frames = range(source.n_frames) if frames is None else frames
    for i in frames:
        fr = source.frame(i)
        views = {}
        for name, img in fr.images.items():
            out, _ = cross.step(name, i, img, trackers)
            px, conf = np.full((3, 2), np.nan), np.zeros(3)
            for k, lab in enumerate(EFFECTORS):
                b = out["blobs"][lab]
                if b is not None:
                    px[k], conf[k] = b["centroid"], b["confidence"]
            views[name] = (px, conf)
        body = core.step(views, {}, int(i * 1e9 / fps), list(views), [])
        _score(st, i, fr.truth, body["points"], rig.names)
        st.frames += 1
        if st.pair is not None:
            _score(st.pair, i, fr.truth, body["points"], rig.names[:2])
            st.pair.frames += 1
    return st


def _score(st: ChainStats, i: int, truth: dict, points: dict, names) -> None:
    if not truth:
        return
    true = {lab: np.asarray(truth["points"][lab], float) for lab in EFFECTORS}
    vis = truth.get("visible", {})
    for lab in EFFECTORS:
        if sum(bool(vis.get(n, {}).get(lab)) for n in names) < 2:
            continue
        st.visible2[lab] += 1
        if lab == "face" and st.first_face_visible is None:
            st.first_face_visible = i
        p = points.get(lab)
        if p is None:
            continue
        pos = np.asarray(p["position"], float)
        st.reported[lab] += 1
        if lab == "face" and st.first_face_reported is None:
            st.first_face_reported = i
        d = {other: float(np.linalg.norm(pos - true[other])) for other in EFFECTORS}
        st.err_all[lab].append(d[lab])
        if min(d, key=d.get) == lab or d[lab] < 0.03:
            st.correct[lab] += 1
            st.err_ok[lab].append(d[lab])
