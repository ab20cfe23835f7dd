"""`kagami calibrate cameras` on synthetic ChArUco views of known cameras, and its refusals."""
import shutil

import cv2
import numpy as np
import pytest
import yaml

from kagami.calibration import cli
from kagami.calibration.board import Board
from kagami.runtime.cameras import CameraRig
from kagami.runtime.errors import CalibrationError

from calib_helpers import BOARD, TABLE_ORIGIN


def angle_deg(Ra, Rb):
    return float(np.degrees(np.arccos(np.clip((np.trace(Ra.T @ Rb) - 1) / 2, -1, 1))))


def relative(a, b):
    R = b.R @ a.R.T
    return R, b.t - R @ a.t


def args_for(d, out, *extra):
    return ["--board", BOARD, "--images", f"cam0={d}/cam0/*.png", "--images", f"cam1={d}/cam1/*.png",
            "-o", str(out), *extra]


def test_calibration_recovers_the_studio_rig(calib_dir, truth_rig, tmp_path, capsys):
    out = tmp_path / "cameras.yaml"
    world = ["--world-from-board-image", f"cam0={calib_dir}/table/cam0.png",
             "--world-from-board-image", f"cam1={calib_dir}/table/cam1.png",
             "--world-origin=" + ",".join(map(str, TABLE_ORIGIN))]
    assert cli.main(args_for(calib_dir, out, *world)) == 0
    printed = capsys.readouterr().out
    rig = CameraRig.load(out)                       # valid against the cameras schema
    doc = yaml.safe_load(out.read_text())
    assert [c["name"] for c in doc["cameras"]] == ["cam0", "cam1"]
    for cam in doc["cameras"]:
        assert cam["rms_px"] <= 0.3
        assert f"{cam['name']:<10}" in printed
    R_true, t_true = relative(truth_rig["cam0"], truth_rig["cam1"])
    R_est, t_est = relative(rig["cam0"], rig["cam1"])
    rot, trans = angle_deg(R_true, R_est), 1000 * np.linalg.norm(t_true - t_est)
    world_rot = max(angle_deg(truth_rig[n].R, rig[n].R) for n in rig.names)
    world_pos = max(1000 * np.linalg.norm(truth_rig[n].center - rig[n].center) for n in rig.names)
    print(f"calibration: RMS {[round(c['rms_px'], 3) for c in doc['cameras']]} px, relative rotation "
          f"{rot:.3f} deg, translation {trans:.2f} mm; world frame {world_rot:.3f} deg, {world_pos:.2f} mm")
    assert rot <= 0.1
    assert trans <= 2.0
    assert world_rot <= 0.3 and world_pos <= 5.0
    for cam in rig:
        assert np.allclose(cam.K, truth_rig[cam.name].K, atol=2.0)
    pic = cv2.imread(str(out.with_suffix(".residuals.png")))
    assert pic is not None and pic.shape[1] >= 2 * 480


def _only(calib_dir, tmp_path, cam, pattern):
    d = tmp_path / "subset"
    (d / cam).mkdir(parents=True)
    for p in sorted((calib_dir / cam).glob(pattern)):
        shutil.copy(p, d / cam / p.name)
    return d


def test_refuses_a_camera_where_no_board_is_found(calib_dir, tmp_path):
    d = tmp_path / "blank"
    for cam in ("cam0", "cam1"):
        (d / cam).mkdir(parents=True)
        for k in range(3):
            cv2.imwrite(str(d / cam / f"{k}.png"), np.full((480, 640), 128, np.uint8))
    with pytest.raises(CalibrationError, match="cam0: the board was not found in any image"):
        cli.run(cli.build_parser().parse_args(args_for(d, tmp_path / "o.yaml")))


def test_refuses_too_few_views(calib_dir, tmp_path):
    d = _only(calib_dir, tmp_path, "cam0", "cam0_close0[0-2].png")
    shutil.copytree(calib_dir / "cam1", d / "cam1")
    with pytest.raises(CalibrationError, match=r"cam0: the board was found in only 3 image\(s\).*at least 5"):
        cli.run(cli.build_parser().parse_args(args_for(d, tmp_path / "o.yaml")))


def test_refuses_images_of_different_sizes(calib_dir, tmp_path):
    d = _only(calib_dir, tmp_path, "cam0", "cam0_close*.png")
    shutil.copytree(calib_dir / "cam1", d / "cam1")
    img = cv2.imread(str(d / "cam0" / "cam0_close03.png"))
    cv2.imwrite(str(d / "cam0" / "cam0_close03.png"), cv2.resize(img, (320, 240)))
    with pytest.raises(CalibrationError, match="images of different sizes"):
        cli.run(cli.build_parser().parse_args(args_for(d, tmp_path / "o.yaml")))


def test_refuses_cameras_sharing_no_views(calib_dir, tmp_path):
    d = _only(calib_dir, tmp_path, "cam0", "cam0_close*.png")
    (d / "cam1").mkdir()
    for p in sorted((calib_dir / "cam1").glob("cam1_close*.png")):
        shutil.copy(p, d / "cam1" / p.name)
    with pytest.raises(CalibrationError, match="cam1.*no moment.*extrinsics are impossible"):
        cli.run(cli.build_parser().parse_args(args_for(d, tmp_path / "o.yaml")))


def test_main_reports_refusals_with_exit_code_2(tmp_path, capsys):
    assert cli.main(["--board", "charuco:9x6", "--images", "cam0=x", "-o", str(tmp_path / "o.yaml")]) == 2
    assert "charuco:COLSxROWS" in capsys.readouterr().err
    assert cli.main(["--board", BOARD, "--images", f"cam0={tmp_path}/none/*.png", "-o", "o.yaml"]) == 2
    assert "no images matched" in capsys.readouterr().err


def test_chessboard_detection_is_ordered_the_same_in_every_view(truth_rig):
    from kagami.calibration.synthetic import ViewRenderer, board_pose_in_camera, random_board_poses
    rng = np.random.default_rng(3)
    board = Board("chessboard:9x6:0.03")
    cams = list(truth_rig)
    for pose in random_board_poses(cams, board, 3, rng, centre=[0, -0.4, 0.95], spread=0.1):
        for cam in cams:
            R, t = board_pose_in_camera(cam, board, *pose)
            det = board.detect(ViewRenderer(board, cam).render(R, t, rng))
            assert det is not None and len(det) == 54
            px, _ = cv2.projectPoints(det.object, cv2.Rodrigues(R)[0], t, cam.K, cam.dist)
            assert np.abs(px.reshape(-1, 2) - det.image).max() < 1.0  # a flipped grid is tens of px off
