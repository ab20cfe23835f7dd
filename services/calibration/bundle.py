"""Joint refinement of every camera's intrinsics, the rig's extrinsics and the board poses.

The per-camera intrinsics and the pairwise stereo poses are a good start but each is fitted to part
of the data: a principal point that is half a pixel off turns straight into a relative rotation
that is 0.05° off.  This bundle adjustment fits all of them at once to every detected corner of
every view (``scipy.optimize.least_squares``, sparse finite-difference Jacobian, soft-L1 loss with
a 1 px scale so a stray corner cannot drag the rig).

Parameters: per camera ``fx fy cx cy k1 k2 p1 p2 [k3]``; per camera but the reference, its pose
relative to the reference (Rodrigues vector, translation); per moment, the board's pose in the
reference camera's frame.
"""
from __future__ import annotations

import logging

import cv2
import numpy as np
from scipy.optimize import least_squares
from scipy.sparse import lil_matrix

log = logging.getLogger(__name__)


def _compose(R_a, t_a, R_b, t_b):
    """(R_a, t_a) after (R_b, t_b): x -> R_a (R_b x + t_b) + t_a."""
    return R_a @ R_b, R_a @ t_b + t_a


def _rodrigues(r: np.ndarray) -> np.ndarray:
    """(N, 3) rotation vectors -> (N, 3, 3) matrices."""
    theta = np.linalg.norm(r, axis=1)
    k = r / np.where(theta > 1e-12, theta, 1.0)[:, None]
    Kx = np.zeros((len(r), 3, 3))
    Kx[:, 0, 1], Kx[:, 0, 2], Kx[:, 1, 2] = -k[:, 2], k[:, 1], -k[:, 0]
    Kx -= Kx.transpose(0, 2, 1)
    s, c = np.sin(theta)[:, None, None], np.cos(theta)[:, None, None]
    return np.eye(3) + s * Kx + (1 - c) * (Kx @ Kx)


def refine(cals: dict, poses: dict, names: list[str], fix_k3: bool = True,
           max_nfev: int = 200) -> tuple[dict, dict, dict[str, float]]:
    """Refine intrinsics (in ``cals``: name -> Intrinsics), poses (name -> (R, t) relative to the
    reference ``names[0]``) jointly; returns updated intrinsics, poses and per-camera RMS px."""
    n_int = 8 if fix_k3 else 9
    ref = names[0]
    moments = sorted({k for n in names for k in cals[n].poses})
    # initial board pose of each moment in the reference frame, from the first camera that saw it
    board = {}
    for m in moments:
        for n in names:
            if m in cals[n].poses:
                Rc, tc = poses[n]
                Rb, tb = cals[n].poses[m]
                board[m] = _compose(Rc.T, -Rc.T @ tc, Rb, tb)
                break
    obs = [(n, m) for n in names for m in sorted(cals[n].poses)]
    cam_i = {n: i for i, n in enumerate(names)}
    mom_i = {m: i for i, m in enumerate(moments)}
    off_ext = n_int * len(names)
    off_brd = off_ext + 6 * (len(names) - 1)

    x0 = []
    for n in names:
        K, d = cals[n].K, cals[n].dist
        x0 += [K[0, 0], K[1, 1], K[0, 2], K[1, 2], d[0], d[1], d[2], d[3]] + ([] if fix_k3 else [d[4]])
    for n in names[1:]:
        x0 += list(cv2.Rodrigues(poses[n][0])[0].ravel()) + list(poses[n][1])
    for m in moments:
        x0 += list(cv2.Rodrigues(board[m][0])[0].ravel()) + list(board[m][1])
    x0 = np.asarray(x0, dtype=np.float64)

    def unpack_cam(x, n):
        i = cam_i[n] * n_int
        fx, fy, cx, cy = x[i:i + 4]
        K = np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]])
        dist = np.zeros(5)
        dist[:4] = x[i + 4:i + 8]
        if not fix_k3:
            dist[4] = x[i + 8]
        if n == ref:
            return K, dist, np.eye(3), np.zeros(3)
        j = off_ext + 6 * (cam_i[n] - 1)
        return K, dist, cv2.Rodrigues(x[j:j + 3])[0], x[j + 3:j + 6]

    # every corner of every view, flattened: its camera, moment, board point and pixel
    rc = np.concatenate([np.full(len(cals[n].detections[m]), cam_i[n]) for n, m in obs])
    rm = np.concatenate([np.full(len(cals[n].detections[m]), mom_i[m]) for n, m in obs])
    X = np.concatenate([cals[n].detections[m].object for n, m in obs])
    uv = np.concatenate([cals[n].detections[m].image for n, m in obs])
    n_cam = len(names)

    def residuals(x):
        intr = x[:off_ext].reshape(n_cam, n_int)
        ext = np.concatenate([np.zeros((1, 6)), x[off_ext:off_brd].reshape(-1, 6)])
        brd = x[off_brd:].reshape(-1, 6)
        Rm, Rc = _rodrigues(brd[:, :3]), _rodrigues(ext[:, :3])
        p = np.einsum("nij,nj->ni", Rm[rm], X) + brd[rm, 3:]
        p = np.einsum("nij,nj->ni", Rc[rc], p) + ext[rc, 3:]
        q = intr[rc]
        xn, yn = p[:, 0] / p[:, 2], p[:, 1] / p[:, 2]
        r2 = xn * xn + yn * yn
        k3 = 0.0 if fix_k3 else q[:, 8]
        radial = 1 + r2 * (q[:, 4] + r2 * (q[:, 5] + r2 * k3))
        xd = xn * radial + 2 * q[:, 6] * xn * yn + q[:, 7] * (r2 + 2 * xn * xn)
        yd = yn * radial + q[:, 6] * (r2 + 2 * yn * yn) + 2 * q[:, 7] * xn * yn
        return np.stack([q[:, 0] * xd + q[:, 2] - uv[:, 0], q[:, 1] * yd + q[:, 3] - uv[:, 1]], axis=1).ravel()

    sizes = [2 * len(cals[n].detections[m]) for n, m in obs]
    sparsity = lil_matrix((sum(sizes), len(x0)), dtype=np.int8)
    row = 0
    for (n, m), size in zip(obs, sizes):
        rows = slice(row, row + size)
        i = cam_i[n] * n_int
        sparsity[rows, i:i + n_int] = 1
        if n != ref:
            j = off_ext + 6 * (cam_i[n] - 1)
            sparsity[rows, j:j + 6] = 1
        j = off_brd + 6 * mom_i[m]
        sparsity[rows, j:j + 6] = 1
        row += size
    r0 = residuals(x0)
    sol = least_squares(residuals, x0, jac_sparsity=sparsity, loss="soft_l1", f_scale=1.0,
                        x_scale="jac", max_nfev=max_nfev, method="trf")
    r1 = sol.fun
    log.info("bundle adjustment: %d views, %d corners, RMS %.3f -> %.3f px (%d evaluations)",
             len(obs), len(r1) // 2, np.sqrt(np.mean(r0 ** 2) * 2), np.sqrt(np.mean(r1 ** 2) * 2), sol.nfev)
    new_cals, new_poses, rms = {}, {}, {}
    row = 0
    per_cam = {n: [] for n in names}
    for (n, m), size in zip(obs, sizes):
        per_cam[n].append(r1[row:row + size])
        row += size
    for n in names:
        K, dist, Rc, tc = unpack_cam(sol.x, n)
        c = cals[n]
        board_poses = {}
        for m in c.poses:
            j = off_brd + 6 * mom_i[m]
            board_poses[m] = _compose(Rc, tc, cv2.Rodrigues(sol.x[j:j + 3])[0], sol.x[j + 3:j + 6])
        res = np.concatenate(per_cam[n]).reshape(-1, 2)
        rms[n] = float(np.sqrt(np.mean(np.sum(res ** 2, axis=1))))
        view_rms = {}
        for m, r in zip(sorted(c.poses), per_cam[n]):
            view_rms[m] = float(np.sqrt(np.mean(np.sum(r.reshape(-1, 2) ** 2, axis=1))))
        new_cals[n] = type(c)(c.name, c.image_size, K, dist, rms[n], board_poses, view_rms, c.detections)
        new_poses[n] = (Rc, tc)
    return new_cals, new_poses, rms
