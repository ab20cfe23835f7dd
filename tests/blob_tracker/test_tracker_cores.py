"""The blob tracker's pure cores on a small synthetic scene (no studio, no sockets)."""
import cv2
import numpy as np
import pytest

from kagami.blob_tracker.background import BackgroundModel
from kagami.blob_tracker.core import CameraTracker, check_frame
from kagami.blob_tracker.errors import FrameError, SkinModelError
from kagami.blob_tracker.markers import MarkerDetector
from kagami.blob_tracker.skin import SkinModel, permissive_mask
from kagami.blob_tracker.tracker import LABELS, face_prior, side_sign
from kagami.runtime.cameras import Camera, CameraRig
from kagami.runtime.errors import KagamiError
from kagami.runtime.paths import config_dir

from bt_scene import SKIN, WOOD, MiniScene, scene_camera


def lin(a, b, i0, i1):
    def f(i):
        t = min(1.0, max(0.0, (i - i0) / (i1 - i0)))
        return (a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t)
    return f


def run(scene, n):
    """Per frame: {label: error px | 'missing' | None (absent and not reported)}, and the tracker."""
    ct = CameraTracker(scene_camera())
    rows = []
    for i in range(n):
        img, truth = scene.frame(i)
        out = ct.step(img)
        row = {}
        for lab in LABELS:
            rep, t = out["blobs"][lab], truth[lab]
            if rep is None:
                row[lab] = None if t is None else "missing"
            else:
                row[lab] = float(np.hypot(rep["centroid"][0] - t[0], rep["centroid"][1] - t[1])) if t else "invented"
        rows.append(row)
    return rows, ct


# --- segmentation ----------------------------------------------------------------------------
def test_a_tracked_blob_is_followed_below_the_size_a_new_blob_needs():
    """Hysteresis (issue 9, a far camera's 11-17 px hands flickered out on alternate frames): a blob
    where a track was last frame is kept down to half the minimum area; one of the same size
    anywhere else is still too small to become a candidate."""
    from kagami.blob_tracker.segment import Segmenter
    img = np.full((120, 160, 3), (80, 160, 80), np.uint8)
    img[40:44, 30:34] = SKIN                   # 16 px: under the 20 px minimum
    img[40:44, 110:114] = SKIN                 # the same, where nothing was tracked
    seg = Segmenter(SkinModel(), BackgroundModel(), scale=1.0, min_area_px=20.0)
    assert seg.segment(img, gate=False).candidates == []
    hold = np.zeros(img.shape[:2], np.uint8)
    hold[36:47, 26:38] = 255                   # the tracked blob's last region, dilated
    cands = seg.segment(img, gate=False, hold=hold).candidates
    assert len(cands) == 1 and abs(cands[0].centroid[0] - 31.5) < 0.5
    img[40:44, 30:34] = (80, 160, 80)
    img[41:43, 31:33] = SKIN                   # shrunk to 4 px: under half the minimum, let go
    assert seg.segment(img, gate=False, hold=hold).candidates == []


# --- skin -------------------------------------------------------------------------------------
def test_learned_skin_model_rejects_wood_that_the_fixed_rule_accepts():
    img = np.zeros((40, 80, 3), np.uint8)
    img[:, :40] = SKIN
    img[:, 40:] = WOOD
    ycc = cv2.cvtColor(img, cv2.COLOR_BGR2YCrCb)
    assert permissive_mask(ycc)[:, 40:].all()           # the fixed rule calls wood skin
    model = SkinModel()
    skin = np.zeros(img.shape[:2], np.uint8)
    skin[:, :40] = 255
    model.seed(ycc, skin, cv2.bitwise_not(skin))
    m = model.mask(ycc)
    assert m[:, 2:38].all() and not m[:, 42:].any()


def test_skin_model_round_trip_and_bad_files(tmp_path):
    ycc = cv2.cvtColor(np.full((20, 20, 3), SKIN, np.uint8), cv2.COLOR_BGR2YCrCb)
    model = SkinModel()
    model.seed(ycc, np.full((20, 20), 255, np.uint8))
    model.save(tmp_path / "skin.yaml")
    back = SkinModel.load(tmp_path / "skin.yaml")
    assert np.array_equal(back.mask(ycc), model.mask(ycc))
    (tmp_path / "bad.yaml").write_text("kind: something_else\n")
    with pytest.raises(SkinModelError, match="calibrate skin"):
        SkinModel.load(tmp_path / "bad.yaml")
    with pytest.raises(SkinModelError, match="not found"):
        SkinModel.load(tmp_path / "none.yaml")
    with pytest.raises(SkinModelError, match="20 pixels"):
        SkinModel().seed(ycc, np.zeros((20, 20), np.uint8))


# --- background -------------------------------------------------------------------------------
def test_background_marks_moving_and_freezes_tracked_regions():
    rng = np.random.default_rng(0)
    bg = np.full((60, 80, 3), 120, np.uint8)
    model = BackgroundModel(threshold=20, rate=0.2, warmup=3)
    for _ in range(6):
        frame = np.clip(bg + rng.normal(0, 2, bg.shape), 0, 255).astype(np.uint8)
        model.foreground(frame)
        model.update(frame)
    moved = frame.copy()
    moved[10:30, 10:30] = 220
    assert model.foreground(moved)[10:30, 10:30].all() and not model.foreground(moved)[40:, 40:].any()
    frozen = np.zeros(bg.shape[:2], np.uint8)
    frozen[5:35, 5:35] = 255
    for _ in range(30):                     # held still for a second: not absorbed where frozen
        model.update(moved, frozen=frozen)
    assert model.foreground(moved)[10:30, 10:30].all()
    brighter = cv2.convertScaleAbs(frame, alpha=1.1)          # a global change of light
    assert np.count_nonzero(model.foreground(brighter)[40:, 40:]) == 0


# --- geometry of the views ----------------------------------------------------------------------
def test_side_sign_follows_the_calibration_not_a_constant():
    rig = CameraRig.load(config_dir() / "cameras" / "studio4.yaml")
    assert all(side_sign(c) == 1.0 for c in rig)             # cameras in front: person's left on image right
    behind = Camera.look_at("behind", eye=(0.0, 1.5, 1.1), target=(0.0, 0.0, 1.0))
    assert side_sign(behind) == -1.0                          # seen from behind: mirrored
    uv, area = face_prior(rig["cam0"])
    assert rig["cam0"].in_image(uv[None])[0] and 1000 < area < 20000


# --- tracking -----------------------------------------------------------------------------------
def test_static_scene_labels_and_subpixel_centroids():
    rows, ct = run(MiniScene(n=30), 30)
    for lab in LABELS:
        errs = [r[lab] for r in rows[8:] if isinstance(r[lab], float)]
        assert len(errs) == 22 and np.median(errs) < 1.0, (lab, errs)
    assert ct.seeding == "final"


def test_hands_crossing_keep_their_labels():
    sc = MiniScene(left=lin((450, 300), (190, 300), 10, 50), right=lin((190, 300), (450, 300), 10, 50))
    rows, _ = run(sc, 60)
    for r in rows[8:]:
        for lab in ("left_hand", "right_hand"):
            assert r[lab] == "missing" or r[lab] < 25, rows     # never on the other hand (~260 px away)
    assert all(r[lab] < 2 for r in rows[52:] for lab in LABELS)


def test_hand_leaving_is_missing_never_invented_and_comes_back():
    def left(i):
        p = (lin((420, 320), (700, 320), 10, 25)(i) if i < 25
             else (None if i < 35 else lin((700, 320), (420, 320), 35, 50)(i)))
        return None if p is None or p[0] > 680 else p
    rows, ct = run(MiniScene(left=left, right=lambda i: (220.0, 330.0)), 60)
    assert all(r["left_hand"] is None for r in rows[25:36])            # out of view: reported missing
    assert all(r["left_hand"] != "invented" for r in rows)
    assert all(isinstance(r["left_hand"], float) and r["left_hand"] < 3 for r in rows[42:])
    assert all(isinstance(r["right_hand"], float) for r in rows[8:])   # the other hand never took its label


class TurningAway(MiniScene):
    """The face walks 100 px from the calibrated prior, then the user turns away: hair where the
    face was and a sliver of skin (the edge of the face) at its side."""

    def frame(self, i):
        u = 320.0 + 100.0 * min(1.0, max(0.0, (i - 40) / 30))
        self.face = (u, 150.0)
        img, truth = super().frame(i)
        if i >= 80:
            cv2.ellipse(img, (int(u), 150), (42, 54), 0, 0, 360, (40, 50, 60), -1)
            cv2.ellipse(img, (int(u) + 34, 150), (6, 30), 0, 0, 360, SKIN, -1)
            truth["face"] = None
        return img, truth


def test_a_lost_hand_is_not_reacquired_on_the_edge_of_a_face_turning_away():
    def right(i):  # it leaves the view as the user turns away and comes back, moving, 25 frames later
        if i < 85:
            return (230.0, 330.0)
        return None if i <= 110 else (120.0 + 3 * (i - 110), 330.0 - (i - 110))

    rows, ct = run(TurningAway(left=lambda i: (500.0, 330.0), right=right), 140)
    assert all(r["face"] is None for r in rows[82:])                 # the sliver is no face either
    assert not any(r["right_hand"] == "invented" for r in rows)       # ... and no hand
    assert all(isinstance(r["right_hand"], float) and r["right_hand"] < 3 for r in rows[115:])
    assert all(isinstance(r["left_hand"], float) and r["left_hand"] < 3 for r in rows[10:])


# --- markers, frames ------------------------------------------------------------------------------
def test_markers_found_with_ids_and_corners():
    d = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50)
    img = np.full((480, 640), 255, np.uint8)
    img[100:200, 100:200] = cv2.aruco.generateImageMarker(d, 3, 100)
    img[100:200, 300:400] = cv2.aruco.generateImageMarker(d, 7, 100)
    found = MarkerDetector().detect(cv2.cvtColor(img, cv2.COLOR_GRAY2BGR))
    assert [m["id"] for m in found] == [3, 7]
    assert np.allclose(found[0]["corners"][0], [99.5, 99.5], atol=1.5)
    with pytest.raises(KagamiError, match="DICT_4X4_50"):
        MarkerDetector("DICT_NOPE")


@pytest.mark.parametrize("side", [12, 140])  # a far panel's marker (found by 3 px windows only), a near one
@pytest.mark.parametrize("blank", range(6))
def test_a_marker_coming_into_view_is_found_within_three_idle_searches(side, blank):
    # idle searches take one threshold window each, in turn: whatever window comes next when the
    # panel appears, the one that sees it comes within 3 searches (6 frames at idle_every 2)
    d = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50)
    empty = np.full((480, 640), 200, np.uint8)
    panel = empty.copy()
    panel[200:200 + side, 300:300 + side] = cv2.aruco.generateImageMarker(d, 5, side)
    panel = cv2.GaussianBlur(panel, (3, 3), 0.7)
    det = MarkerDetector(idle_every=2)
    assert all(det.detect(empty) == [] for _ in range(blank))
    found = [det.detect(panel) for _ in range(6)]
    first = next((i for i, f in enumerate(found) if f), None)
    assert first is not None and [m["id"] for m in found[first]] == [5]
    assert all(f and f[0]["id"] == 5 for f in found[first:])  # then followed in its region


@pytest.mark.parametrize("image, what", [
    (np.zeros((480, 640), np.uint8), "shape"),
    (np.zeros((480, 640, 3), np.float32), "dtype"),
    (np.zeros((240, 320, 3), np.uint8), "calibration"),
    (np.zeros((0, 640, 3), np.uint8), "empty"),
    ("not an image", "array"),
])
def test_check_frame_says_what_is_wrong(image, what):
    with pytest.raises(FrameError, match=what):
        check_frame(image, scene_camera())


def test_a_slow_change_of_light_keeps_every_label():
    sc = MiniScene(n=90)
    ct = CameraTracker(scene_camera())
    errs = {lab: [] for lab in LABELS}
    for i in range(90):
        img, truth = sc.frame(i)
        gain = 1.0 - 0.3 * i / 89                      # 30 % darker by the end (3 s)
        out = ct.step(cv2.convertScaleAbs(img, alpha=gain))
        for lab in LABELS:
            rep = out["blobs"][lab]
            if i >= 8:
                assert rep is not None, (i, lab)
                errs[lab].append(np.hypot(rep["centroid"][0] - truth[lab][0], rep["centroid"][1] - truth[lab][1]))
    assert all(np.median(e) < 1.0 and max(e) < 4.0 for e in errs.values()), {k: max(v) for k, v in errs.items()}
    assert ct.skin.n_updates >= 4                      # the model was refreshed on the way


def test_a_young_background_already_tells_what_moved_from_what_stood_still():
    """The face search may run from the third frame: what moved since the first frames shows, a
    still thing does not; the segmentation's gate still waits for a ready model."""
    skin = (120, 150, 200)
    bg = BackgroundModel()
    still = np.full((40, 60, 3), 90, np.uint8)
    still[10:20, 40:50] = skin                     # skin-coloured furniture, never moving
    for i in range(4):
        frame = still.copy()
        frame[10 + 2 * i:20 + 2 * i, 5:15] = skin   # a face swaying down
        if i < 3:
            assert not bg.young_ready and bg.foreground(frame, young=True).min() == 255
            bg.update(frame)
    moved = bg.foreground(frame, young=True)
    assert bg.young_ready and not bg.ready
    assert moved[10:20, 40:50].max() == 0, "the still furniture is not called moving"
    assert moved[20:26, 5:15].min() == 255, "where the face moved to is"
    assert bg.foreground(frame).min() == 255, "the segmentation's gate still waits for a ready model"
