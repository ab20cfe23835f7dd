"""Marker panel pose: both estimators against known poses, the angle definition, bad input."""
import numpy as np
import pytest

from kagami.runtime.errors import MessageError
from kagami.runtime.paths import config_dir
from kagami.triangulator.panel import (PanelEstimator, PanelModel, angle_about_normal, kabsch,
                                       parse_markers)


@pytest.fixture(scope="module")
def model():
    return PanelModel.load(config_dir() / "panel.yaml")


def panel_rotation(angle_deg, tilt_deg):
    """Panel standing on the table facing the cameras (-Y), leaning back by tilt, turned by angle."""
    t = np.radians(tilt_deg)
    n = np.array([0.0, -np.cos(t), np.sin(t)])
    h = np.cross([0, 0, 1.0], n)
    h /= np.linalg.norm(h)
    a = np.radians(angle_deg)
    x = np.cos(a) * h + np.sin(a) * np.cross(n, h)
    return np.stack([x, np.cross(n, x), n], axis=1)


def synth_views(rig, model, R, p, noise_px, rng):
    return {c.name: {mid: c.project(cs @ R.T + p) + rng.normal(0, noise_px, (4, 2))
                     for mid, cs in model.corners.items()} for c in rig}


def test_model_corners_follow_panel_yaml(model):
    assert sorted(model.corners) == [3, 7]
    c = model.corners[3]
    assert np.allclose(c[0], [-0.10, 0.04, 0]) and np.allclose(c[2], [-0.02, -0.04, 0])


def test_angle_definition():
    assert angle_about_normal(panel_rotation(0, 20)) == pytest.approx(0, abs=1e-9)
    assert angle_about_normal(panel_rotation(35, 20)) == pytest.approx(35)
    assert angle_about_normal(panel_rotation(-120, 0)) == pytest.approx(-120)
    flat = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]])  # lying flat, x along world +Y
    assert angle_about_normal(flat) == pytest.approx(90)


def test_kabsch_recovers_a_rigid_motion():
    rng = np.random.default_rng(0)
    P = rng.normal(size=(8, 3))
    R = panel_rotation(40, 30)
    Rf, p = kabsch(P, P @ R.T + [1, 2, 3])
    assert np.allclose(Rf, R) and np.allclose(p, [1, 2, 3])


@pytest.mark.parametrize("method", ["triangulate", "pnp"])
def test_pose_and_angle_accuracy(rig2, model, method):
    rng = np.random.default_rng(1)
    est = PanelEstimator(list(rig2), model, method=method)
    angle_err, pos_err = [], []
    for _ in range(100):
        ang = rng.uniform(-90, 90)
        R = panel_rotation(ang, rng.uniform(10, 40))
        p = np.array([rng.uniform(-0.1, 0.1), -0.45, 0.80])
        pose = est.estimate(synth_views(rig2, model, R, p, 0.3, rng))
        angle_err.append(abs((pose.angle_deg - ang + 180) % 360 - 180))
        pos_err.append(np.linalg.norm(pose.position - p))
        assert pose.views == ["cam0", "cam1"] and pose.method == method
    print(f"panel {method}: angle error mean {np.mean(angle_err):.3f} deg, p95 "
          f"{np.percentile(angle_err, 95):.3f} deg, position {1000 * np.mean(pos_err):.2f} mm")
    assert np.mean(angle_err) < (0.3 if method == "triangulate" else 0.5)
    assert np.mean(pos_err) < 0.005


def test_one_view_falls_back_to_pnp(rig2, model):
    rng = np.random.default_rng(2)
    R, p = panel_rotation(25, 20), np.array([0.0, -0.45, 0.8])
    views = synth_views(rig2, model, R, p, 0.2, rng)
    pose = PanelEstimator(list(rig2), model).estimate({"cam1": views["cam1"]})
    assert pose.method == "pnp" and pose.views == ["cam1"]
    assert pose.angle_deg == pytest.approx(25, abs=1.0)
    one_marker = {"cam0": {7: views["cam0"][7]}, "cam1": {7: views["cam1"][7]}}
    pose = PanelEstimator(list(rig2), model).estimate(one_marker)
    assert pose.method == "triangulate" and pose.angle_deg == pytest.approx(25, abs=1.0)
    assert PanelEstimator(list(rig2), model).estimate({}) is None


def test_parse_markers_checks_the_body():
    body = {"camera": "cam0", "markers": [{"id": 3, "corners": [[0, 0], [1, 0], [1, 1], [0, 1]]},
                                          {"id": 12, "corners": [[0, 0]] * 4}]}
    assert list(parse_markers(body, [3, 7])) == [3]
    with pytest.raises(MessageError, match="4 finite"):
        parse_markers({"markers": [{"id": 3, "corners": [[0, 0]] * 3}]}, [3])
    with pytest.raises(MessageError, match="no 'markers' list"):
        parse_markers({"camera": "cam0"}, [3])
    with pytest.raises(MessageError, match="malformed marker"):
        parse_markers({"markers": [{"corners": []}]}, [3])
