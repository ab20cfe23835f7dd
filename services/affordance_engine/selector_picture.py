"""The picture of docs/img/selector.png: the scene selector as the renderer draws it, in three moments.

``python -m kagami.affordance_engine.selector_picture -o docs/img/selector.png`` steps a
:class:`~.switching.SceneSwitcher` in the tea scene with scripted hands (both hands up: the summon
disc grows; the shelf open; a hand on the door button: the dwell ring half full), relaxes the real
pose synthesiser onto the same hands, renders each moment with the renderer's own RoomRenderer
from the free viewpoint, and writes the three side by side (JPEG-compressed PNG under 150 KB).
"""
from __future__ import annotations

import argparse
import logging
import sys

import cv2
import numpy as np

from kagami.runtime import body

from .scene_file import load_scene_file
from .selector import load_selector
from .switching import SceneSwitcher

log = logging.getLogger(__name__)

FACE = np.array([0.0, -0.20, 1.20])
REST = {"left_hand": np.array([0.20, -0.40, 0.765]), "right_hand": np.array([-0.20, -0.40, 0.765])}
UP = {"left_hand": FACE + [0.20, -0.05, 0.13], "right_hand": FACE + [-0.20, -0.05, 0.13]}


def moments() -> list[tuple[str, dict, dict]]:
    """[(caption, effectors points, scene body)] at: summoning, open, pressing half-way."""
    spec = load_selector()
    sw = SceneSwitcher(load_scene_file("tea"), spec)
    door = FACE + spec.button_offsets()["door"]
    plan = [(None, REST)] * 5 + [(None, UP)] * 20 + [("summon", UP)] + [(None, UP)] * 14 + [("open", UP)] \
        + [(None, {"left_hand": door, "right_hand": REST["right_hand"]})] * 14 \
        + [("press", {"left_hand": door, "right_hand": REST["right_hand"]})]
    captions = {"summon": "both hands up: the summon disc grows", "open": "the shelf: one button per scene",
                "press": "a still hand on 'door': the ring fills"}
    out = []
    for i, (name, hands) in enumerate(plan):
        pts = {"face": {"position": FACE.tolist()},
               **{h: {"position": [float(v) for v in p]} for h, p in hands.items()}}
        step = sw.step({"points": pts, "panel": None}, i / 30, i)
        if name:
            out.append((captions[name], pts, step.scene))
    return out


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("-o", "--output", default="docs/img/selector.png")
    p.add_argument("--width", type=int, default=400)
    args = p.parse_args(argv)
    from kagami.pose_synthesiser import service as pose
    from kagami.renderer.core import RoomRenderer
    from kagami.renderer.viewpoint import viewpoint

    synth = pose.build(pose.OPTIONS())
    view = viewpoint(args.width, args.width * 3 // 4, [0.55, -1.75, 1.45], [0.0, -0.35, 1.0], 1.0)
    room = RoomRenderer(view, body.load(), room=True)
    tiles = []
    try:
        for caption, pts, scene in moments():
            for _ in range(4):
                skeleton = synth.step({"points": pts}, 0.0)
            room.set_skeleton(skeleton)
            room.set_scene(scene)
            bgr = room.render(bgr=True)
            cv2.putText(bgr, caption, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (20, 20, 20), 1, cv2.LINE_AA)
            tiles.append(bgr)
    finally:
        room.close()
    picture = np.hstack(tiles)
    ok, jpeg = cv2.imencode(".jpg", picture, [cv2.IMWRITE_JPEG_QUALITY, 85])
    cv2.imwrite(args.output, cv2.imdecode(jpeg, cv2.IMREAD_COLOR), [cv2.IMWRITE_PNG_COMPRESSION, 9])
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    logging.basicConfig(level=logging.WARNING)
    sys.exit(main(sys.argv[1:]))
