"""Temporal filters of the triangulated points: One Euro smoothing (Casiez et al. 2012, optional)
and a motion gate (:class:`MotionGate`) that rejects impossible jumps.

One Euro:

Each point is low-passed with a cutoff that rises with its speed: ``fc = min_cutoff + beta * |v|``
(``fc`` in Hz, ``|v|`` the point's filtered speed in m/s, so ``beta`` is in Hz per m/s).  Slow points
are smoothed hard (jitter removed), fast points barely (little lag).

The lag it adds: an exponential low-pass of cutoff ``fc`` behind a point moving at a steady speed
trails it by ``tau = 1 / (2 pi fc)`` seconds (exactly, also when sampled: ``alpha = dt / (dt + tau)``
lags a ramp by ``dt (1 - alpha) / alpha = tau``), i.e. by ``|v| tau`` metres.  :func:`lag_s` gives
it; with the defaults (min_cutoff 1.0 Hz, beta 10 Hz per m/s): 159 ms at rest (where a lag shows as
nothing but less jitter), 27 ms at 0.5 m/s, 15 ms at 1 m/s (a reaching hand).  Measured on a ramp by
tests/triangulator/test_smoothing.py.

The speed is estimated from consecutive raw samples (Casiez's reference differentiates against the
previous *filtered* value, which overestimates the speed of a lagging point and makes the lag
depend on the frame rate); so the stated lag holds as given.

Time is the capture time of each sample (``stamp_ns``), so replays smooth the same as live runs.
A missing sample (NaN) or a gap longer than ``max_gap_s`` restarts that point's filter: the first
sample after it passes through unchanged.
"""
from __future__ import annotations

import math

import numpy as np


def _alpha(cutoff_hz: np.ndarray | float, dt_s: float) -> np.ndarray | float:
    tau = 1.0 / (2.0 * math.pi * np.asarray(cutoff_hz))
    return 1.0 / (1.0 + tau / dt_s)


def lag_s(speed_m_s: float, min_cutoff: float = 1.0, beta: float = 10.0) -> float:
    """Steady-state lag (s) of the filter behind a point moving at ``speed_m_s``."""
    return 1.0 / (2.0 * math.pi * (min_cutoff + beta * abs(speed_m_s)))


class OneEuroFilter:
    """One Euro filter over P points in 3D.

    Args:
        n_points: P.
        min_cutoff: cutoff at rest, Hz (> 0).
        beta: cutoff increase per m/s of speed, Hz·s/m (>= 0).
        d_cutoff: cutoff of the speed estimate, Hz (> 0).
        max_gap_s: a longer gap between samples restarts the filter.
    """

    def __init__(self, n_points: int, min_cutoff: float = 1.0, beta: float = 10.0,
                 d_cutoff: float = 1.0, max_gap_s: float = 0.5):
        if min_cutoff <= 0 or d_cutoff <= 0 or beta < 0:
            raise ValueError("One Euro filter needs min_cutoff > 0, d_cutoff > 0 and beta >= 0 "
                             f"(got {min_cutoff}, {d_cutoff}, {beta})")
        self.min_cutoff, self.beta, self.d_cutoff = float(min_cutoff), float(beta), float(d_cutoff)
        self.max_gap_s = float(max_gap_s)
        self.x = np.full((n_points, 3), np.nan)    # filtered position
        self.raw = np.full((n_points, 3), np.nan)  # previous raw sample (for the speed)
        self.dx = np.zeros((n_points, 3))          # filtered velocity, m/s
        self.t: float | None = None

    def lag_s(self, speed_m_s: float) -> float:
        """Steady-state lag (s) at this speed with this filter's settings."""
        return lag_s(speed_m_s, self.min_cutoff, self.beta)

    def reset(self) -> None:
        self.x[:] = np.nan
        self.raw[:] = np.nan
        self.dx[:] = 0.0
        self.t = None

    def __call__(self, t_s: float, points: np.ndarray) -> np.ndarray:
        """Filter one sample.

        Args:
            t_s: sample time, seconds (capture time; must increase).
            points: (P, 3) positions, metres; NaN rows = missing.
        Returns:
            (P, 3) filtered positions (NaN where the input is missing).
        """
        points = np.asarray(points, dtype=np.float64)
        present = np.isfinite(points).all(axis=1)
        dt = None if self.t is None else t_s - self.t
        if dt is None or dt <= 0 or dt > self.max_gap_s:
            restart = np.ones(len(points), dtype=bool)
            dt = dt if dt is not None and 0 < dt <= self.max_gap_s else None
        else:
            restart = ~np.isfinite(self.x).all(axis=1)
        out = np.full_like(points, np.nan)
        fresh = present & restart
        out[fresh] = points[fresh]
        self.dx[fresh] = 0.0
        go = present & ~restart
        if go.any() and dt is not None:
            dx = (points[go] - self.raw[go]) / dt
            a_d = _alpha(self.d_cutoff, dt)
            edx = self.dx[go] + a_d * (dx - self.dx[go])
            cutoff = self.min_cutoff + self.beta * np.linalg.norm(edx, axis=1)
            a = _alpha(cutoff, dt)[:, None]
            out[go] = self.x[go] + a * (points[go] - self.x[go])
            self.dx[go] = edx
        self.x = np.where(present[:, None], out, np.nan)
        self.raw = np.where(present[:, None], points, np.nan)
        self.dx[~present] = 0.0
        self.t = t_s
        return out


class MotionGate:
    """Rejects a triangulated point that jumped further than a body part can move.

    Each point is predicted at constant velocity from its last two accepted positions; a new
    position further than ``slack_m + max_accel_m_s2 * dt^2`` from the prediction is rejected
    (reported missing: it is two views agreeing on a wrong point, e.g. a wild blob shifted along
    the epipolar line, which no reprojection test can see).  After ``relock_frames`` rejections in
    a row, or a gap longer than ``max_gap_s``, the new position is taken as it is (the gate never
    locks a point out for long) and the point starts afresh: no velocity from the last accepted
    position, which may be the wrong one (a velocity from it would reject the next right ones too).
    At 30 fps the defaults allow 8.6 cm off the prediction (a hand taken for the other is 20 cm or
    more away).  Captured motion sets the acceleration: the CMU clip's hands reach 3.8 m/s and, at
    30 fps, 31 m/s² at the 99th percentile and 49 m/s² at most (its right hand is above 20 m/s², the
    earlier default, in 1 frame in 10); the studio's scripts stay below 1 m/s and 4.3 m/s².

    Args:
        n_points: P.
        max_accel_m_s2: largest plausible acceleration, m/s².
        slack_m: measurement noise allowance, metres.
        relock_frames: rejections in a row after which a position is accepted anyway.
        max_gap_s: a longer gap restarts the point.
        max_speed_m_s: a velocity above this between two accepted points is not believed (one of
            them was wrong: a hand's track that sat on the head for a frame); the next point is
            then judged as after a restart.
    """

    def __init__(self, n_points: int, max_accel_m_s2: float = 50.0, slack_m: float = 0.03,
                 relock_frames: int = 3, max_gap_s: float = 0.5, max_speed_m_s: float = 6.0):
        if max_accel_m_s2 <= 0 or slack_m < 0 or relock_frames < 1 or max_speed_m_s <= 0:
            raise ValueError("motion gate needs max_accel_m_s2 > 0, slack_m >= 0, relock_frames >= 1, "
                             "max_speed_m_s > 0")
        self.a_max, self.slack, self.relock = float(max_accel_m_s2), float(slack_m), int(relock_frames)
        self.v_max = float(max_speed_m_s)
        self.max_gap_s = float(max_gap_s)
        self.p = np.full((n_points, 3), np.nan)     # last accepted position
        self.v = np.full((n_points, 3), np.nan)     # velocity between the last two accepted
        self.t = np.full(n_points, np.nan)          # time of the last accepted position
        self.strikes = np.zeros(n_points, dtype=int)
        self.rejected = 0

    def _near(self, t_s: float, points: np.ndarray):
        """``(dt, fresh, near)``: (P,) seconds since each point was last accepted, and (P,) bool
        which points have no prediction to judge them by (never seen, or after a gap) and which lie
        within reach of their prediction."""
        dt = t_s - self.t
        fresh = ~np.isfinite(self.p).all(axis=1) | ~(dt > 0) | (dt > self.max_gap_s)
        v = np.where(np.isfinite(self.v), self.v, 0.0)
        pred = self.p + v * np.where(np.isfinite(dt), dt, 0.0)[:, None]
        with np.errstate(invalid="ignore"):
            off = np.linalg.norm(points - pred, axis=1)
            near = off <= self.slack + self.a_max * dt ** 2 * np.where(np.isfinite(self.v).all(axis=1), 1, 4)
        return dt, fresh, near

    def continues(self, t_s: float, points: np.ndarray) -> np.ndarray:
        """(P,) bool: which of the (P, 3) points lie within reach of their part's motion so far
        (False where missing or with nothing to judge by); the state is not changed."""
        points = np.asarray(points, dtype=np.float64)
        _, fresh, near = self._near(t_s, points)
        return np.isfinite(points).all(axis=1) & ~fresh & near

    def __call__(self, t_s: float, points: np.ndarray) -> np.ndarray:
        """(P,) bool: which of the (P, 3) points (NaN = missing) pass; updates the state."""
        points = np.asarray(points, dtype=np.float64)
        present = np.isfinite(points).all(axis=1)
        dt, fresh, near = self._near(t_s, points)
        accept = present & (fresh | near | (self.strikes + 1 >= self.relock))
        reject = present & ~accept
        restart = fresh | (accept & ~near)     # relocked: the last accepted point may be the wrong one
        self.strikes = np.where(reject, self.strikes + 1, np.where(accept, 0, self.strikes))
        self.rejected += int(reject.sum())
        with np.errstate(invalid="ignore"):
            new_v = np.where((accept & ~restart)[:, None], (points - self.p) / dt[:, None], np.nan)
            new_v[np.linalg.norm(new_v, axis=1) > self.v_max] = np.nan   # from a wrong point: unknown
        self.v = np.where(accept[:, None], new_v, self.v)
        self.p = np.where(accept[:, None], points, self.p)
        self.t = np.where(accept, t_s, self.t)
        return accept
