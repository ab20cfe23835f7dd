"""Seeded generators of malformed input, at two levels.

- :func:`wire_garbage`: ZeroMQ frames no decoder can accept (random bytes, bad msgpack, a missing or
  ill-typed envelope, a buffer of the wrong size, a hostile array descriptor, a non-UTF-8 topic).
  Every receiver must count each one as malformed, whatever its input policy.
- :func:`bad_body`: a well-formed envelope whose body breaks the contract of docs/contracts.md in a
  field the reader needs (wrong type, wrong shape, unknown camera, missing key). NaN positions are
  not used: the contract reads them as "not seen".
"""
from __future__ import annotations

import msgpack
import numpy as np

from kagami.runtime.messages import Message, encode
from kagami.runtime.testing import make_message

PARTS = ("face", "left_hand", "right_hand")


def _envelope(seq: int) -> dict:
    return {"schema": {"name": "frame", "version": 1}, "seq": seq, "stamp_ns": 1, "trace": []}


def wire_garbage(rng: np.random.Generator, topic: str, i: int) -> list[bytes]:
    """The ``i``-th malformed message on ``topic`` (kind ``i % 8``)."""
    t = topic.encode()
    kind = i % 8
    junk = rng.bytes(int(rng.integers(1, 200)))
    if kind == 0:
        return [t + junk]                                   # one frame only
    if kind == 1:
        return [t, junk]                                    # random bytes for the map
    if kind == 2:
        return [t, b"\xc1\xc1" + junk]                      # never valid msgpack
    if kind == 3:
        return [t, msgpack.packb({"n": int(rng.integers(100))})]   # no envelope
    if kind == 4:
        env = _envelope(i)
        env["seq"] = "not a number"
        return [t, msgpack.packb(env)]                      # ill-typed envelope
    if kind == 5:
        good = encode(Message(topic, "frame", 1, i, 1, [], {"a": np.zeros(8, np.uint8)}))
        return [bytes(good[0]), bytes(good[1]), junk[:3] + b"\x00"]   # buffer of the wrong size
    if kind == 6:
        env = _envelope(i)
        env["image"] = {"__ndarray__": 0, "dtype": "uint8", "shape": [2**40, 2**40], "encoding": "raw"}
        return [t, msgpack.packb(env), b"\x00" * 16]       # hostile descriptor
    return [t + b"\xff\xfe", msgpack.packb(_envelope(i))]   # topic not UTF-8


def _image_mutation(rng, w: int, h: int):
    k = int(rng.integers(8))
    return [None, "an image", [[1, 2], [3, 4]], np.zeros((h, w), np.uint8), np.zeros((h, w, 4), np.uint8),
            np.zeros((h // 2, w, 3), np.uint8), np.zeros((h, w, 3), np.float32), np.zeros((0, 0, 3), np.uint8)][k]


def _bad_frames(rng, cams, w, h):
    cam = cams[int(rng.integers(len(cams)))]
    k = int(rng.integers(4))
    if k == 0:
        return f"frames/{cam}", {"camera": cam, "image": _image_mutation(rng, w, h), "frame_index": 0}
    if k == 1:
        return "frames/cam9", {"camera": "cam9", "image": np.zeros((h, w, 3), np.uint8), "frame_index": 0}
    if k == 2:
        other = cams[(cams.index(cam) + 1) % len(cams)]
        return f"frames/{cam}", {"camera": other, "image": np.zeros((h, w, 3), np.uint8), "frame_index": 0}
    return f"frames/{cam}", {"camera": cam, "frame_index": 0}          # no image


def _bad_blob(rng):
    k = int(rng.integers(5))
    return ["a blob", {}, {"centroid": "middle", "confidence": 0.9}, {"centroid": [1.0], "confidence": 0.9},
            {"centroid": [1.0, 2.0, 3.0, 4.0], "confidence": 0.9}][k]


def _bad_blobs(rng, cams, w, h):
    cam = cams[int(rng.integers(len(cams)))]
    good = {p: {"centroid": [100.0, 100.0], "confidence": 0.9, "area": 100} for p in PARTS}
    k = int(rng.integers(4))
    if k == 0:
        return f"blobs/{cam}", {"camera": "cam9", "image_size": [w, h], "blobs": good}
    if k == 1:
        return f"blobs/{cam}", {"camera": cam, "image_size": [w, h], "blobs": ["face"] if rng.random() < .5 else 7}
    if k == 2:
        return f"blobs/{cam}", {"camera": cam, "image_size": [w, h]}  # no blobs
    part = PARTS[int(rng.integers(3))]
    return f"blobs/{cam}", {"camera": cam, "image_size": [w, h], "blobs": {**good, part: _bad_blob(rng)}}


def _bad_markers(rng, cams, w, h, panel_ids=(3, 7)):
    cam = cams[int(rng.integers(len(cams)))]
    mid = int(panel_ids[int(rng.integers(len(panel_ids)))])
    k = int(rng.integers(4))
    if k == 0:
        return f"markers/{cam}", {"camera": "cam9", "markers": []}
    if k == 1:
        return f"markers/{cam}", {"camera": cam, "markers": {"id": mid}}
    if k == 2:
        return f"markers/{cam}", {"camera": cam, "markers": [{"id": "three", "corners": [[0, 0]] * 4}]}
    corners = [[[0, 0]] * 3, "corners", [[0, 0, 0]] * 4, None][int(rng.integers(4))]
    return f"markers/{cam}", {"camera": cam, "markers": [{"id": mid, "corners": corners}]}


def _bad_points(rng):
    k = int(rng.integers(5))
    if k == 0:
        return ["face", "left_hand"] if rng.random() < .5 else "points"
    part = PARTS[int(rng.integers(3))]
    entry = [{"position": [0.1, 0.2]}, {"position": ["x", "y", "z"]}, {"position": [[1, 2, 3], [4, 5, 6]]},
             {"position": "here"}][k - 1]
    return {p: {"position": [0.0, -0.3, 1.0]} for p in PARTS} | {part: entry}


def _bad_points_body(family):
    def make(rng, cams, w, h):
        body = {"points": _bad_points(rng)}
        if family == "targets":
            body |= {"postures": {"left_hand": "open", "right_hand": "open"}, "source": "fuzz"}
        return family, body
    return make


def _bad_skeleton(rng, cams, w, h):
    k = int(rng.integers(3))
    joints = [["head"], {"head": [0.0, 1.0]}, {"head": "up", "neck": [0, 0, 1]}][k]
    return "skeleton", {"joints": joints, "links": {}, "flags": {}, "iterations": 1, "residual_m": 0.0,
                        "converged": True}


def _bad_scene(rng, cams, w, h):
    k = int(rng.integers(3))
    objects = ["teapot", {"teapot": "a teapot"},
               {"teapot": {"kind": "teapot", "state": "idle", "held_by": None, "values": {},
                           "parts": [{"name": "body", "shape": "box", "size": [0.1], "position": [0, 0],
                                      "rotation": [1, 0, 0, 0], "colour": [1, 1, 1, 1]}]}}][k]
    return "scene", {"name": "tea", "t_s": 0.0, "objects": objects}


BODY_FUZZERS = {"frames": _bad_frames, "blobs": _bad_blobs, "markers": _bad_markers,
                "effectors": _bad_points_body("effectors"), "targets": _bad_points_body("targets"),
                "skeleton": _bad_skeleton, "scene": _bad_scene}
SCHEMA_OF = {"frames": "frame", "blobs": "blobs", "markers": "markers", "effectors": "effectors",
             "targets": "targets", "skeleton": "skeleton", "scene": "scene"}


def bad_body(rng: np.random.Generator, family: str, cams: list[str], width: int, height: int,
             seq: int) -> Message:
    """A message on ``family`` with a valid envelope and a body that breaks the contract."""
    topic, body = BODY_FUZZERS[family](rng, cams, width, height)
    return make_message(topic, SCHEMA_OF[family], body, seq=seq)
