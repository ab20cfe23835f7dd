"""``kagami export FILE --format sheet -o OUT.jpg``: a picture of what a recording holds.

A few moments of the recording, one row each: every camera's recorded frame with the recorded
skeleton (red links, white joints) and the measured effectors (green rings) projected into it
through the recorded rig, and the seq and time in the corner.
"""
from __future__ import annotations

import cv2
import numpy as np
import yaml

from kagami.runtime.cameras import CameraRig

from .errors import RecordingReadError

RED, WHITE, GREEN = (40, 40, 230), (255, 255, 255), (60, 220, 60)


def _rig(rec) -> CameraRig:
    text = rec.metadata().get("kagami.cameras", {}).get("cameras.yaml")
    if not text:
        raise RecordingReadError(f"{rec.path} holds no camera calibration: a sheet needs it to draw the skeleton")
    return CameraRig.from_dict(yaml.safe_load(text), source=f"{rec.path} (kagami.cameras)")


def _draw(image: np.ndarray, cam, skeleton: dict | None, effectors: dict | None) -> np.ndarray:
    out = image.copy()
    if skeleton:
        joints = skeleton["joints"]
        for link in skeleton.get("links", {}).values():
            a, b = cam.project(np.array([joints[link["from"]], joints[link["to"]]], dtype=np.float64))
            cv2.line(out, tuple(int(v) for v in a), tuple(int(v) for v in b), RED, 3, cv2.LINE_AA)
        for p in cam.project(np.array(list(joints.values()), dtype=np.float64)):
            cv2.circle(out, tuple(int(v) for v in p), 4, WHITE, -1, cv2.LINE_AA)
    for point in ((effectors or {}).get("points") or {}).values():
        if point and point.get("position") is not None:
            p = cam.project(np.array([point["position"]], dtype=np.float64))[0]
            cv2.circle(out, tuple(int(v) for v in p), 12, GREEN, 2, cv2.LINE_AA)
    return out


def write_sheet(rec, out, moments: int = 3, width: int = 320) -> int:
    """Draw ``moments`` evenly spaced ticks that have frames of every camera; returns how many."""
    rig = _rig(rec)
    topics = rec.require(["frames"])
    by_seq: dict[int, dict] = {}
    for family in ("skeleton", "effectors"):
        if family in rec.counts:
            for r in rec.records([family]):
                by_seq.setdefault(r.sequence, {})[family] = r
    ticks = sorted(s for s, v in by_seq.items() if "skeleton" in v) or sorted(
        {r.sequence for r in rec.records([topics[0]])})
    if not ticks:
        raise RecordingReadError(f"{rec.path}: no frames to draw")
    chosen = {ticks[int(i)] for i in np.linspace(len(ticks) * 0.2, len(ticks) - 1, moments)}
    frames: dict[int, dict[str, np.ndarray]] = {}
    for r in rec.records(topics):
        if r.sequence in chosen:
            msg = r.message()
            frames.setdefault(msg.seq, {})[msg.body["camera"]] = np.asarray(msg.body["image"])
    rows = []
    for seq in sorted(chosen):
        extra = {k: v.message().body for k, v in by_seq.get(seq, {}).items()}
        cells = []
        for cam in rig:
            image = frames.get(seq, {}).get(cam.name)
            if image is None:
                continue
            cell = _draw(image, cam, extra.get("skeleton"), extra.get("effectors"))
            scale = width / cell.shape[1]
            cell = cv2.resize(cell, (width, int(cell.shape[0] * scale)), interpolation=cv2.INTER_AREA)
            cv2.putText(cell, f"{cam.name} seq {seq}", (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, WHITE, 1, cv2.LINE_AA)
            cells.append(cell)
        if cells:
            rows.append(np.hstack(cells))
    if not rows:
        raise RecordingReadError(f"{rec.path}: no tick has frames of the rig's cameras {rig.names}")
    width_max = max(r.shape[1] for r in rows)
    sheet = np.vstack([np.pad(r, ((0, 0), (0, width_max - r.shape[1]), (0, 0))) for r in rows])
    cv2.imwrite(str(out), sheet, [cv2.IMWRITE_JPEG_QUALITY, 80])
    return len(rows)
