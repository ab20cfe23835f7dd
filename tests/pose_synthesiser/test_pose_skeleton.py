"""The skeleton model: loading, scaling, the trued-up rest pose, the height estimate."""
import numpy as np
import pytest

from kagami.runtime import body as skeleton
from kagami.runtime.errors import ConfigError


def test_load_has_every_joint_and_exact_rest_lengths():
    sk = skeleton.load()
    for name in skeleton.REQUIRED_JOINTS:
        assert name in sk.index
    assert sk.rest.shape == (sk.n_joints, 3)
    assert np.abs(sk.link_errors(sk.rest)).max() < 1e-12
    assert sk.height_m == pytest.approx(1.70)


def test_scaling_is_linear():
    sk = skeleton.load()
    big = sk.scaled(1.87)
    assert big.scale == pytest.approx(1.1)
    np.testing.assert_allclose(big.lengths, sk.lengths * 1.1)
    np.testing.assert_allclose(big.rest, sk.rest * 1.1)
    np.testing.assert_allclose(big.offsets["face"][1], sk.offsets["face"][1] * 1.1)
    assert big.body["torso_half_width"] == pytest.approx(sk.body["torso_half_width"] * 1.1)


@pytest.mark.parametrize("height", [0.2, 3.0, float("nan")])
def test_implausible_height_is_refused(height):
    with pytest.raises(ConfigError, match="height"):
        skeleton.load().scaled(height)


def test_malformed_file_names_the_problem(tmp_path):
    bad = tmp_path / "skeleton.yaml"
    bad.write_text("reference_height_m: 1.7\njoints: {head: [0, 0, 1]}\nlinks: []\nmeasured_points: {}\n")
    with pytest.raises(ConfigError, match="lacks"):
        skeleton.load(bad)
    with pytest.raises(ConfigError, match="missing.yaml: the skeleton not found"):
        skeleton.load(tmp_path / "missing.yaml")


def rot_x(deg):
    a = np.radians(deg)
    return np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])


@pytest.mark.parametrize("seated", [True, False])
def test_height_estimate_from_the_face_freezes(seated):
    sk = skeleton.load()
    est = skeleton.HeightEstimator(sk, window_s=2.0, seated=seated)
    rng = np.random.default_rng(3)
    f = 1.80 / 1.70
    pelvis = sk.rest[sk.index["pelvis"]] * f
    face = (sk.rest[sk.index["head"]] + np.array([0.0, -0.095, -0.01])) * f
    for i in range(90):                         # a 1.80 m user leaning forward at times (about the pelvis)
        lean = 12.0 * abs(np.sin(i / 10)) if seated else 0.0
        est.update(i / 30, pelvis + rot_x(lean) @ (face - pelvis) + rng.normal(0, 0.003, 3))
    assert est.frozen
    assert est.height_m == pytest.approx(1.80, abs=0.02)
    assert est.update(10.0, face * 2) == est.height_m          # frozen: no longer moves


def test_height_estimate_ignores_missing_faces():
    est = skeleton.HeightEstimator(skeleton.load())
    assert est.update(0.0, None) == pytest.approx(1.70)
    assert est.update(0.1, np.array([np.nan, 0, 1])) == pytest.approx(1.70)
    assert not est.frozen
