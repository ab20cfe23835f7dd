"""Hand labels that agree across the cameras of one process (the crossing check, made robust).

In one view two hands that cross, touch or hide one another share a blob, and when they part the
view alone cannot always say which is which: the appearance templates that place them inside the
merge lose their grip on compressed video (MPEG/JPEG blocks flatten the shading they match), and a
hidden hand's constant-velocity prediction drifts.  Another calibrated camera that saw the hands
apart all along can: the left hand of view A and the left hand of view B are rays that (nearly)
meet in the world, the left of A and the right of B do not.

:class:`HandAgreement` keeps each camera's latest hand reports per tick.  When a camera reports
both hands cleanly (``source == "blob"``) and another camera did too on the same tick, the two
pairings are compared by the closest distance between their rays (metres): if the swapped
pairing is clearly the consistent one -- its rays meet (within ``meet_m`` summed over the two
hands: noise gives millimetres, a blob that is not the other view's hand centimetres) and far
better than the straight pairing -- for ``confirm`` ticks in a row, one of the two cameras has its
hand labels swapped.  Which one: with three cameras or more, the one the other cameras of that tick
side against (a view that stays swapped is outvoted, instead of swapping the correct views in turn);
else the one that does not see the face (:meth:`~kagami.blob_tracker.core.CameraTracker.sees_face`)
when the other does (a view of the user's back or the side of the head re-acquires hands by the
side-of-body prior alone, which assumes a facing the user may not have: on the CMU clip held out,
that view had mirrored its hands and was the more settled one); else the one whose hand labels are
the less settled (fewer frames since its hands last shared a blob or were re-acquired,
:attr:`~kagami.blob_tracker.tracker.Track.settled`).  Two equally settled cameras decide nothing
(two cameras cannot outvote each other); neither does a pair of views where both pairings fit (the
hands on one epipolar plane).

Two cameras whose clean hand reports agree have placed both hands in the world; with a third camera,
:meth:`HandAgreement.place_hands` tells it where they are, so that it does not start a hand track on
a blob far from both (the head of a user who walked back in face first).
"""
from __future__ import annotations

import logging

import numpy as np

from .merge import is_clean

log = logging.getLogger(__name__)

HANDS = ("left_hand", "right_hand")


def ray_gap(cam_a, px_a: np.ndarray, cam_b, px_b: np.ndarray) -> np.ndarray:
    """(K,) closest distance (metres) between the rays of pixels ``px_a`` (K, 2) of ``cam_a`` and
    ``px_b`` (K, 2) of ``cam_b``, where both run forward; inf where they do not meet in front."""
    oa, da = cam_a.rays(np.asarray(px_a, float).reshape(-1, 2))
    ob, db = cam_b.rays(np.asarray(px_b, float).reshape(-1, 2))
    n = np.cross(da, db)
    nn = np.linalg.norm(n, axis=1)
    w = ob - oa
    with np.errstate(divide="ignore", invalid="ignore"):
        gap = np.abs(np.sum(w * n, axis=1)) / nn
        # ray parameters of the closest points (both must be in front of their camera)
        ta = np.sum(np.cross(w, db) * n, axis=1) / nn**2
        tb = np.sum(np.cross(w, da) * n, axis=1) / nn**2
    ok = np.isfinite(gap) & (ta > 0) & (tb > 0)
    return np.where(ok, gap, np.inf)


def ray_meet(cam_a, px_a: np.ndarray, cam_b, px_b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(:func:`ray_gap`'s (K,) gaps, (K, 3) midpoints of the closest approaches) of pixels ``px_a``
    (K, 2) of ``cam_a`` and ``px_b`` (K, 2) of ``cam_b``, each camera's rays computed once."""
    oa, da = cam_a.rays(np.asarray(px_a, float).reshape(-1, 2))
    ob, db = cam_b.rays(np.asarray(px_b, float).reshape(-1, 2))
    n = np.cross(da, db)
    nn2 = np.sum(n * n, axis=1)
    w = ob - oa
    with np.errstate(divide="ignore", invalid="ignore"):
        ta = np.sum(np.cross(w, db) * n, axis=1) / nn2
        tb = np.sum(np.cross(w, da) * n, axis=1) / nn2
        gap = np.abs(np.sum(w * n, axis=1)) / np.sqrt(nn2)
    ok = np.isfinite(gap) & (ta > 0) & (tb > 0)
    mid = 0.5 * ((oa + ta[:, None] * da) + (ob + tb[:, None] * db))
    return np.where(ok, gap, np.inf), mid


def ray_midpoint(cam_a, pa, cam_b, pb) -> np.ndarray:
    """(3,) midpoint of the closest approach of two pixels' rays (world, metres)."""
    oa, da = cam_a.rays(np.asarray(pa, float).reshape(1, 2))
    ob, db = cam_b.rays(np.asarray(pb, float).reshape(1, 2))
    oa, da, ob, db = oa[0], da[0], ob[0], db[0]
    w = oa - ob
    a, b, c, d, e = da @ da, da @ db, db @ db, da @ w, db @ w
    den = a * c - b * b
    if abs(den) < 1e-12:
        return oa
    s, t = (b * e - c * d) / den, (a * e - b * d) / den
    return 0.5 * ((oa + s * da) + (ob + t * db))


class HandAgreement:
    """Cross-camera hand-label check for the trackers of one process.

    Args:
        min_gap_m: the straight pairing's summed ray gap must exceed this (metres) before a swap is
            considered (below it both pairings may fit).
        ratio: the swapped pairing must be below ``ratio`` x the straight one.
        meet_m: and its summed ray gap below this (metres).
        confirm: consecutive ticks the swap must be the better pairing.
        min_settled: the camera kept must have held both hands apart this many frames.
    """

    def __init__(self, min_gap_m: float = 0.04, ratio: float = 0.35, confirm: int = 3,
                 min_settled: int = 15, meet_m: float = 0.03):
        self.min_gap_m, self.ratio, self.meet_m = float(min_gap_m), float(ratio), float(meet_m)
        self.confirm, self.min_settled = int(confirm), int(min_settled)
        self.latest: dict[str, tuple[int, np.ndarray]] = {}    # camera -> (tick, (2, 2) hand px)
        self._votes: dict[tuple[str, str], int] = {}
        self.face_seen: dict[str, tuple[int, bool]] = {}    # camera -> (tick, it sees the face)
        self.swaps = 0

    def check(self, name: str, tick: int, blobs: dict, trackers: dict) -> bool:
        """Record camera ``name``'s reports of ``tick`` and swap a camera's hands if they disagree.

        Args:
            blobs: label -> report (``blobs`` of :meth:`CameraTracker.step`); swapped in place when
                it is this camera that is corrected.
            trackers: camera name -> :class:`~kagami.blob_tracker.core.CameraTracker`.
        Returns:
            True when this camera's labels were swapped (its ``blobs`` now say so).
        """
        clean = [is_clean(blobs.get(h)) for h in HANDS]
        if not all(clean):
            self.latest.pop(name, None)
            return False
        px = np.array([blobs[h]["centroid"] for h in HANDS], float)
        self.latest[name] = (tick, px)
        state = trackers.get(name)
        self.face_seen[name] = (tick, state is not None and state.sees_face(blobs.get("face")))
        swapped_here = False
        for other, px_other in self._others(tick, trackers, name):
            key = tuple(sorted((name, other)))
            if self._relation(trackers, name, px, other, px_other) >= 0:
                self._votes[key] = 0
                continue
            self._votes[key] = self._votes.get(key, 0) + 1
            if self._votes[key] < self.confirm:
                continue
            self._votes[key] = 0
            loser, why = self._odd_one(trackers, tick, name, px, other, px_other)
            if loser is None:
                continue
            trackers[loser].tracker.swap_hands()
            self.swaps += 1
            log.info("%s: hand labels disagreed with %s; %s's hand labels swapped (%s)", name, other,
                     loser, why)
            if loser == name:
                blobs["left_hand"], blobs["right_hand"] = blobs["right_hand"], blobs["left_hand"]
                px = px[::-1].copy()
                self.latest[name] = (tick, px)
                swapped_here = True
            else:
                t_o, p_o = self.latest[other]
                self.latest[other] = (t_o, p_o[::-1].copy())
        return swapped_here

    def _others(self, tick: int, trackers: dict, *skip: str) -> list[tuple[str, np.ndarray]]:
        """(camera, (2, 2) hand px) of the other cameras that reported both hands on ``tick``."""
        return [(cam, px) for cam, (t, px) in self.latest.items()
                if t == tick and cam in trackers and cam not in skip]

    def _relation(self, trackers: dict, a: str, px_a: np.ndarray, b: str, px_b: np.ndarray) -> int:
        """+1: the two cameras' hand labels agree (as labelled, their rays meet within ``meet_m``
        and swapped they do not); -1: they are swapped (see the class docstring); 0: undecided."""
        cam_a, cam_b = trackers[a].camera, trackers[b].camera
        straight = ray_gap(cam_a, px_a, cam_b, px_b).sum()
        crossed = ray_gap(cam_a, px_a, cam_b, px_b[::-1]).sum()
        if straight > self.min_gap_m and crossed < min(self.ratio * straight, self.meet_m):
            return -1
        if crossed > self.min_gap_m and straight < min(self.ratio * crossed, self.meet_m):
            return 1
        return 0

    def _odd_one(self, trackers: dict, tick: int, a: str, px_a: np.ndarray, b: str,
                 px_b: np.ndarray) -> tuple[str | None, str]:
        """Which of two disagreeing cameras to correct, and why: the one the other cameras of this
        tick side against (a majority: two cameras cannot outvote each other, three can), else the
        one that cannot see the face when the other can (a view of the user's back acquires hands
        by the side-of-body prior alone, and the user may not face where it assumes: the face-seeing
        view's labels are the ones :mod:`.relink` moves the other's to), else the less settled one
        (:attr:`~kagami.blob_tracker.tracker.Track.settled`), else neither."""
        votes = {a: 0, b: 0}
        for third, px3 in self._others(tick, trackers, a, b):
            with_a = self._relation(trackers, third, px3, a, px_a)
            with_b = self._relation(trackers, third, px3, b, px_b)
            if with_a > 0 and with_b < 0:
                votes[b] += 1
            elif with_b > 0 and with_a < 0:
                votes[a] += 1
        if votes[a] != votes[b]:
            loser = a if votes[a] > votes[b] else b
            return loser, f"{max(votes.values())} other view(s) agree with {a if loser == b else b}"
        face = {cam: self.face_seen.get(cam) == (tick, True) for cam in (a, b)}
        if face[a] != face[b]:
            loser = b if face[a] else a
            return loser, f"{a if loser == b else b} sees the face, {loser} does not"
        s_a, s_b = trackers[a].tracker.settled(), trackers[b].tracker.settled()
        if max(s_a, s_b) < self.min_settled or s_a == s_b:
            return None, ""
        loser = a if s_a < s_b else b
        return loser, f"settled {min(s_a, s_b)} vs {max(s_a, s_b)} frames"

    def place_hands(self, tick: int, trackers: dict, meet_m: float = 0.02, apart_m: float = 0.1,
                    radius_m: float = 0.15) -> int:
        """Tell every other camera where two cameras' clean hand reports of ``tick`` put the hands.

        Two cameras whose left-hand rays meet (within ``meet_m``), whose right-hand rays meet, at
        two points at least ``apart_m`` apart, have placed both hands in the world.  Each camera
        that is neither of the two gets the points' projections and ``radius_m`` at their depth
        (px) as :attr:`~kagami.blob_tracker.tracker.LabelTracker.hands_elsewhere`, for its next
        frame (this tick's, for a camera processed after them; else the next tick's: a hand moves
        10 cm a tick at 3 m/s): a blob it would start a hand track on far from both is not a hand
        (the head of a user who walked back into its view face first, taken by the right-hand track
        on the CMU clip, 3 cameras, while the two other views held both hands).  The first pair
        that agrees is used.  Returns how many cameras were told.
        """
        now = [(cam, px) for cam, (t, px) in self.latest.items() if t == tick and cam in trackers]
        for a in range(len(now)):
            for b in range(a + 1, len(now)):
                (na, pa), (nb, pb) = now[a], now[b]
                gap, points = ray_meet(trackers[na].camera, pa, trackers[nb].camera, pb)    # (2,), (2, 3)
                if not (gap <= meet_m).all() or np.linalg.norm(points[0] - points[1]) < apart_m:
                    continue
                told = 0
                for n, state in trackers.items():
                    if n in (na, nb):
                        continue
                    cam = state.camera
                    uv, depth = cam.project(points), cam.world_to_camera(points)[:, 2]
                    if not np.isfinite(uv).all() or (depth <= 0).any():
                        continue
                    state.tracker.hands_elsewhere = [(uv[k], cam.focal_px * radius_m / depth[k]) for k in range(2)]
                    told += 1
                return told
        return 0
