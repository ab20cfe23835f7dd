"""Acclaim ASF (skeleton) + AMC (motion) files, as CMU's motion-capture database writes them.

ASF: ``:units`` (``length`` L: a file length of 1 is 1/L inches; ``angle deg|rad``), ``:root``
(``order`` of the root's values, ``axis`` rotation order, ``position``, ``orientation``),
``:bonedata`` (per bone: ``name``, ``direction`` (3,) unit in the skeleton's frame, ``length``,
``axis`` a0 a1 a2 ORDER, ``dof`` rx ry rz ...), ``:hierarchy`` (parent child child ...).
AMC: header lines (``:FULLY-SPECIFIED``, ``:DEGREES``), then per frame its number alone on a line
and one line per bone with its dof values.  AMC does not record the frame rate (CMU: 120 fps).

Forward kinematics (the Acclaim convention): a bone's frame is
``M = M_parent @ C @ R(dof) @ C^-1`` with ``C`` its ``axis`` rotation, and its far end is
``start + length * M @ direction``; rotations about fixed axes in the listed order.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from .tree import MotionFileError, Tree, euler

INCH_M = 0.0254


@dataclasses.dataclass
class _Bone:
    name: str
    direction: np.ndarray
    length: float
    axis: np.ndarray
    axis_order: str
    dof: tuple[str, ...]
    line: int


def _lines(path: Path) -> list[str]:
    try:
        return path.read_text(errors="replace").splitlines()
    except OSError as exc:
        raise MotionFileError(path, None, f"cannot read it ({exc}); check the path") from None


def _floats(path, line_no, words, n=None) -> np.ndarray:
    try:
        vals = np.array([float(w) for w in words], dtype=np.float64)
    except ValueError:
        raise MotionFileError(path, line_no, f"expected numbers, got {' '.join(words)!r}") from None
    if n is not None and len(vals) != n:
        raise MotionFileError(path, line_no, f"expected {n} numbers, got {len(vals)}")
    if not np.all(np.isfinite(vals)):
        raise MotionFileError(path, line_no, "a value is not finite")
    return vals


def _rotation(order: str, angles_deg: np.ndarray) -> np.ndarray:
    """(F, 3, 3): rotations about fixed axes applied in ``order`` (e.g. ``"xyz"``: x first)."""
    return euler(order[::-1], angles_deg[:, ::-1])


def read_asf(path: str | Path) -> tuple[dict, list[_Bone], dict[str, list[str]]]:
    """Parse an ASF file: (root spec, bones, hierarchy {parent: [children]})."""
    path = Path(path)
    lines = _lines(path)
    units = {"length": 1.0, "angle": "deg"}
    root = {"order": ["tx", "ty", "tz", "rx", "ry", "rz"], "axis": "xyz",
            "position": np.zeros(3), "orientation": np.zeros(3)}
    bones: list[_Bone] = []
    hierarchy: dict[str, list[str]] = {}
    section, cur, cur_line = None, None, 0
    for no, raw in enumerate(lines, 1):
        text = raw.split("#", 1)[0].strip()
        if not text:
            continue
        words = text.split()
        key = words[0].lower()
        if key.startswith(":"):
            section = key
            if key in (":version", ":name", ":documentation"):
                continue
            if len(words) > 1 and key == ":units":
                continue
            continue
        if section == ":units":
            if key == "length":
                units["length"] = float(_floats(path, no, words[1:2], 1)[0])
            elif key == "angle":
                units["angle"] = words[1].lower() if len(words) > 1 else "deg"
        elif section == ":root":
            if key == "order":
                root["order"] = [w.lower() for w in words[1:]]
            elif key == "axis":
                root["axis"] = words[1].lower() if len(words) > 1 else "xyz"
            elif key in ("position", "orientation"):
                root[key] = _floats(path, no, words[1:4], 3)
        elif section == ":bonedata":
            if key == "begin":
                cur, cur_line = {}, no
            elif key == "end":
                if cur is None or "name" not in cur:
                    raise MotionFileError(path, no, "a bone without a name; every begin..end needs 'name'")
                direction = np.asarray(cur.get("direction", np.zeros(3)))
                norm = float(np.linalg.norm(direction))
                bones.append(_Bone(cur["name"], direction / norm if norm > 0 else direction,
                                   float(cur.get("length", 0.0)), np.asarray(cur.get("axis", np.zeros(3))),
                                   cur.get("axis_order", "xyz"), tuple(cur.get("dof", ())), cur_line))
                cur = None
            elif cur is None:
                raise MotionFileError(path, no, f"{words[0]!r} outside a bone's begin..end")
            elif key == "name":
                cur["name"] = words[1]
            elif key == "direction":
                cur["direction"] = _floats(path, no, words[1:4], 3)
            elif key == "length":
                cur["length"] = float(_floats(path, no, words[1:2], 1)[0])
            elif key == "axis":
                cur["axis"] = _floats(path, no, words[1:4], 3)
                cur["axis_order"] = words[4].lower() if len(words) > 4 else "xyz"
            elif key == "dof":
                cur["dof"] = [w.lower() for w in words[1:]]
        elif section == ":hierarchy":
            if key in ("begin", "end"):
                continue
            hierarchy.setdefault(words[0], []).extend(words[1:])
    if not bones:
        raise MotionFileError(path, None, "no bones found; is this an ASF file (':bonedata' section)?")
    if "root" not in hierarchy:
        raise MotionFileError(path, None, "no ':hierarchy' with a 'root' line")
    known = {b.name for b in bones} | {"root"}
    for parent, kids in hierarchy.items():
        for name in [parent, *kids]:
            if name not in known:
                raise MotionFileError(path, None, f"the hierarchy names {name!r}, which is not a bone")
    scale = INCH_M / units["length"]
    root["metres_per_unit"] = scale
    root["radians"] = units["angle"].startswith("rad")
    return root, bones, hierarchy


def read_amc(path: str | Path, bones: dict[str, _Bone], root_order: list[str]) -> dict[str, np.ndarray]:
    """Parse an AMC file: {bone or "root": (F, values) array}; every frame must give every bone."""
    path = Path(path)
    lines = _lines(path)
    width = {name: len(b.dof) for name, b in bones.items()}
    width["root"] = len(root_order)
    frames: list[dict[str, np.ndarray]] = []
    frame_line = 0
    for no, raw in enumerate(lines, 1):
        text = raw.split("#", 1)[0].strip()
        if not text or text.startswith(":"):
            continue
        words = text.split()
        if len(words) == 1 and words[0].isdigit():
            if frames:
                _check_frame(path, frame_line, frames[-1], width)
            frames.append({})
            frame_line = no
            continue
        if not frames:
            raise MotionFileError(path, no, f"{words[0]!r} before the first frame number")
        name = words[0]
        if name not in width:
            raise MotionFileError(path, no, f"unknown bone {name!r}; the skeleton (ASF) has no such bone — "
                                            "is this AMC for another skeleton?")
        frames[-1][name] = _floats(path, no, words[1:], width[name])
    if not frames:
        raise MotionFileError(path, None, "no frames; an AMC file has frame numbers followed by bone lines")
    _check_frame(path, frame_line, frames[-1], width)
    return {name: np.array([f.get(name, np.zeros(w)) for f in frames]).reshape(len(frames), w)
            for name, w in width.items()}


def _check_frame(path, line, frame, width) -> None:
    missing = [n for n, w in width.items() if w and n not in frame]
    if missing:
        raise MotionFileError(path, line, f"the frame lacks bones {missing[:5]}; every frame must give every bone")


def load(asf: str | Path, amc: str | Path, fps: float = 120.0) -> Tree:
    """The :class:`Tree` of an ASF skeleton moved by an AMC clip (``fps``: CMU records 120)."""
    root, bone_list, hierarchy = read_asf(asf)
    bones = {b.name: b for b in bone_list}
    values = read_amc(amc, bones, root["order"])
    n = len(values["root"])
    names, parents, order = ["root"], [-1], []
    stack = [("root", 0)]
    while stack:                                     # parents before children
        parent, pi = stack.pop(0)
        for child in hierarchy.get(parent, []):
            names.append(child)
            parents.append(pi)
            order.append(child)
            stack.append((child, len(names) - 1))
    J = len(names)
    to_rad = 180.0 / np.pi if root["radians"] else 1.0
    pos = np.zeros((n, J, 3))
    rot = np.zeros((n, J, 3, 3))
    rest = np.zeros((J, 3))
    rv = values["root"]
    col = {k: i for i, k in enumerate(root["order"])}
    t = np.stack([rv[:, col[k]] if k in col else np.zeros(n) for k in ("tx", "ty", "tz")], axis=1)
    angles = np.stack([rv[:, col[k]] * to_rad if k in col else np.zeros(n) for k in ("rx", "ry", "rz")], axis=1)
    axis = root["axis"]
    ang = np.stack([angles[:, "xyz".index(a)] for a in axis], axis=1)
    C = _rotation(axis, root["orientation"][None, :])[0]
    rot[:, 0] = C @ _rotation(axis, ang) @ C.T
    pos[:, 0] = t + root["position"]
    for j in range(1, J):
        b = bones[names[j]]
        p = parents[j]
        C = _rotation(b.axis_order, b.axis[None, :])[0]
        if b.dof:
            v = values[b.name] * to_rad
            rots = [(d[1], v[:, k]) for k, d in enumerate(b.dof) if d in ("rx", "ry", "rz")]
            R = _rotation("".join(a for a, _ in rots), np.stack([a for _, a in rots], axis=1)) if rots \
                else np.broadcast_to(np.eye(3), (n, 3, 3))
        else:
            R = np.broadcast_to(np.eye(3), (n, 3, 3))
        rot[:, j] = rot[:, p] @ (C @ R @ C.T)
        pos[:, j] = pos[:, p] + b.length * (rot[:, j] @ b.direction)
        rest[j] = rest[p] + b.length * b.direction
    return Tree(names=tuple(names), parents=np.array(parents), positions=pos, rotations=rot, rest=rest,
                fps=float(fps), metres_per_unit=root["metres_per_unit"], source=f"{asf} + {amc}")
