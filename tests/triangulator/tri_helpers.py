"""Shared fixtures of the triangulator tests: the studio rigs and synthetic observations."""
import numpy as np
import pytest

from kagami.runtime.cameras import CameraRig
from kagami.runtime.paths import config_dir


@pytest.fixture(scope="session")
def rig2():
    return CameraRig.load(config_dir() / "cameras" / "studio.yaml")


@pytest.fixture(scope="session")
def rig4():
    return CameraRig.load(config_dir() / "cameras" / "studio4.yaml")


def body_points(n, seed=0):
    """(n, 3) points where face and hands of a seated user can be (world, metres)."""
    rng = np.random.default_rng(seed)
    return rng.uniform([-0.35, -0.45, 0.55], [0.35, 0.05, 1.35], (n, 3))


def observe(rig, points, noise_px=1.0, outlier_rate=0.0, seed=0):
    """Project (n, 3) points into every camera -> (n, V, 2) pixels with seeded Gaussian noise and
    occasional wild blobs (uniform over the image); NaN where the point falls outside a view."""
    rng = np.random.default_rng(seed)
    px = np.stack([c.project(points) for c in rig], axis=1)
    inside = np.stack([c.in_image(px[:, v]) for v, c in enumerate(rig)], axis=1)
    px = px + rng.normal(0.0, noise_px, px.shape)
    if outlier_rate:
        wild = rng.random(px.shape[:2]) < outlier_rate
        px[wild] = rng.uniform([0, 0], [640, 480], (wild.sum(), 2))
    px[~inside] = np.nan
    return px
