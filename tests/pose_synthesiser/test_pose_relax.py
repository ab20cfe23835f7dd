"""The relaxation (paper §2.2 eq. 1-2) and its constraints, on hand-made inputs."""

import numpy as np
import pytest

from kagami.runtime import body as skeleton
from kagami.pose_synthesiser.relax import RelaxParams, Relaxer, body_frame

SK = skeleton.load()
IX = SK.index


def pins(left=(0.25, -0.35, 0.85), right=(-0.25, -0.35, 0.85), head=None, seated=True):
    out = {IX["head"]: SK.rest[IX["head"]] if head is None else np.asarray(head, float)}
    if seated:
        out[IX["pelvis"]] = SK.rest[IX["pelvis"]]
    for name, p in (("left_hand", left), ("right_hand", right)):
        if p is not None:
            out[IX[name]] = np.asarray(p, float)
    return out


def lowest_on_circle(shoulder, hand, l1, l2, g):
    """The point of the elbow's circle lowest along gravity direction g."""
    a = hand - shoulder
    d = np.linalg.norm(a)
    a /= d
    x = (d * d + l1 * l1 - l2 * l2) / (2 * d)
    c = shoulder + x * a
    gp = g - (g @ a) * a
    return c + np.sqrt(l1 * l1 - x * x) * gp / np.linalg.norm(gp)


def test_pins_hold_and_links_are_exact():
    res = Relaxer(SK).solve(SK.rest, pins())
    assert res.converged and res.residual_m <= 1e-3
    np.testing.assert_allclose(res.pose[IX["left_hand"]], [0.25, -0.35, 0.85], atol=1e-9)
    np.testing.assert_allclose(res.pose[IX["pelvis"]], SK.rest[IX["pelvis"]], atol=1e-9)


def test_plain_gravity_hangs_the_elbow_lowest():
    """With no outward lean of the elbow's weight, the elbow settles at its circle's lowest point."""
    r = Relaxer(SK, RelaxParams(elbow_out=0.0, elbow_back=0.0, settle_m=1e-5, max_iterations=2000))
    for left in [(0.25, -0.35, 0.85), (0.1, -0.4, 1.0), (0.35, -0.2, 0.75)]:
        P = r.solve(SK.rest, pins(left=left)).pose
        want = lowest_on_circle(P[IX["left_shoulder"]], P[IX["left_hand"]], 0.291, 0.271, np.array([0, 0, -1.0]))
        assert np.linalg.norm(P[IX["left_elbow"]] - want) < 0.003


def test_elbow_weight_leans_outward_and_back():
    r = Relaxer(SK, RelaxParams(settle_m=1e-5, max_iterations=2000))
    P = r.solve(SK.rest, pins()).pose
    left, fwd, _ = (np.array(v) for v in body_frame(P[IX["pelvis"]], P[IX["head"]], (0, -1, 0)))
    for side, sign in (("left", 1), ("right", -1)):
        g = np.array([0, 0, -1.0]) + r.p.elbow_out * sign * left - r.p.elbow_back * fwd
        want = lowest_on_circle(P[IX[f"{side}_shoulder"]], P[IX[f"{side}_hand"]], 0.291, 0.271, g)
        assert np.linalg.norm(P[IX[f"{side}_elbow"]] - want) < 0.003
    assert P[IX["left_elbow"], 0] > P[IX["left_shoulder"], 0] - 0.02     # not tucked inward


def test_spring_signs_pull_stretched_links_together():
    """The loop alone (no final projection) shortens stretched links: docs/design.md §1.3's sign note."""
    stretched = SK.rest * 1.15
    r = Relaxer(SK, RelaxParams(final_projection=False, gravity_step=0.0, max_iterations=100, settle_m=1e-7))
    res = r.solve(stretched, {IX["pelvis"]: SK.rest[IX["pelvis"]]})
    assert np.abs(SK.link_errors(stretched)).max() > 0.04
    assert res.residual_m < 0.002


def test_missing_hand_hangs_from_its_shoulder():
    P = Relaxer(SK).solve(SK.rest, pins(left=None)).pose
    s, h = P[IX["left_shoulder"]], P[IX["left_hand"]]
    assert h[2] < s[2] - 0.5                   # hangs nearly straight down
    assert np.hypot(*(h - s)[:2]) < 0.15


def test_unseated_torso_hangs_from_the_head():
    head = SK.rest[IX["head"]] + np.array([0.1, -0.05, 0.0])
    r, P = Relaxer(SK), SK.rest
    for _ in range(3):                           # a few frames: the pendulum settles, warm-started
        P = r.solve(P, pins(left=None, right=None, head=head, seated=False)).pose
    below = P[IX["pelvis"]] - head
    assert abs(below[0]) < 0.02 and abs(below[1]) < 0.02 and below[2] < -0.6


def test_seated_head_is_put_on_the_torso_sphere():
    far = SK.rest[IX["head"]] + np.array([0.0, -0.3, 0.3])
    res = Relaxer(SK).solve(SK.rest, pins(head=far))
    assert res.residual_m < 1e-6
    assert np.linalg.norm(res.pose[IX["head"]] - res.pose[IX["pelvis"]]) == pytest.approx(0.67, abs=1e-6)


def test_backward_elbow_is_flipped_to_the_natural_side():
    init = SK.rest.copy()
    hand = np.array([0.22, -0.45, 0.95])
    s = init[IX["left_shoulder"]]
    mid = (s + hand) / 2
    init[IX["left_elbow"]] = mid + np.array([0, -0.1, 0.15])      # bent forward-up: hyperextended
    P = Relaxer(SK).solve(init, pins(left=hand)).pose
    assert P[IX["left_elbow"], 2] < mid[2]                         # now below the shoulder-hand line


def test_free_elbows_and_hands_stay_out_of_the_torso():
    r = Relaxer(SK)
    init = SK.rest.copy()
    init[IX["left_elbow"]] = [0.0, -0.02, 0.8]                    # inside the torso
    P = r.solve(init, pins(left=(0.05, -0.3, 0.8), right=None)).pose
    left, fwd, up = (np.array(v) for v in body_frame(P[IX["pelvis"]], P[IX["head"]], (0, -1, 0)))
    for j in ("left_elbow", "right_elbow", "right_hand"):
        rel = P[IX[j]] - P[IX["pelvis"]]
        e = (rel @ left / r.torso_ab[0]) ** 2 + (rel @ fwd / r.torso_ab[1]) ** 2
        height = (P[IX["neck"]] - P[IX["pelvis"]]) @ up
        assert e >= 0.999 or not 0 < rel @ up < height, j


def test_soft_target_stretches_the_arm_toward_it():
    far = np.array([0.3, -1.5, 1.0])
    res = Relaxer(SK).solve(SK.rest, pins(left=None), soft={IX["left_hand"]: far})
    P = res.pose
    arm = P[IX["left_hand"]] - P[IX["left_shoulder"]]
    assert np.linalg.norm(arm) > 0.55                              # nearly straight
    towards = (far - P[IX["left_shoulder"]]) / np.linalg.norm(far - P[IX["left_shoulder"]])
    assert arm @ towards / np.linalg.norm(arm) > 0.98
    assert res.residual_m < 1e-3


def test_time_cap_bounds_the_solve():
    r = Relaxer(SK, RelaxParams(max_iterations=10**6, settle_m=0.0, time_cap_s=0.01))
    res = r.solve(SK.rest, pins())
    assert res.iterations < 10**6        # the time cap stopped it, not the iteration cap
    assert not res.settled and res.residual_m < 1e-3


def test_warm_start_needs_fewer_sweeps():
    r = Relaxer(SK)
    cold = r.solve(SK.rest, pins())
    warm = r.solve(cold.pose, pins(left=(0.252, -0.352, 0.85)))
    assert warm.iterations < cold.iterations


def test_nothing_pinned_does_not_fall_away():
    P = SK.rest
    r = Relaxer(SK)
    for _ in range(5):
        P = r.solve(P, {}).pose
    np.testing.assert_allclose(P[IX["pelvis"]], SK.rest[IX["pelvis"]])
    assert np.abs(SK.link_errors(P)).max() < 1e-9
