"""Accuracy of the blob tracker on the synthetic studio, against its ground truth (no sockets).

Per scenario, label and camera-pooled frames:

- **label accuracy**: over the frames where the label is visible (truth ``visible``), the share in
  which it is reported *and* its centroid lies nearer to that label's projected true point than to
  the other two labels' (within ``tie_px`` of its own counts too: a hand over the face projects
  next to the face point).  Missing when visible counts as wrong.
- **invented**: frames where the label is reported although not visible.
- **centroid error**: distance (px) from the reported centroid to the projected true point
  (``rig[cam].project``), median and 90th percentile over the visible, reported frames.
- **longest swap**: the longest run of consecutive frames, inside the scripted ``cross`` and
  ``hand_over_face`` phases, in which a label sits on another label's true point.

The bare baseline (``inRange`` + ``morphologyEx`` open + connected components with the tracker's own
call, :func:`~.segment.components`, on the same full frames) is timed in the same run beside the
tracker core.
"""
from __future__ import annotations

import dataclasses
import time

import cv2
import numpy as np

from .crossview import CrossView
from .core import CameraTracker
from .segment import DISC3, components
from .skin import PERMISSIVE_HI, PERMISSIVE_LO
from .tracker import LABELS

SWAP_PHASES = ("cross", "hand_over_face")


def baseline(image: np.ndarray):
    """The bare OpenCV skin pipeline on one full frame (what the tracker is compared against)."""
    ycc = cv2.cvtColor(image, cv2.COLOR_BGR2YCrCb)
    mask = cv2.inRange(ycc, PERMISSIVE_LO, PERMISSIVE_HI)
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, DISC3)
    return components(mask)


@dataclasses.dataclass
class LabelStats:
    visible: int = 0
    correct: int = 0
    invented: int = 0
    errors: list = dataclasses.field(default_factory=list)
    longest_swap: int = 0
    _run: dict = dataclasses.field(default_factory=dict)

    @property
    def accuracy(self) -> float:
        return self.correct / self.visible if self.visible else float("nan")

    def median(self) -> float:
        return float(np.median(self.errors)) if self.errors else float("nan")

    def p90(self) -> float:
        return float(np.percentile(self.errors, 90)) if self.errors else float("nan")


@dataclasses.dataclass
class ScenarioResult:
    scenario: str
    frames: int
    labels: dict
    tracker_ms: list
    baseline_ms: list
    stage_ms: dict
    shots: list = dataclasses.field(default_factory=list)

    def ms(self) -> tuple[float, float]:
        return float(np.median(self.tracker_ms)), float(np.median(self.baseline_ms))


def judge(report: dict | None, label: str, truth_px: dict, visible: bool, tie_px: float = 6.0):
    """(correct, swapped, error_px) of one label's report against the projected truth of a view.

    ``truth_px``: label -> (2,) projected true point (NaN if behind the camera).
    """
    if report is None:
        return False, False, None
    c = np.asarray(report["centroid"], float)
    d = {lab: float(np.linalg.norm(c - p)) if np.isfinite(p).all() else np.inf for lab, p in truth_px.items()}
    own = d[label]
    nearest = min(d, key=d.get)
    correct = visible and (nearest == label or own <= tie_px)
    swapped = nearest != label and own > tie_px
    return correct, swapped, (own if visible else None)


def run_scenario(studio, rig, scenario: str, frames=None, options: dict | None = None,
                 shots_at=(), time_baseline: bool = True) -> ScenarioResult:
    """Track every camera of ``studio`` over ``frames`` (an iterable of frame indices, default all).

    Args:
        studio: a :class:`kagami.studio.studio.Studio` (``frame(i).images``, ``.truth``).
        rig: its :class:`CameraRig`.
        shots_at: frame indices at which to keep (camera, image, blobs) for pictures.
    """
    trackers = {cam.name: CameraTracker(cam, dict(options or {}, markers=False)) for cam in rig}
    cross = CrossView(rig, next(iter(trackers.values())).o)
    stats = {lab: LabelStats() for lab in LABELS}
    t_ms, b_ms = [], []
    stage = {k: [] for k in ("segment", "track", "update")}
    shots = []
    frames = range(studio.n_frames) if frames is None else frames
    n = 0
    for i in frames:
        fr = studio.frame(i)
        truth = fr.truth
        phase = str(truth.get("phase", ""))
        pts = np.array([truth["points"][lab] if truth["points"].get(lab) is not None else [np.nan] * 3
                        for lab in LABELS], float)
        for name, img in fr.images.items():
            tr = trackers[name]
            t0 = time.perf_counter()
            out, _ = cross.step(name, i, img, trackers)
            t_ms.append((time.perf_counter() - t0) * 1e3)
            for k in stage:
                stage[k].append(tr.timing_ms[k])
            if time_baseline:
                t0 = time.perf_counter()
                baseline(img)
                b_ms.append((time.perf_counter() - t0) * 1e3)
            px = rig[name].project(pts)
            truth_px = {lab: px[j] for j, lab in enumerate(LABELS)}
            vis = truth.get("visible", {}).get(name, {})
            for lab in LABELS:
                st = stats[lab]
                visible = bool(vis.get(lab, False))
                rep = out["blobs"][lab]
                ok, swapped, err = judge(rep, lab, truth_px, visible)
                st.visible += visible
                st.correct += ok
                st.invented += (rep is not None and not visible)
                if err is not None:
                    st.errors.append(err)
                key = name
                run = st._run.get(key, 0) + 1 if (swapped and phase in SWAP_PHASES) else 0
                st._run[key] = run
                st.longest_swap = max(st.longest_swap, run)
            if i in shots_at:
                shots.append((name, i, img.copy(), out["blobs"], truth_px))
        n += 1
    return ScenarioResult(scenario, n, stats, t_ms, b_ms,
                          {k: float(np.median(v)) for k, v in stage.items() if v}, shots)


def draw(image: np.ndarray, blobs: dict, truth_px: dict | None = None) -> np.ndarray:
    """A copy of a frame with the labelled blobs (box, centroid, label) and the true points (x)."""
    colours = {"face": (0, 255, 255), "left_hand": (0, 200, 0), "right_hand": (255, 80, 0)}
    out = image.copy()
    for lab, b in blobs.items():
        col = colours[lab]
        if truth_px is not None and np.isfinite(truth_px[lab]).all():
            u, v = truth_px[lab]
            cv2.drawMarker(out, (int(round(u)), int(round(v))), col, cv2.MARKER_TILTED_CROSS, 10, 1)
        if b is None:
            continue
        x, y, w, h = b["bbox"]
        cv2.rectangle(out, (x, y), (x + w, y + h), col, 1)
        u, v = b["centroid"]
        cv2.circle(out, (int(round(u)), int(round(v))), 3, col, -1)
        tag = f"{lab} {b['confidence']:.2f}" + (" M" if b.get("merged_with") else "")
        cv2.putText(out, tag, (x, max(10, y - 4)), cv2.FONT_HERSHEY_SIMPLEX, 0.4, col, 1, cv2.LINE_AA)
    return out
