"""The picture of ``kagami bench affordance --plot``: each scene's values over its script, with events.

One strip per scene, x = the tick's script time (seq / 30 fps, seconds): tea — the cup's fill and
the teapot's tilt; door — the door's angle and the user's hand's angle about the hinge (what the
door would do without its stop); handshake — the gap between the robot's hand and the avatar's
(cm), the robot's state; turntable — the disk's angle and the true panel angle less its offset.
Events are ticks with their names.  Input: ``{scene: rows}`` as :func:`.figures.by_topic` reads.
"""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from kagami.runtime.errors import KagamiError

from .figures import by_topic

FPS = 30.0
BG, INK, GRID = (250, 250, 250), (40, 40, 40), (215, 215, 215)
BLUE, RED, GREEN, GREY = (200, 90, 30), (40, 40, 220), (60, 160, 60), (150, 150, 150)


def _series(scene: str, t: dict) -> tuple[str, list, tuple]:
    """(title, [(label, colour, [(t_s, value)])], (lo, hi)) of one scene."""
    seqs = sorted(t.get("scene", {}))
    objs = {s: t["scene"][s]["objects"] for s in seqs}
    if scene == "tea":
        return ("tea: cup fill (0..1) and teapot tilt / 70 deg",
                [("fill", BLUE, [(s / FPS, objs[s]["cup"]["values"]["fill"]) for s in seqs]),
                 ("tilt", RED, [(s / FPS, objs[s]["teapot"]["values"]["tilt_deg"] / 70.0) for s in seqs])], (0, 1))
    if scene == "door":
        from .figures import _door_geometry
        hinge = _door_geometry()
        user = []
        for s in seqs:
            eff = (t.get("effectors", {}).get(s) or {}).get("points", {}).get("left_hand")
            if eff and objs[s]["door"]["state"] == "engaged":
                rel = np.asarray(eff["position"]) - hinge.hinge
                user.append((s / FPS, float(np.degrees(np.arctan2(rel @ hinge.n0, rel @ hinge.d0))) - hinge.offset_deg))
        return ("door: door angle (deg, range 0..90) and the user's hand angle while engaged",
                [("door", BLUE, [(s / FPS, objs[s]["door"]["values"]["angle_deg"]) for s in seqs]),
                 ("user hand", RED, user)], (-10, 110))
    if scene == "handshake":
        gaps = []
        for s in seqs:
            robot = objs[s]["robot"]
            if robot["state"] == "shake" and s in t.get("skeleton", {}):
                hand = next(p for p in robot["parts"] if p["name"] == "hand")["position"]
                gaps.append((s / FPS, 100 * float(np.linalg.norm(np.subtract(
                    hand, t["skeleton"][s]["joints"][robot["held_by"] or "right_hand"])))))
        reach = [(s / FPS, 10 * objs[s]["robot"]["values"]["reach_m"]) for s in seqs]
        return ("handshake: robot hand to avatar hand while shaking (cm); robot hand from rest (dm)",
                [("gap cm", RED, gaps), ("reach dm", BLUE, reach)], (0, 5))
    truth = []
    first = None
    for s in seqs:
        panel = (t.get("truth", {}).get(s) or {}).get("panel")
        if panel is not None and objs[s]["turntable"]["state"] == "driven":
            first = panel["angle_deg"] if first is None else first
            truth.append((s / FPS, panel["angle_deg"] - first))
    return ("turntable: disk angle and true panel angle - offset (deg)",
            [("true panel", GREEN, truth),
             ("disk", BLUE, [(s / FPS, objs[s]["turntable"]["values"]["angle_deg"]) for s in seqs])], (-70, 70))


def plot_scenes(runs: dict, path: str | Path, width: int = 1100, strip: int = 190) -> Path:
    """Draw every scene of ``runs`` ({scene: rows}) into one PNG at ``path``."""
    img = np.full((strip * len(runs) + 20, width, 3), BG, np.uint8)
    x0, x1 = 60, width - 20
    font = cv2.FONT_HERSHEY_SIMPLEX
    for k, (scene, rows) in enumerate(runs.items()):
        t = by_topic(rows)
        title, series, (lo, hi) = _series(scene, t)
        top, bottom = 40 + k * strip, 40 + (k + 1) * strip - 45
        span = max((max(s for s in t["scene"]) + 1) / FPS, 1.0)

        def xy(ts, v):
            return (int(x0 + (x1 - x0) * ts / span), int(bottom - (bottom - top) * (v - lo) / (hi - lo)))

        for frac in (0.0, 0.5, 1.0):
            v = lo + frac * (hi - lo)
            cv2.line(img, xy(0, v), xy(span, v), GRID, 1)
            cv2.putText(img, f"{v:g}", (x0 - 45, xy(0, v)[1] + 4), font, 0.4, INK, 1, cv2.LINE_AA)
        cv2.putText(img, title, (x0, top - 8), font, 0.5, INK, 1, cv2.LINE_AA)
        for j, (label, colour, pts) in enumerate(series):
            if len(pts) > 1:
                cv2.polylines(img, [np.array([xy(a, min(hi, max(lo, b))) for a, b in pts], np.int32)], False,
                              colour, 2, cv2.LINE_AA)
            cv2.putText(img, label, (x1 - 200 + 100 * j, top - 8), font, 0.45, colour, 1, cv2.LINE_AA)
        for n, (seq, ev) in enumerate(sorted(t["events"], key=lambda e: e[0])):
            x = xy(seq / FPS, lo)[0]
            cv2.line(img, (x, bottom), (x, bottom + 6), GREY, 1)
            cv2.putText(img, ev["type"], (x - 20, bottom + 18 + 11 * (n % 2)), font, 0.33, INK, 1, cv2.LINE_AA)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), img, [cv2.IMWRITE_PNG_COMPRESSION, 9]):
        raise KagamiError(f"could not write {path}; give a .png path in a writable folder")
    return path
