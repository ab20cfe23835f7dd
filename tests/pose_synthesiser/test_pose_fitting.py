"""Body-part fitting: +Z along each link, orthonormal frames, a twist that moves continuously."""
import numpy as np

from kagami.runtime import body as skeleton
from kagami.pose_synthesiser.fabrik import FabrikSolver, fabrik_chain
from kagami.pose_synthesiser.fitting import Fitter, _qswing, quat_to_matrix, quaternions
from kagami.pose_synthesiser.synthesis import PoseSynthesiser

SK = skeleton.load()


def random_rotations(rng, n):
    q = rng.normal(size=(n, 4))
    return quat_to_matrix(q / np.linalg.norm(q, axis=1, keepdims=True))


def test_quaternion_round_trip():
    R = random_rotations(np.random.default_rng(0), 200)
    q = quaternions(R)
    assert np.all(q[:, 0] >= 0)
    np.testing.assert_allclose(quat_to_matrix(q), R, atol=1e-12)


def test_swing_maps_u_onto_v_including_opposites():
    rng = np.random.default_rng(1)
    u = rng.normal(size=(50, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = rng.normal(size=(50, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    v[:3] = -u[:3]
    v[3] = u[3]
    for a, b in zip(u, v):
        q = np.array(_qswing(tuple(a), tuple(b)))
        np.testing.assert_allclose(quat_to_matrix(q[None])[0] @ a, b, atol=1e-6)


def test_rest_pose_fits_the_rest_frames():
    f = Fitter(SK)
    pos, q, length = f.fit(SK.rest)
    np.testing.assert_allclose(quat_to_matrix(q), f.rest_frames, atol=1e-12)
    np.testing.assert_allclose(length, SK.lengths, atol=1e-12)
    np.testing.assert_allclose(pos, (SK.rest[SK.link_a] + SK.rest[SK.link_b]) / 2)


def test_parts_follow_a_motion_continuously():
    """Along a smooth motion every link's +Z is its direction and the frames never jump."""
    s = PoseSynthesiser({"height_m": 1.7})
    prev = None
    for i in range(120):
        a = i / 120 * 2 * np.pi
        left = (0.25 + 0.1 * np.sin(a), -0.35 - 0.15 * np.sin(2 * a), 0.95 + 0.2 * np.cos(a))
        right = (-0.2 - 0.15 * np.cos(a), -0.4, 0.85 + 0.25 * np.sin(a))
        face = (0.04 * np.sin(a), -0.095, 1.21)
        out = s.step({"points": {"face": {"position": face}, "left_hand": {"position": left},
                                 "right_hand": {"position": right}}}, i / 30)
        for name, link in out["links"].items():
            d = np.subtract(out["joints"][link["to"]], out["joints"][link["from"]])
            R = quat_to_matrix(np.array([link["rotation"]]))[0]
            np.testing.assert_allclose(R[:, 2], d / np.linalg.norm(d), atol=1e-9)
            mid = np.add(out["joints"][link["to"]], out["joints"][link["from"]]) / 2
            np.testing.assert_allclose(link["position"], mid)
        q = np.array([out["links"][n]["rotation"] for n in SK.links])
        if prev is not None:
            assert np.all(np.einsum("ij,ij->i", q, prev) > 0.98), "a part's frame jumped between frames"
        prev = q


def test_fabrik_chain_reaches_and_keeps_lengths():
    joints = np.array([[0, 0, 0], [0, 0, -0.3], [0, 0, -0.6]], float)
    lengths = np.array([0.3, 0.3])
    out, it = fabrik_chain(joints + [0.01, 0, 0], lengths, np.array([0.3, -0.2, -0.2]))
    assert np.linalg.norm(out[-1] - [0.3, -0.2, -0.2]) <= 1e-3 and it > 0
    np.testing.assert_allclose(np.linalg.norm(np.diff(out, axis=0), axis=1), lengths, atol=1e-9)
    out, it = fabrik_chain(joints, lengths, np.array([5.0, 0, 0]))
    np.testing.assert_allclose(out[-1], [0.6, 0, 0])


def test_fabrik_solver_keeps_every_link():
    f = FabrikSolver(SK)
    ix = SK.index
    P, it = f.solve(SK.rest[ix["head"]] + [0, -0.05, -0.02], {"left_hand": np.array([0.25, -0.35, 0.85]),
                                                             "right_hand": None})
    assert np.abs(SK.link_errors(P)).max() <= 1e-3
    assert np.linalg.norm(P[ix["left_hand"]] - [0.25, -0.35, 0.85]) <= 1e-3
