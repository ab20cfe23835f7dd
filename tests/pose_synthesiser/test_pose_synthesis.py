"""The synthesiser core on hard inputs: out of reach, lost hands, coincident targets, the torso."""
import numpy as np
import pytest

from kagami.pose_synthesiser.synthesis import PoseSynthesiser, parse_points
from kagami.runtime.errors import ConfigError, MessageError

FACE = [0.0, -0.095, 1.21]


def body(left=(0.25, -0.35, 0.85), right=(-0.25, -0.35, 0.85), face=FACE, postures=None):
    pts = {n: (None if p is None else {"position": list(p), "residual_px": 0.5, "views": ["cam0", "cam1"],
                                       "confidence": 0.9})
           for n, p in (("face", face), ("left_hand", left), ("right_hand", right))}
    out = {"points": pts}
    if postures is not None:
        out["postures"] = postures
    return out


def links_ok(out, sk):
    P = sk.pose_array(out["joints"])
    assert np.all(np.isfinite(P))
    assert np.abs(sk.link_errors(P)).max() <= 1e-3
    return P


def test_a_plain_frame():
    s = PoseSynthesiser({"height_m": 1.7})
    out = s.step(body(), 0.0)
    P = links_ok(out, s.sk)
    assert out["converged"]
    assert out["flags"]["left_hand"] == {"tracked": True, "reached": True, "holding": False}
    np.testing.assert_allclose(P[s.ix["left_hand"]], [0.25, -0.35, 0.85], atol=1e-9)
    assert out["postures"] == {"left_hand": "relaxed", "right_hand": "relaxed"}
    assert set(out["links"]) == set(s.sk.links)
    np.testing.assert_allclose(P[s.ix["head"]], [0.0, 0.0, 1.22], atol=0.01)


def test_target_beyond_reach_stretches_and_is_flagged():
    s = PoseSynthesiser({"height_m": 1.7})
    far = np.array([0.4, -3.0, 1.2])
    for i in range(3):
        out = s.step(body(left=far), i / 30)
    P = links_ok(out, s.sk)
    assert out["flags"]["left_hand"]["reached"] is False
    arm = P[s.ix["left_hand"]] - P[s.ix["left_shoulder"]]
    to = far - P[s.ix["left_shoulder"]]
    assert np.linalg.norm(arm) > 0.97 * (0.291 + 0.271)
    assert arm @ to / np.linalg.norm(arm) / np.linalg.norm(to) > 0.98


def test_lost_hand_holds_then_hangs():
    s = PoseSynthesiser({"height_m": 1.7, "hold_s": 0.5})
    s.step(body(left=(0.2, -0.4, 1.0)), 0.0)
    held = s.step(body(left=None), 0.3)
    P = links_ok(held, s.sk)
    assert held["flags"]["left_hand"] == {"tracked": False, "reached": True, "holding": True}
    np.testing.assert_allclose(P[s.ix["left_hand"]], [0.2, -0.4, 1.0], atol=1e-9)
    hung = s.step(body(left=None), 0.8)
    P = links_ok(hung, s.sk)
    assert hung["flags"]["left_hand"] == {"tracked": False, "reached": False, "holding": False}
    assert P[s.ix["left_hand"], 2] < P[s.ix["left_shoulder"], 2] - 0.45
    back = s.step(body(left=(0.2, -0.4, 1.0)), 0.9)
    assert back["flags"]["left_hand"]["tracked"] and back["flags"]["left_hand"]["reached"]


def test_coincident_targets_give_a_sane_pose():
    s = PoseSynthesiser({"height_m": 1.7})
    p = (0.0, -0.35, 0.9)
    out = s.step(body(left=p, right=p), 0.0)
    P = links_ok(out, s.sk)
    assert P[s.ix["left_elbow"], 0] > 0.05 and P[s.ix["right_elbow"], 0] < -0.05   # each on its side


def test_target_inside_the_torso_is_moved_out():
    s = PoseSynthesiser({"height_m": 1.7})
    out = s.step(body(left=(0.0, 0.0, 0.9)), 0.0)
    P = links_ok(out, s.sk)
    assert out["flags"]["left_hand"]["reached"] is False
    hand = P[s.ix["left_hand"]]
    assert np.hypot(hand[0] / 0.17, hand[1] / 0.11) >= 0.99
    assert hand[1] < -0.1                             # on the axis: moved out to the front


@pytest.mark.parametrize("bad", [[np.nan, 0, 1], [np.inf, 0, 1], [1e9, 0, 0]])
def test_non_finite_points_are_not_seen(bad):
    pts = parse_points({"face": {"position": bad}, "left_hand": None})
    assert pts == {"face": None, "left_hand": None, "right_hand": None}
    s = PoseSynthesiser({"height_m": 1.7})
    out = s.step(body(left=bad, face=bad), 0.0)
    links_ok(out, s.sk)
    assert out["flags"]["left_hand"]["tracked"] is False and out["flags"]["face"]["tracked"] is False


@pytest.mark.parametrize("points", [None, [1, 2], {"face": {"position": [1, 2]}}, {"left_hand": {"position": "x"}}])
def test_malformed_points_raise_a_message_error(points):
    with pytest.raises(MessageError, match="points"):
        PoseSynthesiser({"height_m": 1.7}).step({"points": points}, 0.0)


def test_postures_are_carried_and_bad_names_reported():
    s = PoseSynthesiser({"height_m": 1.7})
    out = s.step(body(postures={"left_hand": "grasp", "right_hand": "open"}), 0.0)
    assert out["postures"] == {"left_hand": "grasp", "right_hand": "open"}
    assert out["fingers"]["left_hand"]["index"][0] > out["fingers"]["right_hand"]["index"][0]
    out = s.step(body(postures={"left_hand": "wave", "right_hand": "pinch"}), 0.1)
    assert out["postures"] == {"left_hand": "grasp", "right_hand": "pinch"}
    assert s.problems and "wave" in s.problems[0]
    out = s.step(body(), 0.2)                         # effectors carry no postures: keep them
    assert out["postures"] == {"left_hand": "grasp", "right_hand": "pinch"}


def test_face_lost_holds_the_head():
    s = PoseSynthesiser({"height_m": 1.7})
    first = s.step(body(face=(0.05, -0.12, 1.19)), 0.0)
    out = s.step(body(face=None), 1.0)
    assert out["flags"]["face"] == {"tracked": False, "holding": True}
    np.testing.assert_allclose(out["joints"]["head"], first["joints"]["head"], atol=1e-6)


def test_height_is_estimated_then_frozen():
    s = PoseSynthesiser({"height_window_s": 1.0})
    f = 1.85 / 1.70
    for i in range(40):
        out = s.step(body(left=np.array([0.25, -0.35, 0.85]) * f, right=np.array([-0.25, -0.35, 0.85]) * f,
                          face=np.array(FACE) * f), i / 30)
    assert s.estimator.frozen
    assert out["height_m"] == pytest.approx(1.85, abs=0.02)
    links_ok(out, s.sk)


def test_unknown_option_is_refused():
    with pytest.raises(ConfigError, match="unknown"):
        PoseSynthesiser({"gravity": 1.0})


@pytest.mark.parametrize("options", [{"stiffness": 0.0}, {"max_iterations": "many"}, {"hold_s": -1},
                                     {"skeleton": "no_such_skeleton.yaml"}])
def test_bad_option_values_are_config_errors(options):
    with pytest.raises(ConfigError):
        PoseSynthesiser(options)
