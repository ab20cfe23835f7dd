"""Messages as Foxglove's well-known types (JSON, with their JSON Schemas), for the Foxglove app.

- ``frames/<camera>`` -> ``foxglove.CompressedImage`` (JPEG, base64 in JSON), topic ``/<camera>/image``;
- ``skeleton`` -> ``foxglove.SceneUpdate``: a sphere per joint, a line list of the links, frame ``world``;
- ``effectors`` -> ``foxglove.SceneUpdate``: the measured face and hands as small cubes;
- once at the start, ``/room``: the floor and the table (docs/contracts.md: table top at 0.72 m,
  front edge at y = -0.30 m), so the 3D panel shows the room.

World frame as everywhere in kagami: +Z up, metres (Foxglove's 3D panel is Z-up too).
"""
from __future__ import annotations

import base64
import json

import cv2
import numpy as np

_TIME = {"type": "object", "title": "time", "properties": {
    "sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}}}
_VEC3 = {"type": "object", "properties": {k: {"type": "number"} for k in "xyz"}}
_QUAT = {"type": "object", "properties": {k: {"type": "number"} for k in "xyzw"}}
_POSE = {"type": "object", "properties": {"position": _VEC3, "orientation": _QUAT}}
_COLOR = {"type": "object", "properties": {k: {"type": "number", "minimum": 0, "maximum": 1} for k in "rgba"}}
_PRIM = {"type": "object", "properties": {"pose": _POSE, "size": _VEC3, "color": _COLOR}}
_LINE = {"type": "object", "properties": {
    "type": {"type": "integer", "description": "0 LINE_STRIP, 1 LINE_LOOP, 2 LINE_LIST"}, "pose": _POSE,
    "thickness": {"type": "number"}, "scale_invariant": {"type": "boolean"},
    "points": {"type": "array", "items": _VEC3}, "color": _COLOR,
    "colors": {"type": "array", "items": _COLOR}, "indices": {"type": "array", "items": {"type": "integer"}}}}
_ENTITY = {"type": "object", "properties": {
    "timestamp": _TIME, "frame_id": {"type": "string"}, "id": {"type": "string"},
    "lifetime": {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
    "frame_locked": {"type": "boolean"},
    "metadata": {"type": "array", "items": {"type": "object", "properties": {
        "key": {"type": "string"}, "value": {"type": "string"}}}},
    **{k: {"type": "array", "items": _PRIM} for k in ("cubes", "spheres", "cylinders", "arrows")},
    "lines": {"type": "array", "items": _LINE},
    **{k: {"type": "array", "items": {"type": "object"}} for k in ("triangles", "texts", "models")}}}

SCHEMAS = {
    "foxglove.CompressedImage": {
        "title": "foxglove.CompressedImage", "description": "A compressed image", "type": "object",
        "properties": {"timestamp": _TIME, "frame_id": {"type": "string"},
                       "data": {"type": "string", "contentEncoding": "base64"}, "format": {"type": "string"}}},
    "foxglove.SceneUpdate": {
        "title": "foxglove.SceneUpdate", "description": "An update to the entities displayed in a 3D scene",
        "type": "object", "properties": {
            "deletions": {"type": "array", "items": {"type": "object", "properties": {
                "timestamp": _TIME, "type": {"type": "integer"}, "id": {"type": "string"}}}},
            "entities": {"type": "array", "items": _ENTITY}}},
}

_IDENTITY = {"position": {"x": 0.0, "y": 0.0, "z": 0.0}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}


def schema_bytes(name: str) -> bytes:
    return json.dumps(SCHEMAS[name]).encode("utf-8")


def stamp(ns: int) -> dict:
    return {"sec": int(ns) // 1_000_000_000, "nsec": int(ns) % 1_000_000_000}


def _vec(p) -> dict:
    return {"x": float(p[0]), "y": float(p[1]), "z": float(p[2])}


def _pose(p) -> dict:
    return {"position": _vec(p), "orientation": dict(_IDENTITY["orientation"])}


def _rgba(r, g, b, a=1.0) -> dict:
    return {"r": r, "g": g, "b": b, "a": a}


def _entity(entity_id: str, stamp_ns: int, **prims) -> dict:
    base = {"timestamp": stamp(stamp_ns), "frame_id": "world", "id": entity_id,
            "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": False, "metadata": []}
    base.update({k: [] for k in ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models")})
    base.update(prims)
    return base


def compressed_image(body: dict, stamp_ns: int, quality: int = 85) -> dict:
    """A ``frame`` body -> foxglove.CompressedImage (JPEG)."""
    ok, jpeg = cv2.imencode(".jpg", np.ascontiguousarray(body["image"]), [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise ValueError("JPEG encoding failed")
    return {"timestamp": stamp(stamp_ns), "frame_id": str(body.get("camera", "camera")),
            "data": base64.b64encode(jpeg.tobytes()).decode("ascii"), "format": "jpeg"}


def skeleton_scene(body: dict, stamp_ns: int) -> dict:
    """A ``skeleton`` body -> foxglove.SceneUpdate: joints as spheres, links as a line list."""
    joints = body.get("joints", {})
    spheres = [{"pose": _pose(p), "size": _vec([0.05] * 3), "color": _rgba(0.9, 0.3, 0.2)}
               for p in joints.values()]
    points = []
    for link in body.get("links", {}).values():
        if link.get("from") in joints and link.get("to") in joints:
            points += [_vec(joints[link["from"]]), _vec(joints[link["to"]])]
    line = {"type": 2, "pose": _IDENTITY, "thickness": 0.02, "scale_invariant": False, "points": points,
            "color": _rgba(0.95, 0.85, 0.7), "colors": [], "indices": []}
    return {"deletions": [], "entities": [_entity("avatar", stamp_ns, spheres=spheres, lines=[line])]}


def effectors_scene(body: dict, stamp_ns: int) -> dict:
    """An ``effectors`` body -> foxglove.SceneUpdate: each measured point as a small cube."""
    cubes = [{"pose": _pose(p["position"]), "size": _vec([0.04] * 3), "color": _rgba(0.2, 0.8, 0.3, 0.8)}
             for p in (body.get("points") or {}).values() if p and p.get("position") is not None]
    return {"deletions": [], "entities": [_entity("effectors", stamp_ns, cubes=cubes)]}


def room_scene(stamp_ns: int) -> dict:
    """The floor and the table, once: entities with no lifetime stay."""
    floor = {"pose": _pose([0.0, -0.6, -0.005]), "size": _vec([3.0, 3.0, 0.01]), "color": _rgba(0.5, 0.5, 0.55)}
    table = {"pose": _pose([0.0, -0.65, 0.70]), "size": _vec([1.4, 0.7, 0.04]), "color": _rgba(0.55, 0.4, 0.25)}
    return {"deletions": [], "entities": [_entity("room", stamp_ns, cubes=[floor, table])]}
