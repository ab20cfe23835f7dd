"""Which nodes of a captured skeleton are kagami's joints (kagami.runtime.body).

The result is a :class:`Recipe`: per kagami joint the node whose position it takes (``pelvis``,
``spine``, ``neck``, shoulders, elbows, wrists), the head as a point along the head bone, the hand
direction for the palm centre, and the nodes whose frames give the head's and the pelvis's
orientation.

- ASF/AMC (CMU names): pelvis = root, spine = the end of ``lowerback`` or ``upperback`` (whichever
  sits nearer 47 % of the way up to the neck, as kagami's spine does), neck = the end of
  ``thorax``, head = the middle of the ``head`` bone, shoulder = the end of ``lclavicle``, elbow =
  the end of ``lhumerus``, wrist = the end of ``lwrist``, hand direction along ``lhand``.
- BVH (names vary: ``LeftForeArm`` / ``LeftElbow`` / ``forearm.L`` / ``mixamorig:LeftForeArm``):
  the elbow is the side's joint named like a forearm or elbow; the shoulder is its parent (past
  twist/roll joints); the wrist its child on the way to the hand (or its End Site); the neck the
  highest joint named ``neck`` (else the head's parent), the head the highest named ``head``
  (else the neck's child); the pelvis the root; the spine the neck's ancestor nearest 47 % up.
"""
from __future__ import annotations

import dataclasses
import re

import numpy as np

from .tree import MotionFileError, Tree

SPINE_FRACTION = 0.47      # kagami's spine: this fraction of the way from the pelvis up to the neck


@dataclasses.dataclass
class Recipe:
    """Node indices of a :class:`Tree` for kagami's joints (see the module docstring)."""
    pelvis: int
    spine: int
    neck: int
    head: tuple[int, int, float]         # head centre = a + f * (b - a)
    shoulder: dict[str, int]             # side -> node
    elbow: dict[str, int]
    wrist: dict[str, int]
    hand_dir: dict[str, tuple[int, int]]  # side -> (from, to) nodes: the palm lies along from -> to
    head_frame: int                      # node whose frame turns the head
    root_frame: int                      # node whose frame turns the pelvis


def _spine(tree: Tree, pelvis: int, neck: int) -> int:
    chain = [j for j in tree.ancestors(neck) if j != pelvis and pelvis in tree.ancestors(j) + [j]]
    if not chain:
        return pelvis
    rest = tree.rest
    goal = rest[pelvis] + SPINE_FRACTION * (rest[neck] - rest[pelvis])
    return min(chain, key=lambda j: float(np.linalg.norm(rest[j] - goal)))


def for_asf(tree: Tree) -> Recipe:
    """The recipe for CMU-named ASF bones (a node is a bone's far end)."""
    try:
        ix = tree.index
        neck = ix("thorax")
        pelvis = 0
        spine = _spine(tree, pelvis, neck)
        head = ix("head")
        out = dict(shoulder={}, elbow={}, wrist={}, hand_dir={})
        for side, s in (("left", "l"), ("right", "r")):
            out["shoulder"][side] = ix(f"{s}clavicle")
            out["elbow"][side] = ix(f"{s}humerus")
            out["wrist"][side] = ix(f"{s}wrist")
            out["hand_dir"][side] = (ix(f"{s}wrist"), ix(f"{s}hand"))
    except ValueError as exc:
        raise MotionFileError(tree.source, None, f"the skeleton lacks a CMU bone ({exc}); kagami reads ASF "
                                                 "skeletons with CMU's bone names (thorax, head, lclavicle, "
                                                 "lhumerus, ...)") from None
    return Recipe(pelvis=pelvis, spine=spine, neck=neck, head=(int(tree.parents[head]), head, 0.5),
                  head_frame=head, root_frame=0, **out)


def _norm(name: str) -> str:
    return name.split(":")[-1].lower()


def _side(name: str) -> str | None:
    n = _norm(name)
    if n.startswith("left") or n.endswith(("left", ".l", "_l")) or n.startswith(("l_", "l.")):
        return "left"
    if n.startswith("right") or n.endswith(("right", ".r", "_r")) or n.startswith(("r_", "r.")):
        return "right"
    if re.match(r"^[lr](?=(collar|clavicle|shoulder|uparm|upperarm|humerus|arm|forearm|lowerarm|elbow|radius"
                r"|wrist|hand))", n):
        return "left" if n[0] == "l" else "right"
    return None


_ELBOW = re.compile(r"forearm|lowerarm|loarm|elbow|radius|lower_arm")
_HAND = re.compile(r"hand|wrist")
_SKIP = re.compile(r"twist|roll|/end|nub")
_FINGER = re.compile(r"thumb|index|middle|ring|pinky|finger|hand.+\d")


def for_bvh(tree: Tree) -> Recipe:
    """The recipe for a BVH skeleton (a node is a joint's origin; see the module docstring)."""
    names = tree.names
    depth = [tree.depth(j) for j in range(len(names))]

    def highest(pattern, exclude=r"$^", side=None):
        found = [j for j, n in enumerate(names) if re.search(pattern, _norm(n)) and not re.search(exclude, _norm(n))
                 and not n.endswith("/end") and (side is None or _side(n) == side)]
        return min(found, key=lambda j: depth[j]) if found else None

    def lacks(what):
        return MotionFileError(tree.source, None, f"cannot find the {what} among the joints {list(names)[:12]}...; "
                                                  "kagami needs neck/head and per side a forearm (or elbow) joint")

    out = dict(shoulder={}, elbow={}, wrist={}, hand_dir={})
    for side in ("left", "right"):
        elbow = highest(_ELBOW.pattern, _SKIP.pattern, side)
        if elbow is None:
            raise lacks(f"{side} elbow")
        shoulder = int(tree.parents[elbow])
        while shoulder >= 0 and _SKIP.search(_norm(names[shoulder])):
            shoulder = int(tree.parents[shoulder])
        wrist = _down(tree, elbow)
        beyond = _down(tree, wrist)
        out["shoulder"][side], out["elbow"][side], out["wrist"][side] = shoulder, elbow, wrist
        out["hand_dir"][side] = (wrist, beyond) if beyond != wrist else (elbow, wrist)
    neck = highest(r"neck")
    head = highest(r"head|face|skull", r"top|end|eye|site")
    if neck is None and head is not None:
        neck = int(tree.parents[head])
    if head is None and neck is not None:
        kids = [k for k in tree.children(neck) if _side(names[k]) is None]
        head = kids[0] if kids else None
    if neck is None or head is None:
        raise lacks("neck and head")
    kids = [k for k in tree.children(head) if not re.search(r"eye", _norm(names[k]))]
    top = kids[0] if kids else head
    bone = float(np.linalg.norm(tree.rest[top] - tree.rest[head]))
    torso = float(np.linalg.norm(tree.rest[head] - tree.rest[0]))
    head_pt = (head, top, 0.5) if bone > 0.08 * torso else (head, head, 0.0)
    return Recipe(pelvis=0, spine=_spine(tree, 0, neck), neck=neck, head=head_pt, head_frame=head,
                  root_frame=0, **out)


def _down(tree: Tree, j: int) -> int:
    """The next node below ``j`` toward the hand: a child named like a hand or wrist, else the only
    non-finger child (past twist/roll joints), else ``j`` itself."""
    kids = tree.children(j)
    named = [k for k in kids if _HAND.search(_norm(tree.names[k])) and not _FINGER.search(_norm(tree.names[k]))]
    pick = named[0] if named else None
    if pick is None:
        plain = [k for k in kids if not _FINGER.search(_norm(tree.names[k]))]
        pick = plain[0] if len(plain) == 1 else (kids[0] if len(kids) == 1 else None)
        if pick is None and kids:
            pick = kids[0]                # several fingers: the first shows the way
    if pick is None:
        return j
    if _SKIP.search(_norm(tree.names[pick])) and not tree.names[pick].endswith("/end") and tree.children(pick):
        return _down(tree, pick)
    return pick
