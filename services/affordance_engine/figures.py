"""The issue's figures of each scene, from what the whole pipeline published (pure: rows in, dict out).

Input: the tapped rows of one run (``{"topic", "seq", "body"}``) of ``events``, ``scene``,
``skeleton``, ``truth`` and ``effectors``.  :func:`analyse` returns the scene's event sequence and
its figures (see each ``_<scene>`` function); :func:`cross_events` replays the run's effectors into
the engines of the *other* scenes and returns the events they would fire (none is the goal: no
false grasps from passing hands).
"""
from __future__ import annotations

import numpy as np

from .engine import Engine
from .hinged import Hinged
from .scene_file import load_scene_file

SCENES = ("tea", "door", "handshake", "turntable")


def by_topic(rows: list[dict]) -> dict:
    """topic family -> {seq: body} (events: a list of (seq, body) in arrival order)."""
    out: dict = {"events": []}
    for r in rows:
        fam = r["topic"].split("/")[0]
        if fam == "events":
            out["events"].append((r["seq"], r["body"]))
        else:
            out.setdefault(fam, {})[r["seq"]] = r["body"]
    return out


def sequence(events: list) -> list[str]:
    """'type(object)' per event, in seq order."""
    return [f"{b['type']}({b['object']})" for _, b in sorted(events, key=lambda e: e[0])]


def _tea(t: dict) -> dict:
    scenes = [t["scene"][s] for s in sorted(t["scene"])]
    fills = [s["objects"]["cup"]["values"]["fill"] for s in scenes]
    peak = int(np.argmax(fills))
    last = scenes[-1]["objects"]
    off = {oid: float(np.linalg.norm(np.subtract(last[oid]["position"], scenes[0]["objects"][oid]["position"])))
           for oid in ("teapot", "cup")}
    return {"fill_peak": round(max(fills), 3), "fill_end": round(fills[-1], 3),
            "fill_rose_then_fell": bool(max(fills) > fills[0] + 0.2 and fills[-1] < max(fills) - 0.1
                                        and 0 < peak < len(fills) - 1),
            "home_error_cm": {k: round(v * 100, 2) for k, v in off.items()},
            "ended_idle": all(last[k]["state"] == "idle" for k in ("teapot", "cup"))}


def _door_geometry() -> Hinged:
    """The door scene's hinge (geometry only: p_o(q), q*)."""
    spec = load_scene_file("door")
    return Hinged(_Obj(spec.objects["door"]), spec.objects["door"]["affordances"]["hinged"], None)


def _door(t: dict) -> dict:
    hinge = _door_geometry()
    lo, hi = hinge.lo, hinge.hi
    on_arc, angles, user_deg = [], [], []
    for seq, body in sorted(t["scene"].items()):
        door = body["objects"]["door"]
        angles.append(door["values"]["angle_deg"])
        if door["state"] != "engaged" or seq not in t.get("skeleton", {}):
            continue
        hand = np.asarray(t["skeleton"][seq]["joints"][door["held_by"]])
        on_arc.append(float(np.linalg.norm(hand - hinge.grip_point(hinge.nearest_angle(hand)))))
        eff = (t.get("effectors", {}).get(seq) or {}).get("points", {}).get(door["held_by"])
        if eff:
            rel = np.asarray(eff["position"]) - hinge.hinge
            user_deg.append(float(np.degrees(np.arctan2(rel @ hinge.n0, rel @ hinge.d0))) - hinge.offset_deg)
    ev = sorted(t["events"], key=lambda e: e[0])
    opened = [s for s, b in ev if b["type"] == "door_open"]
    taken = [s for s, b in ev if b["type"] == "grasp" and b["object"] == "parcel"]
    return {"engaged_ticks": len(on_arc), "hand_off_arc_mm_max": round(1000 * max(on_arc, default=np.nan), 3),
            "hand_off_arc_mm_median": round(1000 * float(np.median(on_arc)) if on_arc else np.nan, 3),
            "angle_min": round(min(angles), 2), "angle_max": round(max(angles), 2),
            "in_range": bool(lo - 1e-6 <= min(angles) and max(angles) <= hi + 1e-6),
            "user_hand_max_deg": round(max(user_deg, default=np.nan), 1),
            "parcel_taken_after_open": bool(taken and opened and taken[0] > opened[0])}


class _Obj:
    """A stand-in object for geometry only (the door's hinge from its scene entry)."""

    def __init__(self, spec):
        self.position = np.asarray(spec["position"], float)
        self.values, self.rotation, self.state = {}, np.eye(3), "closed"


def _handshake(t: dict) -> dict:
    gaps, states = [], []
    for seq, body in sorted(t["scene"].items()):
        robot = body["objects"]["robot"]
        states.append(robot["state"])
        if robot["state"] == "shake" and seq in t.get("skeleton", {}):
            hand = next(p for p in robot["parts"] if p["name"] == "hand")["position"]
            gaps.append(float(np.linalg.norm(np.subtract(hand, t["skeleton"][seq]["joints"][robot["held_by"] or
                                                                                         "right_hand"]))))
    order = [s for i, s in enumerate(states) if i == 0 or s != states[i - 1]]
    last = t["scene"][max(t["scene"])]["objects"]["robot"]
    return {"shake_ticks": len(gaps), "gap_cm_max": round(100 * max(gaps, default=np.nan), 2),
            "gap_cm_median": round(100 * float(np.median(gaps)) if gaps else np.nan, 2),
            "states": order, "retreated": "retreat" in order and order[-1] == "rest",
            "shakes": int(last["values"]["shakes"])}


def _turntable(t: dict) -> dict:
    errs, first = [], None
    for seq, body in sorted(t["scene"].items()):
        disk = body["objects"]["turntable"]
        truth = (t.get("truth", {}).get(seq) or {}).get("panel")
        if disk["state"] != "driven" or truth is None:
            continue
        if first is None:
            first = truth["angle_deg"] - disk["values"]["angle_deg"]
        d = (disk["values"]["angle_deg"] - (truth["angle_deg"] - first) + 180) % 360 - 180
        errs.append(abs(d))
    return {"ticks": len(errs), "error_deg_median": round(float(np.median(errs)) if errs else np.nan, 3),
            "error_deg_p95": round(float(np.percentile(errs, 95)) if errs else np.nan, 3)}


def analyse(scene: str, rows: list[dict]) -> dict:
    t = by_topic(rows)
    out = {"scene": scene, "ticks": len(t.get("scene", {})), "events": sequence(t["events"])}
    out.update({"tea": _tea, "door": _door, "handshake": _handshake, "turntable": _turntable}[scene](t))
    return out


def cross_events(scene: str, rows: list[dict]) -> dict:
    """other scene -> the events its engine fires on this run's effectors (panel events aside:
    the turntable is driven by the panel, not by hands)."""
    t = by_topic(rows)
    out = {}
    for other in SCENES:
        if other == scene:
            continue
        engine = Engine(load_scene_file(other))
        fired = []
        for seq in sorted(t.get("effectors", {})):
            body = t["effectors"][seq]
            for e in engine.step(body, seq / 30.0, seq).events:       # the script's clock (30 fps)
                if not e["type"].startswith("turntable_"):
                    fired.append(f"{e['type']}({e['object']}) at {e['t_s']:.1f} s")
        out[other] = fired
    return out
