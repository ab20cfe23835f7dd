"""Three views or more: a view whose hand labels are swapped relative to the others is corrected, so
adding a camera never makes the 3D result worse (issue 9)."""
import numpy as np
import pytest

from kagami.runtime.cameras import CameraRig
from kagami.runtime.paths import config_dir
from kagami.triangulator.core import EffectorsCore
from kagami.triangulator.labels import relabel_faceless_views

TRUTH = np.array([[0.0, -0.19, 1.17], [0.2, -0.40, 0.77], [-0.2, -0.40, 0.77]])   # face, left, right


def _run(rig, swapped: str | None, agree: bool, frames: int = 30, seed: int = 0, finite: bool = True):
    """(rms (3,) metres, relabelled views) over ``frames`` random poses near a seated user, with
    0.5 px of centroid noise, the hands of camera ``swapped`` exchanged."""
    rng = np.random.default_rng(seed)
    core = EffectorsCore(rig, agree_labels=agree)
    errs = []
    for _ in range(frames):
        t = TRUTH + rng.normal(0.0, 0.05, TRUTH.shape)
        blobs = {}
        for cam in rig:
            px = cam.project(t) + rng.normal(0.0, 0.5, (3, 2))
            if cam.name == swapped:
                px = px[[0, 2, 1]]
            blobs[cam.name] = (px, np.full(3, 0.9))
        errs.append(np.linalg.norm(core.points(blobs).points - t, axis=1))
    e = np.array(errs)
    assert np.isfinite(e).all() or not finite
    return np.sqrt(np.mean(e ** 2, axis=0)), core.relabelled_views


@pytest.mark.parametrize("rig_name", ["studio3", "room3"])
@pytest.mark.parametrize("bad", ["cam0", "cam1", "cam2"])
def test_a_view_with_swapped_hands_is_corrected(rig_name, bad):
    rig = CameraRig.load(config_dir() / "cameras" / f"{rig_name}.yaml")
    clean, _ = _run(rig, None, agree=True)
    fixed, relabelled = _run(rig, bad, agree=True)
    assert relabelled >= 20          # that one view, in (nearly) every frame: where both labellings
    #                                  reproject within 3 px the swap does no harm and is left alone
    assert (fixed <= clean + 0.002).all()                # as good as with correct labels
    assert fixed.max() < 0.01


def test_without_the_check_the_swapped_view_is_combined():
    """What the check prevents (the issue's 18 cm): cam0's swapped hands agree with cam1's under the
    wrong label along the stereo pair's epipolar lines."""
    rig = CameraRig.load(config_dir() / "cameras" / "studio3.yaml")
    worse, relabelled = _run(rig, "cam0", agree=False)
    assert relabelled == 0 and worse[1:].max() > 0.05


def test_two_views_have_no_majority():
    rig = CameraRig.load(config_dir() / "cameras" / "studio.yaml")
    _, relabelled = _run(rig, "cam1", agree=True, frames=5, finite=False)
    assert relabelled == 0


def test_three_views_two_cameras_plus_one_adding_a_camera_never_hurts():
    rig3 = CameraRig.load(config_dir() / "cameras" / "studio3.yaml")
    rig2 = CameraRig(rig3.cameras[:2], "first two")
    two, _ = _run(rig2, None, agree=True)
    three, _ = _run(rig3, "cam2", agree=True)
    assert (three <= two + 0.001).all()


def _views(rig, truth, edit, rng, noise_px=0.5):
    """{camera: (pixels (3, 2), confidence (3,))} of ``truth`` (3, 3) with 0.5 px of noise (about
    1 cm in 3D from two of the room rig's far views), after ``edit[camera]`` (label -> the truth
    label whose pixel it reports, or None: not reported)."""
    names = {"face": 0, "left_hand": 1, "right_hand": 2}
    blobs = {}
    for cam in rig:
        true_px = cam.project(truth) + rng.normal(0.0, noise_px, (3, 2))
        px, conf = true_px.copy(), np.full(3, 0.9)
        for label, source in edit.get(cam.name, {}).items():
            k = names[label]
            px[k] = np.nan if source is None else true_px[names[source]]
            conf[k] = 0.0 if source is None else 0.9
        blobs[cam.name] = (px, conf)
    return blobs


@pytest.mark.parametrize("rig_name,bad,blind", [("studio3", "cam2", "cam1"), ("studio3", "cam0", "cam2"),
                                                ("room3", "cam0", "cam1")])
def test_a_view_with_rotated_labels_gives_its_hand_where_one_other_view_sees_it(rig_name, bad, blind):
    """A user who walked out of a view and back in face first: that view's right-hand track took
    the face, its left-hand track the right hand, its face track is lost.  The one other view that
    sees the right hand and this view's blob under the wrong label still make the right hand (their
    rays meet), and the wrong labels are never combined (captured motion, issue 9)."""
    rig = CameraRig.load(config_dir() / "cameras" / f"{rig_name}.yaml")
    rng = np.random.default_rng(3)
    core = EffectorsCore(rig)
    edit = {blind: {"right_hand": None}, bad: {"face": None, "left_hand": "right_hand", "right_hand": "face"}}
    v_bad, v_blind = rig.names.index(bad), rig.names.index(blind)
    for _ in range(20):
        t = TRUTH + rng.normal(0.0, 0.05, TRUTH.shape)
        tri = core.points(_views(rig, t, edit, rng))
        assert np.linalg.norm(tri.points[2] - t[2]) < 0.025, "the right hand, from one view and the rotated one"
        assert set(np.flatnonzero(tri.used[2])) == set(range(3)) - {v_blind}
        assert np.linalg.norm(tri.points[1] - t[1]) < 0.025 and not tri.used[1, v_bad]
    assert core.relabelled_views == 20


@pytest.mark.parametrize("rig_name,at_least", [("studio3", 20), ("room3", 15)])
def test_a_rotated_view_sides_with_the_one_of_two_disagreeing_views_its_blob_meets(rig_name, at_least):
    """The CMU clip with three cameras (frames 352-372, issue 9): cam0 sees both hands and no face,
    cam1's right-hand track sits on the face, cam2's three labels are rotated.  The right hand's two
    other views disagree, so there is no point to check cam2 against; its blob (under the left-hand
    label) meets cam0's right-hand ray and not cam1's, which says which of the two is right: cam2 is
    corrected, and the right hand is made from cam0 and cam2, without cam1's wrong blob.  (The
    room rig's cameras stand 4-5 m away: there 0.5 px of noise puts cam2's face-label blob more
    than 3 px from the others' left hand in a few frames, and nothing can be checked.)"""
    rig = CameraRig.load(config_dir() / "cameras" / f"{rig_name}.yaml")
    rng = np.random.default_rng(5)
    core = EffectorsCore(rig)
    edit = {"cam0": {"face": None}, "cam1": {"right_hand": "face"},
            "cam2": {"face": "left_hand", "left_hand": "right_hand", "right_hand": "face"}}
    right = 0
    for _ in range(20):
        t = TRUTH + rng.normal(0.0, 0.05, TRUTH.shape)
        tri = core.points(_views(rig, t, edit, rng))
        if np.linalg.norm(tri.points[2] - t[2]) < 0.025 and tri.used[2].tolist() == [True, False, True]:
            right += 1
            assert np.linalg.norm(tri.points[1] - t[1]) < 0.025 and np.linalg.norm(tri.points[0] - t[0]) < 0.025
    assert right >= at_least, f"the right hand from cam0 and the corrected cam2 in {right} of 20 frames"


@pytest.mark.parametrize("rig_name", ["studio3", "room3"])
def test_a_blob_that_fits_the_others_point_for_its_own_label_is_never_moved(rig_name):
    """The held-out placement with three cameras (frame 477): cam0's left-hand track sits on the
    face, its right hand is right.  Moving the face blob to the face is right; moving the right
    hand, which the other two views' right hand places, to the left hand (its ray meets cam1's left
    hand by chance) made a left hand 1.4 m off."""
    rig = CameraRig.load(config_dir() / "cameras" / f"{rig_name}.yaml")
    rng = np.random.default_rng(7)
    core = EffectorsCore(rig)
    edit = {"cam0": {"face": None, "left_hand": "face"}, "cam1": {"face": None}, "cam2": {"left_hand": None}}
    for _ in range(20):
        t = TRUTH + rng.normal(0.0, 0.05, TRUTH.shape)
        tri = core.points(_views(rig, t, edit, rng))
        assert np.linalg.norm(tri.points[2] - t[2]) < 0.025 and tri.used[2].all()
        assert not np.isfinite(tri.points[1]).all() or np.linalg.norm(tri.points[1] - t[1]) < 0.025


@pytest.mark.parametrize("rig_name", ["studio3", "room3"])
def test_a_rotated_view_is_placed_by_the_others_points_before_two_rays_that_meet(rig_name):
    """The rotated view's left-hand blob (really the right hand) also meets the one other view's
    left hand somewhere along its epipolar line; the right hand the two other views triangulate
    says what it is, so no left hand is made from it."""
    rig = CameraRig.load(config_dir() / "cameras" / f"{rig_name}.yaml")
    rng = np.random.default_rng(4)
    core = EffectorsCore(rig)
    edit = {"cam0": {"face": None, "left_hand": "right_hand", "right_hand": "face"},
            "cam1": {"face": None},
            "cam2": {"left_hand": None}}
    for _ in range(20):
        t = TRUTH + rng.normal(0.0, 0.05, TRUTH.shape)
        tri = core.points(_views(rig, t, edit, rng))
        assert np.linalg.norm(tri.points[2] - t[2]) < 0.025
        assert np.linalg.norm(tri.points[0] - t[0]) < 0.025, "the face, from cam2 and cam0's blob"
        assert not np.isfinite(tri.points[1]).all() or np.linalg.norm(tri.points[1] - t[1]) < 0.025


@pytest.mark.parametrize("pair", [("cam0", "cam1"), ("cam0", "cam2"), ("cam1", "cam2"), ("cam2", "cam0")])
def test_two_views_a_faceless_view_with_rotated_labels_gives_way_to_the_one_with_a_face(pair):
    """Two views, no majority: the user turned away from one of them, whose right-hand track took
    the head and its left-hand track the right hand.  The view that still sees the face is
    believed: the right hand and the face are made from both views (the CMU clip's 2-camera rig,
    issue 9), never under a wrong label.  Not in every frame: where that view's right-hand blob
    also meets the other's left hand along an epipolar line, "head is face, the rest as labelled"
    explains as much, as closely, and nothing tells them apart (the studio's stereo pair, whose
    epipolar lines run through both hands at one height, is left out for that)."""
    room = CameraRig.load(config_dir() / "cameras" / "room3.yaml")
    rig = CameraRig([room[name] for name in pair], "two of room3")
    rng = np.random.default_rng(5)
    core = EffectorsCore(rig)
    edit = {pair[1]: {"face": None, "left_hand": "right_hand", "right_hand": "face"}}
    right_hands = 0
    for _ in range(20):
        t = TRUTH + rng.normal(0.0, 0.05, TRUTH.shape)
        tri = core.points(_views(rig, t, edit, rng))
        assert np.linalg.norm(tri.points[0] - t[0]) < 0.025, "the face, from the rotated view's head blob"
        if tri.present[2]:
            assert np.linalg.norm(tri.points[2] - t[2]) < 0.025 and tri.used[2].all()
            right_hands += 1
    assert right_hands >= 16, "the right hand, from both views (no right hand at all before)"
    assert core.relabelled_views == 20


def test_a_faceless_view_is_not_relabelled_on_the_word_of_another_faceless_view():
    """Two views without a face disagree (cam0 rotated, cam1 right) and a third sees only the face:
    cam1 is not relabelled to agree with cam0, nor cam0's hands with cam1 (which of the two is
    wrong is not known); the face the third view vouches for is made from cam0's head blob."""
    rig = CameraRig.load(config_dir() / "cameras" / "room3.yaml")
    rng = np.random.default_rng(6)
    edit = {"cam0": {"face": None, "left_hand": "right_hand", "right_hand": "face"},
            "cam1": {"face": None},
            "cam2": {"left_hand": None, "right_hand": None}}
    triangulator = EffectorsCore(rig).triangulator
    for _ in range(20):
        t = TRUTH + rng.normal(0.0, 0.05, TRUTH.shape)
        views = _views(rig, t, edit, rng)
        px = np.stack([views[name][0] for name in rig.names], axis=1)
        conf = np.stack([views[name][1] for name in rig.names], axis=1)
        new_px, _, changed = relabel_faceless_views(triangulator, px, conf)
        assert changed == [0]
        np.testing.assert_array_equal(new_px[:, 1], px[:, 1])
        np.testing.assert_array_equal(new_px[0, 0], px[2, 0])      # cam0's head blob is the face
        assert not np.isfinite(new_px[2, 0]).all(), "cam0's right-hand blob: only cam1 vouches for it"


def test_two_views_that_swap_hands_are_told_apart_by_where_the_hands_just_were():
    """Two views, both with the face, and one of them swaps the hands (a crossing its tracker lost):
    no majority and no face decides, and the swapped rays meet nowhere (one hand raised), so the
    hands are lost; where each hand was a moment ago says which view is wrong: it is corrected as
    long as the hands were seen recently, and never without that."""
    rig = CameraRig.load(config_dir() / "cameras" / "studio.yaml")
    rng = np.random.default_rng(8)
    core = EffectorsCore(rig)
    t = TRUTH.copy()
    t[1, 2] += 0.2                                                    # the left hand raised
    swapped = {"cam1": {"left_hand": "right_hand", "right_hand": "left_hand"}}
    for k in range(30):
        t[1:] += rng.normal(0.0, 0.005, (2, 3))                       # hands moving about 15 cm/s
        body = core.step(_views(rig, t, swapped if k >= 10 else {}, rng), {}, 1_000_000_000 + k * 33_000_000,
                         ["cam0", "cam1"], [])
        for i, part in enumerate(("left_hand", "right_hand")):
            assert np.linalg.norm(np.subtract(body["points"][part]["position"], t[1 + i])) < 0.02, (k, part)
    assert core.relabelled_views == 20
    fresh = EffectorsCore(rig)              # the same swapped views with no recent hands: nothing to go by
    tri = fresh.points(_views(rig, t, swapped, rng), stamp_ns=2_000_000_000)
    assert fresh.relabelled_views == 0 and not np.isfinite(tri.points[1:]).any()


def test_a_hand_one_view_has_under_the_other_label_continues_where_it_was_a_moment_ago():
    """Both views see the face; the left hand is hidden from cam0 and cam1's tracker reports the
    right hand under the left-hand label (its right-hand track lost).  No label is seen by two views,
    so no check can move it; where the right hand was a moment ago says the blob is the right hand:
    it is made from both views in every frame while it was seen recently, never without that."""
    rig = CameraRig.load(config_dir() / "cameras" / "studio.yaml")
    edit = {"cam0": {"left_hand": None}, "cam1": {"left_hand": "right_hand", "right_hand": None}}
    for lead in (10, 0):
        rng = np.random.default_rng(8)
        core = EffectorsCore(rig, motion_gate={})
        t = TRUTH.copy()
        t[1, 2] += 0.2                                                # the left hand raised
        both = 0
        for k in range(lead + 20):
            t[1:] += rng.normal(0.0, 0.005, (2, 3))                   # hands moving about 15 cm/s
            body = core.step(_views(rig, t, edit if k >= lead else {}, rng), {}, 1_000_000_000 + k * 33_000_000,
                             ["cam0", "cam1"], [])
            if k < lead:
                continue
            assert body["points"]["left_hand"] is None, "cam1's blob is never kept as the left hand"
            right = body["points"]["right_hand"]
            if right is not None:
                assert np.linalg.norm(np.subtract(right["position"], t[2])) < 0.02
                both += right["views"] == ["cam0", "cam1"]
        assert both == (20 if lead else 0), lead
        assert core.relabelled_views == (20 if lead else 0)


def test_a_correction_that_breaks_the_motion_gives_way_to_the_views_as_labelled():
    """Three views: cam1's face track slid onto the right hand passing in front of the face, and
    cam2 lost the face while its right-hand track took the head.  The label check, outvoted,
    corrects cam0's right hand away, and the right hand it makes jumps; the views as their trackers
    labelled them make the right hand where it was moving: that point is taken (counted), and only
    with a motion gate to say what continues."""
    rig = CameraRig.load(config_dir() / "cameras" / "room3.yaml")
    edit = {"cam1": {"face": "right_hand"}, "cam2": {"face": None, "right_hand": "face"}}
    for gate in ({}, None):
        rng = np.random.default_rng(3)
        core = EffectorsCore(rig, motion_gate=gate)
        t = TRUTH.copy()
        right = 0
        for k in range(20):
            t[1:] += rng.normal(0.0, 0.005, (2, 3))
            body = core.step(_views(rig, t, edit if k >= 10 else {}, rng), {}, 1_000_000_000 + k * 33_000_000,
                             rig.names, [])
            point = body["points"]["right_hand"]
            if k >= 10 and point is not None:
                right += np.linalg.norm(np.subtract(point["position"], t[2])) < 0.02
        if gate is not None:
            assert right == 10 and core.points_as_labelled == 10
        else:
            assert right == 0 and core.points_as_labelled == 0


@pytest.mark.parametrize("rig_name,face_view", [("room3", "cam0"), ("room3", "cam2"), ("studio3", "cam1")])
def test_two_faceless_views_that_agree_on_swapped_hands_are_corrected_by_the_one_that_sees_the_face(
        rig_name, face_view):
    """The CMU clip 1.4 m off with three cameras (frames 319-323, issue 9): the user turned so that
    only one view sees the face; the two others, faceless, both hold the hands swapped, so they
    agree with each other and outvote it.  The trackers anchor hand labels on the face: the view
    that sees it keeps its hands, the two faceless ones are swapped to agree with it, and both
    hands are made right, with it (before: it was swapped to agree with the two, and both hands
    were made mirrored from all three)."""
    rig = CameraRig.load(config_dir() / "cameras" / f"{rig_name}.yaml")
    rng = np.random.default_rng(7)
    swapped = {"face": None, "left_hand": "right_hand", "right_hand": "left_hand"}
    edit = {name: swapped for name in rig.names if name != face_view}
    core = EffectorsCore(rig)
    all_views = 0
    for _ in range(20):
        t = TRUTH + rng.normal(0.0, 0.05, TRUTH.shape)
        tri = core.points(_views(rig, t, edit, rng))
        for p in (1, 2):
            assert np.linalg.norm(tri.points[p] - t[p]) < 0.025 and tri.used[p, rig.names.index(face_view)]
        all_views += int(tri.used[1:].all())
    assert core.relabelled_views == 40, "both faceless views, in every frame"
    assert all_views >= 18, "a moved blob the face-seeing view's ray does not meet within 3 px is left out"


@pytest.mark.parametrize("rig_name,bad", [("room3", "cam0"), ("room3", "cam2"), ("studio3", "cam1")])
def test_the_one_view_with_a_face_is_still_corrected_when_its_face_is_on_a_hand(rig_name, bad):
    """The other side of the rule above: the one view that reports a face walked back in face first,
    so its face track took the left hand, its left-hand track the right hand and its right-hand track
    the face; the two views that do not see the face are right.  Its face blob lies on the left hand
    the others make, so it is corrected by them, and no point is made under a wrong label."""
    rig = CameraRig.load(config_dir() / "cameras" / f"{rig_name}.yaml")
    rng = np.random.default_rng(8)
    edit = {name: {"face": None} for name in rig.names if name != bad}
    edit[bad] = {"face": "left_hand", "left_hand": "right_hand", "right_hand": "face"}
    core = EffectorsCore(rig)
    for _ in range(20):
        t = TRUTH + rng.normal(0.0, 0.05, TRUTH.shape)
        tri = core.points(_views(rig, t, edit, rng))
        for p in (1, 2):
            assert np.linalg.norm(tri.points[p] - t[p]) < 0.025
        assert not tri.present[0] or np.linalg.norm(tri.points[0] - t[0]) < 0.025
    assert core.relabelled_views == 20


def test_a_face_blob_a_hand_beside_it_pulls_off_is_not_taken_for_that_hand():
    """The CMU clip centred, 3 cameras, start-up (frames 5 and 7, issue 9): the left hand is held
    beside the face; cam0 does not see it apart (no left-hand track yet), its face blob takes the
    hand in and lies 3-4 px off, toward it; cam1 sees face and hand apart.  cam0's face ray meets
    cam1's left-hand ray (cam0 and cam1 side by side: any point along the epipolar line), and moving
    cam0's face to the left hand made a left hand 18 cm off.  Two rays that meet by chance do not
    move a blob that near the others' point for its own label."""
    rig = CameraRig.load(config_dir() / "cameras" / "room3.yaml")
    rng = np.random.default_rng(11)
    core = EffectorsCore(rig)
    edit = {"cam0": {"left_hand": None, "right_hand": None}, "cam2": {"left_hand": None, "right_hand": None}}
    wrong = 0
    for _ in range(20):
        t = TRUTH + rng.normal(0.0, 0.02, TRUTH.shape)
        t[1] = t[0] + (0.13, 0.0, -0.02)                  # the left hand beside the face
        blobs = _views(rig, t, edit, rng, noise_px=0.3)
        px0 = rig["cam0"].project(t)
        towards = (px0[1] - px0[0]) / np.linalg.norm(px0[1] - px0[0])
        blobs["cam0"][0][0] += 3.5 * towards              # the merged face blob's centroid
        tri = core.points(blobs)
        if np.isfinite(tri.points[1]).all() and np.linalg.norm(tri.points[1] - t[1]) > 0.03:
            wrong += 1
    assert wrong == 0, f"a left hand over 3 cm off in {wrong} of 20 frames"


@pytest.mark.parametrize("back_m", [0.05, 0.10])
def test_a_faceless_views_hand_track_on_the_back_of_the_head_is_no_face_ray(back_m):
    """The CMU clip where it puts the climber, 3 cameras (frames 83-84, issue 9): cam2 sees the back
    of the head; its right-hand track holds the head, its left-hand track the right hand.  Relabelled
    to agree with cam0 and cam1, its head blob lands on their face point, and used as a face ray it
    pulled the face 6 cm off (13 cm for a head centre 8 cm behind the face): it tells the label was
    wrong, and is left out; the right hand gets cam2's other blob."""
    rig = CameraRig.load(config_dir() / "cameras" / "room3.yaml")
    rng = np.random.default_rng(3)
    core = EffectorsCore(rig)
    for _ in range(20):
        t = TRUTH + rng.normal(0.0, 0.02, TRUTH.shape)
        blobs = _views(rig, t, {"cam2": {"face": None, "left_hand": "right_hand", "right_hand": None}}, rng,
                       noise_px=0.3)
        px, conf = blobs["cam2"]
        px[2], conf[2] = rig["cam2"].project((t[0] + (0.0, back_m, 0.0))[None])[0], 0.9   # behind the face
        tri = core.points(blobs)
        assert tri.present.all()
        assert np.linalg.norm(tri.points[0] - t[0]) < 0.02
        assert not tri.used[0, 2], "the head seen from behind made a face ray"
        assert np.linalg.norm(tri.points[2] - t[2]) < 0.02 and tri.used[2, 2]
    assert core.relabelled_views == 20
