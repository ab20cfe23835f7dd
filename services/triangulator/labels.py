"""Labels that agree across three or more views: a view whose labels are permuted is corrected.

One tracker can mislabel its view (the hands swapped after a crossing it could not follow, a hand
taken for the face) while the others are right.  The per-point view rejection of
:mod:`.triangulate` would then drop that view's blob from each point at best, or, when two wrong
blobs happen to agree with one right one, combine them.  :func:`agree_labels` looks at each view in
turn before the solve: the other views alone triangulate face and hands; the view's own blobs are
reprojected against those points under every permutation of the three labels; if a permutation
other than the identity fits clearly better (the identity off by more than half ``max_px``
somewhere; over the labels it moves, the permutation within ``max_px`` each and its summed
reprojection error under ``ratio`` times the identity's), the view's labels are permuted
accordingly (counted by the caller).  With
two views there is no majority: nothing is changed.

Shapes: ``P`` = 3 labels (face, left_hand, right_hand), ``V`` views; pixels (P, V, 2), NaN = not seen.
"""
from __future__ import annotations

import itertools

import numpy as np

PERMUTATIONS = [p for p in itertools.permutations(range(3)) if p != (0, 1, 2)]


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
    changed = []
    for v in range(V):
        if seen[:, v].sum() == 0:
            continue
        others = px.copy()
        others[:, v] = np.nan
        if (np.isfinite(others).all(axis=2).sum(axis=1) < 2).all():
            continue
        pts = triangulator.solve(others, conf).points                # (3, 3)
        err = _reprojection_matrix(cameras[v], pts, px[:, v])
        own = [err[p, p] for p in range(3) if seen[p, v] and np.isfinite(err[p, p])]
        if not own or max(own) <= 0.5 * max_px:
            continue
        best, best_gain = None, None
        for perm in PERMUTATIONS:        # label p of this view is really label perm[p]
            moved = [p for p in range(3) if seen[p, v] and perm[p] != p]
            if not moved:
                continue
            e = [err[p, perm[p]] for p in moved]
            if any(not np.isfinite(x) or x > max_px for x in e):
                continue
            before = float(np.nansum([err[p, p] for p in moved]))
            if not np.sum(e) < ratio * before:
                continue
            if best_gain is None or before - np.sum(e) > best_gain:
                best, best_gain = perm, before - float(np.sum(e))
        if best is None:
            continue
        new_px, new_conf = np.full_like(px[:, v], np.nan), np.zeros_like(conf[:, v])
        for p in range(3):
            if seen[p, v]:
                new_px[best[p]], new_conf[best[p]] = px[p, v], conf[p, v]
        px[:, v], conf[:, v] = new_px, new_conf
        seen[:, v] = np.isfinite(new_px).all(axis=1)
        changed.append(v)
    return px, conf, changed
