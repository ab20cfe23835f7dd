"""A camera that sees the user's back has a hand track on the head and the real hand untracked; a
camera that sees the face moves it (the CMU clip on the room rig, issue 9).  Nothing is moved where
this view's reports fit, where nothing gives the face's position, or where the only blob the ray
meets is the other hand's."""
import numpy as np

from kagami.blob_tracker.core import CameraTracker
from kagami.blob_tracker.merge import report
from kagami.blob_tracker.relink import HandRelink
from kagami.blob_tracker.segment import Candidate, Segmentation
from kagami.runtime.cameras import CameraRig
from kagami.runtime.paths import config_dir

FACE, LEFT, RIGHT = np.array([0.0, -0.19, 1.17]), np.array([0.3, -0.42, 1.02]), np.array([-0.22, -0.58, 0.82])
HEAD_BACK = FACE + np.array([0.0, 0.04, 0.0])     # the back of the head, seen by a camera behind


def _rig():
    return CameraRig.load(config_dir() / "cameras" / "room3.yaml")


def _view(cam, parts: dict, held: list[str | None]):
    """A camera's state after a frame whose candidates are the world points ``parts`` (name ->
    (3,)), with the face, left and right tracks holding the candidates named by ``held``."""
    state = CameraTracker(cam)
    w, h = cam.image_size
    names = list(parts)
    cands = [Candidate(k + 1, cam.project(p[None])[0], 150.0, (0, 0, 12, 12), 0.0, 1.2, 1.0, 0.9, False)
             for k, p in enumerate(parts.values())]
    state.last_seg = Segmentation(cands, np.zeros((h // 2, w // 2), np.int32), np.zeros((h // 2, w // 2), np.uint8),
                                  np.zeros((h // 2, w // 2, 3), np.uint8), 0.5)
    state.tracker.assigned = [names.index(x) if x is not None else -1 for x in held]
    blobs = {}
    for t, (lab, x) in enumerate(zip(("face", "left_hand", "right_hand"), held)):
        track = state.tracker.tracks[t]
        if x is None:
            blobs[lab] = None
            continue
        c = cands[names.index(x)]
        track.pos, track.area, track.missing, track.track_id = c.centroid.copy(), c.area, 0, t
        blobs[lab] = report(c.centroid, c.area, c.bbox, 0.0, 0.9, t, [])
    return state, blobs


def _guide(cam):
    return {lab: report(cam.project(p[None])[0], 300.0, (0, 0, 10, 10), 0.0, 0.9, k, [])
            for k, (lab, p) in enumerate((("face", FACE), ("left_hand", LEFT), ("right_hand", RIGHT)))}


def _scene(rig, faceless="cam1", guide="cam0", held=("left", "head")):
    """The faceless view: its left-hand track on the right hand's blob and its right-hand track on
    the head (``held``), the left hand's blob free."""
    state, blobs = _view(rig[faceless], {"head": HEAD_BACK, "left": LEFT, "right": RIGHT},
                         [None, "right", "head"] if held == ("left", "head") else [None, *held])
    return {faceless: state, guide: CameraTracker(rig[guide])}, blobs


def test_a_faceless_views_hands_move_to_the_blobs_the_face_seeing_views_rays_meet():
    rig = _rig()
    states, blobs = _scene(rig)
    relink = HandRelink()
    moved = 0
    for tick in (1, 2):                             # a wrong report is out-voted twice before it moves
        assert relink.after_step("cam0", tick, _guide(rig["cam0"]), states) == 0
        moved += relink.after_step("cam1", tick, blobs, states)
        if tick == 1:
            assert moved == 0 and blobs["left_hand"]["confidence"] == 0.9
    assert moved == 2
    cam = rig["cam1"]
    for lab, p in (("left_hand", LEFT), ("right_hand", RIGHT)):
        assert np.linalg.norm(np.array(blobs[lab]["centroid"]) - cam.project(p[None])[0]) < 0.5, lab
        assert blobs[lab]["confidence"] < 0.8, "a moved track is not a clean guide for others"
    tracks = states["cam1"].tracker.tracks
    assert np.linalg.norm(tracks[1].pos - cam.project(LEFT[None])[0]) < 0.5
    assert states["cam1"].tracker.assigned[1:] == [1, 2]


def test_a_hand_moved_onto_a_blob_cut_by_the_image_border_weighs_as_the_trackers_own_cut_blob():
    """The free blob is the left hand half out of the view (the CMU clip 1.25 m off, cam2's hand at
    its border, whose centroid lies 4-5 px inward): the moved track's report is as unsure as the
    tracker's own report of a cut blob, so it pulls the triangulated point less."""
    from kagami.blob_tracker.tracker import BLOB_CONF, BORDER_CONF
    rig = _rig()
    states, blobs = _scene(rig)
    left = states["cam1"].last_seg.candidates[1]
    assert np.linalg.norm(left.centroid - rig["cam1"].project(LEFT[None])[0]) < 0.5
    left.border = True
    relink = HandRelink()
    for tick in (1, 2):
        relink.after_step("cam0", tick, _guide(rig["cam0"]), states)
        relink.after_step("cam1", tick, blobs, states)
    assert blobs["left_hand"]["confidence"] == round(relink.confidence * BORDER_CONF / BLOB_CONF, 3)
    assert blobs["right_hand"]["confidence"] == relink.confidence


def test_a_view_processed_before_the_face_seeing_one_is_corrected_for_its_next_frame():
    rig = _rig()
    states, blobs = _scene(rig)
    relink = HandRelink()
    for tick in (1, 2):                              # cam1 first: its reports of the tick are out
        relink.after_step("cam1", tick, blobs, states)
        relink.after_step("cam0", tick, _guide(rig["cam0"]), states)
    assert blobs["left_hand"]["confidence"] == 0.9, "what was published is left as it was"
    tracks = states["cam1"].tracker.tracks
    assert np.linalg.norm(tracks[1].pos - rig["cam1"].project(LEFT[None])[0]) < 0.5
    assert np.linalg.norm(tracks[2].pos - rig["cam1"].project(RIGHT[None])[0]) < 0.5


def test_reports_that_fit_are_left_alone():
    rig = _rig()
    states, blobs = _scene(rig, held=("left", "right"))
    relink = HandRelink()
    for tick in (1, 2, 3):
        relink.after_step("cam0", tick, _guide(rig["cam0"]), states)
        assert relink.after_step("cam1", tick, blobs, states) == 0
    assert states["cam1"].tracker.assigned[1:] == [1, 2]


def test_nothing_moves_without_a_face_point_or_onto_the_other_hands_blob():
    rig = _rig()
    relink = HandRelink()
    states, blobs = _scene(rig)
    guide = _guide(rig["cam0"])
    guide["face"] = None                             # no view sees the face: no face point, no guide
    for tick in (1, 2, 3):
        relink.after_step("cam0", tick, guide, states)
        assert relink.after_step("cam1", tick, blobs, states) == 0
    # the left hand hidden in the faceless view: its ray meets only the right hand's blob, held by
    # the right-hand track, which fits -- it is not taken
    state, blobs = _view(rig["cam1"], {"head": HEAD_BACK, "right": RIGHT}, [None, None, "right"])
    states = {"cam1": state, "cam0": CameraTracker(rig["cam0"])}
    guide = _guide(rig["cam0"])
    guide["left_hand"] = report(rig["cam0"].project(RIGHT[None])[0] + (0.0, 0.0), 300.0, (0, 0, 10, 10),
                                0.0, 0.9, 1, [])
    guide["right_hand"] = None
    for tick in (1, 2, 3):
        relink.after_step("cam0", tick, guide, states)
        assert relink.after_step("cam1", tick, blobs, states) == 0
    assert state.tracker.assigned == [-1, -1, 1] and blobs["right_hand"]["confidence"] == 0.9


def _two_ticks(good_blobs: dict, bad_blobs: dict, states: dict) -> tuple[list[int], dict]:
    """Two ticks of a fresh relink, cam0 then cam1: (what it moved in cam1 each tick, cam1's last blobs)."""
    relink = HandRelink()
    moved = []
    for tick in (1, 2):
        relink.after_step("cam0", tick, dict(good_blobs), states)
        blobs = dict(bad_blobs)
        moved.append(relink.after_step("cam1", tick, blobs, states))
    return moved, blobs


def test_with_no_view_seeing_the_face_the_view_whose_report_nothing_meets_is_moved():
    """CMU clip 1.25 m off: the user turned from both cameras; one view's right-hand track sat on
    a blob no ray of the other view meets, while the real hand was a free blob that the other
    view's right hand meets.  After two ticks in a row that view's track is moved; the other's
    is left alone."""
    rig = _rig()
    wrong = np.array([-0.05, -0.05, 1.45])                    # a patch of skin near the head
    good, good_blobs = _view(rig["cam0"], {"left": LEFT, "right": RIGHT}, [None, "left", "right"])
    bad, bad_blobs = _view(rig["cam1"], {"left": LEFT, "right": RIGHT, "patch": wrong}, [None, "left", "patch"])
    states = {"cam0": good, "cam1": bad}
    moved, blobs = _two_ticks(good_blobs, bad_blobs, states)
    assert moved == [0, 1]
    assert bad.tracker.assigned[2] == 1 and good.tracker.assigned[1:] == [0, 1]
    assert np.linalg.norm(np.asarray(blobs["right_hand"]["centroid"]) - rig["cam1"].project(RIGHT[None])[0]) < 0.5
    # both views explained either way (each has a free blob the other's report meets): nothing
    both, both_blobs = _view(rig["cam0"], {"left": LEFT, "right": RIGHT, "patch": wrong}, [None, "left", "right"])
    bad, bad_blobs = _view(rig["cam1"], {"left": LEFT, "right": RIGHT, "patch": wrong}, [None, "left", "patch"])
    states, relink = {"cam0": both, "cam1": bad}, HandRelink()
    for tick in (1, 2, 3):
        relink.after_step("cam0", tick, dict(both_blobs), states)
        assert relink.after_step("cam1", tick, dict(bad_blobs), states) == 0



def test_a_track_already_on_the_blob_the_rays_meet_is_not_moved_again():
    """The CMU clip 1.25 m off, 3 cameras: cam2's right-hand track followed the hand into view
    across the border, unreported while cut (its centroid lies inward), and the relink "moved" it
    onto the blob it already held every frame, a new track id each time, reporting the cut blob."""
    rig = _rig()
    states, blobs = _scene(rig, held=("left", "right"))
    blobs["right_hand"] = None                      # the tracker holds the right hand's blob, unreported
    relink = HandRelink()
    ids = states["cam1"].tracker.tracks[2].track_id
    for tick in (1, 2, 3):
        relink.after_step("cam0", tick, _guide(rig["cam0"]), states)
        assert relink.after_step("cam1", tick, blobs, states) == 0
    assert blobs["right_hand"] is None and states["cam1"].tracker.tracks[2].track_id == ids


def _faceless_pair(rig, cam1_parts: dict, cam1_held: list):
    """cam0 sees neither the face nor anything but the hands, both held cleanly; cam1 as given."""
    good, good_blobs = _view(rig["cam0"], {"left": LEFT, "right": RIGHT}, [None, "left", "right"])
    bad, bad_blobs = _view(rig["cam1"], cam1_parts, cam1_held)
    return {"cam0": good, "cam1": bad}, good_blobs, bad_blobs


def test_with_no_view_seeing_the_face_a_face_track_on_the_other_views_hand_gives_it_up():
    """The CMU clip where it puts the climber, 2 cameras, the back turned to both: cam1's face track,
    re-acquired while the user faced away, took the right hand, and the right-hand track the ear
    the face track had followed (19 frames without a right hand).  The right-hand track moves to
    the blob cam0's right hand meets, and the face track lets it go."""
    rig = _rig()
    ear = HEAD_BACK + np.array([0.07, 0.0, 0.0])
    states, good_blobs, bad_blobs = _faceless_pair(rig, {"left": LEFT, "right": RIGHT, "ear": ear},
                                                   ["right", "left", "ear"])
    bad_blobs["face"]["area"] = 60.0       # a hand's size: a face turned away, not one cam1 sees
    moved, blobs = _two_ticks(good_blobs, bad_blobs, states)
    assert moved == [0, 1]
    bad = states["cam1"].tracker
    assert bad.assigned == [-1, 0, 1], "the right hand on its blob, the face track let go"
    assert blobs["face"] is None and bad.tracks[0].pos is None
    assert np.linalg.norm(np.asarray(blobs["right_hand"]["centroid"]) - rig["cam1"].project(RIGHT[None])[0]) < 0.5


def test_a_hand_report_a_third_view_agrees_with_is_not_moved():
    """The CMU clip where it puts the climber, 3 cameras: cam2's left-hand track had taken the face,
    cam0's and cam1's held the left hand.  cam1's face track holds the head, which cam2's "left
    hand" ray meets: cam1 is not the wrong view (cam0 agrees with its left hand), and nothing moves."""
    rig = _rig()
    states, good_blobs, bad_blobs = _faceless_pair(rig, {"left": LEFT, "right": RIGHT, "head": FACE},
                                                   ["head", "left", "right"])
    bad_blobs["face"]["area"] = 60.0       # the ear of a head turned away: no face cam1 sees
    odd, odd_blobs = _view(rig["cam2"], {"face": FACE, "right": RIGHT}, [None, "face", "right"])
    states["cam2"] = odd
    relink = HandRelink()
    for tick in (1, 2, 3):
        relink.after_step("cam0", tick, dict(good_blobs), states)
        relink.after_step("cam1", tick, dict(bad_blobs), states)
        relink.after_step("cam2", tick, dict(odd_blobs), states)
    assert states["cam1"].tracker.assigned == [2, 0, 1], "cam1, which cam0 agrees with, is left alone"
    assert states["cam0"].tracker.assigned[1:] == [0, 1]
