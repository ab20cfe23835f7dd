"""Camera calibration from board detections: intrinsics, extrinsics, the world frame (pure core).

Input: per camera, the board detections of its images keyed by *moment* (views of the same moment
in different cameras share a key: the file stem or the video frame index).

1. Intrinsics per camera: ``cv2.calibrateCamera`` over its views (k1 k2 p1 p2, k3 fixed at 0 unless
   asked for); views it fits badly (a far, small board caught on the wrong branch of the planar
   pose ambiguity) are left out and the fit repeated; then every view's board pose is solved again
   with the final intrinsics, trying both planar branches (IPPE), and views that still do not fit
   are ignored.
2. Extrinsics: the reference camera (the first, in natural order) is fixed; every other camera's
   pose relative to one already placed comes from the views both saw: the board poses give one
   relative pose per shared view; their robust mean (views more than 3× the median angle away
   dropped) checks ``cv2.stereoCalibrate`` (intrinsics fixed, over the corners both saw; OpenCV 5
   takes no initial guess), whose answer is kept unless it strays from that mean.
   Cameras are placed breadth-first through the pairs sharing the most views.
3. Bundle adjustment of all intrinsics, extrinsics and board poses together
   (:mod:`kagami.calibration.bundle`).
4. World frame: the board lying flat on the table, seen by one camera or more at one moment (its
   pose fitted to all those views at once): its plane is z = ``world_origin[2]``, +Z up (out of the
   table: the board frame turned 180° about its x), the board's origin corner at ``world_origin``.
   Without one, the reference camera's first view of the board is used (then Z is only "up" if
   that board lay flat).

Every problem raises :class:`CalibrationError` saying what was wrong and what to do.
"""
from __future__ import annotations

import dataclasses
import logging
import re
from pathlib import Path
from typing import Mapping, Sequence

import cv2
import numpy as np
import yaml
from scipy.optimize import least_squares

from kagami.runtime.cameras import Camera, CameraRig
from kagami.runtime.errors import CalibrationError

from .board import Detection
from .bundle import refine

log = logging.getLogger(__name__)

MIN_VIEWS = 5          # intrinsics from fewer board views are not trustworthy
MIN_SHARED = 3         # views two cameras must share for a trustworthy relative pose
FLIP = np.diag([1.0, -1.0, -1.0])  # board frame (z into the table) -> world frame (Z up)


def _natural_key(name: str):
    """``cam2`` before ``cam10``."""
    return [int(p) if p.isdigit() else p for p in re.split(r"(\d+)", name)]


@dataclasses.dataclass
class Intrinsics:
    """One camera's calibration: K (3, 3), dist (5,), rms_px over all corners, per-view board poses
    (board -> camera, R (3, 3), t (3,)), per-view RMS, and the detections used."""

    name: str
    image_size: tuple[int, int]
    K: np.ndarray
    dist: np.ndarray
    rms_px: float
    poses: dict[str, tuple[np.ndarray, np.ndarray]]
    view_rms: dict[str, float]
    detections: dict[str, Detection]


@dataclasses.dataclass
class RigCalibration:
    """The result: the rig (world frame), each camera's intrinsics, each pair's stereo RMS."""

    rig: CameraRig
    intrinsics: dict[str, Intrinsics]
    pair_rms: dict[tuple[str, str], float]
    world_from: str


def calibrate_intrinsics(name: str, detections: Mapping[str, Detection], image_size: tuple[int, int],
                         min_views: int = MIN_VIEWS, fix_k3: bool = True) -> Intrinsics:
    """Intrinsics of one camera from its board views (see the module docstring)."""
    views = {k: d for k, d in detections.items() if d is not None}
    if not views:
        raise CalibrationError(f"{name}: the board was not found in any image; check --board (kind, "
                               "size, dictionary) against the printed board and that it is in view")
    if len(views) < min_views:
        raise CalibrationError(f"{name}: the board was found in only {len(views)} image(s); intrinsics need "
                               f"at least {min_views} views of the board at different angles and places")
    keys = sorted(views)
    flags = cv2.CALIB_FIX_K3 if fix_k3 else 0
    used = list(keys)
    for _ in range(3):  # drop views the fit explains badly (a wrong planar-pose branch), refit
        rms, K, dist, view_rms = _calibrate(name, [views[k] for k in used], image_size, flags)
        limit = max(3.0 * float(np.median(view_rms)), 1.0)
        keep = [k for k, r in zip(used, view_rms) if r <= limit]
        if len(keep) == len(used) or len(keep) < min_views:
            break
        log.info("%s: %d view(s) fit badly (> %.2f px) and are left out of the intrinsics: %s", name,
                 len(used) - len(keep), limit, ", ".join(k for k in used if k not in keep))
        used = keep
    # every view's board pose with the final intrinsics (also the ones left out above)
    poses, view_rms = {}, {}
    for k in keys:
        pose = board_pose(views[k], K, dist)
        if pose is None or pose[2] > max(3.0 * rms, 1.0):
            log.warning("%s: view %s does not fit the calibration (%s); ignored", name, k,
                        "no pose" if pose is None else f"{pose[2]:.2f} px")
            continue
        poses[k], view_rms[k] = (pose[0], pose[1]), pose[2]
    log.info("%s: intrinsics from %d views: RMS %.3f px, f = %.1f px", name, len(used), rms, K[0, 0])
    return Intrinsics(name, tuple(image_size), K, dist, float(rms), poses, view_rms,
                      {k: views[k] for k in poses})


def _calibrate(name, dets, image_size, flags):
    obj = [d.object.astype(np.float32) for d in dets]
    img = [d.image.astype(np.float32).reshape(-1, 1, 2) for d in dets]
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
    try:
        rms, K, dist, rvecs, tvecs = cv2.calibrateCamera(obj, img, tuple(image_size), None, None,
                                                         flags=flags, criteria=crit)
    except cv2.error as exc:
        raise CalibrationError(f"{name}: OpenCV could not calibrate from {len(dets)} views ({exc}); "
                               "give more views with the board tilted in different directions") from exc
    view_rms = []
    for o, i, r, t in zip(obj, img, rvecs, tvecs):
        proj, _ = cv2.projectPoints(o, r, t, K, dist)
        view_rms.append(float(np.sqrt(np.mean(np.sum((proj - i).reshape(-1, 2) ** 2, axis=1)))))
    return float(rms), K, dist.reshape(-1)[:5], view_rms


def board_pose(det: Detection, K: np.ndarray, dist: np.ndarray):
    """The board's pose in one view: (R board -> camera, t, RMS px), trying both planar branches."""
    best = None
    try:
        n, rvecs, tvecs, _ = cv2.solvePnPGeneric(det.object, det.image, K, dist, flags=cv2.SOLVEPNP_IPPE)
    except cv2.error:
        return None
    for rvec, tvec in zip(rvecs, tvecs):
        rvec, tvec = cv2.solvePnPRefineLM(det.object, det.image, K, dist, rvec.copy(), tvec.copy())
        proj, _ = cv2.projectPoints(det.object, rvec, tvec, K, dist)
        err = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - det.image) ** 2, axis=1))))
        if tvec[2, 0] > 0 and (best is None or err < best[2]):
            best = (cv2.Rodrigues(rvec)[0], tvec.reshape(3), err)
    return best


def _mean_rotation(rotations: Sequence[np.ndarray]) -> np.ndarray:
    U, _, Vt = np.linalg.svd(np.sum(rotations, axis=0))
    return U @ np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))]) @ Vt


def _angle_deg(Ra: np.ndarray, Rb: np.ndarray) -> float:
    c = (np.trace(Ra.T @ Rb) - 1) / 2
    return float(np.degrees(np.arccos(np.clip(c, -1, 1))))


def relative_pose(a: Intrinsics, b: Intrinsics) -> tuple[np.ndarray, np.ndarray, float, int]:
    """Pose of camera b relative to camera a (``x_b = R x_a + t``) from their shared views.

    Returns:
        R (3, 3), t (3,), the stereo RMS in pixels, and the number of shared views used.
    """
    shared = sorted(set(a.poses) & set(b.poses))
    if not shared:
        raise CalibrationError(f"cameras {a.name} and {b.name} saw the board at no common moment; "
                               "extrinsics need views both took at once (same file stem / frame index)")
    rel = []
    for k in shared:
        Ra, ta = a.poses[k]
        Rb, tb = b.poses[k]
        R = Rb @ Ra.T
        rel.append((R, tb - R @ ta))
    R0 = _mean_rotation([r for r, _ in rel])
    ang = np.array([_angle_deg(R0, r) for r, _ in rel])
    keep = ang <= max(3 * np.median(ang), 0.5)
    R0 = _mean_rotation([r for (r, _), k in zip(rel, keep) if k])
    t0 = np.median([t for (_, t), k in zip(rel, keep) if k], axis=0)
    obj, ia, ib = [], [], []  # stereoCalibrate (OpenCV 5) takes no extrinsic guess: R0, t0 check it
    for k, good in zip(shared, keep):
        o, pa, pb = a.detections[k].common(b.detections[k])
        if good and len(o) >= 4:
            obj.append(o.astype(np.float32))
            ia.append(pa.astype(np.float32).reshape(-1, 1, 2))
            ib.append(pb.astype(np.float32).reshape(-1, 1, 2))
    if not obj:
        raise CalibrationError(f"cameras {a.name} and {b.name}: their shared views have no corners in "
                               "common; show them more of the board at once")
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
    try:
        rms, *_, R, T, _, _ = cv2.stereoCalibrate(
            obj, ia, ib, a.K, a.dist, b.K, b.dist, tuple(a.image_size),
            flags=cv2.CALIB_FIX_INTRINSIC, criteria=crit)
    except cv2.error as exc:
        log.warning("%s-%s: stereoCalibrate failed (%s); using the mean of the board poses", a.name, b.name, exc)
        return R0, t0, float("nan"), len(obj)
    if _angle_deg(R, R0) > 5 or np.linalg.norm(T.reshape(3) - t0) > 0.1 * max(np.linalg.norm(t0), 1e-3):
        log.warning("%s-%s: stereoCalibrate moved far from the board poses' mean; keeping the mean", a.name, b.name)
        return R0, t0, float(rms), len(obj)
    return R, T.reshape(3), float(rms), len(obj)


def _placement_order(cals: Mapping[str, Intrinsics], names: list[str]) -> list[tuple[str, str]]:
    """(placed, new) pairs, breadth-first from the reference through the pairs sharing most views."""
    placed, order = [names[0]], []
    while len(placed) < len(names):
        best = None
        for p in placed:
            for n in names:
                if n in placed:
                    continue
                shared = len(set(cals[p].poses) & set(cals[n].poses))
                if shared and (best is None or shared > best[0]):
                    best = (shared, p, n)
        if best is None:
            lonely = [n for n in names if n not in placed]
            raise CalibrationError(f"camera(s) {', '.join(lonely)} saw the board at no moment that "
                                   f"{', '.join(placed)} also saw: extrinsics are impossible; take views "
                                   "where the board is seen by those cameras and a placed one at once")
        if best[0] < MIN_SHARED:
            log.warning("%s and %s share only %d view(s); the relative pose may be poor (want >= %d)",
                        best[1], best[2], best[0], MIN_SHARED)
        placed.append(best[2])
        order.append((best[1], best[2]))
    return order


def calibrate_rig(detections: Mapping[str, Mapping[str, Detection | None]],
                  image_sizes: Mapping[str, tuple[int, int]],
                  world: Mapping[str, Detection | None] | None = None,
                  world_origin: Sequence[float] = (0.0, 0.0, 0.0), min_views: int = MIN_VIEWS,
                  fix_k3: bool = True, bundle: bool = True, progress=None) -> RigCalibration:
    """Calibrate every camera and place them in the world frame.

    Args:
        detections: {camera: {moment key: Detection or None (board not found)}}.
        image_sizes: {camera: (w, h)}.
        world: {camera: Detection or None} of the board lying on the table (any cameras that see
            it at that moment), or None (see the module docstring).
        world_origin: world coordinates of the board's origin corner on the table, metres.
        bundle: refine everything jointly at the end (:mod:`kagami.calibration.bundle`).
        progress: optional callable(text) told what is being done.
    """
    names = sorted(detections, key=_natural_key)
    if not names:
        raise CalibrationError("no cameras given: pass --images CAM=GLOB for each camera or --video-dir")
    say = progress or (lambda text: None)
    cals = {}
    for n in names:
        say(f"intrinsics {n}")
        cals[n] = calibrate_intrinsics(n, detections[n], image_sizes[n], min_views, fix_k3)
    poses = {names[0]: (np.eye(3), np.zeros(3))}   # camera pose relative to the reference
    pair_rms = {}
    for a, b in _placement_order(cals, names):
        say(f"extrinsics {a} -> {b}")
        R, t, rms, n_shared = relative_pose(cals[a], cals[b])
        Ra, ta = poses[a]
        poses[b] = (R @ Ra, R @ ta + t)
        pair_rms[(a, b)] = rms
        log.info("%s -> %s: %d shared views, stereo RMS %.3f px, baseline %.3f m", a, b, n_shared, rms,
                 np.linalg.norm(t))
    if bundle and len(names) > 1:
        say("bundle adjustment")
        cals, poses, _ = refine(cals, poses, names, fix_k3=fix_k3)
    # world frame: the board's pose in the reference frame -> world -> reference
    if world:
        Rb, tb, used = world_board_pose(world, cals, poses)
        world_from = f"board on the table seen by {', '.join(used)}"
    else:
        first = sorted(cals[names[0]].poses)[0]
        Rb, tb = cals[names[0]].poses[first]
        world_from = f"{names[0]}'s first board view ({first}); no table view given"
        log.warning("no --world-from-board-image: the world frame is the board of %s view %s", names[0], first)
    origin = np.asarray(world_origin, dtype=np.float64)
    R_rw = Rb @ FLIP.T                       # world -> reference
    t_rw = tb - R_rw @ origin
    cameras = []
    for n in names:
        Rn, tn = poses[n]
        c = cals[n]
        cameras.append(Camera(name=n, image_size=c.image_size, K=c.K, dist=c.dist, R=Rn @ R_rw,
                              t=Rn @ t_rw + tn))
    return RigCalibration(CameraRig(cameras, source="kagami calibrate"), cals, pair_rms, world_from)


def world_board_pose(world: Mapping[str, Detection | None], cals: Mapping[str, Intrinsics],
                     poses: Mapping[str, tuple[np.ndarray, np.ndarray]]):
    """Pose (R, t: board -> reference camera) of the board on the table, fitted to every view of it.

    Returns:
        R (3, 3), t (3,), and the cameras used.
    """
    views = {}
    for cam, det in world.items():
        if cam not in cals:
            raise CalibrationError(f"world view: camera {cam!r} is not among the calibrated cameras "
                                   f"({', '.join(cals)})")
        if det is None:
            raise CalibrationError(f"world view of {cam}: the board was not found in it; give a picture of "
                                   "the board lying flat on the table, wholly in view")
        views[cam] = det
    best = None
    for cam, det in views.items():  # start from the single view that fits best
        pose = board_pose(det, cals[cam].K, cals[cam].dist)
        if pose is not None and (best is None or pose[2] < best[3]):
            Rc, tc = poses[cam]
            best = (cam, Rc.T @ pose[0], Rc.T @ (pose[1] - tc), pose[2])
    if best is None:
        raise CalibrationError("world view: the board's pose could not be computed from "
                               f"{', '.join(views)}; give a sharper picture of the board on the table")
    x0 = np.concatenate([cv2.Rodrigues(best[1])[0].ravel(), best[2]])

    def residuals(x):
        R, t = cv2.Rodrigues(x[:3])[0], x[3:]
        out = []
        for cam, det in views.items():
            Rc, tc = poses[cam]
            proj, _ = cv2.projectPoints(det.object, cv2.Rodrigues(Rc @ R)[0], Rc @ t + tc,
                                        cals[cam].K, cals[cam].dist)
            out.append((proj.reshape(-1, 2) - det.image).ravel())
        return np.concatenate(out)
    sol = least_squares(residuals, x0, loss="soft_l1", f_scale=1.0)
    rms = float(np.sqrt(np.mean(sol.fun ** 2) * 2))
    log.info("world: board on the table from %s: RMS %.3f px", ", ".join(views), rms)
    return cv2.Rodrigues(sol.x[:3])[0], sol.x[3:], list(views)


def write_rig(result: RigCalibration, path) -> None:
    """Write cameras.yaml (docs/design.md §4 shape, plus each camera's ``rms_px``)."""
    doc = result.rig.to_dict()
    for cam in doc["cameras"]:
        cam["rms_px"] = round(result.intrinsics[cam["name"]].rms_px, 4)
    Path(path).write_text("# written by `kagami calibrate cameras`; world frame: " + result.world_from + "\n"
                          + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None))
