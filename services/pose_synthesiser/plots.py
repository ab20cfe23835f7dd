"""Pictures for ``kagami bench pose``: elbow error over time, and poses drawn front and side.

Input: the bench's results, ``{scenario: (frames, runs)}`` with frames ``[(t_s, truth joints)]``
and runs ``{solver: Run}`` (see :mod:`kagami.pose_synthesiser.bench`).  Output: PNG files.
"""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from kagami.runtime.errors import KagamiError

from kagami.runtime.body import load

COLOURS = {"truth": (60, 180, 60), "relax warm": (40, 40, 230), "fabrik warm": (230, 120, 30)}
BG, INK, GRID = (250, 250, 250), (40, 40, 40), (215, 215, 215)


def _save(path: Path, img: np.ndarray) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    params = [cv2.IMWRITE_JPEG_QUALITY, 85] if path.suffix.lower() in (".jpg", ".jpeg") else []
    if not cv2.imwrite(str(path), img, params):
        raise KagamiError(f"could not write {path}; give a .png path in a writable folder")
    return path


def plot_errors(results: dict, path: Path, width: int = 1000, strip: int = 170, max_cm: float = 15.0) -> Path:
    """One strip per scenario: mean elbow error (cm) per frame, relaxation vs FABRIK (warm)."""
    img = np.full((strip * len(results) + 50, width, 3), BG, np.uint8)
    x0, x1 = 60, width - 20
    for k, (sc, (frames, runs)) in enumerate(results.items()):
        top, bottom = 50 + k * strip, 50 + (k + 1) * strip - 30
        for cm in range(0, int(max_cm) + 1, 5):
            y = int(bottom - (bottom - top) * cm / max_cm)
            cv2.line(img, (x0, y), (x1, y), GRID, 1)
            cv2.putText(img, f"{cm}", (x0 - 30, y + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4, INK, 1, cv2.LINE_AA)
        cv2.putText(img, f"{sc}: elbow error, cm (mean of both) over {frames[-1][0]:.0f} s", (x0, top - 6),
                    cv2.FONT_HERSHEY_SIMPLEX, 0.5, INK, 1, cv2.LINE_AA)
        for name in ("fabrik warm", "relax warm"):
            e = np.asarray(runs[name].elbow).mean(axis=1) * 100
            xs = np.linspace(x0, x1, len(e))
            ys = bottom - (bottom - top) * np.clip(e, 0, max_cm) / max_cm
            pts = np.stack([xs, ys], axis=1).astype(np.int32).reshape(-1, 1, 2)
            cv2.polylines(img, [pts], False, COLOURS[name], 1, cv2.LINE_AA)
    for i, name in enumerate(("relax warm", "fabrik warm")):
        cv2.putText(img, name, (x0 + 200 * i, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, COLOURS[name], 1, cv2.LINE_AA)
    return _save(path, img)


def _draw_pose(img, pose, ix, links, origin, scale, axes, colour):
    def px(p):
        return int(origin[0] + p[axes[0]] * scale * axes[2]), int(origin[1] - (p[2] - 0.9) * scale)
    for a, b in links:
        cv2.line(img, px(pose[a]), px(pose[b]), colour, 2, cv2.LINE_AA)
    for j in ix.values():
        cv2.circle(img, px(pose[j]), 3, colour, -1, cv2.LINE_AA)


def draw_poses(results: dict, path: Path, per_scenario: int = 3, cell: int = 260) -> Path:
    """Rows: scenarios; columns: a few moments, each front (x-z) and side (y-z): truth, relax, FABRIK."""
    sk = load()
    ix = sk.index
    links = list(zip(sk.link_a, sk.link_b))
    img = np.full((cell * len(results) + 30, 2 * cell * per_scenario, 3), BG, np.uint8)
    for r, (sc, (frames, runs)) in enumerate(results.items()):
        picks = np.linspace(0, len(frames) - 1, per_scenario + 2)[1:-1].astype(int)
        for c, i in enumerate(picks):
            t, truth = frames[i]
            tp = sk.pose_array({n: truth[n] for n in sk.names})
            for v, axes in enumerate(((0, 0, 1.0), (1, 1, -1.0))):       # front (as seen from the desk); side
                ox = (2 * c + v) * cell + cell // 2
                oy = 30 + r * cell + cell // 2
                for name, pose in (("truth", tp), ("fabrik warm", runs["fabrik warm"].poses[i]),
                                   ("relax warm", runs["relax warm"].poses[i])):
                    _draw_pose(img, pose, ix, links, (ox, oy), cell / 1.3, axes, COLOURS[name])
                label = f"{sc} {t:.1f}s {'front' if v == 0 else 'side'}"
                cv2.putText(img, label, (ox - cell // 2 + 5, oy - cell // 2 + 14), cv2.FONT_HERSHEY_SIMPLEX,
                            0.4, INK, 1, cv2.LINE_AA)
    for i, name in enumerate(COLOURS):
        cv2.putText(img, name, (10 + 160 * i, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, COLOURS[name], 1, cv2.LINE_AA)
    return _save(path, img)


def draw_motion(results: dict, path: Path, per_clip: int = 3, cell: int = 220) -> Path:
    """Rows: clips; columns: a few frames (those where the paper's elbows are worst, spread over
    the clip), each front (x-z) and side (y-z): truth, the paper's relaxation, ours.  ``results``:
    ``{clip: (frames, skeleton, runs)}`` from :func:`kagami.pose_synthesiser.bench_motion.run_files`."""
    colours = {"truth": COLOURS["truth"], "paper": COLOURS["relax warm"], "ours": (200, 40, 160)}
    img = np.full((cell * len(results) + 30, 2 * cell * per_clip, 3), BG, np.uint8)
    for r, (clip, (frames, sk, runs)) in enumerate(results.items()):
        ix, links = sk.index, list(zip(sk.link_a, sk.link_b))
        err = np.asarray(runs["paper"].elbow).mean(axis=1)
        chunks = np.array_split(np.arange(len(frames)), per_clip)
        picks = [int(c[np.argmax(err[c])]) for c in chunks if len(c)]
        centre = np.mean([f["pelvis"] for _, f in frames], axis=0)
        for c, i in enumerate(picks):
            t, truth = frames[i]
            tp = sk.pose_array({n: truth[n] for n in sk.names}) - centre * [1, 1, 0]
            for v, axes in enumerate(((0, 0, 1.0), (1, 1, -1.0))):
                ox, oy = (2 * c + v) * cell + cell // 2, 30 + r * cell + cell // 2
                for name, pose in (("truth", tp), ("paper", runs["paper"].poses[i] - centre * [1, 1, 0]),
                                   ("ours", runs["ours"].poses[i] - centre * [1, 1, 0])):
                    _draw_pose(img, pose + [0, 0, 0.9 - centre[2] - 0.3], ix, links, (ox, oy), cell / 1.5, axes,
                               colours[name])
                cv2.putText(img, f"{clip[:18]} {t:.1f}s {'front' if v == 0 else 'side'}",
                            (ox - cell // 2 + 5, oy - cell // 2 + 14), cv2.FONT_HERSHEY_SIMPLEX, 0.38, INK, 1,
                            cv2.LINE_AA)
    for i, name in enumerate(colours):
        cv2.putText(img, name, (10 + 120 * i, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, colours[name], 1, cv2.LINE_AA)
    return _save(path, img)
