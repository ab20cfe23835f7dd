"""Synthetic calibration data: ChArUco views rendered through the studio's known cameras.

Per camera 16 close views (intrinsics) and 10 views both cameras took at once (extrinsics), plus
the board lying on the table at a known place (world frame), written as PNGs the way a user would
give them: ``<dir>/<camera>/<moment>.png`` and ``<dir>/table/<camera>.png``.
"""
from pathlib import Path

import cv2
import numpy as np
import pytest

from kagami.calibration.board import Board
from kagami.calibration.calibrate import FLIP
from kagami.calibration.synthetic import ViewRenderer, board_pose_in_camera, random_board_poses
from kagami.runtime.cameras import CameraRig
from kagami.runtime.paths import config_dir

BOARD = "charuco:9x6:0.04:0.03"
TABLE_ORIGIN = np.array([-0.16, -0.55, 0.72])  # where the board's origin corner lies on the table


@pytest.fixture(scope="session")
def truth_rig():
    return CameraRig.load(config_dir() / "cameras" / "studio.yaml")


@pytest.fixture(scope="session")
def calib_dir(tmp_path_factory, truth_rig):
    rng = np.random.default_rng(1)
    root = tmp_path_factory.mktemp("calib")
    board = Board(BOARD)
    cams = list(truth_rig)
    rend = {c.name: ViewRenderer(board, c) for c in cams}

    def write(cam, name, R_bw, centre):
        R, t = board_pose_in_camera(cam, board, R_bw, centre)
        path = root / cam.name / f"{name}.png"
        path.parent.mkdir(exist_ok=True)
        cv2.imwrite(str(path), rend[cam.name].render(R, t, rng))

    for cam in cams:
        for k, pose in enumerate(random_board_poses([cam], board, 16, rng, centre=cam.center + 0.5 * cam.forward,
                                                    spread=0.1, max_tilt_deg=55, min_visible=0.6)):
            write(cam, f"{cam.name}_close{k:02d}", *pose)
    for k, pose in enumerate(random_board_poses(cams, board, 10, rng, centre=[0, -0.4, 0.95], spread=0.25,
                                                max_tilt_deg=40)):
        for cam in cams:
            write(cam, f"{k:04d}", *pose)
    (root / "table").mkdir()
    for cam in cams:
        img = rend[cam.name].render(cam.R @ FLIP, cam.R @ TABLE_ORIGIN + cam.t, rng)
        cv2.imwrite(str(root / "table" / f"{cam.name}.png"), img)
    return Path(root)
