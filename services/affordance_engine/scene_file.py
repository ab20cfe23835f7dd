"""Scene files (``config/scenes/<name>.yaml``): the objects, their affordances, the studio's script.

One file per scene defines every virtual object once: its kind, pose, drawable parts and
affordances with their parameters (docs/affordances.md), the named places the script aims at, and
the synthetic studio's script (``studio: {duration_s, keys}``).  The affordance engine steps the
objects; the studio performs the script against the same objects.

:func:`load_scene_file` refuses a bad file before anything starts, naming the file, the object and
the field: the JSON Schema ``schemas/scene_file.schema.json`` first, then the references the schema
cannot check (``pourable.into`` names a fillable, ``requires`` names an object with that value, a
handshake's ``offer`` is a place, part names are unique, a script key's ``from`` names an anchor).
"""
from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np

from kagami.runtime.errors import ConfigError
from kagami.runtime.paths import config_dir
from kagami.runtime.schemas import errors_for
from kagami.runtime.yamlfile import load_yaml

#: the value each affordance type publishes (what ``graspable.requires`` may name)
VALUES = {"hinged": ("angle_deg",), "turntable": ("angle_deg",), "fillable": ("fill",),
          "pourable": ("tilt_deg",), "handshake_agent": ("reach_m",)}
#: the anchors a studio key may place a hand relative to besides hinged objects
STUDIO_ANCHORS = ("world", "face", "panel")


def scenes_dir() -> Path:
    return config_dir() / "scenes"


def scene_path(name: str) -> Path:
    """``config/scenes/<name>.yaml`` (a name is letters, digits, ``_`` and ``-``)."""
    if not re.fullmatch(r"[A-Za-z0-9_-]+", str(name)):
        raise ConfigError(f"scene name {name!r}: use letters, digits, '_' or '-' (a file in {scenes_dir()})")
    return scenes_dir() / f"{name}.yaml"


def available_scenes() -> list[str]:
    return sorted(p.stem for p in scenes_dir().glob("*.yaml"))


@dataclasses.dataclass
class SceneFile:
    """A validated scene file.

    Attributes:
        name: the scene's name.
        source: the file it came from.
        objects: object id -> its mapping as written (kind, position, yaw_deg, parts, affordances).
        places: place name -> (3,) world metres.
        studio: ``{duration_s, keys}``, the synthetic studio's script.
    """

    name: str
    source: str
    objects: dict
    places: dict
    studio: dict

    def studio_objects(self) -> dict:
        """What the studio's script aims at: object id -> {kind, position, ...} and place name ->
        [x, y, z]; a hinged object also carries the knob geometry of ``kagami.studio.script.door_knob``
        (hinge, knob_radius, knob_standoff, closed_dir, opens_toward, range_deg)."""
        out: dict = {name: list(p) for name, p in self.places.items()}
        for oid, obj in self.objects.items():
            entry = {"kind": obj["kind"], "position": list(obj["position"])}
            aff = obj.get("affordances") or {}
            if "hinged" in aff:
                h = aff["hinged"]
                entry.update(hinge=list(obj["position"]), knob_radius=h["knob_radius"],
                             knob_standoff=h.get("knob_standoff", 0.0), closed_dir=list(h["closed_dir"]),
                             opens_toward=list(h["opens_toward"]), range_deg=list(h["range_deg"]))
            if "graspable" in aff:
                yaw = np.radians(obj.get("yaw_deg", 0.0))
                c, s = np.cos(yaw), np.sin(yaw)
                g = np.asarray(aff["graspable"]["grasp"], float)
                entry["grasp"] = [float(v) for v in np.asarray(obj["position"]) +
                                  np.array([c * g[0] - s * g[1], s * g[0] + c * g[1], g[2]])]
            out[oid] = entry
        return out


def _where(path: list) -> str:
    """'object 'teapot', field affordances.graspable.reach_radius' from a schema error path."""
    parts = [str(p) for p in path]
    if len(parts) >= 2 and parts[0] == "objects":
        field = ".".join(parts[2:]) or "<the object>"
        return f"object {parts[1]!r}, field {field}"
    return "field " + (".".join(parts) or "<top level>")


def _schema_problems(doc) -> list[str]:
    out = []
    for problem in errors_for("scene_file", doc):       # "objects/teapot/affordances/...: message"
        where, _, message = problem.partition(": ")
        out.append(f"{_where([] if where == '<root>' else where.split('/'))}: {message}")
    return out


def _reference_problems(doc: dict) -> list[str]:
    objects, places = doc["objects"], doc.get("places") or {}
    problems = []
    for oid, obj in objects.items():
        aff = obj.get("affordances") or {}
        names = [p["name"] for p in obj.get("parts") or []]
        for dup in sorted({n for n in names if names.count(n) > 1}):
            problems.append(f"object {oid!r}, field parts: two parts are named {dup!r}; names must be unique")
        for target in (aff.get("pourable") or {}).get("into", []):
            if target not in objects:
                problems.append(f"object {oid!r}, field affordances.pourable.into: {target!r} is not an "
                                f"object of this scene (objects: {', '.join(objects)})")
            elif "fillable" not in (objects[target].get("affordances") or {}):
                problems.append(f"object {oid!r}, field affordances.pourable.into: {target!r} has no "
                                "fillable affordance to pour into")
        if "pourable" in aff and "graspable" not in aff:
            problems.append(f"object {oid!r}, field affordances.pourable: a pourable must also be graspable")
        if "drinkable" in aff and not {"graspable", "fillable"} <= set(aff):
            problems.append(f"object {oid!r}, field affordances.drinkable: a drinkable must also be "
                            "graspable and fillable")
        req = (aff.get("graspable") or {}).get("requires")
        if req:
            other = objects.get(req["object"])
            have = [v for t in (other or {}).get("affordances", {}) for v in VALUES.get(t, ())]
            if other is None:
                problems.append(f"object {oid!r}, field affordances.graspable.requires.object: "
                                f"{req['object']!r} is not an object of this scene")
            elif req["value"] not in have:
                problems.append(f"object {oid!r}, field affordances.graspable.requires.value: "
                                f"{req['object']!r} has no value {req['value']!r} "
                                f"(it has: {', '.join(have) or 'none'})")
        agent = aff.get("handshake_agent")
        if agent and agent["offer"] not in places:
            problems.append(f"object {oid!r}, field affordances.handshake_agent.offer: {agent['offer']!r} "
                            f"is not a place of this scene (places: {', '.join(places) or 'none'})")
        hinged = aff.get("hinged")
        if hinged:
            lo, hi = hinged["range_deg"]
            if not lo < hi:
                problems.append(f"object {oid!r}, field affordances.hinged.range_deg: [{lo}, {hi}] must be increasing")
            d, n = (np.asarray(hinged[k], float) for k in ("closed_dir", "opens_toward"))
            if abs(np.linalg.norm(d) - 1) > 1e-3 or abs(np.linalg.norm(n) - 1) > 1e-3 or abs(d @ n) > 1e-3 \
                    or abs(d[2]) > 1e-3 or abs(n[2]) > 1e-3:
                problems.append(f"object {oid!r}, field affordances.hinged: closed_dir and opens_toward must be "
                                "horizontal, unit and perpendicular (the hinge axis is vertical)")
            elif not lo <= hinged.get("angle_deg", lo) <= hi:
                problems.append(f"object {oid!r}, field affordances.hinged.angle_deg: outside range_deg")
    anchors = set(STUDIO_ANCHORS) | {oid for oid, o in objects.items() if "hinged" in (o.get("affordances") or {})}
    for i, key in enumerate(doc["studio"]["keys"]):
        for side in ("left", "right"):
            anchor = (key.get(side) or {}).get("from", "world") if isinstance(key.get(side), dict) else "world"
            if anchor not in anchors:
                problems.append(f"field studio.keys[{i}].{side}.from: {anchor!r} is no anchor of this scene "
                                f"({', '.join(sorted(anchors))})")
    return problems


def parse_scene(doc, source: str = "<memory>") -> SceneFile:
    """Validate a parsed scene document; raise ConfigError naming ``source``, the object and the field."""
    problems = _schema_problems(doc)
    if not problems:
        problems = _reference_problems(doc)
    if problems:
        more = f" (and {len(problems) - 4} more)" if len(problems) > 4 else ""
        raise ConfigError(f"{source}: bad scene file: " + "; ".join(problems[:4]) + more
                          + ". Fix the file (schemas/scene_file.schema.json, docs/affordances.md).")
    return SceneFile(name=str(doc["name"]), source=source, objects=doc["objects"],
                     places={k: np.asarray(v, float) for k, v in (doc.get("places") or {}).items()},
                     studio=doc["studio"])


def load_scene_file(name_or_path: str | Path) -> SceneFile:
    """Load a scene by name (``config/scenes/<name>.yaml``) or by path; refuse a bad one."""
    text = str(name_or_path)
    path = Path(text) if ("/" in text or text.endswith((".yaml", ".yml"))) else scene_path(text)
    if not path.is_file():
        raise ConfigError(f"{path}: no scene file for {text!r}; scenes: {', '.join(available_scenes())} "
                          f"(add config/scenes/<name>.yaml)")
    return parse_scene(load_yaml(path, "the scene file"), source=str(path))


__all__ = ["SceneFile", "load_scene_file", "parse_scene", "scene_path", "available_scenes"]
