"""From one joined group of views to the body of an ``effectors`` message (docs/contracts.md).

:func:`parse_blobs` / :func:`~kagami.triangulator.panel.parse_markers` check each incoming body
(raising :class:`MessageError` on what does not fit, so the shell counts it and carries on);
:class:`EffectorsCore` triangulates face and hands from every camera of a group at once (one batched
solve), estimates the marker panel and applies the optional One Euro smoothing.
"""
from __future__ import annotations

import logging
from typing import Mapping

import numpy as np

from kagami.runtime.cameras import CameraRig
from kagami.runtime.errors import MessageError
from kagami.runtime.body import EFFECTORS

from .labels import agree_labels, relabel_by_prior, relabel_faceless_views
from .options import ROBUST_DEFAULTS
from .panel import PanelEstimator, PanelModel
from .smoothing import MotionGate, OneEuroFilter
from .triangulate import Triangulator

log = logging.getLogger(__name__)

PARTS = EFFECTORS
PRIOR_MAX_AGE_S = 0.5


def parse_blobs(body: Mapping, rig: CameraRig) -> tuple[str, np.ndarray, np.ndarray]:
    """Check a ``blobs/<cam>`` body.

    Returns:
        camera name, pixels (3, 2) (face, left_hand, right_hand; NaN = not seen), confidence (3,).
    Raises:
        MessageError: unknown camera, ``blobs`` not a map, a centroid that is not a finite [u, v].
    """
    if not isinstance(body, Mapping):
        raise MessageError("blobs message body is not a map")
    cam = body.get("camera")
    if cam not in rig.names:
        raise MessageError(f"blobs message for camera {cam!r}, which is not in the rig "
                           f"({', '.join(rig.names)}); check the tracker's camera names against "
                           f"{rig.source}")
    blobs = body.get("blobs")
    if not isinstance(blobs, Mapping):
        raise MessageError(f"blobs/{cam}: 'blobs' must be a map {{face|left_hand|right_hand: null | "
                           "{centroid, ...}}")
    px = np.full((len(PARTS), 2), np.nan)
    conf = np.zeros(len(PARTS))
    for i, part in enumerate(PARTS):
        blob = blobs.get(part)
        if blob is None:
            continue
        try:
            c = np.asarray(blob["centroid"], dtype=np.float64)
            k = float(blob.get("confidence", 1.0))
        except (KeyError, TypeError, ValueError) as exc:
            raise MessageError(f"blobs/{cam}: {part} has no usable centroid/confidence ({exc}); "
                               "expected {centroid: [u, v], confidence: 0..1, ...}") from exc
        if c.shape != (2,) or not np.isfinite(c).all():
            raise MessageError(f"blobs/{cam}: {part} centroid {blob.get('centroid')!r:.60} is not a "
                               "finite [u, v] pair")
        px[i], conf[i] = c, k if np.isfinite(k) else 0.0
    return cam, px, conf


def robust_scales(robust: Mapping | None) -> np.ndarray | None:
    """(3,) the polish's scale of each part (pixels, in :data:`PARTS` order) from ``{face, hands}``;
    None for None (no polish)."""
    if robust is None:
        return None
    return np.array([float(robust["face"] if part == "face" else robust["hands"]) for part in PARTS])


def _take_point(dst, p: int, src, k: int) -> None:
    """Point ``p`` of the triangulation ``dst`` becomes point ``k`` of ``src`` (in place)."""
    for name in ("points", "residual_px", "view_residual_px", "used", "rejected", "confidence"):
        getattr(dst, name)[p] = getattr(src, name)[k]


def _vec(a) -> list[float]:
    return [float(v) for v in a]


class EffectorsCore:
    """Triangulation, panel pose and smoothing for the groups of one rig.

    Args:
        rig: the calibrated cameras.
        max_reprojection_px: view rejection threshold (pixels).
        panel: the panel model (None: no panel estimate).
        panel_method: "triangulate" or "pnp" (see :mod:`kagami.triangulator.panel`).
        smoothing: None or {min_cutoff, beta, d_cutoff, max_gap_s} for a One Euro filter.
        motion_gate: None or {max_accel_m_s2, slack_m, relock_frames, max_gap_s, max_speed_m_s} for a
            :class:`~kagami.triangulator.smoothing.MotionGate` (points that jump are missing).
        min_blob_confidence: blobs below this are not used (the tracker reports a hidden hand's
            constant-velocity prediction at 0.15: a guess, not a measurement).
        agree_labels: a view whose labels are permuted relative to the others is corrected first
            (with three views or more by the majority, and a view without a face by the views with
            one: :mod:`kagami.triangulator.labels`; ``relabelled_views``).
        guess_max_px: a hidden hand's prediction (a report under ``min_blob_confidence``) fills a
            point the measured blobs leave missing, when it meets a measured ray within this many
            pixels, or within ``max_reprojection_px`` where the motion gate says the point continues
            its part's motion (``points_from_guesses``); 0: never.
        robust: None or {face, hands}: pixels above which a view of a point made from three views
            or more counts less (:meth:`~kagami.triangulator.triangulate.Triangulator.solve`'s
            ``robust_px``); None: plain least squares.

    With a motion gate, a point of a relabelled group that is missing or breaks its part's motion
    is replaced by the one the views as labelled make where that one continues the motion
    (``points_as_labelled``).
    """

    def __init__(self, rig: CameraRig, max_reprojection_px: float = 3.0,
                 panel: PanelModel | None = None, panel_method: str = "triangulate",
                 smoothing: Mapping | None = None, motion_gate: Mapping | None = None,
                 min_blob_confidence: float = 0.2, agree_labels: bool = True, guess_max_px: float = 1.0,
                 robust: Mapping | None = ROBUST_DEFAULTS):
        self.rig = rig
        self.names = rig.names
        self.triangulator = Triangulator(list(rig), max_reprojection_px=max_reprojection_px)
        self.panel = PanelEstimator(list(rig), panel, panel_method, max_reprojection_px) if panel else None
        self.filter = OneEuroFilter(len(PARTS), **dict(smoothing)) if smoothing is not None else None
        self.gate = MotionGate(len(PARTS), **dict(motion_gate)) if motion_gate is not None else None
        self.min_conf = float(min_blob_confidence)
        self.robust_px = robust_scales(robust)
        self.guess_max_px = float(guess_max_px)
        self.points_from_guesses = 0
        self.points_as_labelled = 0
        self.rejected_views = 0
        self.agree = bool(agree_labels)
        self.relabelled_views = 0
        self._last = np.full((len(PARTS), 3), np.nan)   # last published positions
        self._last_t = np.full(len(PARTS), np.nan)      # and when (capture stamp, ns)

    def points(self, blobs: Mapping[str, tuple[np.ndarray, np.ndarray]], stamp_ns: int | None = None):
        """Triangulate face and hands: ``blobs`` {camera: (pixels (3, 2), confidence (3,))}.
        The last published positions (if under ``PRIOR_MAX_AGE_S`` old) break ties between
        equally large sets of agreeing views."""
        px = np.full((len(PARTS), len(self.names), 2), np.nan)
        conf = np.zeros((len(PARTS), len(self.names)))
        for v, name in enumerate(self.names):
            if name in blobs:
                px[:, v], conf[:, v] = blobs[name]
        guesses = np.isfinite(px).all(axis=2) & (conf > 0) & (conf < self.min_conf)   # (3, V)
        px_all, conf_all = px.copy(), conf.copy()
        px[conf < self.min_conf] = np.nan
        as_labelled = (px.copy(), conf.copy())
        relabelled = []
        if self.agree and len(self.names) >= 3:
            px, conf, changed = agree_labels(self.triangulator, list(self.rig), px, conf,
                                             max_px=self.triangulator.max_reprojection_px)
            relabelled += changed
        if self.agree:
            px, conf, changed = relabel_faceless_views(self.triangulator, px, conf,
                                                       max_px=self.triangulator.max_reprojection_px)
            relabelled += changed
        self.relabelled_views += len(relabelled)
        guesses[:, relabelled] = False          # a relabelled view's guesses carry its old labels
        prior = None
        if stamp_ns is not None:
            age_s = (stamp_ns - self._last_t) * 1e-9
            fresh = (age_s > 0) & (age_s <= PRIOR_MAX_AGE_S)          # NaN (never published): not fresh
            prior = np.where(fresh[:, None], self._last, np.nan) if fresh.any() else None
        tri = self.triangulator.solve(px, conf, prior=prior, robust_px=self.robust_px)
        if self.agree and prior is not None:
            px, conf, changed = relabel_by_prior(self.triangulator, px, conf, prior, base=tri)
            if changed:
                self.relabelled_views += len(changed)
                guesses[:, changed] = False
                tri = self.triangulator.solve(px, conf, prior=prior, robust_px=self.robust_px)
        if self.guess_max_px > 0 and guesses.any():
            self._fill_from_guesses(tri, px, conf, px_all, conf_all, guesses, stamp_ns)
        if relabelled and self.gate is not None and stamp_ns is not None:
            self._keep_motion(tri, stamp_ns * 1e-9, *as_labelled, prior)
        return tri

    def _keep_motion(self, tri, t_s: float, px, conf, prior) -> None:
        """Where a relabelled group's point is missing or breaks its part's motion and the views as
        the trackers labelled them (``px``, ``conf``) give one that continues it, that one is taken
        (``tri`` updated in place; counted in ``points_as_labelled``): a correction two wrong views
        outvoted the right one into shows as a jump."""
        keeps = self.gate.continues(t_s, tri.points)
        if keeps.all():
            return
        alt = self.triangulator.solve(px, conf, prior=prior, robust_px=self.robust_px)
        take = ~keeps & alt.present & self.gate.continues(t_s, alt.points)
        for p in np.flatnonzero(take):
            _take_point(tri, p, alt, p)
            self.points_as_labelled += 1

    def _continues(self, p: int, point: np.ndarray, residual_px: float, stamp_ns: int | None) -> bool:
        """Whether a guess-filled ``point`` (3,) of part ``p`` meets the rays within what a measured
        point may (``max_reprojection_px``) and the motion gate says it continues the part's motion."""
        if self.gate is None or stamp_ns is None or not residual_px <= self.triangulator.max_reprojection_px:
            return False
        points = np.full((len(PARTS), 3), np.nan)
        points[p] = point
        return bool(self.gate.continues(stamp_ns * 1e-9, points)[p])

    def _fill_from_guesses(self, tri, px, conf, px_all, conf_all, guesses, stamp_ns=None) -> None:
        """Points the measured blobs leave missing, made with a hidden hand's prediction (a report
        under ``min_blob_confidence``: ``guesses`` (3, V)) where it meets at least one measured ray
        within ``guess_max_px``, or within ``max_reprojection_px`` where the motion gate says the
        point continues its part's motion (a hand whose blob a far camera loses every third frame);
        ``tri`` is updated in place, counted in ``points_from_guesses``."""
        rows = [p for p in range(len(PARTS)) if not tri.present[p] and guesses[p].any()
                and np.isfinite(px[p]).all(axis=1).any()]
        if not rows:
            return
        trial_px = np.where(guesses[rows][..., None], px_all[rows], px[rows])
        trial = self.triangulator.solve(trial_px, np.where(guesses[rows], conf_all[rows], conf[rows]),
                                        robust_px=None if self.robust_px is None else self.robust_px[rows])
        for k, p in enumerate(rows):
            measured = trial.used[k] & ~guesses[p]
            if not (trial.present[k] and measured.any()):
                continue
            close = trial.residual_px[k] <= self.guess_max_px
            if not (close or self._continues(p, trial.points[k], trial.residual_px[k], stamp_ns)):
                continue
            _take_point(tri, p, trial, k)
            self.points_from_guesses += 1

    def step(self, blobs: Mapping[str, tuple[np.ndarray, np.ndarray]],
             markers: Mapping[str, Mapping[int, np.ndarray]], stamp_ns: int,
             views_joined: list[str], late_views: list[str]) -> dict:
        """The effectors body of one group (see docs/contracts.md).

        Args:
            blobs: {camera: (pixels (3, 2), confidence (3,))} from :func:`parse_blobs`.
            markers: {camera: {marker id: (4, 2) pixels}} from ``parse_markers``.
            stamp_ns: the group's capture time (for the smoothing's clock).
        """
        tri = self.points(blobs, stamp_ns)
        self.rejected_views += int(tri.rejected.sum())
        positions = tri.points
        present = tri.present
        if self.gate is not None:
            present = present & self.gate(stamp_ns * 1e-9, positions)
            positions = np.where(present[:, None], positions, np.nan)
        self._last = np.where(present[:, None], positions, self._last)
        self._last_t = np.where(present, float(stamp_ns), self._last_t)
        if self.filter is not None:
            positions = self.filter(stamp_ns * 1e-9, positions)
        points = {}
        for i, part in enumerate(PARTS):
            if not present[i]:
                points[part] = None
                continue
            points[part] = {"position": _vec(positions[i]), "residual_px": float(tri.residual_px[i]),
                            "views": [self.names[v] for v in np.flatnonzero(tri.used[i])],
                            "confidence": float(tri.confidence[i])}
        panel = None
        if self.panel is not None and markers:
            pose = self.panel.estimate(markers)
            panel = pose.to_body() if pose is not None else None
        return {"points": points, "panel": panel, "views_joined": list(views_joined),
                "late_views": list(late_views)}
