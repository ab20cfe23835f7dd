"""Property: whatever the targets (in reach, far out, coincident, inside the torso, missing, NaN),
the skeleton is finite, every link is within 1 mm, and a frame returns within its caps."""
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from kagami.pose_synthesiser.synthesis import SWITCHES, PoseSynthesiser

FACE = np.array([0.0, -0.095, 1.21])
coord = st.floats(-1.0, 1.0, allow_nan=False)
vec = st.tuples(coord, coord, coord).map(np.array)


@st.composite
def point(draw, other=None):
    kind = draw(st.sampled_from(["reach", "far", "inside", "missing", "nan", "coincident", "shoulder"]))
    if kind == "reach":
        return np.array([0.0, -0.3, 0.9]) + draw(vec) * np.array([0.4, 0.25, 0.3])
    if kind == "far":
        d = draw(vec)
        return np.array([0.0, 0.0, 1.0]) + d / max(np.linalg.norm(d), 1e-3) * draw(st.floats(0.7, 50.0))
    if kind == "inside":
        return np.array([0.0, 0.0, 0.8]) + draw(vec) * np.array([0.1, 0.06, 0.2])
    if kind == "missing":
        return None
    if kind == "nan":
        return np.array([np.nan, 0.0, draw(coord)])
    if kind == "shoulder":
        return np.array([0.19, 0.0, 1.05]) + draw(vec) * 0.01
    return "coincident"


@st.composite
def frame(draw):
    left, right = draw(point()), draw(point())
    if isinstance(left, str):
        left = right if not isinstance(right, str) else np.array([0.0, -0.3, 0.9])
    if isinstance(right, str):
        right = left
    face = draw(st.one_of(st.none(), vec.map(lambda v: FACE + v * 0.15), vec.map(lambda v: FACE + v * 3.0)))
    return {"face": face, "left_hand": left, "right_hand": right}


def as_body(pts):
    return {"points": {k: None if v is None else {"position": [float(x) for x in v]} for k, v in pts.items()}}


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(frame(), min_size=1, max_size=4), st.booleans(), st.booleans(), st.booleans())
def test_any_targets_give_a_finite_exact_skeleton(frames, seated, estimate_height, beyond_paper):
    s = PoseSynthesiser({"seated": seated, "height_m": None if estimate_height else 1.7,
                         "max_iterations": 200, "time_cap_s": 0.02,
                         **{k: beyond_paper for k in SWITCHES}})
    for i, pts in enumerate(frames):
        out = s.step(as_body(pts), i * 0.2)
        assert out["iterations"] <= 200     # the cap (the time it takes is kagami bench pose's figure)
        P = s.sk.pose_array(out["joints"])
        assert np.all(np.isfinite(P))
        assert np.abs(s.sk.link_errors(P)).max() <= 1e-3
        assert 0 <= out["iterations"] <= 200
        assert out["residual_m"] <= 1e-3
        for link in out["links"].values():
            assert np.all(np.isfinite(link["position"])) and np.all(np.isfinite(link["rotation"]))
            assert abs(np.linalg.norm(link["rotation"]) - 1.0) < 1e-9


@pytest.mark.parametrize("beyond_paper", [False, True])
def test_a_long_random_walk_with_dropouts_stays_exact_and_settles(beyond_paper):
    """1000 frames of fast, jittery hands (about 3 cm a frame), lost hands and NaN: every frame
    finite and exact, and nearly every frame settles well before the cap (the paper's relaxation,
    and with every addition of config/skeleton.yaml's ``synthesis`` on)."""
    rng = np.random.default_rng(1)
    s = PoseSynthesiser({k: beyond_paper for k in SWITCHES})
    lh, rh, face = np.array([0.25, -0.35, 0.85]), np.array([-0.25, -0.35, 0.85]), FACE.copy()
    its, unsettled = [], 0
    for i in range(1000):
        lh = np.clip(lh + rng.normal(0, 0.01, 3), [-0.6, -0.9, 0.3], [0.8, 0.3, 1.6])
        rh = np.clip(rh + rng.normal(0, 0.01, 3), [-0.8, -0.9, 0.3], [0.6, 0.3, 1.6])
        face = np.clip(face + rng.normal(0, 0.002, 3), [-0.2, -0.3, 1.0], [0.2, 0.1, 1.3])
        pts = {"face": face, "left_hand": None if rng.random() < 0.05 else lh,
               "right_hand": None if rng.random() < 0.05 else rh}
        if rng.random() < 0.01:
            pts["left_hand"] = np.array([np.nan, 0.0, 0.0])
        out = s.step(as_body(pts), i / 30)
        P = s.sk.pose_array(out["joints"])
        assert np.all(np.isfinite(P)) and np.abs(s.sk.link_errors(P)).max() <= 1e-3
        its.append(out["iterations"])
        unsettled += not out["converged"]
    assert np.percentile(its, 95) < 40
    assert unsettled <= 5
