"""The N-view triangulation core: accuracy, rejection of a wrong view, missing points, shapes."""
import cv2
import numpy as np
import pytest

from kagami.runtime.cameras import CameraRig
from kagami.runtime.paths import config_dir
from kagami.triangulator.triangulate import Triangulator, closest_point

from tri_helpers import body_points, observe


def rms_cm(a, b):
    return 100 * float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))))


def test_exact_observations_give_exact_points(rig4):
    X = body_points(50)
    tri = Triangulator(list(rig4))
    r = tri.solve(observe(rig4, X, noise_px=0.0))
    assert r.present.all()
    assert np.abs(r.points - X).max() < 1e-6
    assert r.residual_px.max() < 1e-4
    assert not r.rejected.any()


def test_closest_point_of_two_skew_rays():
    # rays x-axis at z=0 and y-axis at z=1: the closest point is midway, (0, 0, 0.5)
    origins = np.array([[-1.0, 0, 0], [0, -1.0, 1.0]])
    dirs = np.array([[[1.0, 0, 0], [0, 1.0, 0]]])
    p = closest_point(origins, dirs, np.ones((1, 2)))
    assert np.allclose(p, [[0, 0, 0.5]])
    # parallel rays do not fix a point
    assert np.isnan(closest_point(origins, np.array([[[1.0, 0, 0], [1.0, 0, 0]]]), np.ones((1, 2)))).all()


def test_tracker_noise_two_cameras_within_a_centimetre(rig2):
    """The unit-level proof of the 1 cm goal: 2 cameras, 1 px centroid noise."""
    X = body_points(3000, seed=1)
    r = Triangulator(list(rig2)).solve(observe(rig2, X, noise_px=1.0, seed=2))
    ok = r.present
    assert ok.mean() > 0.95
    err = rms_cm(r.points[ok], X[ok])
    print(f"2 cameras, 1.0 px noise: {err:.2f} cm RMS, residual {np.nanmedian(r.residual_px):.2f} px")
    assert err < 1.0


def test_matches_cv2_triangulate_points_on_undistorted_views(rig2):
    X = body_points(200, seed=3)
    px = observe(rig2, X, noise_px=0.7, seed=4)
    ok = np.isfinite(px).all(axis=(1, 2))
    c0, c1 = rig2.cameras
    u0 = cv2.undistortPoints(px[ok, 0, None], c0.K, c0.dist, P=c0.K)[:, 0]
    u1 = cv2.undistortPoints(px[ok, 1, None], c1.K, c1.dist, P=c1.K)[:, 0]
    h = cv2.triangulatePoints(c0.projection_matrix, c1.projection_matrix, u0.T, u1.T)
    ref = (h[:3] / h[3]).T
    ours = Triangulator(list(rig2)).solve(px[ok], reject=False).points
    assert np.abs(ours - ref).max() < 2e-3  # same geometry, the two least-squares criteria differ
    assert abs(rms_cm(ours, X[ok]) - rms_cm(ref, X[ok])) < 0.05


def test_one_wrong_camera_of_four_is_rejected(rig4):
    X = body_points(1000, seed=5)
    px = observe(rig4, X, noise_px=1.0, seed=6)
    px[:, 2, 0] += 40.0  # cam2's blob 40 px off
    tri = Triangulator(list(rig4), max_reprojection_px=6.0)
    seen4 = np.isfinite(px).all(axis=(1, 2))
    # (a point only one good view and the wrong one saw cannot be told apart: a shift along the
    # epipolar line is invisible to two views; the goal is about points the rig sees from 3+)
    assert seen4.mean() > 0.98
    r = tri.solve(px[seen4])
    assert r.present.all()
    assert r.rejected[:, 2].mean() > 0.99
    assert r.rejected[:, [0, 1, 3]].mean() < 0.01
    err = rms_cm(r.points, X[seen4])
    naive = tri.solve(px[seen4], reject=False)
    print(f"4 cameras, cam2 40 px off: {err:.2f} cm RMS with rejection, "
          f"{rms_cm(naive.points, X[seen4]):.2f} cm without")
    assert err < 1.0
    assert rms_cm(naive.points, X[seen4]) > 2.0  # the test can fail


def test_two_disagreeing_views_make_the_point_missing(rig2):
    X = body_points(20, seed=7)
    px = observe(rig2, X, noise_px=0.0)
    px[:, 1, 1] += 40.0  # vertical shift: off the epipolar line in this side-by-side rig
    r = Triangulator(list(rig2)).solve(px)
    assert not r.present.any()
    assert np.isnan(r.points).all() and (r.confidence == 0).all()
    assert r.rejected.all()


def test_one_view_is_missing_not_guessed(rig4):
    X = body_points(5, seed=8)
    px = observe(rig4, X, noise_px=0.0)
    px[:, 1:] = np.nan
    r = Triangulator(list(rig4)).solve(px)
    assert not r.present.any() and not r.rejected.any() and not r.used.any()


def test_point_behind_the_cameras_is_rejected(rig2):
    # pixels of a point far behind both cameras: rays meet behind them -> not a point
    cams = list(rig2)
    fwd = np.array([c.forward for c in cams])
    centre = np.mean([c.center for c in cams], axis=0)
    X = centre + 2.0 * fwd.mean(axis=0)          # in front
    Xb = centre - 2.0 * fwd.mean(axis=0)         # behind
    px = np.stack([c.project(X[None])[0] for c in cams])[None]
    # the pixel a point behind the camera maps to through the centre (project() refuses it)
    pb = []
    for c in cams:
        xc = c.world_to_camera(Xb[None])[0]
        pb.append((c.K @ (xc / xc[2]))[:2])
    r = Triangulator(cams).solve(np.array(pb)[None])
    assert not r.present.any()
    assert Triangulator(cams).solve(px).present.all()


def test_confidence_rises_with_views_and_falls_with_residual(rig4):
    X = body_points(200, seed=9)
    tri4 = Triangulator(list(rig4))
    px = observe(rig4, X, noise_px=0.5, seed=10)
    c4 = tri4.solve(px).confidence
    px2 = px.copy()
    px2[:, 2:] = np.nan
    c2 = tri4.solve(px2).confidence
    ok = (c4 > 0) & (c2 > 0)
    assert np.median(c4[ok]) > np.median(c2[ok])
    noisy = tri4.solve(observe(rig4, X, noise_px=2.5, seed=10)).confidence
    assert np.median(noisy[noisy > 0]) < np.median(c4[ok])
    blob_conf = np.full(px.shape[:2], 0.5)
    half = tri4.solve(px, confidence=blob_conf).confidence
    assert np.allclose(half[ok], 0.5 * c4[ok])


def test_shape_is_checked(rig2):
    with pytest.raises(ValueError, match=r"\(M, 2, 2\)"):
        Triangulator(list(rig2)).solve(np.zeros((3, 3, 2)))


def test_two_agreeing_wrong_views_do_not_outvote_two_better_ones(rig4):
    """cam2 and cam3 both see another point 10 cm away (they agree with each other); cam0 and cam1
    agree on the true one.  Two against two is a tie the residuals cannot judge well; where the
    point was last seen (the prior) settles it."""
    X = body_points(400, seed=11)
    rng = np.random.default_rng(12)
    px = np.stack([c.project(X) for c in rig4], axis=1)
    px[:, :2] += rng.normal(0, 0.2, (len(X), 2, 2))
    off = X + [0.07, 0.0, 0.07]
    px[:, 2:] = np.stack([c.project(off) for c in list(rig4)[2:]], axis=1) + rng.normal(0, 1.0, (len(X), 2, 2))
    ok = np.isfinite(px).all(axis=(1, 2))
    tri = Triangulator(list(rig4))
    blind = tri.solve(px[ok])
    prior = X[ok] + rng.normal(0, 0.02, (ok.sum(), 3))  # last seen within a couple of cm
    r = tri.solve(px[ok], prior=prior)
    pick = [(t.used[:, 0] & t.used[:, 1] & ~t.used[:, 2] & ~t.used[:, 3]).mean() for t in (blind, r)]
    print(f"two agreeing wrong views: right pair kept for {pick[0]:.1%} of points without a prior, "
          f"{pick[1]:.1%} with one")
    assert pick[0] > 0.5
    assert pick[1] > 0.99
    assert rms_cm(r.points, X[ok]) < 1.0


def test_two_views_against_two_the_more_trusted_pair_wins_over_the_prior(rig4):
    """1.25 m off the origin, 3 cameras (CMU clip frames 455-458): a far view's left hand found
    along another camera's ray (confidence 0.45) lay 14 px off and met one clean view; the other
    clean view met the first.  The tie went to the candidate nearest the last published point,
    itself made with the guided blob, so it stayed 8 cm off for frames.  The two clean blobs win."""
    X = body_points(1)
    px = observe(rig4, X, noise_px=0.0)
    px[0, 2] = np.nan                                   # three views see it
    px[0, 3] += [14.0, 0.0]                              # the guided blob, off
    conf = np.array([[0.9, 0.9, 0.0, 0.45]])
    tri = Triangulator(list(rig4))
    wrong = tri.solve(np.where(np.arange(4)[None, :, None] == 1, np.nan, px), conf).points   # views 0 and 3
    r = tri.solve(px, conf, prior=wrong)
    assert r.used[0].tolist() == [True, True, False, False]
    assert np.linalg.norm(r.points[0] - X[0]) < 1e-6


@pytest.mark.parametrize("along_m", [-0.08, -0.075])
@pytest.mark.parametrize("noise_px", [-0.5, 0.5, 1.0])
def test_of_two_views_either_of_which_can_go_the_less_confident_one_goes(along_m, noise_px):
    """The CMU clip where it puts the climber, 3 cameras (frame 564, issue 9): cam2's face blob, cut
    and re-acquired (confidence 0.35), lay off the face but on cam0's ray through it, so cam0 and
    cam2 met within 0.02 px; with all three disagreeing, leaving out cam1 (its face right, 1 px of
    noise) fitted best, and the face came out 4-8 cm off.  Either removal leaves two views that
    agree; the residuals cannot say which view is off, and the unsure one is left out."""
    rig = CameraRig.load(config_dir() / "cameras" / "room3.yaml")
    face = np.array([0.49, 0.07, 1.67])
    cam0 = rig["cam0"]
    _, d = cam0.rays(cam0.project(face[None]))
    beside = face + along_m * d[0] / np.linalg.norm(d[0])        # on cam0's ray through the face
    px = np.stack([cam.project((beside if cam.name == "cam2" else face)[None])[0] for cam in rig])
    px[1, 1] += noise_px
    r = Triangulator(list(rig)).solve(px[None], np.array([[0.9, 0.9, 0.35]]))
    assert r.used[0].tolist() == [True, True, False]
    assert np.linalg.norm(r.points[0] - face) < 0.01


@pytest.mark.parametrize("off_px", [2.0, 2.8])
def test_a_view_a_few_pixels_off_within_the_threshold_counts_less_in_a_three_view_point(off_px):
    """The CMU clip 1.25 m off, 3 cameras (frames 581-588 and 615-617, issue 9): cam2 saw the right
    hand partly hidden by the torso, its centroid the visible part's, 4-5 px from the hand's, under
    the 3 px threshold at the compromise point, while cam0 and cam1 agreed within half a pixel.
    Plain least squares gave 1-1.5 cm, two cameras alone 0.2 cm.  The polish leaves the error with
    the view it came from; without it (``robust_px`` None) the point is the plain least squares'."""
    rig = CameraRig.load(config_dir() / "cameras" / "room3.yaml")
    hand = np.array([-0.45, 0.55, 1.1])
    px = np.stack([cam.project(hand[None])[0] for cam in rig])
    px[2] += off_px * np.array([0.6, 0.8])
    tri = Triangulator(list(rig))
    conf = np.array([[0.9, 0.9, 0.45]])
    plain = tri.solve(px[None], conf)
    polished = tri.solve(px[None], conf, robust_px=np.array([0.5]))
    assert plain.used[0].all() and polished.used[0].all(), "cam2 is within the threshold: not rejected"
    err_plain, err = (np.linalg.norm(r.points[0] - hand) for r in (plain, polished))
    assert err < 0.6 * err_plain
    assert polished.view_residual_px[0, :2].max() < 0.5 * plain.view_residual_px[0, :2].max()
    off = tri.solve(px[None], conf, robust_px=np.array([0.0]))
    assert np.allclose(off.points, plain.points)


def test_a_two_view_point_is_not_polished(rig2):
    """Two views cannot tell which of them is off: the polish leaves a two-view point alone."""
    X = body_points(20, seed=3)
    px = observe(rig2, X, noise_px=1.5, seed=4)
    tri = Triangulator(list(rig2))
    assert np.allclose(tri.solve(px).points, tri.solve(px, robust_px=np.full(20, 0.3)).points)
