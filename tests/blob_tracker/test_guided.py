"""A hand too small to be a blob in a far camera is found along another camera's ray through it
(the CMU clip on the room rig: 6-11 skin pixels at 4-5 m, issue 9); nothing is found where the
other camera's ray crosses no free skin within reach of the face."""
import dataclasses

import cv2
import numpy as np
import pytest

from kagami.blob_tracker.core import CameraTracker
from kagami.blob_tracker.guided import GuidedSearch
from kagami.blob_tracker.merge import report
from kagami.blob_tracker.segment import Candidate, Segmentation
from kagami.runtime.cameras import CameraRig
from kagami.runtime.paths import config_dir

FACE, LEFT, RIGHT = np.array([0.0, -0.19, 1.17]), np.array([0.25, -0.45, 0.9]), np.array([-0.25, -0.45, 0.9])


def _blob(labels, skin, index, uv, radius):
    cv2.circle(labels, (int(round(uv[0])), int(round(uv[1]))), radius, int(index), -1)
    cv2.circle(skin, (int(round(uv[0])), int(round(uv[1]))), radius, 255, -1)
    area = float(np.count_nonzero(labels == index))
    box = (int(uv[0]) - radius, int(uv[1]) - radius, 2 * radius, 2 * radius)
    return Candidate(index, np.asarray(uv, float), area, box, 0.0, 1.0, 1.0, 0.9, False)


def _far_view(cam, left_hand_at=None, left_hand_px=2):
    """A far camera's state after a frame: face and right hand tracked as blobs, the left hand
    only a few skin pixels (too small for a blob) at ``left_hand_at`` (world, metres) if given."""
    state = CameraTracker(cam)
    assert state.segmenter.scale == 1.0          # the room rig's far cameras work at full resolution
    w, h = cam.image_size
    labels, skin = np.zeros((h, w), np.int32), np.zeros((h, w), np.uint8)
    face = _blob(labels, skin, 1, cam.project(FACE[None])[0], 9)
    right = _blob(labels, skin, 2, cam.project(RIGHT[None])[0], 4)
    if left_hand_at is not None:
        u, v = np.round(cam.project(np.asarray(left_hand_at)[None])[0]).astype(int)
        skin[v - left_hand_px // 2:v - left_hand_px // 2 + left_hand_px, u - 1:u + 2] = 255
    state.last_seg = Segmentation([face, right], labels, skin.copy(), np.zeros((h, w, 3), np.uint8), 1.0, skin)
    state.tracker.assigned = [0, -1, 1]
    state.tracker.tracks[0].area = face.area
    blobs = {"face": report(face.centroid, face.area, face.bbox, 0.0, 0.9, 0, []), "left_hand": None,
             "right_hand": report(right.centroid, right.area, right.bbox, 0.0, 0.9, 2, [])}
    return state, blobs


def _guide(cam):
    """The near view's clean reports of face and both hands."""
    return {lab: report(cam.project(p[None])[0], 300.0, (0, 0, 10, 10), 0.0, 0.9, k, [])
            for k, (lab, p) in enumerate((("face", FACE), ("left_hand", LEFT), ("right_hand", RIGHT)))}


@pytest.mark.parametrize("guide,far", [("cam0", "cam1"), ("cam1", "cam0"), ("cam2", "cam1")])
def test_a_hand_of_a_few_pixels_is_found_on_the_other_views_ray(guide, far):
    rig = CameraRig.load(config_dir() / "cameras" / "room3.yaml")
    state, blobs = _far_view(rig[far], left_hand_at=LEFT)
    states = {far: state, guide: CameraTracker(rig[guide])}
    search = GuidedSearch()
    assert search.after_step(guide, 7, _guide(rig[guide]), states) == 0
    assert search.after_step(far, 7, blobs, states) == 1
    found = blobs["left_hand"]
    assert found["source"] == "guided" and found["confidence"] < 0.5
    assert np.linalg.norm(np.array(found["centroid"]) - rig[far].project(LEFT[None])[0]) < 1.5
    assert blobs["right_hand"]["source"] == "blob", "the tracked hand is left as it was"


@pytest.mark.parametrize("cut", [False, True])
def test_a_hand_the_image_border_cuts_is_found_with_the_trust_of_a_cut_blob(cut):
    """The CMU clip 1.25 m off, 3 cameras (frames 577-595, issue 9): the right hand entering cam2
    at the image border was found along cam0's ray and reported with a found hand's confidence,
    its centroid 4-10 px inward of the hand's, and pulled the 3D point 1 cm off.  Cut by the
    border, it counts as the tracker counts a cut blob of its own."""
    rig = CameraRig.load(config_dir() / "cameras" / "room3.yaml")
    far = rig["cam1"]
    if cut:                                  # the image ends at the hand's last pixel column
        u = int(round(far.project(LEFT[None])[0, 0]))
        far = dataclasses.replace(far, image_size=(u + 2, far.image_size[1]))
    state, blobs = _far_view(far, left_hand_at=LEFT, left_hand_px=4)
    states = {"cam1": state, "cam0": CameraTracker(rig["cam0"])}
    search = GuidedSearch()
    search.after_step("cam0", 7, _guide(rig["cam0"]), states)
    assert search.after_step("cam1", 7, blobs, states) == 1
    found = blobs["left_hand"]
    assert found["source"] == "guided"
    assert found["confidence"] == pytest.approx(0.25 if cut else 0.45, abs=0.01)


@pytest.mark.parametrize("why", ["no skin there", "the right hand's blob", "out of reach", "a stale guide"])
def test_nothing_is_made_where_the_ray_crosses_no_free_skin_within_reach(why):
    rig = CameraRig.load(config_dir() / "cameras" / "room3.yaml")
    far_at = {"no skin there": None, "the right hand's blob": None,
              "out of reach": LEFT + np.array([0.0, -1.8, 0.0]), "a stale guide": LEFT}[why]
    state, blobs = _far_view(rig["cam1"], left_hand_at=far_at)
    guide = _guide(rig["cam0"])
    if why == "the right hand's blob":       # the near view's left hand seen where the right one is
        guide["left_hand"] = report(rig["cam0"].project(RIGHT[None])[0], 300.0, (0, 0, 10, 10), 0.0, 0.9, 1, [])
    if why == "out of reach":                # the near view's ray through a point 1.8 m behind the left hand
        guide["left_hand"] = report(rig["cam0"].project(far_at[None])[0], 300.0, (0, 0, 10, 10), 0.0, 0.9, 1, [])
    states = {"cam1": state, "cam0": CameraTracker(rig["cam0"])}
    search = GuidedSearch()
    search.after_step("cam0", 5 if why == "a stale guide" else 7, guide, states)
    assert search.after_step("cam1", 7, blobs, states) == 0
    assert blobs["left_hand"] is None


def test_a_view_that_cannot_see_the_face_is_searched_at_the_depth_of_the_guides_face():
    """The far view sees the user's back: no face blob.  The guide's face, at the size its depth
    gives, places the face; the few pixels of the left hand on the guide's ray are found."""
    rig = CameraRig.load(config_dir() / "cameras" / "room3.yaml")
    far, near = rig["cam1"], rig["cam0"]
    state, blobs = _far_view(far, left_hand_at=LEFT)
    blobs["face"] = None
    state.tracker.assigned = [-1, -1, 1]
    guide = _guide(near)
    depth = float(near.world_to_camera(FACE[None])[0, 2])
    guide["face"]["area"] = float(np.pi * 0.062 * 0.082 * near.K[0, 0] * near.K[1, 1] / depth**2)
    states = {"cam1": state, "cam0": CameraTracker(near)}
    search = GuidedSearch()
    search.after_step("cam0", 7, guide, states)
    assert search.after_step("cam1", 7, blobs, states) == 1
    assert np.linalg.norm(np.array(blobs["left_hand"]["centroid"]) - far.project(LEFT[None])[0]) < 1.5
    # without the guide's face (nor a hand two views met on) nothing places the hand: no search
    state, blobs = _far_view(far, left_hand_at=LEFT)
    blobs["face"] = None
    del guide["face"], guide["right_hand"]
    search = GuidedSearch()
    search.after_step("cam0", 8, guide, states | {"cam1": state})
    assert search.after_step("cam1", 8, blobs, states | {"cam1": state}) == 0 and blobs["left_hand"] is None


@pytest.mark.parametrize("gap,right_seen,expected", [(1, False, 1), (12, False, 0), (12, True, 1)])
def test_with_no_face_in_any_view_a_hand_is_looked_for_near_where_two_views_last_met_on_it(gap, right_seen,
                                                                                            expected):
    """The user turned away from every camera (no face anywhere, for seconds): a hand both views
    reported cleanly a tick ago bounds the search along the guide's ray; ten ticks on, it is too old,
    unless the other hand, seen by both views now, bounds it (within both arms' span)."""
    rig = CameraRig.load(config_dir() / "cameras" / "room3.yaml")
    far, near = rig["cam1"], rig["cam0"]
    guide = _guide(near)
    del guide["face"]
    if not right_seen:
        del guide["right_hand"]
    state, blobs = _far_view(far, left_hand_at=LEFT + np.array([0.03, 0.0, 0.02]))
    blobs["face"] = None
    state.tracker.assigned = [-1, -1, 1]
    states = {"cam1": state, "cam0": CameraTracker(near)}
    search = GuidedSearch()
    seen = dict(blobs, left_hand=report(far.project(LEFT[None])[0], 40.0, (0, 0, 6, 6), 0.0, 0.9, 1, []))
    search.after_step("cam0", 6, guide, states)
    search.after_step("cam1", 6, seen, states)             # both views on the left hand: a 3D point
    moved = dict(guide, left_hand=report(near.project((LEFT + np.array([0.03, 0.0, 0.02]))[None])[0],
                                         300.0, (0, 0, 10, 10), 0.0, 0.9, 1, []))
    search.after_step("cam0", 6 + gap, moved, states)
    assert search.after_step("cam1", 6 + gap, blobs, states) == expected


def test_a_blob_both_hands_share_is_not_reported_as_either_hand():
    """Scripted tea on the room rig, 2 cameras: the hands together while pouring are one blob in
    cam1, which its hand tracks share without placing them; reported as the right hand at the blob's
    centroid, its ray met cam0's right-hand ray along the epipolar line 14 cm from the hand."""
    rig = CameraRig.load(config_dir() / "cameras" / "room3.yaml")
    cam = rig["cam1"]
    left, right = np.array([0.04, -0.45, 0.9]), np.array([-0.04, -0.45, 0.9])
    state = CameraTracker(cam)
    w, h = cam.image_size
    labels, skin = np.zeros((h, w), np.int32), np.zeros((h, w), np.uint8)
    face = _blob(labels, skin, 1, cam.project(FACE[None])[0], 9)
    both = _blob(labels, skin, 2, cam.project(((left + right) / 2)[None])[0], 7)
    state.last_seg = Segmentation([face, both], labels, skin.copy(), np.zeros((h, w, 3), np.uint8), 1.0, skin)
    state.tracker.assigned = [0, 1, 1]                      # the hands' merge, neither placed
    state.tracker.tracks[0].area = face.area
    blobs = {"face": report(face.centroid, face.area, face.bbox, 0.0, 0.9, 0, []), "left_hand": None,
             "right_hand": None}
    guide = {lab: report(rig["cam0"].project(p[None])[0], 300.0, (0, 0, 10, 10), 0.0, 0.9, k, [])
             for k, (lab, p) in enumerate((("face", FACE), ("left_hand", left), ("right_hand", right)))}
    states = {"cam1": state, "cam0": CameraTracker(rig["cam0"])}
    search = GuidedSearch()
    search.after_step("cam0", 7, guide, states)
    assert search.after_step("cam1", 7, blobs, states) == 0
    assert blobs["left_hand"] is None and blobs["right_hand"] is None


def test_the_rim_the_opening_took_off_a_tracked_hand_is_not_found_as_the_other_hand():
    """The CMU clip turned 25 degrees, 3 cameras: one view had the right hand under the left label,
    and its ray through it crossed cam0's tracked right hand; the skin the opening took off that
    hand's rim (a ring round the blob, its centroid the hand's) was reported as the left hand too."""
    rig = CameraRig.load(config_dir() / "cameras" / "room3.yaml")
    state, blobs = _far_view(rig["cam1"])
    uv = rig["cam1"].project(RIGHT[None])[0]
    cv2.circle(state.last_seg.skin, (int(round(uv[0])), int(round(uv[1]))), 5, 255, -1)   # the raw mask
    guide = _guide(rig["cam0"])
    guide["left_hand"] = report(rig["cam0"].project(RIGHT[None])[0], 300.0, (0, 0, 10, 10), 0.0, 0.9, 1, [])
    states = {"cam1": state, "cam0": CameraTracker(rig["cam0"])}
    search = GuidedSearch()
    search.after_step("cam0", 7, guide, states)
    assert search.after_step("cam1", 7, blobs, states) == 0
    assert blobs["left_hand"] is None


def _two_guides(rig, far, left_guide_at):
    """``far``'s state (face tracked, no hand blob, a few skin pixels at the right hand), and two
    other views' clean reports: one with the right hand where it is, one with its left hand at
    ``left_guide_at`` (world)."""
    state, blobs = _far_view(rig[far], left_hand_at=RIGHT)
    state.last_seg.candidates.pop()          # the right hand is only a few pixels here too
    state.last_seg.labels[state.last_seg.labels == 2] = 0
    state.last_seg.skin[:] = 0
    u, v = np.round(rig[far].project(RIGHT[None])[0]).astype(int)
    state.last_seg.skin[v - 1:v + 2, u - 1:u + 2] = 255
    fu, fv = np.round(rig[far].project(FACE[None])[0]).astype(int)
    cv2.circle(state.last_seg.skin, (int(fu), int(fv)), 9, 255, -1)
    state.tracker.assigned = [0, -1, -1]
    blobs["right_hand"] = None
    guides = {}
    for cam, hands in (("cam0", {"right_hand": RIGHT}), ("cam2", {"left_hand": left_guide_at})):
        guides[cam] = {lab: report(rig[cam].project(p[None])[0], 300.0, (0, 0, 10, 10), 0.0, 0.9, k, [])
                       for k, (lab, p) in enumerate((("face", FACE), *hands.items()))}
    return state, blobs, guides


@pytest.mark.parametrize("right_track_was", ["beside it", "never placed"])
def test_one_component_two_views_guide_both_hands_to_goes_to_one_hand(right_track_was):
    """The CMU clip turned 25 degrees: cam2 had the right hand under the left label and cam1 the
    right hand right; cam0, which saw the right hand as a few pixels, reported both hands on them
    (both rays cross it), and the triangulator made the left hand there.  The hand whose track in
    this view was last nearest gets it; with no track placed, one hand still does, never both."""
    rig = CameraRig.load(config_dir() / "cameras" / "room3.yaml")
    state, blobs, guides = _two_guides(rig, "cam1", left_guide_at=RIGHT)
    if right_track_was == "beside it":
        state.tracker.tracks[1].pos = rig["cam1"].project(LEFT[None])[0]
        state.tracker.tracks[2].pos = rig["cam1"].project(RIGHT[None])[0] + (6.0, 0.0)
    states = {"cam1": state, "cam0": CameraTracker(rig["cam0"]), "cam2": CameraTracker(rig["cam2"])}
    search = GuidedSearch()
    for cam in ("cam0", "cam2"):
        search.after_step(cam, 7, guides[cam], states)
    assert search.after_step("cam1", 7, blobs, states) == 1
    found = [lab for lab in ("left_hand", "right_hand") if blobs[lab] is not None]
    assert len(found) == 1
    if right_track_was == "beside it":
        assert found == ["right_hand"]
        assert np.linalg.norm(np.array(blobs["right_hand"]["centroid"]) - rig["cam1"].project(RIGHT[None])[0]) < 1.5


def test_a_blob_both_hand_tracks_share_is_the_other_hands_once_one_is_found_elsewhere():
    """The CMU clip where it puts the climber: cam1's two hand tracks both sat on the right hand's
    blob (a merge that was none) while the left hand was a few pixels; the guided search found the
    left hand, and the shared blob, left out as a merge, is then the right hand's."""
    rig = CameraRig.load(config_dir() / "cameras" / "room3.yaml")
    state, blobs = _far_view(rig["cam1"], left_hand_at=LEFT)
    state.tracker.assigned = [0, 1, 1]                     # both tracks on the right hand's blob
    blobs["right_hand"] = None
    states = {"cam1": state, "cam0": CameraTracker(rig["cam0"])}
    search = GuidedSearch()
    search.after_step("cam0", 7, _guide(rig["cam0"]), states)
    assert search.after_step("cam1", 7, blobs, states) == 2
    for lab, p in (("left_hand", LEFT), ("right_hand", RIGHT)):
        assert blobs[lab]["source"] == "guided"
        assert np.linalg.norm(np.array(blobs[lab]["centroid"]) - rig["cam1"].project(p[None])[0]) < 1.5


@pytest.mark.parametrize("hand_at_head", [False, True])
def test_a_hand_report_on_a_fragment_of_the_head_gives_way_to_where_the_guide_puts_the_hand(hand_at_head):
    """The CMU clip at -1.0,1.0, 2 cameras (frames 416-419, issue 9): the climber's back to cam0,
    which sees the head as skin fragments; its face track holds one, its left-hand track another
    beside it, and the left hand itself is a few pixels on cam1's ray through it.  That report gives
    way to the guided one; a hand really at the head, which the guide's ray meets, is kept."""
    rig = CameraRig.load(config_dir() / "cameras" / "room3.yaml")
    far, near = rig["cam1"], rig["cam0"]
    hand = FACE + (0.05, -0.02, -0.06) if hand_at_head else LEFT
    state, blobs = _far_view(far, left_hand_at=None if hand_at_head else LEFT)
    seg, face_px = state.last_seg, far.project(FACE[None])[0]
    state.tracker.tracks[0].pos = face_px.copy()
    frag_px = far.project(hand[None])[0] if hand_at_head else face_px + (6.0, -5.0)
    frag = _blob(seg.labels, seg.skin, 3, frag_px, 2)
    seg.candidates.append(frag)
    state.tracker.assigned = [0, 2, 1]
    blobs["left_hand"] = report(frag.centroid, frag.area, frag.bbox, 0.0, 0.9, 1, [])
    guide = _guide(near)
    guide["left_hand"] = report(near.project(hand[None])[0], 300.0, (0, 0, 10, 10), 0.0, 0.9, 1, [])
    states = {"cam1": state, "cam0": CameraTracker(near)}
    search = GuidedSearch()
    search.after_step("cam0", 7, guide, states)
    found = search.after_step("cam1", 7, blobs, states)
    if hand_at_head:
        assert found == 0 and blobs["left_hand"]["source"] == "blob"
    else:
        assert found == 1 and blobs["left_hand"]["source"] == "guided"
        assert np.linalg.norm(np.array(blobs["left_hand"]["centroid"]) - far.project(LEFT[None])[0]) < 1.5
