"""Labels that agree across views: a view whose labels are permuted is corrected.

One tracker can mislabel its view (the hands swapped after a crossing it could not follow, a hand
taken for the face, or all three labels rotated: a user who walked out of a view and came back in
face first) while the others are right. The per-point view rejection of :mod:`.triangulate` would
then drop that view's blob from each point at best, or, when two wrong blobs happen to agree with
one right one, combine them. :func:`agree_labels` looks at each view before the solve: the other
views alone triangulate face and hands; the view's own blobs are reprojected against those points
under every permutation of the three labels. A blob's *own error* is its distance to the others'
point for its own label or, where they make none, the residual of its ray with theirs. A label a
permutation moves is *checked* when its blob reprojects within ``2 * max_px`` of the others' point
for its new label (its error and the point's, ``POINT_SLACK``), or, where the others make no point
for it (one other view sees it, or several that disagree), when its ray meets exactly one of those
views' rays (their two-view triangulation within ``max_px``: of two disagreeing views, the one it
meets is the one it sides with); a blob moved to a label no other view sees cannot be checked and is
left out. A permutation is taken when it checks at least one label, fails none, moves no blob that
fits the others' point for its own label, leaves none out whose own error is within ``max_px``, and
clearly fits better (an own error over half ``max_px`` somewhere; the checked labels' summed error
under ``ratio`` times their own errors); of several, the one checking the most labels against the
others' points wins, then the one checking the most labels, then the largest gain (a blob the
others' points place outweighs two rays that happen to meet). Of the views with a permutation, the
best one's is taken first (the same ranking), and the others are looked at again against the
corrected labels, until none changes (each view at most once): a view that two wrong ones outvote
under a label is corrected after the rotated one is, whatever the order of the cameras. The one view
that sees the face is not permuted by views that do not, unless its face blob lies on a hand the
others make (its face track took a hand): the trackers anchor their hand labels on the face, and
two faceless views whose hands are both swapped agree with each other (the CMU clip 1.4 m off, the
user turned from two of three cameras); :func:`relabel_faceless_views` then swaps them. Counted by
the caller. With two views there is no majority; there (and wherever the majority cannot decide)
:func:`relabel_faceless_views` believes the views that see the face over a view that lost it.

Shapes: ``P`` = 3 labels (face, left_hand, right_hand), ``V`` views; pixels (P, V, 2), NaN = not seen.
"""
from __future__ import annotations

import dataclasses
import itertools

import numpy as np

PERMUTATIONS = [p for p in itertools.permutations(range(3)) if p != (0, 1, 2)]
POINT_SLACK = 2.0  # a blob checked against the others' point: its error and theirs (max_px each)
FAR_M = 1e6          # a missing point or prior, for distances
PRIOR_NEAR_M = 0.15  # a point this close to where its label was a moment ago continues it
REACH_M = 1.0     # a hand is never farther than this from the face (an arm's length and a half-shoulder)


def _reprojection_matrix(cam, points: np.ndarray, pixels: np.ndarray) -> np.ndarray:
    """(3, 3) error (px) of each of this view's pixels ``pixels`` (3, 2) against each point
    ``points`` (3, 3): ``[p, q]`` = pixel p to point q; NaN where either is missing, inf where the
    point lies behind the camera."""
    proj = cam.project(points)                                   # (3, 2), NaN behind or missing
    behind = np.isfinite(points).all(axis=1) & ~(cam.world_to_camera(points)[:, 2] > 0)
    err = np.linalg.norm(pixels[:, None, :] - proj[None, :, :], axis=2)
    err[:, behind] = np.inf
    err[~np.isfinite(pixels).all(axis=1)] = np.nan
    return err


def agree_labels(triangulator, cameras, px: np.ndarray, conf: np.ndarray, max_px: float = 3.0,
                 ratio: float = 0.25) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """``(px, conf, relabelled views)`` with the labels of disagreeing views permuted.

    Args:
        triangulator: the :class:`~kagami.triangulator.triangulate.Triangulator` of ``cameras``.
        cameras: the V cameras, in the triangulator's order.
        px: (3, V, 2) pixels; conf: (3, V) confidences (NaN pixels are not seen).
    """
    V = px.shape[1]
    seen = np.isfinite(px).all(axis=2)                         # (3, V)
    if V < 3 or (seen.sum(axis=1) >= 3).sum() == 0:
        return px, conf, []
    whole = triangulator.solve(px, conf)
    fits = np.where(seen, whole.view_residual_px, 0.0)
    if (whole.used == seen).all() and np.nan_to_num(fits, nan=np.inf).max() <= 0.5 * max_px:
        return px, conf, []          # every view agrees with all the others: nothing to permute
    px, conf = px.copy(), conf.copy()
    changed, pairs = [], {}          # pairs: the two-view residuals computed so far
    while True:                      # the best-checked correction first: it gives the others a point
        found = [(c[0], v, c[1], c[2]) for v in range(V) if v not in changed and seen[:, v].any()
                 and (c := _best_permutation(triangulator, cameras, px, conf, seen, v, max_px, ratio, pairs))]
        if not found:
            break
        _, v, perm, left_out = max(found, key=lambda f: f[0])
        px, conf = _permuted(px, conf, v, perm, left_out)
        seen[:, v] = np.isfinite(px[:, v]).all(axis=1)
        changed.append(v)
    return px, conf, changed


def _best_permutation(triangulator, cameras, px, conf, seen, v, max_px, ratio, pairs):
    """``(rank, perm, labels left out)`` of the best permutation of view ``v``'s labels against the
    other views (see :func:`agree_labels`), or None when none is clearly better than its own."""
    others = px.copy()
    others[:, v] = np.nan
    if not np.isfinite(others).all(axis=2).any():
        return None
    pts = triangulator.solve(others, conf).points                # (3, 3)
    err = _reprojection_matrix(cameras[v], pts, px[:, v])
    if seen[0, v] and seen[0].sum() == 1 and not (err[0, 1:] <= POINT_SLACK * max_px).any():
        return None                  # the one view with a face, not on the others' hands: it anchors the labels
    own = np.full(3, np.nan)         # (3,) each label's own error: against the others' point, else their rays
    for p in np.flatnonzero(seen[:, v]):
        partners = [w for w in np.flatnonzero(seen[p]) if w != v]
        own[p] = err[p, p] if not np.isnan(err[p, p]) else \
            min((_pair_residual(triangulator, px, conf, v, p, w, p, pairs) for w in partners), default=np.nan)
    if not np.isfinite(own).any() or np.nanmax(own) <= 0.5 * max_px:
        return None
    best = None
    for perm in PERMUTATIONS:        # label p of this view is really label perm[p]
        moved = [p for p in range(3) if seen[p, v] and perm[p] != p]
        if not moved or any(err[p, p] <= max_px for p in moved):
            continue                 # a blob that fits the others' point for its own label stays
        checked = _checked_errors(triangulator, px, conf, seen, v, err, moved, perm, max_px, pairs)
        if checked is None:
            continue
        e, left_out = checked
        if any(np.isnan(err[p, perm[p]]) and err[p, p] <= POINT_SLACK * max_px for p in e):
            continue                 # near the others' point for its own label: two rays that meet do not move it
        on_points = sum(np.isfinite(err[p, perm[p]]) for p in e)
        if not e or any(np.isfinite(own[p]) and own[p] <= max_px for p in left_out):
            continue
        if any(not np.isfinite(x) or x > (POINT_SLACK * max_px if np.isfinite(err[p, perm[p]]) else max_px)
               for p, x in e.items()):
            continue
        before = float(np.nansum([own[p] for p in e]))
        if not sum(e.values()) < ratio * before:
            continue
        rank = (on_points, len(e), before - float(sum(e.values())))
        if best is None or rank > best[0]:
            best = (rank, perm, left_out)
    return best


def _rank(gain: int, sol) -> tuple[int, float]:
    """How a relabelling that gains ``gain`` (points, or rays) ranks among a view's permutations: the largest
    gain, then the smaller summed residual of ``sol``'s points (two rays that meet by chance along
    an epipolar line rarely meet as closely as two rays of one point)."""
    return gain, -float(np.nansum(np.where(sol.present, sol.residual_px, 0.0)))


def _rows(sol, rows: slice):
    """The points ``rows`` of a :class:`~kagami.triangulator.triangulate.Triangulation` (trials
    solved together, one call for all)."""
    return dataclasses.replace(sol, **{f.name: getattr(sol, f.name)[rows] for f in dataclasses.fields(sol)})


def _permuted(px: np.ndarray, conf: np.ndarray, v: int, perm, drop=()) -> tuple[np.ndarray, np.ndarray]:
    """Copies of ``px`` (3, V, 2) and ``conf`` (3, V) with view ``v``'s label p moved to
    ``perm[p]``; the labels in ``drop`` are left out (not seen)."""
    seen = np.isfinite(px[:, v]).all(axis=1)
    new_px, new_conf = px.copy(), conf.copy()
    new_px[:, v], new_conf[:, v] = np.nan, 0.0
    for p in range(3):
        if seen[p] and p not in drop:
            new_px[perm[p], v], new_conf[perm[p], v] = px[p, v], conf[p, v]
    return new_px, new_conf


def _checked_errors(triangulator, px: np.ndarray, conf: np.ndarray, seen: np.ndarray, v: int,
                    err: np.ndarray, moved: list[int], perm, max_px: float,
                    pairs: dict) -> tuple[dict[int, float], list[int]] | None:
    """``({moved label: its error under its new label, px}, [labels left out])`` for view ``v``'s
    labels ``moved`` by ``perm``: against the other views' point (``err``) where they have one; else
    the two-view residual with the other view that sees the new label (of several, which disagree,
    the one this blob meets); a label moved to what no other view sees is left out.  None when
    several other views see the new label, gave no point, and this blob meets none or several."""
    errors, left_out = {}, []
    for p in moved:
        q = perm[p]
        if not np.isnan(err[p, q]):          # the others have a point for q (inf: behind)
            errors[p] = float(err[p, q])
            continue
        partners = [w for w in np.flatnonzero(seen[q]) if w != v]
        if not partners:
            left_out.append(p)
            continue
        meets = [_pair_residual(triangulator, px, conf, v, p, w, q, pairs) for w in partners]
        if len(partners) > 1 and sum(m <= max_px for m in meets) != 1:
            return None                      # the others disagree, and this blob sides with none or all
        errors[p] = min(meets)
    return errors, left_out


def _pair_residual(triangulator, px: np.ndarray, conf: np.ndarray, v: int, p: int, w: int, q: int,
                   pairs: dict) -> float:
    """Two-view residual (px) of view ``v``'s label-``p`` blob with view ``w``'s label-``q`` blob
    (inf when the rays do not make a point in front of both); ``pairs`` keeps what was computed
    (keyed by the two blobs themselves: a permuted view's blobs make new keys)."""
    key = (v, w, q, px[p, v].tobytes(), px[q, w].tobytes(), conf[p, v], conf[q, w])
    if key not in pairs:
        pairs[key] = _two_view_residual(triangulator, px, conf, v, p, w, q)
    return pairs[key]


def _two_view_residual(triangulator, px, conf, v, p, w, q) -> float:
    pair = np.full_like(px, np.nan)
    pair[q, v], pair[q, w] = px[p, v], px[q, w]
    pair_conf = np.zeros_like(conf)
    pair_conf[q, v], pair_conf[q, w] = conf[p, v], conf[q, w]
    res = triangulator.solve(pair, pair_conf, reject=False).view_residual_px[q, v]
    return float(res) if np.isfinite(res) else np.inf


def relabel_faceless_views(triangulator, px: np.ndarray, conf: np.ndarray,
                           max_px: float = 3.0) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """``(px, conf, relabelled views)``: a view without a face whose labels disagree with views
    that have one is permuted to agree with them.

    A tracker anchors its labels on the face (its side-of-body test is centred there); a view that
    lost the face (the user turned away from it, or walked out and back in) keeps its hand labels
    only by following the tracks, and those can rotate: the right-hand label on the head, the left
    on the right hand.  With two views there is no majority to say which of two disagreeing views is
    wrong; the one without a face is the one to doubt.  A permutation of its labels is taken when it
    makes more rays meet in points a view with a face is part of (:func:`_faced_rays`: of two
    faceless views that agree on swapped hands, each is swapped in turn) and keeps every point the
    other views make without it; it moves only blobs whose label another view sees (a blob whose
    label no other view sees is evidence of nothing), a blob it moves must then make a point with a
    view that has a face (a third view that disagrees may be rejected from it; else the blob is left
    out, not kept under a label that fits nowhere or that only another doubtful view vouches for),
    and a hand it makes lies within ``REACH_M`` of the face.  A blob it moves to the face, where the
    others make the face, is left out: this view has no face, so it is the head seen from behind or
    the side (a hand track on it), whose centre lies centimetres behind the face (used as a face
    ray it pulled the face 6 cm off on the CMU clip).  Of several, the largest gain wins,
    then the smaller summed residual (two rays that meet by chance along an epipolar line rarely meet
    as closely as two rays of one point).
    Nothing changes while every view has a face, or none has.
    """
    seen = np.isfinite(px).all(axis=2)                                # (3, V)
    faceless = [v for v in range(px.shape[1]) if not seen[0, v] and seen[1:, v].any()]
    if not faceless or not seen[0].any():
        return px, conf, []

    def agreed(p, c):
        sol = triangulator.solve(p, c)
        s = np.isfinite(p).all(axis=2)
        return sol, sol.present & (sol.used == s).all(axis=1)

    base_sol, base = agreed(px, conf)
    if not ((seen.sum(axis=1) >= 2) & ~base).any():
        return px, conf, []                    # every label two views see is agreed on
    changed = []
    with_face = seen[0].copy()                  # (V,) the views a moved blob must agree with
    for v in faceless:
        best, best_key = None, None
        # its blobs whose label another view sees, and the points made without it (those stay)
        checkable = seen[:, v] & (seen.sum(axis=1) >= 2)
        keep = base_sol.present & ~base_sol.used[:, v]
        for perm in PERMUTATIONS:                # label p of this view is really label perm[p]
            moving = [p for p in range(3) if seen[p, v] and perm[p] != p]
            if not moving or not all(checkable[p] for p in moving):
                continue
            trial_px, trial_conf = _permuted(px, conf, v, perm)
            if base_sol.present[0] and any(perm[p] == 0 for p in moving):
                trial_px[0, v], trial_conf[0, v] = np.nan, 0.0     # the head seen from behind: no face ray
            sol, ok = agreed(trial_px, trial_conf)
            moved_in = [perm[p] for p in moving]
            vouched = [sol.present[q] and sol.used[q, v] and (sol.used[q] & with_face).any() for q in moved_in]
            if not all(vouched):                  # a moved blob no view with a face agrees with: left out
                for q, good in zip(moved_in, vouched):
                    if not good:
                        trial_px[q, v], trial_conf[q, v] = np.nan, 0.0
                sol, ok = agreed(trial_px, trial_conf)
            kept = [q for q in moved_in if np.isfinite(trial_px[q, v]).all()]
            faced = _faced(sol, with_face)
            if not any(faced[q] and sol.used[q, v] for q in kept) or (keep & ~sol.present).any():
                continue
            if ok[0] and any(np.linalg.norm(sol.points[q] - sol.points[0]) > REACH_M for q in kept if q != 0):
                continue                         # a hand out of reach of the face: rays that met by chance
            gain = _faced_rays(sol, with_face) - _faced_rays(base_sol, with_face)
            if gain <= 0:
                continue
            key = _rank(gain, sol)
            if best_key is None or key > best_key:
                best, best_key = (trial_px[:, v].copy(), trial_conf[:, v].copy()), key
        if best is not None:
            px, conf = px.copy(), conf.copy()
            px[:, v], conf[:, v] = best
            base_sol = triangulator.solve(px, conf)
            seen = np.isfinite(px).all(axis=2)
            changed.append(v)
    return px, conf, changed


def _faced(sol, with_face: np.ndarray) -> np.ndarray:
    """(3,) bool: the points of ``sol`` that a view with a face (``with_face`` (V,)) is part of."""
    return sol.present & (sol.used & with_face).any(axis=1)


def _faced_rays(sol, with_face: np.ndarray) -> int:
    """How many rays make points that a view with a face is part of."""
    return int((sol.used & _faced(sol, with_face)[:, None]).sum())


def relabel_by_prior(triangulator, px: np.ndarray, conf: np.ndarray, prior: np.ndarray,
                     near_m: float = PRIOR_NEAR_M, base=None) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """``(px, conf, relabelled views)``: where views disagree and neither a majority nor the face
    decided, a view whose permuted labels make points where those labels were a moment ago is
    permuted.

    Two views that see the same two blobs under swapped labels are symmetric: either could be the
    wrong one, and the two-view checks above accept both.  Where each label was last published
    (``prior`` (3, 3), NaN where not recent) says which: a permutation is taken when every blob it
    moves makes a point with another view within ``near_m`` of its new label's prior, and less than
    half as far from it as from any other label's (hands about to cross are near both; a blob moved
    to a label no other view sees is left out), it keeps every point that lay near its prior, and
    it makes more such points than before; of several, the most, then the smaller summed residual.
    It runs only where a recent label is missing (two views see it but disagree, or one view has
    it and another may have its blob under another label): where the views' labels make a point,
    even far from the prior, they are left alone (hands crossing in front of far cameras: the prior
    itself may be the wrong one, and continuing it swapped tea's hands on the room rig).
    ``base``: the solve of ``px`` already made (else it is made here).
    """
    seen = np.isfinite(px).all(axis=2)
    known = np.isfinite(prior).all(axis=1)

    def near(sol):             # (3,) each point near its own label's prior, and twice as far from the others'
        pts = np.where(sol.present[:, None], sol.points, FAR_M)
        d = np.linalg.norm(pts[:, None, :] - np.where(known[:, None], prior, -FAR_M)[None, :, :], axis=2)  # (3, 3)
        own = np.diag(d)
        others = np.where(np.eye(3, dtype=bool), np.inf, d).min(axis=1)
        return sol.present & known & (own <= near_m) & (2.0 * own < others)

    base = triangulator.solve(px, conf) if base is None else base
    base_near = near(base)
    if not (known & ~base.present).any():
        return px, conf, []                    # every recent label is made
    changed = []
    for v in range(px.shape[1]):
        trials = []                             # (perm, moved blobs, left out, pixels, confidences)
        for perm in PERMUTATIONS:               # label p of this view is really label perm[p]
            moving = [p for p in range(3) if seen[p, v] and perm[p] != p]
            if not moving:
                continue
            alone = [p for p in moving if not (seen[perm[p]] & (np.arange(px.shape[1]) != v)).any()]
            if len(alone) == len(moving):
                continue                         # nothing it moves could be checked
            trials.append((perm, moving, alone, *_permuted(px, conf, v, perm, drop=alone)))
        if not trials:
            continue
        solved = triangulator.solve(np.concatenate([t[3] for t in trials]), np.concatenate([t[4] for t in trials]))
        best, best_key = None, None
        for k, (perm, moving, alone, trial_px, trial_conf) in enumerate(trials):
            sol = _rows(solved, slice(3 * k, 3 * k + 3))
            ok = near(sol)
            if not all(ok[perm[p]] and sol.used[perm[p], v] for p in moving if p not in alone):
                continue
            if (base_near & ~ok).any():
                continue
            gain = int(ok.sum() - base_near.sum())
            if gain <= 0:
                continue
            key = _rank(gain, sol)
            if best_key is None or key > best_key:
                best, best_key = (trial_px, trial_conf, sol), key
        if best is not None:
            px, conf, base = best
            seen = np.isfinite(px).all(axis=2)
            base_near = near(base)
            changed.append(v)
    return px, conf, changed
