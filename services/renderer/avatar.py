"""The avatar, placed from a ``skeleton`` message (docs/contracts.md).

Built once from the skeleton model (``config/skeleton.yaml``: links and body radii): a cylinder per
link placed at the link's midpoint with the link's rotation (local +Z along the link) and length,
a sphere at every joint, an elliptic cylinder for the torso, an ellipsoid head with eyes (so the facing shows), and
for each hand a palm ellipsoid with five three-segment fingers bent by the message's ``fingers``
(flexion angles in radians, positive toward the palm, and a ``spread``).  Radii scale with the
message's ``height_m``.  The palm's centre is the hand joint, where the hand blob was measured.
"""
from __future__ import annotations

import numpy as np

from kagami.runtime.body import HANDS, Skeleton

from .drawing import InstancedGroup, MeshPool
from .geometry import cross3, frame_z, quat_wxyz_to_matrix, rotate, unit

SKIN = (0.93, 0.74, 0.62, 1.0)
SHIRT = (0.25, 0.42, 0.70, 1.0)
JOINT = (0.20, 0.33, 0.58, 1.0)
EYE = (0.08, 0.08, 0.10, 1.0)
FINGERS = ("thumb", "index", "middle", "ring", "little")
# finger segment lengths (metres at the reference height) and the radius of a finger
SEGMENTS = {"thumb": (0.040, 0.032, 0.026), "index": (0.042, 0.026, 0.020), "middle": (0.046, 0.029, 0.022),
            "ring": (0.043, 0.027, 0.021), "little": (0.034, 0.021, 0.018)}
FINGER_RADIUS = 0.0085
ARM_LINKS = {"shoulder-elbow": "upper_arm_radius", "elbow-hand": "forearm_radius"}


def _link_radius(name: str, body: dict) -> float:
    for tail, key in ARM_LINKS.items():
        a, b = tail.split("-")
        if a in name and b in name:
            return float(body[key])
    return float(body.get("neck_radius", 0.045))


class Avatar:
    """Avatar pieces in ``pool``, in five instanced groups (one per shape and colour);
    :meth:`update` places them from one skeleton body.

    Args:
        pool: where the groups live.
        model: the skeleton model (joint and link names, body radii at its reference height).
    """

    def __init__(self, pool: MeshPool, model: Skeleton):
        self.pool = pool
        self.model = model
        pieces: list[tuple[str, str, tuple]] = []           # (key, shape, colour)
        for link in model.links:
            pieces.append((f"link/{link}", "cylinder", SKIN if "elbow-" in link else SHIRT))
        for joint in model.names:
            if joint not in ("head", *HANDS):
                pieces.append((f"joint/{joint}", "sphere", JOINT))
        pieces += [("torso", "cylinder", SHIRT), ("head", "sphere", SKIN),
                   ("eye/left", "sphere", EYE), ("eye/right", "sphere", EYE)]
        for hand in HANDS:
            pieces.append((f"{hand}/palm", "sphere", SKIN))
            pieces += [(f"{hand}/{finger}/{k}", "cylinder", SKIN) for finger in FINGERS for k in range(3)]
        kinds = list(dict.fromkeys((shape, colour) for _, shape, colour in pieces))
        self.groups = []
        self.slots: dict[str, tuple[InstancedGroup, int]] = {}
        for g, (shape, colour) in enumerate(kinds):
            members = [key for key, sh, c in pieces if (sh, c) == (shape, colour)]
            group = InstancedGroup(pool, f"avatar/{g}", shape, colour, len(members))
            self.groups.append(group)
            for i, key in enumerate(members):
                self.slots[key] = (group, i)
        self.keys = [key for key, _, _ in pieces]
        self.visible = False

    def place(self, key: str, position, rotation, scale) -> None:
        group, i = self.slots[key]
        group.place(i, position, rotation, scale)

    def slots_of(self, prefix: str) -> list[tuple[InstancedGroup, int]]:
        """The (group, instance) of every piece whose key starts with ``prefix`` (``left_hand/``)."""
        return [self.slots[k] for k in self.keys if k.startswith(prefix)]

    def hide(self) -> None:
        for group, i in self.slots.values():
            group.hide(i)
        self.visible = False

    def upload(self) -> None:
        for group in self.groups:
            group.upload()

    def update(self, body: dict) -> None:
        """Place the avatar from a skeleton body (joints, links, height_m, fingers).

        Raises:
            ValueError/KeyError/TypeError naming what is missing (the caller reports it).
        """
        joints = {name: np.asarray(p, dtype=np.float64).reshape(3) for name, p in body["joints"].items()}
        missing = [j for j in self.model.names if j not in joints]
        if missing:
            raise ValueError(f"joints {missing} missing")
        if not all(np.isfinite(p).all() for p in joints.values()):
            raise ValueError("a joint position is not finite")
        scale = float(body.get("height_m") or self.model.height_m) / self.model.reference_height_m
        radii = {k: np.asarray(v, dtype=np.float64) * scale for k, v in self.model.body.items()}
        place = self.place
        links = body.get("links") or {}
        for name in self.model.links:
            link = links.get(name)
            a, b = name.split("-", 1)
            if link is not None:
                position, R, length = link["position"], quat_wxyz_to_matrix(link["rotation"]), float(link["length"])
            else:  # derive from the joints
                position, length = (joints[a] + joints[b]) / 2, float(np.linalg.norm(joints[b] - joints[a]))
                R = frame_z(joints[b] - joints[a], [1.0, 0.0, 0.0])
            r = _link_radius(name, radii)
            place(f"link/{name}", position, R, (r, r, length))
        for joint in self.model.names:
            key = f"joint/{joint}"
            if key in self.slots:
                r = float(radii["upper_arm_radius"]) * (1.12 if "shoulder" in joint else 1.0)
                place(key, joints[joint], np.eye(3), (r, r, r))
        across = unit(joints["left_shoulder"] - joints["right_shoulder"], (1.0, 0.0, 0.0))
        up = unit(joints["neck"] - joints["pelvis"])
        torso = frame_z(up, across)
        half_height = 0.5 * float(np.linalg.norm(joints["neck"] - joints["pelvis"]))
        place("torso", (joints["neck"] + joints["pelvis"]) / 2 - 0.01 * scale * up, torso,
              (0.85 * float(radii["torso_half_width"]), float(radii["torso_half_depth"]), 1.9 * half_height))
        head = frame_z(unit(joints["head"] - joints["neck"]), across)
        place("head", joints["head"], head, radii["head_radii"])
        forward = cross3(head[:, 0], head[:, 2])     # x (person's left) x up = the way the face looks
        for side, sign in (("left", 1.0), ("right", -1.0)):
            eye = joints["head"] + head @ np.array([sign * 0.032, 0.0, 0.02]) * scale + forward * 0.088 * scale
            place(f"eye/{side}", eye, np.eye(3), (0.012 * scale,) * 3)
        fingers = body.get("fingers") or {}
        for hand in HANDS:
            self._place_hand(hand, joints, fingers.get(hand) or {}, radii, scale, forward)
        self.visible = True

    def _place_hand(self, hand: str, joints: dict, fingers: dict, radii: dict, scale: float,
                    forward: np.ndarray) -> None:
        side = hand.split("_")[0]
        elbow, centre = joints[f"{side}_elbow"], joints[hand]
        along = unit(centre - elbow)                       # the hand's long axis, wrist -> fingers
        inward = np.array([-1.0 if side == "left" else 1.0, 0.0, 0.0])
        palm_normal = unit(inward - np.dot(inward, along) * along, (0.0, 0.0, -1.0))  # palm faces the midline
        R = frame_z(along, palm_normal)                    # local x: the palm normal
        w, t, length = radii["hand_radii"]
        self.place(f"{hand}/palm", centre, R, (t, w, length))
        across = cross3(along, palm_normal)              # the knuckle line (R's local y)
        spread = float(fingers.get("spread", 0.0)) if isinstance(fingers, dict) else 0.0
        for i, finger in enumerate(FINGERS):
            angles = fingers.get(finger) if isinstance(fingers, dict) else None
            angles = [float(a) for a in (angles or [0.0, 0.0, 0.0])][:3] + [0.0] * 3
            if finger == "thumb":
                base = centre + along * length * 0.2 + across * w * 0.95
                direction = unit(along * 0.6 + across * 0.7 + palm_normal * 0.2)
            else:
                offset = (i - 2.5) * 0.5 * w * 0.75
                base = centre + along * length * 0.92 + across * offset
                direction = rotate(along, palm_normal, (i - 2.5) * spread)
            axis = unit(cross3(direction, palm_normal))   # turning d about d x n moves it toward n
            p, total = base, 0.0
            for k, seg in enumerate(SEGMENTS[finger]):
                total += angles[k]
                d = rotate(direction, axis, total)
                seg_len = seg * scale
                r = FINGER_RADIUS * scale * (1.15 if finger == "thumb" else 1.0)
                self.place(f"{hand}/{finger}/{k}", p + d * seg_len / 2,
                                frame_z(d, palm_normal), (r, r, seg_len))
                p = p + d * seg_len
