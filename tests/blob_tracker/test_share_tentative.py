"""A camera that found no skin-like colour at its calibrated face position takes the tentative skin
model another camera learned where the face search found the face (issue 9).

The CMU clip where the clip puts the climber, room rig: the climber starts 1 m from where the
calibration expects the face.  cam0's face search found the face and cam0 learned a tentative model
there; cam1's calibrated position showed no skin-like colour, so cam1 stayed on the fixed rule,
whose face blob took in the neck and the hand beside it (220 px against 120, 3 px off) and put the
face 5-6 cm off in 3D until cam0's final model came 7 frames later.  Here the fixed rule takes the
whole skin-like wall for one blob; with the shared model the face is found at once.
"""
import numpy as np

from kagami.blob_tracker.core import CameraTracker, share_skin

from bt_scene import MiniScene, scene_camera

FACE = (470.0, 170.0)                 # px: far from the calibrated prior (about 320, 123)
FACE_AREA = np.pi * 40 * 52


def _pair(found: bool):
    """cam0 with a tentative model learned on the face (where its search found it: ``found``),
    cam1 on the fixed rule, its face prior moved to the face as the whole-image search does."""
    scene = MiniScene(n=20, face=FACE, left=lambda i: (560.0, 330.0), right=lambda i: (380.0, 330.0))
    img, _ = scene.frame(0)
    yy, xx = np.mgrid[:img.shape[0], :img.shape[1]]
    face = (((xx - FACE[0]) / 36) ** 2 + ((yy - FACE[1]) / 48) ** 2 <= 1).astype(np.uint8) * 255
    ring = (((xx - FACE[0]) / 48) ** 2 + ((yy - FACE[1]) / 60) ** 2 > 1).astype(np.uint8) * 255
    donor = CameraTracker(scene_camera("cam0"), {"markers": False})
    donor.skin.seed(img, face, ring)
    donor.seeding, donor.found_tentative = "tentative", found
    late = CameraTracker(scene_camera("cam1"), {"markers": False})
    late.step(img)
    late.skin.reset()
    late.seeding = "none"            # (its own calibrated position showed no skin-like colour)
    late.tracker.relocate_face(np.array(FACE), FACE_AREA)
    return scene, donor, late


def _faces(scene, cams, late, frames):
    out = []
    for i in frames:
        share_skin(cams)
        face = late.step(scene.frame(i)[0])["blobs"]["face"]
        out.append(None if face is None else float(np.hypot(*(np.asarray(face["centroid"]) - FACE))))
    return out


def test_a_camera_on_the_fixed_rule_takes_the_model_learned_where_the_face_was_found():
    scene, donor, late = _pair(found=True)
    assert _faces(scene, {"cam1": late}, late, range(1, 3)) == [None, None], \
        "the fixed rule takes the skin-like wall with the face: no face"
    errors = _faces(scene, {"cam0": donor, "cam1": late}, late, range(3, 4))
    assert late.seeding == "tentative"
    errors += _faces(scene, {"cam0": donor, "cam1": late}, late, range(4, 8))     # (then its own)
    assert all(e is not None and e < 1.0 for e in errors), errors


def test_a_model_learned_at_the_calibrated_position_is_not_shared():
    """A tentative model from the calibrated rest pose may be the colour of whatever is there."""
    scene, donor, late = _pair(found=False)
    assert _faces(scene, {"cam0": donor, "cam1": late}, late, range(1, 5)) == [None] * 4
    assert late.seeding == "none"


def test_a_learned_model_replaces_a_shared_tentative_one():
    scene, donor, late = _pair(found=True)
    _faces(scene, {"cam0": donor, "cam1": late}, late, range(1, 3))
    donor.seeding = "final"
    share_skin({"cam0": donor, "cam1": late})
    assert late.seeding == "final"
