"""Biovision BVH files: a ``HIERARCHY`` of joints (OFFSET, CHANNELS, children, ``End Site``), then
``MOTION`` with ``Frames:``, ``Frame Time:`` and one line of channel values per frame.

Forward kinematics: a joint's frame is ``M = M_parent @ T @ R`` with ``T`` its translation (the
root: OFFSET + its position channels; another joint: its position channels when it has them, else
its OFFSET) and ``R`` the product of its rotation channels in the order listed (intrinsic).
Positions are the joints' origins; an ``End Site`` is a node ``"<joint>/end"``.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .tree import MotionFileError, Tree, euler

_CHANNELS = {"xposition", "yposition", "zposition", "xrotation", "yrotation", "zrotation"}


def _tokens(path: Path):
    """(word, line number) of every word of the file."""
    try:
        text = path.read_text(errors="replace")
    except OSError as exc:
        raise MotionFileError(path, None, f"cannot read it ({exc}); check the path") from None
    for no, line in enumerate(text.splitlines(), 1):
        for word in line.split():
            yield word, no


def load(path: str | Path) -> Tree:
    """The :class:`Tree` of a BVH file (its own units: :attr:`Tree.metres_per_unit` is None)."""
    path = Path(path)
    toks = list(_tokens(path))
    pos = 0

    def take(expect: str | None = None):
        nonlocal pos
        if pos >= len(toks):
            last = toks[-1][1] if toks else None
            raise MotionFileError(path, last, f"the file ends early{f' (expected {expect!r})' if expect else ''}")
        word, no = toks[pos]
        pos += 1
        if expect is not None and word.upper() != expect.upper():
            raise MotionFileError(path, no, f"expected {expect!r}, got {word!r}")
        return word, no

    def number():
        word, no = take()
        try:
            v = float(word)
        except ValueError:
            raise MotionFileError(path, no, f"expected a number, got {word!r}") from None
        if not np.isfinite(v):
            raise MotionFileError(path, no, f"{word!r} is not a finite number")
        return v

    names, parents, offsets, channels = [], [], [], []
    take("HIERARCHY")
    stack: list[int] = []
    word, no = take()
    if word.upper() != "ROOT":
        raise MotionFileError(path, no, f"expected 'ROOT', got {word!r}")
    pending = ("ROOT", no)
    while True:
        kind, no = pending
        if kind.upper() == "END":
            take("Site")
            names.append(f"{names[stack[-1]]}/end")
        else:
            name, _ = take()
            names.append(name)
        parents.append(stack[-1] if stack else -1)
        j = len(names) - 1
        take("{")
        take("OFFSET")
        offsets.append([number(), number(), number()])
        chans: list[str] = []
        if kind.upper() != "END":
            take("CHANNELS")
            word, cno = take()
            if not word.isdigit():
                raise MotionFileError(path, cno, f"CHANNELS needs a count, got {word!r}")
            for _ in range(int(word)):
                c, cno = take()
                if c.lower() not in _CHANNELS:
                    raise MotionFileError(path, cno, f"unknown channel {c!r}; use X/Y/Z position or rotation")
                chans.append(c.lower())
        channels.append(chans)
        stack.append(j)
        # children, then the closing braces
        while True:
            word, wno = take()
            up = word.upper()
            if up in ("JOINT", "END"):
                if names[stack[-1]].endswith("/end"):
                    raise MotionFileError(path, wno, "an End Site cannot have children")
                pending = (word, wno)
                break
            if word == "}":
                stack.pop()
                if not stack:
                    pending = None
                    break
                continue
            raise MotionFileError(path, wno, f"expected JOINT, End Site or '}}', got {word!r}")
        if pending is None:
            break
    take("MOTION")
    take("Frames:")
    word, no = take()
    if not word.isdigit() or int(word) < 1:
        raise MotionFileError(path, no, f"'Frames:' needs a count >= 1, got {word!r}")
    n_frames = int(word)
    take("Frame")
    take("Time:")
    frame_time = number()
    if frame_time <= 0:
        raise MotionFileError(path, toks[pos - 1][1], f"'Frame Time:' must be > 0 s, got {frame_time}")
    width = sum(len(c) for c in channels)
    rest_toks = toks[pos:]
    if len(rest_toks) < n_frames * width:
        have = len(rest_toks) // max(width, 1)
        raise MotionFileError(path, rest_toks[-1][1] if rest_toks else toks[-1][1],
                              f"{n_frames} frames of {width} values announced, the file holds {have} whole frames; "
                              "it is truncated (or 'Frames:' is wrong)")
    try:
        data = np.array([float(w) for w, _ in rest_toks[:n_frames * width]], dtype=np.float64)
    except ValueError:
        bad = next((w, n) for w, n in rest_toks[:n_frames * width] if not _is_float(w))
        raise MotionFileError(path, bad[1], f"expected a channel value, got {bad[0]!r}") from None
    if not np.all(np.isfinite(data)):
        k = int(np.flatnonzero(~np.isfinite(data))[0])
        raise MotionFileError(path, rest_toks[k][1], "a channel value is not finite")
    data = data.reshape(n_frames, width)
    return _forward(path, names, parents, np.array(offsets), channels, data, 1.0 / frame_time)


def _is_float(w: str) -> bool:
    try:
        float(w)
        return True
    except ValueError:
        return False


def _forward(path, names, parents, offsets, channels, data, fps) -> Tree:
    F, J = data.shape[0], len(names)
    pos = np.zeros((F, J, 3))
    rot = np.zeros((F, J, 3, 3))
    rest = np.zeros((J, 3))
    col = 0
    for j in range(J):
        chans = channels[j]
        vals = data[:, col:col + len(chans)]
        col += len(chans)
        t = np.broadcast_to(offsets[j], (F, 3)).copy()
        p_idx = {c[0]: k for k, c in enumerate(chans) if c.endswith("position")}
        if p_idx:
            moved = np.stack([vals[:, p_idx[a]] if a in p_idx else np.zeros(F) for a in "xyz"], axis=1)
            t = t + moved if parents[j] < 0 else np.where([[a in p_idx for a in "xyz"]], moved, t)
        r = [(c[0], k) for k, c in enumerate(chans) if c.endswith("rotation")]
        R = euler("".join(a for a, _ in r), vals[:, [k for _, k in r]]) if r else np.broadcast_to(np.eye(3), (F, 3, 3))
        p = parents[j]
        if p < 0:
            pos[:, j], rot[:, j], rest[j] = t, R, 0.0
        else:
            pos[:, j] = pos[:, p] + np.einsum("fij,fj->fi", rot[:, p], t)
            rot[:, j] = rot[:, p] @ R
            rest[j] = rest[p] + offsets[j]
    return Tree(names=tuple(names), parents=np.array(parents), positions=pos, rotations=rot, rest=rest,
                fps=float(fps), metres_per_unit=None, source=str(path))
