"""The rendered picture itself: the avatar's hands land where the camera model projects them, a
door part is drawn at its angle, and a frame only moves nodes (no mesh is built per frame)."""
from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from kagami.runtime import body
from kagami.runtime.cameras import Camera, CameraRig
from kagami.runtime.paths import config_dir


from conftest import pose_synthesiser  # noqa: E402
from kagami.renderer.core import RoomRenderer  # noqa: E402
from kagami.renderer.drawing import box_corners, wxyz_about_z  # noqa: E402
from kagami.renderer.viewpoint import viewpoint  # noqa: E402

POSES = [  # face, left hand, right hand (world, metres)
    ([0.0, -0.09, 1.21], [0.25, -0.30, 0.85], [-0.30, -0.25, 0.95]),
    ([0.02, -0.10, 1.20], [0.10, -0.45, 0.80], [-0.15, -0.40, 1.05]),
    ([-0.02, -0.08, 1.22], [0.35, -0.20, 1.10], [-0.28, -0.42, 0.78]),
]


@pytest.fixture(scope="module")
def skeletons():
    core = pose_synthesiser()
    out = []
    for face, left, right in POSES:
        points = {"face": {"position": face}, "left_hand": {"position": left}, "right_hand": {"position": right}}
        for _ in range(3):  # let the warm start settle
            sk = core.step({"points": points}, 0.0)
        out.append(sk)
    return out


@pytest.fixture(scope="module")
def studio_rig():
    return CameraRig.load(config_dir() / "cameras" / "studio.yaml")


@pytest.mark.parametrize("cam_name", ["cam0", "cam1"])
def test_hands_appear_where_the_camera_model_projects_them(skeletons, studio_rig, cam_name):
    view = viewpoint(640, 480, rig=studio_rig, name=cam_name)   # the studio camera, as an ideal pinhole
    room = RoomRenderer(view, body.load(), room=True)
    try:
        for sk in skeletons:
            room.set_skeleton(sk)
            palms = room.masks({h: room.avatar.slots_of(f"{h}/palm") for h in body.HANDS}, alone=True)
            seen = room.masks({h: room.avatar.slots_of(f"{h}/") for h in body.HANDS})  # as in the picture
            for hand in body.HANDS:
                expected = view.project(np.array([sk["joints"][hand]]), distort=False)[0]
                ys, xs = np.nonzero(palms[hand])
                assert xs.size > 60, f"{hand} is hardly drawn ({xs.size} px) from {cam_name}"
                error = math.hypot(xs.mean() - expected[0], ys.mean() - expected[1])
                assert error <= 3.0, f"{hand}'s palm drawn {error:.2f} px from its projection in {cam_name}"
                ys, xs = np.nonzero(seen[hand])
                assert xs.size > 60, f"{hand} is hidden in the picture from {cam_name}"
                nearest = np.hypot(xs - expected[0], ys - expected[1]).min()
                assert nearest <= 3.0, f"the visible {hand} is {nearest:.1f} px from its projection in {cam_name}"
    finally:
        room.close()


def test_a_rig_viewpoint_scaled_to_another_size_keeps_the_projection(skeletons, studio_rig):
    view = viewpoint(320, 240, rig=studio_rig, name="cam0")
    room = RoomRenderer(view, body.load(), room=False)
    try:
        room.set_skeleton(skeletons[0])
        mask = room.masks({"h": room.avatar.slots_of("left_hand/palm")})["h"]
        ys, xs = np.nonzero(mask)
        full = studio_rig["cam0"].project(np.array([skeletons[0]["joints"]["left_hand"]]), distort=False)[0]
        expected = (full + 0.5) / 2 - 0.5   # pixel centres at integers, half the size
        assert math.hypot(xs.mean() - expected[0], ys.mean() - expected[1]) <= 2.0
    finally:
        room.close()


def door(angle_deg: float, hinge=(0.30, -0.60, 0.75), width=0.80, thickness=0.04, height=1.0) -> dict:
    """A door as the affordance engine draws it: one box part turned about its vertical hinge."""
    a = math.radians(angle_deg)
    centre = [hinge[0] + math.cos(a) * width / 2, hinge[1] + math.sin(a) * width / 2, hinge[2] + height / 2]
    return {"name": "door", "t_s": 0.0, "objects": {"door": {
        "kind": "door", "state": "idle", "held_by": None, "values": {"angle_deg": angle_deg},
        "parts": [{"name": "panel", "shape": "box", "size": [width, thickness, height], "position": centre,
                   "rotation": wxyz_about_z(a), "colour": [0.7, 0.5, 0.3, 1.0]}]}}}


@pytest.mark.parametrize("angle_deg", [0.0, 25.0, 60.0, 110.0])
def test_the_door_is_drawn_at_its_angle(angle_deg):
    top = Camera.look_at("top", (0.2, -0.6, 4.0), (0.2, -0.6, 0.0), image_size=(480, 480), focal_px=900.0,
                         up=(0.0, 1.0, 0.0))
    room = RoomRenderer(top, body.load(), room=False)
    try:
        scene = door(angle_deg)
        assert room.set_scene(scene) == []
        mask = room.masks({"door": room.parts.nodes_of("door/")})["door"]
        assert mask.sum() > 500
        part = scene["objects"]["door"]["parts"][0]
        corners = top.project(box_corners(part["size"], part["position"], part["rotation"]), distort=False)
        hull = np.zeros_like(mask, dtype=np.uint8)
        cv2.fillConvexPoly(hull, cv2.convexHull(np.round(corners).astype(np.int32)), 1)
        iou = (mask & hull.astype(bool)).sum() / (mask | hull.astype(bool)).sum()
        assert iou > 0.85, f"the door's pixels overlap its projected box only {iou:.2f}"
        ys, xs = np.nonzero(mask)           # the panel's long axis, in the world (top view: x right, y up)
        world = np.stack([xs, ys], axis=1).astype(np.float64)
        centred = world - world.mean(axis=0)
        axis = np.linalg.svd(centred, full_matrices=False)[2][0]
        drawn = math.degrees(math.atan2(-axis[1], axis[0])) % 180.0   # image y runs opposite to world y
        diff = abs((drawn - angle_deg % 180.0 + 90.0) % 180.0 - 90.0)
        assert diff < 2.0, f"door drawn at {drawn:.1f} deg, its angle is {angle_deg}"
    finally:
        room.close()


def test_frames_move_nodes_and_never_build_meshes(skeletons):
    room = RoomRenderer(viewpoint(160, 120), body.load())
    try:
        room.set_scene(door(10.0))
        room.set_skeleton(skeletons[0])
        first = room.render()
        built = room.pool.meshes_built
        for i, angle in enumerate([20.0, 40.0, 80.0]):
            room.set_scene(door(angle))
            room.set_skeleton(skeletons[(i + 1) % len(skeletons)])
            picture = room.render()
        assert room.pool.meshes_built == built, "a frame built a mesh"
        assert np.abs(picture.astype(int) - first.astype(int)).sum() > 0, "the picture did not change"
        room.set_scene(None)                 # everything gone: the parts are hidden, not removed
        room.set_skeleton(None)
        empty = room.render()
        room.set_scene(door(10.0))
        assert room.pool.meshes_built == built
        assert not np.array_equal(empty, room.render())
    finally:
        room.close()


def test_a_bad_part_is_reported_and_the_rest_drawn():
    room = RoomRenderer(viewpoint(160, 120), body.load(), room=False)
    try:
        scene = door(30.0)
        scene["objects"]["door"]["parts"].append({"name": "knob", "shape": "torus", "size": [1, 1, 1],
                                                  "position": [0, 0, 0], "rotation": [1, 0, 0, 0]})
        scene["objects"]["cup"] = {"parts": [{"name": "body", "shape": "cylinder", "size": [0.04, 0.04, float("nan")],
                                              "position": [0, -0.5, 0.8], "rotation": [1, 0, 0, 0]}]}
        problems = room.set_scene(scene)
        assert len(problems) == 2 and "torus" in problems[0] and "size" in problems[1]
        assert len(room.parts.nodes_of("door/")) == 1
    finally:
        room.close()


@pytest.mark.parametrize("shading", ["lambert", "pbr"])
def test_the_lean_pass_draws_what_pyrenders_own_pass_draws(skeletons, shading):
    """The same renderer drawing the same state with kagami's lean forward pass and with pyrender's
    own: every pixel equal (the room, the avatar, an opaque and a translucent part, the door turning),
    and the BGR picture is the RGB one with its channels swapped."""
    room = RoomRenderer(viewpoint(320, 240), body.load(), shading=shading)
    lean = room._lean
    assert lean is not None, "the lean pass is not in use with this pyrender"
    try:
        for i, angle in enumerate([10.0, 35.0, 70.0]):
            scene = door(angle)
            scene["objects"]["jug"] = {"parts": [{"name": "water", "shape": "cylinder", "size": [0.05, 0.05, 0.12],
                                                  "position": [0.1, -0.5, 0.8], "rotation": [1, 0, 0, 0],
                                                  "colour": [0.3, 0.5, 0.9, 0.5]}]}
            room.set_scene(scene)
            room.set_skeleton(skeletons[i])
            room._lean = lean
            ours = room.render()
            bgr = room.render(bgr=True)
            room._lean = None
            theirs = room.render()
            differ = int((ours != theirs).any(axis=2).sum())
            assert differ == 0, f"{shading}, door at {angle} deg: {differ} pixels differ from pyrender's pass"
            assert np.array_equal(bgr, ours[:, :, ::-1])
    finally:
        room.close()


def test_renderer_processes_share_one_shader_folder_and_leave_none_behind(tmp_path):
    """Every renderer process used to leave a new ``kagami-shaders-*`` folder in /tmp (hundreds
    after a day of runs); now every process finds the one folder of this content."""
    import os
    import subprocess
    import sys

    code = "from kagami.renderer.shading import lambert_shader_dir as d; print(d())"
    env = dict(os.environ, TMPDIR=str(tmp_path))
    folders = {subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                              check=True).stdout.strip() for _ in range(3)}
    assert len(folders) == 1
    folder = folders.pop()
    assert sorted(os.listdir(tmp_path)) == [os.path.basename(folder)], "a process left a folder of its own"
    from kagami.renderer.shading import LAMBERT_FRAG
    assert open(os.path.join(folder, "mesh.frag")).read() == LAMBERT_FRAG
    assert len(os.listdir(folder)) > 5, "pyrender's other shaders are beside it"
