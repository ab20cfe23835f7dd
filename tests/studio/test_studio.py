"""The synthetic studio's public API and the honesty of its truth (kagami.studio.studio)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from kagami.studio.studio import PARTS, SCENARIOS, Studio, load_scene
from kagami.runtime.cameras import Camera, CameraRig
from kagami.runtime.errors import ConfigError, KagamiError
from kagami.runtime.paths import config_dir
from kagami.runtime.schemas import errors_for

LABEL = {"face": 1, "left_hand": 2, "right_hand": 3}
STEP = 5          # sample every 5th frame (6 per second) to keep the suite fast


@pytest.fixture(scope="module")
def rig():
    return CameraRig.load(config_dir() / "cameras" / "studio.yaml")


@pytest.fixture(scope="module")
def clean(rig):
    """One noise-free studio per scenario (clean pixels carry the exact drawn colours)."""
    return {s: Studio(rig, scenario=s, seed=0, noise=False) for s in SCENARIOS}


def test_api_shapes_and_types(rig):
    studio = Studio(rig, scenario="tea", seed=0)
    assert SCENARIOS == ("tea", "handshake", "door", "turntable")
    assert 20.0 <= studio.duration_s <= 40.0
    assert studio.n_frames == round(studio.duration_s * 30.0)
    frame = studio.frame(7)
    assert set(frame.images) == set(rig.names)
    for cam in rig:
        img = frame.images[cam.name]
        w, h = cam.image_size
        assert img.dtype == np.uint8 and img.shape == (h, w, 3) and img.flags["C_CONTIGUOUS"]
    truth = frame.truth
    assert set(truth) == {"scenario", "t_s", "phase", "joints", "points", "panel", "visible"}
    assert truth["scenario"] == "tea" and truth["panel"] is None
    assert truth["t_s"] == pytest.approx(7 / 30.0)
    assert set(truth["points"]) == set(PARTS)
    assert set(truth["visible"]) == set(rig.names)
    # plain Python types only: JSON round trip is exact
    assert json.loads(json.dumps(truth)) == truth
    pose = studio.pose_at(truth["t_s"])
    assert set(pose) == set(truth["joints"]) | {"face"}
    np.testing.assert_allclose(pose["face"], truth["points"]["face"])
    np.testing.assert_allclose(pose["left_hand"], truth["joints"]["left_hand"])


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_truth_matches_schema(rig, clean, scenario):
    studio = clean[scenario]
    for i in (0, studio.n_frames // 3, studio.n_frames - 1):
        doc = dict(studio.frame(i).truth, schema={"name": "truth", "version": 1}, seq=i,
                   stamp_ns=1_700_000_000_000_000_000, trace=[])
        assert errors_for("truth", doc) == []
    broken = dict(doc, points={"face": [0, 0]})
    assert errors_for("truth", broken)


def test_script_loops_at_fps(rig, clean):
    studio = clean["tea"]
    assert studio.t_of(studio.n_frames) == pytest.approx(0.0, abs=1e-9)
    a = studio.frame(3)
    b = studio.frame(3 + studio.n_frames)
    for cam in rig.names:
        np.testing.assert_array_equal(a.images[cam], b.images[cam])
    # the pose at the end of a pass joins the start smoothly (no jump at the loop)
    p0, p1 = studio.pose_at(0.0), studio.pose_at(studio.duration_s - 1e-6)
    for joint in p0:
        assert np.linalg.norm(p0[joint] - p1[joint]) < 1e-3


def test_deterministic_for_seed_and_index(rig):
    a, b, c = (Studio(rig, scenario="door", seed=s) for s in (4, 4, 5))
    fa, fb, fc = a.frame(40), b.frame(40), c.frame(40)
    for cam in rig.names:
        np.testing.assert_array_equal(fa.images[cam], fb.images[cam])
        np.testing.assert_array_equal(fa.images[cam], a.frame(40).images[cam])   # same call again
        assert np.abs(fa.images[cam].astype(int) - fc.images[cam]).mean() > 1.0    # other noise
    assert fa.truth == fb.truth
    assert fa.truth["points"] != fc.truth["points"]                             # other sway
    # consecutive frames do not reuse the same noise image
    d = a.frame(41).images["cam0"].astype(int) - fa.images["cam0"]
    assert np.abs(d[:40, :40]).mean() > 1.0


def test_noise_and_brightness_drift(rig):
    noisy = Studio(rig, scenario="tea", seed=1)
    flat = Studio(rig, scenario="tea", seed=1, noise=False)
    diff = noisy.frame(0).images["cam0"].astype(float) - flat.frame(0).images["cam0"]
    wall = diff[5:40, 400:500]               # a flat patch of wall (never the performer): noise only
    assert 2.0 < wall.std() < 4.5
    gains = [1.0 + noisy._drift * np.sin(2 * np.pi * noisy.t_of(i) / noisy.duration_s
                                         + noisy._drift_phase) for i in range(0, noisy.n_frames, 30)]
    assert 0.08 < max(gains) - min(gains) <= 0.1 + 1e-9
    means = [noisy.frame(i).images["cam0"][5:40, 400:500].mean() for i in range(0, noisy.n_frames, 120)]
    assert max(means) / min(means) > 1.04


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_truth_is_honest(clean, scenario):
    """Every visible part's projected true point lies inside that part's drawn skin region (>= 99 %
    of sampled frames), never outside all skin, and the pixel there has the drawn skin colour."""
    studio = clean[scenario]
    skin = np.asarray(studio.scene["performer"]["colours"]["skin"], float)
    checked = inside_own = outside_skin = wrong_colour = 0
    for i in range(0, studio.n_frames, STEP):
        frame = studio.frame(i)
        masks = studio.part_masks(i)
        for cam in studio.rig:
            px = cam.project(np.array([frame.truth["points"][p] for p in PARTS]))
            for k, part in enumerate(PARTS):
                if not frame.truth["visible"][cam.name][part]:
                    continue
                checked += 1
                u, v = np.rint(px[k]).astype(int)
                label = masks[cam.name][v, u]
                inside_own += label == LABEL[part]
                outside_skin += label == 0
                ratio = frame.images[cam.name][v, u] / skin          # skin shaded by one factor
                wrong_colour += not (0.55 < ratio.mean() < 1.05 and np.ptp(ratio) < 0.03)
    assert checked > 100
    assert inside_own >= 0.99 * checked
    assert outside_skin == 0
    assert wrong_colour == 0


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_unoccluded_regions_are_centred_on_the_truth(clean, scenario):
    """The centroid of a complete (unoccluded, in-image) face/hand region is within 0.3 px of the
    projected true point, and its area matches the analytic ellipse."""
    studio = clean[scenario]
    errors = []
    for i in range(0, studio.n_frames, 4 * STEP):
        frame = studio.frame(i)
        masks = studio.part_masks(i)
        for cam in studio.rig:
            view = studio._views[cam.name]
            _, _, areas, centres = view.render(
                *_prims_and_panel(studio, frame.truth["t_s"]))
            for part in PARTS:
                lab = LABEL[part]
                ys, xs = np.nonzero(masks[cam.name] == lab)
                if lab not in areas or len(xs) < 0.995 * areas[lab] or len(xs) < 30:
                    continue          # occluded or clipped: its centroid is not the point
                assert len(xs) == pytest.approx(areas[lab], rel=0.03)
                c = np.array([xs.mean(), ys.mean()])
                p = cam.project(np.array([frame.truth["points"][part]]))[0]
                errors.append(np.linalg.norm(c - p))
    assert len(errors) > 20
    assert max(errors) < 0.3, f"max centroid error {max(errors):.3f} px"


def _prims_and_panel(studio, t):
    from kagami.studio.draw import body_primitives
    pose = studio.performer.pose_at(t)
    prims = body_primitives(pose, studio.skeleton.body, studio.scene["performer"], studio.skeleton.scale)
    panel = studio._panel_geometry(pose)
    return prims, panel, studio.panel["texture"] if panel else None


def test_visibility_follows_occlusion_and_image_edges(clean):
    """Frames where a part is hidden by a hand or out of the picture say so."""
    studio = clean["tea"]
    script = studio.script
    seen = {"hand_over_face": [], "right_hand_out": []}
    for phase, t0, t1 in script.phase_intervals():
        if phase in seen:
            for t in np.arange(t0 + 0.1, t1, 0.2):
                seen[phase].append(studio.frame(int(round(t * studio.fps))).truth["visible"])
    # drinking: the left hand covers the face point in every camera
    assert all(not v[c]["face"] for v in seen["hand_over_face"] for c in studio.rig.names)
    # at the shelf the right hand is out of at least one camera's picture
    assert all(any(not v[c]["right_hand"] for c in studio.rig.names) for v in seen["right_hand_out"])
    assert all(v["cam0"]["face"] for v in seen["right_hand_out"])


def test_any_rig_any_size():
    big = Camera.look_at("wide", eye=(0.0, -1.4, 1.25), target=(0.0, 0.0, 0.95), image_size=(800, 600),
                         focal_px=700.0)
    small = Camera.look_at("tiny", eye=(0.5, -1.2, 1.3), target=(0.0, 0.0, 0.95), image_size=(320, 240),
                           focal_px=300.0, dist=(-0.05, 0.01, 0, 0, 0))
    rig = CameraRig([small, big])
    studio = Studio(rig, scenario="handshake", seed=2)
    frame = studio.frame(300)
    assert frame.images["wide"].shape == (600, 800, 3)
    assert frame.images["tiny"].shape == (240, 320, 3)
    assert set(frame.truth["visible"]) == {"tiny", "wide"}
    masks = studio.part_masks(300)
    assert masks["tiny"].shape == (240, 320) and masks["tiny"].dtype == np.uint8
    assert set(np.unique(masks["wide"])) <= {0, 1, 2, 3} and (masks["wide"] == 1).sum() > 500
    skins = studio.skin_masks(300)
    assert skins["wide"].dtype == bool and skins["wide"].sum() == (masks["wide"] > 0).sum()


def test_four_camera_rig():
    rig = CameraRig.load(config_dir() / "cameras" / "studio4.yaml")
    frame = Studio(rig, scenario="turntable", seed=0).frame(90)
    assert sorted(frame.images) == ["cam0", "cam1", "cam2", "cam3"]
    assert frame.truth["panel"] is not None


def test_bad_input_raises_clear_errors(rig):
    with pytest.raises(ConfigError, match="scenario"):
        Studio(rig, scenario="karaoke")
    with pytest.raises(ConfigError, match="CameraRig"):
        Studio([], scenario="tea")
    with pytest.raises(ConfigError, match="fps"):
        Studio(rig, fps=0)
    studio = Studio(rig, scenario="tea")
    with pytest.raises(KagamiError, match=">= 0"):
        studio.frame(-1)


def test_scene_colours_are_skin_like_where_intended():
    """The clutter fires a fixed YCrCb skin rule; the performer's shirt does not."""
    import cv2
    scene = load_scene()
    colours = {b["name"]: b["colour"] for b in scene["room"]["boxes"] + scene["room"]["cylinders"]}
    colours.update({f"performer_{k}": v for k, v in scene["performer"]["colours"].items()})

    def skin(bgr, shade=1.0):
        px = np.clip(np.array([[bgr]], float) * shade, 0, 255).astype(np.uint8)
        _, cr, cb = cv2.cvtColor(px, cv2.COLOR_BGR2YCrCb)[0, 0]
        return 133 <= cr <= 173 and 77 <= cb <= 127

    for name in ("desk", "wooden_box", "cardboard_box", "shelf_low", "beige_mug", "performer_skin"):
        assert skin(colours[name]) and skin(colours[name], 0.65), name
    for name in ("poster", "binder", "plant", "performer_shirt", "performer_collar"):
        assert not skin(colours[name]), name


def test_cameras_in_odd_places_do_not_break_drawing():
    """A camera amid the performer (primitives behind it or straddling its plane) still draws."""
    inside = Camera.look_at("inside", eye=(0.0, -0.25, 1.2), target=(0.0, -1.0, 1.0))
    close = Camera.look_at("close", eye=(0.1, -0.35, 1.0), target=(0.0, 0.0, 1.0))
    above = Camera.look_at("above", eye=(0.0, -0.3, 2.2), target=(0.0, -0.3, 0.7), up=(0, 1, 0))
    studio = Studio(CameraRig([inside, close, above]), scenario="tea", seed=0)
    for i in range(0, studio.n_frames, 120):
        frame = studio.frame(i)
        assert all(img.shape == (480, 640, 3) for img in frame.images.values())
    assert not any(frame.truth["visible"]["inside"].values())     # it looks away from the person
