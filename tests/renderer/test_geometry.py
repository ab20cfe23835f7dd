"""The renderer's small geometry helpers (the avatar is placed with them every skeleton) agree with
numpy's general routines and keep their contracts at the edges."""
import numpy as np

from kagami.renderer.geometry import cross3, frame_z, rotate, unit


def test_helpers_agree_with_numpy_on_random_vectors():
    rng = np.random.default_rng(7)
    for _ in range(200):
        a, b = rng.normal(size=3), rng.normal(size=3)
        assert np.allclose(cross3(a, b), np.cross(a, b), atol=1e-12)
        u = unit(a)
        assert np.isclose(np.linalg.norm(u), 1.0) and np.allclose(u * np.linalg.norm(a), a)
        R = frame_z(a, b)
        assert np.allclose(R.T @ R, np.eye(3), atol=1e-12) and np.isclose(np.linalg.det(R), 1.0)
        assert np.allclose(R[:, 2], u)                       # local +Z along a
        assert R[:, 0] @ b >= -1e-12                         # x leans toward the hint
        angle = rng.uniform(-np.pi, np.pi)
        axis = unit(b)
        v = rotate(a, axis, angle)
        assert np.isclose(np.linalg.norm(v), np.linalg.norm(a))
        assert np.isclose(v @ axis, a @ axis)                # the component along the axis stays
        c, s = np.cos(angle), np.sin(angle)                  # Rodrigues, written out
        expected = a * c + np.cross(axis, a) * s + axis * np.dot(axis, a) * (1 - c)
        assert np.allclose(v, expected, atol=1e-12)


def test_edges_zero_and_non_finite_vectors_and_a_hint_along_z():
    assert np.allclose(unit([0.0, 0.0, 0.0], (1.0, 0.0, 0.0)), [1.0, 0.0, 0.0])
    assert np.allclose(unit([np.nan, 1.0, 0.0]), [0.0, 0.0, 1.0])
    assert np.allclose(unit([np.inf, 0.0, 0.0]), [0.0, 0.0, 1.0])
    R = frame_z([0.0, 0.0, 2.0], [0.0, 0.0, 1.0])            # the hint is z itself: any x will do
    assert np.allclose(R.T @ R, np.eye(3)) and np.allclose(R[:, 2], [0.0, 0.0, 1.0])
