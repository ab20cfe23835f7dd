"""Video folders: write, replay (same frames within codec error, same indices), and every error case."""
from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
import yaml

from kagami.capture.video import CODECS, VideoFolderSource, VideoFolderWriter, load_truth
from kagami.runtime.cameras import Camera, CameraRig
from kagami.runtime.errors import CalibrationError, SourceError

W, H, N = 160, 120, 12


def small_rig(n=2):
    return CameraRig([Camera.look_at(f"cam{i}", (i * 0.5 - 0.25, -1.2, 1.1), (0, 0, 1.0), image_size=(W, H),
                                     focal_px=150.0) for i in range(n)])


def scene(i: int, cam: int) -> np.ndarray:
    """A smooth studio-like image: a gradient wall and a moving skin-coloured disc."""
    yy, xx = np.mgrid[0:H, 0:W]
    img = np.dstack([60 + xx * 0.5, 80 + yy * 0.6, np.full_like(xx, 100.0)]).astype(np.uint8)
    cv2.circle(img, (30 + 8 * i + 10 * cam, 60), 14, (120, 160, 220), -1)
    return img


def truth(i: int) -> dict:
    return {"scenario": "unit", "t_s": i / 30.0, "phase": "reach" if i < N // 2 else "cross",
            "points": {"face": [0.0, -0.1, 1.2 + i * 0.01], "left_hand": None, "right_hand": [0.1, 0.2, 0.9]}}


@pytest.fixture
def folder(tmp_path):
    out = tmp_path / "clip"
    with VideoFolderWriter(out, small_rig(), fps=30.0, codec="mp4v") as w:
        for i in range(N):
            w.write({f"cam{c}": scene(i, c) for c in range(2)}, truth(i))
    return out


def test_round_trip_same_frames_indices_and_truth(folder):
    src = VideoFolderSource(folder)
    assert src.n_frames == N and src.fps == pytest.approx(30.0) and src.rig.names == ["cam0", "cam1"]
    ticks = []
    while (t := src.read()) is not None:
        ticks.append(t)
    src.close()
    assert [t.index for t in ticks] == list(range(N)) == [t.frame_index for t in ticks]
    errors = [np.abs(t.images[f"cam{c}"].astype(int) - scene(t.index, c)).mean()
              for t in ticks for c in range(2)]
    assert max(errors) < 3.0, f"mp4v mean abs error {max(errors):.2f} grey levels"
    assert [t.truth for t in ticks] == [json.loads(json.dumps(truth(i))) for i in range(N)]


@pytest.mark.parametrize("codec", ["png", "mjpg"])
def test_other_codecs_round_trip(tmp_path, codec):
    out = tmp_path / codec
    with VideoFolderWriter(out, small_rig(1), fps=15.0, codec=codec) as w:
        for i in range(5):
            w.write({"cam0": scene(i, 0)})
    assert (out / f"cam0{CODECS[codec][1]}").is_file() and not (out / "truth.jsonl").read_text()
    src = VideoFolderSource(out)
    imgs = [src.read().images["cam0"] for _ in range(5)]
    assert src.read() is None and src.fps == pytest.approx(15.0)
    err = max(np.abs(im.astype(int) - scene(i, 0)).mean() for i, im in enumerate(imgs))
    assert err == 0 if codec == "png" else err < 3.0


def test_loop_keeps_seq_increasing(folder):
    src = VideoFolderSource(folder, loop=True)
    ticks = [src.read() for _ in range(2 * N + 3)]
    assert [t.index for t in ticks] == list(range(2 * N + 3))
    assert [t.frame_index for t in ticks] == [i % N for i in range(2 * N + 3)]
    assert np.array_equal(ticks[N].images["cam1"], ticks[0].images["cam1"])
    assert ticks[N].truth == ticks[0].truth and src.stats()["loops"] == 2


def test_missing_video_names_the_file(folder):
    (folder / "cam1.mp4").unlink()
    with pytest.raises(SourceError, match=r"cam1\.mp4.*no video for camera 'cam1'.*cam0\.mp4"):
        VideoFolderSource(folder)


def test_two_videos_for_one_camera(folder):
    (folder / "cam0.avi").write_bytes((folder / "cam0.mp4").read_bytes())
    with pytest.raises(SourceError, match=r"'cam0' has 2 videos \(cam0\.mp4, cam0\.avi\)"):
        VideoFolderSource(folder)


def test_differing_frame_counts_name_both_files(folder):
    with VideoFolderWriter(folder / "short", small_rig(), fps=30.0) as w:
        for i in range(N - 3):
            w.write({f"cam{c}": scene(i, c) for c in range(2)})
    (folder / "cam1.mp4").write_bytes((folder / "short" / "cam1.mp4").read_bytes())
    with pytest.raises(SourceError, match=rf"different frame counts \(cam0\.mp4: {N}, cam1\.mp4: {N - 3}\)"):
        VideoFolderSource(folder)


def test_truncated_mp4_names_the_file(folder):
    data = (folder / "cam1.mp4").read_bytes()
    (folder / "cam1.mp4").write_bytes(data[: len(data) * 2 // 3])
    with pytest.raises(SourceError, match=r"cam1\.mp4: cannot be opened as a video \(truncated"):
        VideoFolderSource(folder)


def test_truncated_avi_names_the_file_and_frame(tmp_path):
    out = tmp_path / "avi"
    with VideoFolderWriter(out, small_rig(1), fps=30.0, codec="png") as w:
        for i in range(N):
            w.write({"cam0": scene(i, 0)})
    data = (out / "cam0.avi").read_bytes()
    (out / "cam0.avi").write_bytes(data[: len(data) // 2])
    with pytest.raises(SourceError, match=rf"cam0\.avi: truncated or corrupt: frame \d+ of {N}"):
        VideoFolderSource(out)
    # without the up-front check the same file fails at the frame where it ends
    src = VideoFolderSource(out, verify=False)
    with pytest.raises(SourceError, match=rf"cam0\.avi: truncated or corrupt: frame \d+ of {N}"):
        for _ in range(N):
            src.read()


def test_empty_video_file(folder):
    (folder / "cam0.mp4").write_bytes(b"")
    with pytest.raises(SourceError, match=r"cam0\.mp4: empty file"):
        VideoFolderSource(folder)


def test_cameras_yaml_missing_K_names_the_file(folder):
    doc = yaml.safe_load((folder / "cameras.yaml").read_text())
    del doc["cameras"][1]["K"]
    (folder / "cameras.yaml").write_text(yaml.safe_dump(doc))
    with pytest.raises(CalibrationError, match=r"cameras\.yaml.*K"):
        VideoFolderSource(folder)


def test_missing_cameras_yaml_and_folder(folder, tmp_path):
    (folder / "cameras.yaml").unlink()
    with pytest.raises(CalibrationError, match=r"cameras\.yaml: camera calibration file not found"):
        VideoFolderSource(folder)
    with pytest.raises(SourceError, match="video folder not found"):
        VideoFolderSource(tmp_path / "nowhere")


def test_size_mismatch_with_calibration(folder):
    doc = yaml.safe_load((folder / "cameras.yaml").read_text())
    doc["cameras"][0]["image_size"] = [320, 240]
    (folder / "cameras.yaml").write_text(yaml.safe_dump(doc))
    with pytest.raises(SourceError, match=r"cam0\.mp4: frames are 160x120 but .* at 320x240"):
        VideoFolderSource(folder)


def test_bad_truth_line_names_file_and_line(folder):
    lines = (folder / "truth.jsonl").read_text().splitlines()
    lines[3] = '{"scenario": "unit"'
    (folder / "truth.jsonl").write_text("\n".join(lines) + "\n")
    with pytest.raises(SourceError, match=r"truth\.jsonl:4: not valid JSON"):
        VideoFolderSource(folder)
    lines[3] = '{"scenario": "unit"}'
    (folder / "truth.jsonl").write_text("\n".join(lines) + "\n")
    with pytest.raises(SourceError, match=r"truth\.jsonl:4: expected a JSON object with an integer"):
        load_truth(folder / "truth.jsonl")


def test_writer_refuses_wrong_image(tmp_path):
    with VideoFolderWriter(tmp_path / "w", small_rig(1), fps=30.0) as w:
        with pytest.raises(SourceError, match=r"cam0\.mp4: frame 0 is .*expected uint8 \(120, 160, 3\)"):
            w.write({"cam0": np.zeros((H, W), np.uint8)})
        with pytest.raises(SourceError, match="unknown"):
            VideoFolderWriter(tmp_path / "x", small_rig(1), fps=30.0, codec="h265")


def test_corrupt_bytes_inside_a_png_avi_name_the_file_and_frame(tmp_path):
    out = tmp_path / "png"
    with VideoFolderWriter(out, small_rig(1), fps=30.0, codec="png") as w:
        for i in range(N):
            w.write({"cam0": scene(i, 0)})
    data = bytearray((out / "cam0.avi").read_bytes())
    third = len(data) // 3
    data[third:third + 4000] = bytes(4000)
    (out / "cam0.avi").write_bytes(bytes(data))
    with pytest.raises(SourceError, match=rf"cam0\.avi: truncated or corrupt: frame \d+ of {N}"):
        VideoFolderSource(out)


def test_probe_summarises_a_folder(folder, capsys):
    from kagami.capture.probe import main, probe

    out = probe(folder)
    assert out["frames"] == N and out["truth_frames"] == N and out["replay_ticks_per_s"] > 0
    assert out["cameras"]["cam1"] == {"file": "cam1.mp4", "codec": "FMP4", "size": [W, H]}
    assert main([str(folder)]) == 0 and f"{N} frames at 30.000 fps" in capsys.readouterr().out
    (folder / "cam0.mp4").unlink()
    assert main([str(folder)]) == 2
