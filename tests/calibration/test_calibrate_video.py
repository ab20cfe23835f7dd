"""`kagami calibrate cameras` from a video folder (ChArUco) and a single camera with a chessboard."""
import cv2
import numpy as np
import yaml

from kagami.calibration import cli
from kagami.calibration.board import Board
from kagami.calibration.calibrate import FLIP
from kagami.calibration.synthetic import ViewRenderer, board_pose_in_camera, random_board_poses

from calib_helpers import BOARD, TABLE_ORIGIN


def test_video_folder_with_world_frame(truth_rig, tmp_path, capsys):
    rng = np.random.default_rng(5)
    board = Board(BOARD)
    cams = list(truth_rig)
    rend = {c.name: ViewRenderer(board, c) for c in cams}
    poses = []
    for cam in cams:  # close views of one camera (the other mostly misses the board), then shared ones
        poses += random_board_poses([cam], board, 10, rng, centre=cam.center + 0.5 * cam.forward,
                                    spread=0.1, max_tilt_deg=50, min_visible=0.6)
    poses += random_board_poses(cams, board, 8, rng, centre=[0, -0.4, 0.95], spread=0.25, max_tilt_deg=40)
    writers = {c.name: cv2.VideoWriter(str(tmp_path / f"{c.name}.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 10,
                                       c.image_size) for c in cams}
    for R_bw, centre in poses:
        for c in cams:
            R, t = board_pose_in_camera(c, board, R_bw, centre)
            writers[c.name].write(cv2.cvtColor(rend[c.name].render(R, t, rng), cv2.COLOR_GRAY2BGR))
    for c in cams:  # last frame: the board on the table
        writers[c.name].write(cv2.cvtColor(rend[c.name].render(c.R @ FLIP, c.R @ TABLE_ORIGIN + c.t, rng),
                                           cv2.COLOR_GRAY2BGR))
        writers[c.name].release()
    out = tmp_path / "cameras.yaml"
    key = f"{len(poses):06d}"
    assert cli.main(["--board", BOARD, "--video-dir", str(tmp_path), "--every", "1", "--world-frame", key,
                     "--world-origin=" + ",".join(map(str, TABLE_ORIGIN)), "-o", str(out)]) == 0
    doc = yaml.safe_load(out.read_text())
    assert [c["name"] for c in doc["cameras"]] == ["cam0", "cam1"]
    assert all(c["rms_px"] <= 0.4 for c in doc["cameras"])  # MJPEG costs a little
    for c in doc["cameras"]:
        assert np.linalg.norm(np.subtract(c["t"], truth_rig[c["name"]].t)) < 0.01
    assert "world frame: board on the table seen by cam0, cam1" in capsys.readouterr().out


def test_single_camera_chessboard_intrinsics(truth_rig, tmp_path):
    rng = np.random.default_rng(6)
    board = Board("chessboard:9x6:0.03")
    cam = truth_rig["cam0"]
    rend = ViewRenderer(board, cam)
    (tmp_path / "cam0").mkdir()
    for k, pose in enumerate(random_board_poses([cam], board, 10, rng, centre=cam.center + 0.55 * cam.forward,
                                                spread=0.08, max_tilt_deg=45)):
        R, t = board_pose_in_camera(cam, board, *pose)
        cv2.imwrite(str(tmp_path / "cam0" / f"{k:03d}.png"), rend.render(R, t, rng))
    out = tmp_path / "one.yaml"
    assert cli.main(["--board", "chessboard:9x6:0.03", "--images", f"cam0={tmp_path}/cam0/*.png",
                     "-o", str(out)]) == 0
    (c,) = yaml.safe_load(out.read_text())["cameras"]
    assert c["rms_px"] <= 0.3
    assert np.allclose(c["K"], cam.K, atol=3.0)
