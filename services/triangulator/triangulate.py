"""N-view triangulation of 2D observations (paper §2.1, docs/design.md §1.2): batched, with view rejection.

Every observation is a pixel in one camera's (distorted) image.  It is undistorted into a ray through
that camera's centre; each 3D point is the least-squares point closest to its rays (for a point with
rays ``c_v + s d_v``: ``sum_v w_v (I - d_v d_v^T) p = sum_v w_v (I - d_v d_v^T) c_v``), solved for
all points of a batch in one numpy call.  Optionally (``refine``) the weights ``w_v = (f_v / z_v)^2``
(``z_v`` the point's depth in view v) are refined once so the solution minimises (to first order)
the squared reprojection error in pixels instead of the squared distance to the rays.

Residuals are in pixels of the *undistorted* (ideal pinhole) image of each camera: the distance
between ``K [x/z, y/z, 1]`` of the point and the undistorted observation.  For the small lens
distortion of the studio rigs this differs from the error in the raw image by well under 1 %.

A view whose residual exceeds ``max_reprojection_px`` (or that sees the point behind itself) is
rejected.  With three views or more, the point first restarts from the largest set of views that
agree with a point made from a pair of them (every pair is tried; ties go to the candidate nearest
where the point was last seen, if the caller says, else to the smaller residual).
Then, while a used view is still over the threshold, the one whose removal leaves the smallest worst
residual is dropped (leave-one-out, so one wild view cannot make an honest one look worst) and the
point is solved again, while at least ``min_views`` views remain.  A point that is still
inconsistent with only two views
left, or that fewer than two views saw, is missing (NaN): never guessed.

A point made from three views or more is then polished (``robust_px``, per point): twice, each
view's weight is scaled by ``min(1, robust_px / residual)`` (Huber's weights, residual in pixels) and
the point solved again.  A view within the threshold can still be off by a few pixels (a hand partly
hidden behind its sleeve in one view: that view's centroid is the visible part's, 4-5 px from the
hand's, while the other two agree within half a pixel); plain least squares splits that error over
all the views, the polish leaves it with the view it came from.  Two views cannot tell which of them
is off, so a two-view point is never polished.

Shapes: ``M`` points, ``V`` cameras (in the order the Triangulator was built with).  NaN = not seen.
"""
from __future__ import annotations

import dataclasses
import logging
from typing import Sequence

import cv2
import numpy as np

from kagami.runtime.cameras import Camera

log = logging.getLogger(__name__)


@dataclasses.dataclass
class Triangulation:
    """The result of :meth:`Triangulator.solve` for M points over V views.

    Attributes:
        points: (M, 3) world points, metres; NaN where missing.
        residual_px: (M,) RMS reprojection error over the used views, pixels; NaN where missing.
        view_residual_px: (M, V) reprojection error of each view at the final point (also for the
            rejected views, so a caller can see how wrong they were); NaN where not seen or missing.
        used: (M, V) bool, the views the point was made from (all False where missing).
        rejected: (M, V) bool, views that saw the point but were rejected as disagreeing.
        confidence: (M,) 0..1; 0 where missing.
    """

    points: np.ndarray
    residual_px: np.ndarray
    view_residual_px: np.ndarray
    used: np.ndarray
    rejected: np.ndarray
    confidence: np.ndarray

    @property
    def present(self) -> np.ndarray:
        """(M,) bool: the point was triangulated."""
        return np.isfinite(self.points).all(axis=1)


def closest_point(origins: np.ndarray, dirs: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Least-squares point closest to rays, batched.

    Args:
        origins: (V, 3) ray origins (one per view, e.g. the camera centres), metres.
        dirs: (M, V, 3) unit ray directions (finite everywhere; rays of weight 0 are ignored).
        weights: (M, V) non-negative weights; 0 = ray not used.
    Returns:
        (M, 3) points; NaN where fewer than two rays have weight or the rays are (nearly) parallel.
    """
    wd = weights[..., None] * dirs                                  # (M, V, 3)
    wsum = weights.sum(axis=1)                                      # (M,)
    A = _EYE * (wsum * (1 + 1e-12))[:, None, None] - np.matmul(wd.transpose(0, 2, 1), dirs)
    dc = np.einsum("mvi,vi->mv", dirs, origins)                     # (M, V)
    b = weights @ origins - np.einsum("mvi,mv->mi", wd, dc)
    enough = (weights > 0).sum(axis=1) >= 2
    A[~enough] = _EYE
    out = np.linalg.solve(A, b[..., None])[..., 0]
    # parallel rays: the normal matrix is rank 2 -> the regularised solve runs far off
    cond_ok = np.linalg.det(A) > 1e-9 * np.maximum(wsum, 1e-300) ** 3
    out[~(enough & cond_ok)] = np.nan
    return out


_EYE = np.eye(3)


class Triangulator:
    """Triangulates observations from a fixed list of calibrated cameras.

    Args:
        cameras: the V cameras, in the column order of every pixel array given to :meth:`solve`.
        max_reprojection_px: a view whose residual exceeds this is rejected (pixels).
        min_views: fewest agreeing views a point needs (>= 2).
        refine: re-weight the rays once by (f / depth)^2 (pixel-error least squares); off by
            default: on the studio rigs it changes the 3D error by < 1 % and costs a third more.
    """

    def __init__(self, cameras: Sequence[Camera], max_reprojection_px: float = 3.0,
                 min_views: int = 2, refine: bool = False):
        if min_views < 2:
            raise ValueError("min_views must be at least 2: one ray does not fix a point")
        self.cameras = list(cameras)
        self.names = [c.name for c in self.cameras]
        self.max_reprojection_px = float(max_reprojection_px)
        self.min_views = int(min_views)
        self.refine = bool(refine)
        self.R = np.stack([c.R for c in self.cameras])            # (V, 3, 3)
        self.t = np.stack([c.t for c in self.cameras])            # (V, 3)
        self.centers = np.stack([c.center for c in self.cameras])  # (V, 3)
        self.focal = np.stack([[c.K[0, 0], c.K[1, 1]] for c in self.cameras])  # (V, 2)
        self._f2 = self.focal.mean(axis=1) ** 2                   # (V,) for the pixel weights

    @property
    def n_views(self) -> int:
        return len(self.cameras)

    # --- pieces ------------------------------------------------------------------------------
    def normalise(self, pixels: np.ndarray) -> np.ndarray:
        """(M, V, 2) distorted pixels -> (M, V, 2) undistorted normalised coordinates, NaN kept."""
        out = np.empty_like(pixels)
        for v, cam in enumerate(self.cameras):
            out[:, v] = cv2.undistortPoints(pixels[:, v, None], cam.K, cam.dist)[:, 0]
        return out

    def directions(self, norm: np.ndarray) -> np.ndarray:
        """(M, V, 2) normalised coordinates (finite) -> (M, V, 3) unit world ray directions."""
        d_cam = np.concatenate([norm, np.ones(norm.shape[:-1] + (1,))], axis=-1)
        d = np.einsum("vji,mvj->mvi", self.R, d_cam)  # R^T d_cam per view
        return d / np.linalg.norm(d, axis=-1, keepdims=True)

    def camera_coords(self, points: np.ndarray) -> np.ndarray:
        """(..., 3) world points -> (..., V, 3) coordinates in each camera's frame."""
        return np.einsum("vij,...j->...vi", self.R, points) + self.t

    def reprojection(self, points: np.ndarray, norm: np.ndarray) -> np.ndarray:
        """Pixel residual of each point in each view.

        Args:
            points: (M, 3) or (M, K, 3) world points (K candidates per observation row), finite.
            norm: (M, V, 2) undistorted normalised observations (NaN = unseen).
        Returns:
            (M, V) or (M, K, V) residuals in pixels: inf where the point is behind the camera,
            NaN where the view did not see it.
        """
        xc = self.camera_coords(points)
        depth = xc[..., 2]
        front = depth > 1e-6
        proj = xc[..., :2] / np.where(front, depth, 1.0)[..., None]
        if points.ndim == 3:
            norm = norm[:, None]
        err = np.sqrt((((proj - norm) * self.focal) ** 2).sum(axis=-1))
        return np.where(front | np.isnan(err), err, np.inf)

    def _solve_used(self, dirs: np.ndarray, used: np.ndarray,
                    conf: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Points from the used rays (weighted by ``conf`` when given), then (refine) re-weighted by
        (f / depth)^2; and the weights."""
        w = used.astype(np.float64) if conf is None else used * conf
        points = closest_point(self.centers, dirs, w)
        if self.refine:
            depth = self.camera_coords(np.where(np.isfinite(points), points, 0.0))[..., 2]
            w = np.where(used & (depth > 1e-6), self._f2 / np.maximum(depth, 1e-6) ** 2, 0.0) \
                * (1.0 if conf is None else conf)
            refined = closest_point(self.centers, dirs, w)
            points = np.where(np.isfinite(refined), refined, points)
        return points, w

    def _leave_one_out(self, dirs: np.ndarray, norm: np.ndarray, used: np.ndarray,
                       w: np.ndarray, conf: np.ndarray | None = None) -> np.ndarray:
        """(M,) index of the used view whose removal leaves the smallest worst residual; where
        several removals each leave the others agreeing (within the threshold), the least confident
        of those views (``conf`` (M, V)): which of them is off, the residuals of the views left
        cannot tell (two rays meet along their epipolar lines however far off one is), and a
        blob the tracker is unsure of (a cut or re-acquired face, 0.35) is the one to doubt."""
        m, v = used.shape
        drop = np.broadcast_to(np.eye(v, dtype=bool), (m, v, v))          # (M, drop, view)
        w_loo = np.where(drop, 0.0, w[:, None, :]).reshape(m * v, v)
        dirs_loo = np.broadcast_to(dirs[:, None], (m, v, v, 3)).reshape(m * v, v, 3)
        cand = closest_point(self.centers, dirs_loo, w_loo).reshape(m, v, 3)
        ok = np.isfinite(cand).all(axis=2)
        res = self.reprojection(np.where(ok[..., None], cand, 0.0), norm)  # (M, drop, view)
        keep = used[:, None, :] & ~drop
        worst = np.where(keep, np.where(np.isnan(res), np.inf, res), -np.inf).max(axis=2)
        worst = np.where(used & ok, worst, np.inf)
        best = np.argmin(worst, axis=1)
        if conf is None:
            return best
        fine = worst <= self.max_reprojection_px                          # (M, drop)
        doubt = np.argmin(np.where(fine, np.round(conf, 2) * 1e3 + worst, np.inf), axis=1)
        return np.where(fine.sum(axis=1) >= 2, doubt, best)

    def _consensus(self, dirs: np.ndarray, norm: np.ndarray, used: np.ndarray,
                   prior: np.ndarray | None = None, conf: np.ndarray | None = None) -> np.ndarray:
        """(M, V) the largest set of views agreeing (within the threshold) with a point made from a
        pair of them.  Every pair is tried (V = 4: six).  Ties (two views against two) go to the
        set of the larger summed confidence ``conf`` (M, V) (a blob found along another camera's
        ray, 0.45, against two clean ones), then to the candidate nearest the ``prior`` (M, 3) where
        it is finite, else to the smaller summed residual — which is a weak judge: a pair's
        residual hides noise along its epipolar lines."""
        m, v = used.shape
        pairs = [(i, j) for i in range(v) for j in range(i + 1, v)]
        w = np.zeros((m, len(pairs), v))
        for k, (i, j) in enumerate(pairs):
            w[:, k, i], w[:, k, j] = used[:, i], used[:, j]
        dirs_k = np.repeat(dirs, len(pairs), axis=0)
        cand = closest_point(self.centers, dirs_k, w.reshape(-1, v)).reshape(m, len(pairs), 3)
        for _ in range(2):  # the pair's point, then the point of all the views it agrees with
            ok = np.isfinite(cand).all(axis=2)
            res = self.reprojection(np.where(ok[..., None], cand, 0.0), norm)   # (M, pairs, V)
            inlier = used[:, None, :] & (res <= self.max_reprojection_px) & ok[..., None]
            refit = closest_point(self.centers, dirs_k, inlier.reshape(-1, v).astype(np.float64))
            cand = np.where(np.isfinite(refit), refit, cand.reshape(-1, 3)).reshape(m, len(pairs), 3)
        n_in = inlier.sum(axis=2)
        spread = np.where(inlier, res, 0.0).sum(axis=2)
        tie = spread
        if prior is not None:
            dist = np.linalg.norm(cand - prior[:, None, :], axis=2)               # metres
            has = np.isfinite(prior).all(axis=1)[:, None] & ok
            tie = np.where(has, 1e3 * dist, spread)
        trust = 0.0 if conf is None else np.where(inlier, conf[:, None, :], 0.0).sum(axis=2)   # (M, pairs)
        score = np.where(n_in >= 2, n_in * 1e8 + np.round(trust, 2) * 1e5 - tie, -np.inf)
        best = np.argmax(score, axis=1)
        chosen = inlier[np.arange(m), best]
        return np.where(np.isfinite(score[np.arange(m), best])[:, None], chosen, used)

    # --- the whole solve -------------------------------------------------------------------------
    def solve(self, pixels: np.ndarray, confidence: np.ndarray | None = None,
              reject: bool = True, prior: np.ndarray | None = None,
              robust_px: np.ndarray | None = None) -> Triangulation:
        """Triangulate M points seen (or not: NaN) by the V cameras.

        Args:
            pixels: (M, V, 2) distorted pixel observations; NaN rows = not seen by that view.
            confidence: (M, V) 0..1 confidence of each observation (e.g. the blob's); default 1.
                It weights the rays (a template-placed hand counts less than a clean blob) and
                scales the points' confidence.
            reject: run the rejection loop (False: use every view that saw the point).
            prior: (M, 3) where each point was last seen (NaN: unknown), to break ties between
                equally large sets of agreeing views (three views or more only).
            robust_px: (M,) pixels, the residual above which a view of a point made from three
                views or more counts less (see the module docstring); None or 0: not polished.
        Returns:
            a :class:`Triangulation`.
        """
        pixels = np.asarray(pixels, dtype=np.float64)
        if pixels.ndim != 3 or pixels.shape[1:] != (self.n_views, 2):
            raise ValueError(f"pixels must have shape (M, {self.n_views}, 2), got {pixels.shape}")
        norm = self.normalise(pixels)
        seen = ~np.isnan(norm).any(axis=-1)
        dirs = self.directions(np.where(seen[..., None], norm, 0.0))
        used = seen.copy()
        thr = self.max_reprojection_px
        cw = None
        if confidence is not None:
            cw = np.clip(np.nan_to_num(np.asarray(confidence, dtype=np.float64)), 0.05, 1.0)
        points, w = self._solve_used(dirs, used, cw)
        finite = np.isfinite(points).all(axis=1)
        res = self.reprojection(np.where(finite[:, None], points, 0.0), norm)
        if reject and self.n_views >= 3:
            worst = np.where(used, np.where(np.isnan(res), np.inf, res), -np.inf).max(axis=1)
            rows = np.flatnonzero((worst > thr) & (used.sum(axis=1) >= 3))
            if len(rows):  # several views, some disagree: start from the largest agreeing set
                used[rows] = self._consensus(dirs[rows], norm[rows], used[rows],
                                             None if prior is None else np.asarray(prior, float)[rows],
                                             None if cw is None else cw[rows])
                p_sub, w[rows] = self._solve_used(dirs[rows], used[rows], None if cw is None else cw[rows])
                points[rows] = p_sub
                ok = np.isfinite(p_sub).all(axis=1)
                res[rows] = self.reprojection(np.where(ok[:, None], p_sub, 0.0), norm[rows])
        for _ in range(self.n_views if reject else 0):
            worst = np.where(used, np.where(np.isnan(res), np.inf, res), -np.inf).max(axis=1)
            n_used = used.sum(axis=1)
            bad = (worst > thr) & (n_used >= 2)
            if not bad.any():
                break
            can_drop = bad & (n_used > self.min_views)
            used[bad & ~can_drop] = False  # the last two views disagree: neither is believed
            rows = np.flatnonzero(can_drop)
            if len(rows):
                pick = self._leave_one_out(dirs[rows], norm[rows], used[rows], w[rows],
                                           None if cw is None else cw[rows])
                used[rows, pick] = False
            sub = np.flatnonzero(bad)
            p_sub, w[sub] = self._solve_used(dirs[sub], used[sub], None if cw is None else cw[sub])
            points[sub] = p_sub
            ok = np.isfinite(p_sub).all(axis=1)
            res[sub] = self.reprojection(np.where(ok[:, None], p_sub, 0.0), norm[sub])
        if robust_px is not None:
            self._polish(points, res, dirs, norm, used, cw, np.asarray(robust_px, np.float64))
        return self._result(points, res, seen, used, confidence)

    def _polish(self, points, res, dirs, norm, used, conf, scale_px, rounds: int = 2) -> None:
        """Huber re-weighting of the points made from three views or more (``points`` (M, 3) and
        ``res`` (M, V) updated in place); ``scale_px`` (M,), 0 where a point is not polished.  A
        point whose views are all within its scale keeps its weights, so it is left as it is."""
        over = (np.where(used, np.nan_to_num(res, nan=0.0), 0.0) > scale_px[:, None]).any(axis=1)
        rows = np.flatnonzero((used.sum(axis=1) >= 3) & np.isfinite(points).all(axis=1) & (scale_px > 0) & over)
        if not len(rows):
            return
        base = used[rows] * (1.0 if conf is None else conf[rows])           # (R, V)
        k = scale_px[rows, None]
        p, r = points[rows], res[rows]
        for _ in range(rounds):
            w = base * np.minimum(1.0, k / np.maximum(np.nan_to_num(r, nan=0.0), 1e-9))
            new = closest_point(self.centers, dirs[rows], w)
            p = np.where(np.isfinite(new).all(axis=1)[:, None], new, p)
            r = self.reprojection(p, norm[rows])
        points[rows], res[rows] = p, r

    def _result(self, points, res, seen, used, confidence) -> Triangulation:
        n_used = used.sum(axis=1)
        present = (n_used >= self.min_views) & ~np.isnan(points).any(axis=1)
        used &= present[:, None]
        points[~present] = np.nan
        res = np.where(present[:, None] & seen, res, np.nan)
        n = np.maximum(n_used, 1)
        sq = np.where(used, res, 0.0)
        rms = np.sqrt((sq * sq).sum(axis=1) / n)
        if confidence is None:
            mean_conf = 1.0
        else:
            conf_in = np.clip(np.nan_to_num(np.asarray(confidence, dtype=np.float64)), 0.0, 1.0)
            mean_conf = (conf_in * used).sum(axis=1) / n
        sigma = self.max_reprojection_px / 2.0
        conf = mean_conf * np.exp(-0.5 * (rms / sigma) ** 2) * (1 - 0.25 ** (n_used - 1.0))
        conf = np.where(present, np.minimum(conf, 1.0), 0.0)
        rms[~present] = np.nan
        rejected = seen & ~used & (seen.sum(axis=1) >= 2)[:, None]
        return Triangulation(points=points, residual_px=rms, view_residual_px=res, used=used,
                             rejected=rejected, confidence=conf)
