"""Drawing of the synthetic studio: projection of the ellipsoids, depth, the room, the panel."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from kagami.studio.bench import main as bench_main
from kagami.studio.draw import Ellipsoid, ViewRenderer
from kagami.studio.draw_room import render_room
from kagami.studio.studio import Studio, load_scene
from kagami.runtime.cameras import Camera, CameraRig
from kagami.runtime.paths import config_dir


@pytest.fixture(scope="module")
def rig():
    return CameraRig.load(config_dir() / "cameras" / "studio.yaml")


@pytest.fixture(scope="module")
def scene():
    return load_scene()


def _fixed_skin_rule(bgr: np.ndarray) -> np.ndarray:
    ycrcb = cv2.cvtColor(bgr, cv2.COLOR_BGR2YCrCb)
    return cv2.inRange(ycrcb, (0, 133, 77), (255, 173, 127)) > 0


def test_ellipsoids_project_centred_with_their_area(rig, scene):
    """Random hand- and face-sized ellipsoids anywhere in the picture (lens distortion included):
    the drawn region's centroid is within 0.15 px of Camera.project(centre), its area within 2 %
    of the analytic ellipse."""
    cam = rig["cam0"]
    rng = np.random.default_rng(11)
    view = ViewRenderer(cam, render_room(cam, {"planes": []}, scene["light"]), scene["light"])
    errors = []
    for _ in range(60):
        px = rng.uniform([60, 60], [580, 420])
        depth = rng.uniform(0.8, 1.6)
        ray = np.append(cam.undistort(px[None])[0], 1.0) * depth
        centre = cam.R.T @ (ray - cam.t)
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        axes = q * rng.uniform(0.02, 0.08, size=3)
        _, labels, areas, centres = view.render([Ellipsoid(centre, axes, np.float32([140, 170, 222]), 2)])
        ys, xs = np.nonzero(labels == 2)
        assert len(xs) == pytest.approx(areas[2], rel=0.02)
        errors.append(np.hypot(xs.mean() - centres[2][0], ys.mean() - centres[2][1]))
        np.testing.assert_allclose(centres[2], cam.project(centre[None])[0], atol=1e-9)
    assert max(errors) < 0.15, f"max centroid error {max(errors):.3f} px"


def test_the_desk_hides_what_is_below_its_top(rig, scene):
    cam = rig["cam0"]
    view = ViewRenderer(cam, render_room(cam, scene["room"], scene["light"]), scene["light"])
    skin = np.float32([140, 170, 222])
    ball = np.eye(3) * 0.04
    _, below, _, _ = view.render([Ellipsoid(np.array([0.0, -0.5, 0.64]), ball, skin, 3)])
    _, above, _, _ = view.render([Ellipsoid(np.array([0.0, -0.5, 0.78]), ball, skin, 3)])
    _, behind, _, _ = view.render([Ellipsoid(np.array([0.0, 0.0, 0.45]), ball, skin, 3)])
    assert (below == 3).sum() == 0
    assert (above == 3).sum() > 500
    assert (behind == 3).sum() == 0                      # behind the desk's front edge, low


def test_clutter_fires_a_fixed_skin_rule_and_the_wall_barely(rig, scene):
    for cam in rig:
        room = render_room(cam, scene["room"], scene["light"])
        fired = _fixed_skin_rule(room.image)
        rates = {}
        for k, name in enumerate(room.names):
            mask = room.object_ids == k
            if mask.sum() > 200:
                rates[name] = fired[mask].mean()
        for name in ("desk", "wooden_box", "cardboard_box", "beige_mug", "shelf_side"):
            if name in rates:
                assert rates[name] > 0.6, (cam.name, name, rates[name])
        assert {"desk", "shelf_side"} <= set(rates)
        assert rates["back_wall"] < 0.1
        for name in ("poster", "binder", "plant", "side_cabinet"):
            assert rates.get(name, 0.0) < 0.05, (cam.name, name)


def test_panel_markers_are_detectable_where_the_truth_says(rig):
    studio = Studio(rig, scenario="turntable", seed=0)
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    detector = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50), params)
    errors, views = [], 0
    for i in range(0, studio.n_frames, 24):
        frame = studio.frame(i)
        for cam in rig:
            views += 2
            corners, ids, _ = detector.detectMarkers(frame.images[cam.name])
            for c, marker_id in zip(corners, [] if ids is None else ids.ravel()):
                true = cam.project(np.array(frame.truth["panel"]["markers"][str(marker_id)]))
                errors.append(c.reshape(4, 2) - true)
    errors = np.array(errors)
    assert len(errors) >= 0.85 * views
    assert np.sqrt((errors ** 2).mean()) < 0.6
    assert np.abs(errors.reshape(-1, 2).mean(axis=0)).max() < 0.15     # no half-pixel bias


def test_bench_prints_rates_and_writes_a_contact_sheet(tmp_path, capsys):
    sheet = tmp_path / "studio.png"
    assert bench_main(["--frames", "4", "--save-contact-sheet", str(sheet)]) == 0
    out = capsys.readouterr().out
    assert "cam0" in out and "cam1" in out and "ratio" in out and "real-time need" in out
    img = cv2.imread(str(sheet))
    assert img is not None and img.shape[0] > 400 and img.shape[1] > 1000
    assert bench_main(["--frames", "2", "--cameras", str(tmp_path / "none.yaml")]) == 1
    assert bench_main(["--frames", "2", "--honesty", "--step", "120"]) == 0
    out = capsys.readouterr().out
    rows = [line.split() for line in out.splitlines() if line.split()[:1] == ["turntable"]]
    assert rows and rows[-1][2] == "100.00%" and rows[-1][3] == "0.00%"


def test_small_camera_is_drawn_at_its_own_scale():
    cam = Camera.look_at("c", eye=(0.0, -1.3, 1.3), target=(0.0, 0.0, 1.0), image_size=(160, 120),
                         focal_px=150.0)
    studio = Studio(CameraRig([cam]), scenario="tea", seed=0, noise=False)
    frame = studio.frame(0)
    face = studio.part_masks(0)["c"] == 1
    assert frame.truth["visible"]["c"]["face"]
    assert 40 < face.sum() < 400
