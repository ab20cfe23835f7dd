"""The studio's performer and scripts: skeleton, IK, scripted moments (kagami.studio.performer)."""
from __future__ import annotations

import numpy as np
import pytest

from kagami.studio.performer import LoopNoise, Performer, Skeleton, two_bone_ik
from kagami.studio.script import Script, door_knob, minimum_jerk
from kagami.studio.studio import SCENARIOS, Studio
from kagami.runtime.cameras import CameraRig
from kagami.runtime.errors import ConfigError
from kagami.runtime.paths import config_dir

DESK_Z, DESK_FRONT_Y = 0.72, -0.30


@pytest.fixture(scope="module")
def rig():
    return CameraRig.load(config_dir() / "cameras" / "studio.yaml")


def _times(script: Script, step_s: float = 0.1):
    return np.arange(0.0, script.duration_s, step_s)


@pytest.mark.parametrize("height", [1.70, 1.55])
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_links_keep_the_skeleton_lengths(scenario, height):
    sk = Skeleton.load(height)
    perf = Performer(Script.load(scenario), sk, seed=3)
    ref = Skeleton.load()
    for t in _times(perf.script, 0.25):
        pose = perf.pose_at(t)
        for (a, b), length in sk.lengths.items():
            assert np.linalg.norm(pose.joints[a] - pose.joints[b]) == pytest.approx(length, abs=1e-6)
            assert length == pytest.approx(ref.lengths[(a, b)] * height / 1.70)
        if height == 1.70:     # scripts are written for the reference performer; others reach
            assert pose.reach_error == {"left": 0.0, "right": 0.0}, f"unreachable at {t:.2f} s"
        np.testing.assert_allclose(pose.joints["pelvis"], sk.rest["pelvis"])      # seated


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_hands_stay_above_the_desk_and_out_of_the_body(scenario):
    perf = Performer(Script.load(scenario), seed=0)
    for t in _times(perf.script):
        pose = perf.pose_at(t)
        for side in ("left", "right"):
            hand = pose.points[f"{side}_hand"]
            if hand[1] < DESK_FRONT_Y:
                assert hand[2] > DESK_Z + 0.02, f"{side} hand in the desk at {t:.1f} s"
            # not inside the chest (an ellipsoid about the spine-neck midpoint)
            centre = pose.joints["spine"] + 0.55 * (pose.joints["neck"] - pose.joints["spine"])
            local = pose.torso.T @ (hand - centre) / np.array([0.17, 0.11, 0.20])
            assert np.linalg.norm(local) > 1.0, f"{side} hand inside the torso at {t:.1f} s"


def test_elbow_hangs_as_gravity_would():
    shoulder = np.array([-0.19, 0.0, 1.05])
    outward = np.array([-1.0, 0.0, 0.0])     # the right arm's own side
    back = np.array([0.0, 1.0, 0.0])
    for target in ([-0.12, -0.50, 0.95], [-0.30, -0.35, 0.80], [0.10, -0.30, 0.90]):
        target = np.asarray(target)
        elbow, hand, err = two_bone_ik(shoulder, target, 0.291, 0.271, outward, back)
        assert err == 0.0
        np.testing.assert_allclose(hand, target)
        assert np.linalg.norm(elbow - shoulder) == pytest.approx(0.291)
        assert np.linalg.norm(hand - elbow) == pytest.approx(0.271)
        # among all elbows on the IK circle, this one is within 2 cm of the lowest
        u = (target - shoulder) / np.linalg.norm(target - shoulder)
        lows = []
        for a in np.linspace(0, 2 * np.pi, 361):
            e, _, _ = two_bone_ik(shoulder, target, 0.291, 0.271, outward, back, np.degrees(a))
            lows.append(e[2])
        assert elbow[2] - min(lows) < 0.02
        off_axis = (elbow - shoulder) - u * ((elbow - shoulder) @ u)
        assert off_axis[2] < 0                    # below the shoulder-hand line
        assert off_axis @ outward > -0.01         # and not tucked inward
    # out of reach: the hand stops on the line, the error says by how much
    _, hand, err = two_bone_ik(shoulder, shoulder + [0, -1.0, 0], 0.291, 0.271, outward, back)
    assert err == pytest.approx(1.0 - 0.562, abs=1e-3)
    assert np.linalg.norm(hand - shoulder) == pytest.approx(0.562, abs=1e-3)


def test_idle_sway_is_small_seeded_and_loops():
    script = Script.load("tea")
    a, b, still = Performer(script, seed=1), Performer(script, seed=2), Performer(script, sway=0.0)
    pa, pb, ps = a.pose_at(1.0), b.pose_at(1.0), still.pose_at(1.0)
    moved = np.linalg.norm(pa.points["face"] - ps.points["face"])
    assert 1e-4 < moved < 0.03
    assert np.linalg.norm(pa.points["face"] - pb.points["face"]) > 1e-4
    noise = LoopNoise(np.random.default_rng(0), 4, 32.0)
    np.testing.assert_allclose(noise(3.3), noise(3.3 + 32.0), atol=1e-9)
    assert minimum_jerk(0.0) == 0.0 and minimum_jerk(1.0) == 1.0 and minimum_jerk(0.5) == 0.5


def test_door_hand_follows_the_hinge_arc():
    script = Script.load("door")
    perf = Performer(script, seed=0)
    door = script.objects["door"]
    radius = np.hypot(door["knob_radius"], door["knob_standoff"] + 0.03)
    for phase, t0, t1 in script.phase_intervals():
        if phase not in ("open_door", "close_door"):
            continue
        for t in np.linspace(t0, t1, 12):
            hand = perf.pose_at(t).points["left_hand"]
            d = hand[:2] - np.asarray(door["hinge"][:2])
            assert np.linalg.norm(d) == pytest.approx(radius, abs=0.012)
    knob, axes = door_knob(door, 100.0)
    np.testing.assert_allclose(axes.T @ axes, np.eye(3), atol=1e-12)
    assert knob[1] > door["hinge"][1]         # opened toward the user


def test_turntable_panel_is_held_and_turned():
    script = Script.load("turntable")
    perf = Performer(script, seed=0)
    angles = []
    for t in _times(script, 0.2):
        pose = perf.pose_at(t)
        R = pose.panel["rotation"]
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-9)
        assert np.linalg.det(R) == pytest.approx(1.0)
        # config/panel.yaml's angle: from h = normalise(Z x n) to the panel x, about n
        n = R[:, 2]
        h = np.cross([0, 0, 1.0], n)
        h /= np.linalg.norm(h)
        angle = np.degrees(np.arctan2(np.cross(h, R[:, 0]) @ n, h @ R[:, 0]))
        assert angle == pytest.approx(pose.panel["angle_deg"], abs=1e-6)
        assert n[1] < -0.5                        # faces the cameras
        for side, sign in (("left", 1), ("right", -1)):
            local = R.T @ (pose.points[f"{side}_hand"] - pose.panel["position"])
            assert sign * local[0] == pytest.approx(0.14, abs=0.01)
        angles.append(pose.panel["angle_deg"])
    assert max(angles) == pytest.approx(60.0, abs=0.5) and min(angles) == pytest.approx(-60.0, abs=0.5)


def test_scripts_name_the_objects_they_reach_for():
    want = {"tea": {"shelf", "teapot", "cup"}, "handshake": {"robot", "robot_hand"},
            "door": {"cabinet", "door"}, "turntable": {"turntable"}}
    for scenario, names in want.items():
        script = Script.load(scenario)
        assert names <= set(script.objects)
        assert 20.0 <= script.duration_s <= 40.0


def _runs(flags, dt):
    out, start = [], None
    for k, f in enumerate(list(flags) + [False]):
        if f and start is None:
            start = k
        if not f and start is not None:
            out.append((start * dt, (k - start) * dt))
            start = None
    return out


@pytest.fixture(scope="module")
def moments(rig):
    """Per scenario: per sampled frame (phase, crossed, hand over face, hand out of a view)."""
    out = {}
    for scenario in SCENARIOS:
        studio = Studio(rig, scenario=scenario, seed=0, noise=False)
        rows = []
        for i in range(0, studio.n_frames, 6):
            frame = studio.frame(i)
            labels = studio.part_masks(i)
            p = frame.truth["points"]
            crossed, over, out_l, out_r = True, False, False, False
            for cam in rig:
                px = cam.project(np.array([p["face"], p["left_hand"], p["right_hand"]]))
                crossed &= bool(px[1, 0] < px[2, 0])       # the left hand left of the right one
                u, v = np.rint(px[0]).astype(int)
                w, h = cam.image_size
                over |= bool(0 <= u < w and 0 <= v < h and labels[cam.name][v, u] in (2, 3))
                inside = cam.in_image(px)
                out_l |= not inside[1]
                out_r |= not inside[2]
            rows.append((frame.truth["phase"], crossed, over, out_l, out_r))
        out[scenario] = (rows, 6 / studio.fps)
    return out


def test_hands_cross_pass_the_face_and_leave_the_view(moments):
    """Across the scripts each moment lasts >= 1 s at least twice; tea has all three; and while
    the truth names a moment, it is happening in the images."""
    totals = {"cross": 0, "hand_over_face": 0, "out": 0}
    for scenario, (rows, dt) in moments.items():
        cols = list(zip(*rows))
        long = {"cross": _runs(cols[1], dt), "hand_over_face": _runs(cols[2], dt),
                "out": _runs(np.array(cols[3]) | np.array(cols[4]), dt)}
        for k, runs in long.items():
            n = sum(1 for _, length in runs if length >= 1.0)
            totals[k] += n
            if scenario == "tea":
                assert n >= 1, f"tea has no {k} of a second or more"
        for phase, crossed, over, out_l, out_r in rows:
            assert crossed or phase != "cross"
            assert over or phase != "hand_over_face"
            assert out_l or phase != "left_hand_out"
            assert out_r or phase != "right_hand_out"
    assert all(n >= 2 for n in totals.values()), totals
    phases = {row[0] for rows, _ in moments.values() for row in rows}
    assert {"cross", "hand_over_face", "left_hand_out", "right_hand_out"} <= phases


@pytest.mark.parametrize("broken, match", [
    ({"keys": [{"t": 0, "left": {"at": [0, 0, 1]}, "right": {"at": [0, 0, 1]}}, {"t": 0}]}, "increasing"),
    ({"keys": [{"t": 0, "left": {"at": [0, 0, 1]}}]}, "both hands"),
    ({"keys": [{"t": 0, "left": {"at": [0, 0, 1]}, "right": {"at": [0, 0, 1]}}, {"t": 5}]}, "duration_s"),
    ({"keys": [{"t": 0, "left": {"at": [0, 1]}, "right": {"at": [0, 0, 1]}}, {"t": 10}]}, r"\[x, y, z\]"),
    ({"keys": [{"t": 0, "left": {"at": [0, 0, 1], "from": "moon"}, "right": {"at": [0, 0, 1]}},
               {"t": 10}]}, "from"),
])
def test_bad_scripts_are_refused_clearly(broken, match):
    doc = {"name": "x", "duration_s": 10.0, **broken}
    with pytest.raises(ConfigError, match=match):
        Script(doc, source="x.yaml")
    with pytest.raises(ConfigError, match="no studio script"):
        Script.load("karaoke")
