"""``kagami studio export``: the folder it writes replays as the same frames, seq and truth."""
from __future__ import annotations

import json

import numpy as np
import pytest

from kagami.studio import export as export_mod
from kagami.studio.export import export, main
from kagami.capture.video import VideoFolderSource
from kagami.runtime.cameras import CameraRig
from kagami.runtime.errors import ConfigError
from kagami.runtime.paths import config_dir

from test_capture_service import FakeStudio, small_rig


def replay(folder):
    src = VideoFolderSource(folder)
    ticks = []
    while (t := src.read()) is not None:
        ticks.append(t)
    src.close()
    return src, ticks


def test_export_writes_a_replayable_folder(tmp_path):
    out = tmp_path / "clip"
    summary = export("tea", out, small_rig(), n_frames=5, studio_factory=FakeStudio, fps=20.0)
    assert summary["frames"] == 5 and sorted(p.name for p in out.iterdir()) == [
        "cam0.mp4", "cam1.mp4", "cameras.yaml", "truth.jsonl"]
    src, ticks = replay(out)
    assert src.fps == pytest.approx(20.0) and [t.index for t in ticks] == list(range(5))
    studio = FakeStudio(small_rig(), fps=20.0)
    for t in ticks:
        want = studio.frame(t.index)
        assert t.truth == json.loads(json.dumps(want.truth))
        for cam, img in want.images.items():
            assert np.abs(t.images[cam].astype(int) - img).mean() < 4.0  # flat dark grey: YUV rounding


def test_export_length_is_bounded_by_the_scenario(tmp_path):
    s = export("tea", tmp_path / "a", small_rig(), seconds=100.0, studio_factory=FakeStudio)
    assert s["frames"] == 6
    s = export("tea", tmp_path / "b", small_rig(), seconds=0.1, studio_factory=FakeStudio)
    assert s["frames"] == 3
    with pytest.raises(ConfigError, match="> 0"):
        export("tea", tmp_path / "c", small_rig(), n_frames=0, studio_factory=FakeStudio)


def test_export_refuses_a_non_empty_folder_unless_forced(tmp_path):
    out = tmp_path / "clip"
    export("tea", out, small_rig(), n_frames=2, studio_factory=FakeStudio, codec="png")
    with pytest.raises(ConfigError, match="not empty.*--force"):
        export("tea", out, small_rig(), n_frames=2, studio_factory=FakeStudio)
    (out / "notes.txt").write_text("keep me")
    export("tea", out, small_rig(), n_frames=3, studio_factory=FakeStudio, force=True)
    # the old .avi videos are gone (they would make each camera ambiguous), other files stay
    assert sorted(p.name for p in out.iterdir()) == [
        "cam0.mp4", "cam1.mp4", "cameras.yaml", "notes.txt", "truth.jsonl"]
    assert VideoFolderSource(out).n_frames == 3


def test_main_help_and_errors(tmp_path, capsys, monkeypatch):
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0 and "--scenario" in capsys.readouterr().out
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("x")
    assert main(["-o", str(tmp_path / "full")]) == 2
    assert main(["-o", str(tmp_path / "y"), "--cameras", str(tmp_path / "missing.yaml")]) == 2
    with pytest.raises(SystemExit):
        main(["-o", str(tmp_path / "z"), "--seconds", "1", "--frames", "3"])


def test_main_exports_with_the_studio_rig(tmp_path, capsys, monkeypatch):
    real_export = export_mod.export
    monkeypatch.setattr(export_mod, "export",
                        lambda *a, **kw: real_export(*a, studio_factory=FakeStudio, **kw))
    rig = small_rig()
    rig.save(tmp_path / "cams.yaml")
    assert main(["--scenario", "tea", "-o", str(tmp_path / "o"), "--cameras", str(tmp_path / "cams.yaml"),
                 "--frames", "4", "--codec", "mjpg"]) == 0
    assert "exported 4 frames" in capsys.readouterr().out
    assert VideoFolderSource(tmp_path / "o").n_frames == 4
    assert CameraRig.load(tmp_path / "o" / "cameras.yaml").names == rig.names
    assert (config_dir() / "cameras" / "studio.yaml").is_file()  # the default --cameras


def test_studio_round_trip_both_cameras(tmp_path):
    """The acceptance test: export 20 frames of the real studio, replay, compare.

    mp4v keeps the picture but not the studio's per-pixel sensor noise: mean abs error about 3.4
    grey levels, 2.0 after a 9x9 Gaussian blur of both; the lossless png codec gives 0.
    """
    import cv2

    studio_mod = pytest.importorskip("kagami.studio.studio")
    rig = CameraRig.load(config_dir() / "cameras" / "studio.yaml")
    studio = studio_mod.Studio(rig, scenario="tea", seed=3, fps=30.0)
    for codec, frames, limit, blurred_limit in (("mp4v", 20, 4.5, 2.5), ("png", 3, 0.0, 0.0)):
        out = tmp_path / codec
        assert main(["--scenario", "tea", "-o", str(out), "--frames", str(frames), "--seed", "3",
                     "--codec", codec]) == 0
        src, ticks = replay(out)
        assert src.n_frames == frames and [t.index for t in ticks] == list(range(frames))
        errors, blurred = [], []
        for t in ticks:
            want = studio.frame(t.index)
            assert t.truth == json.loads(json.dumps(want.truth))
            assert sorted(t.images) == rig.names
            for cam in rig.names:
                got, ref = t.images[cam], want.images[cam]
                errors.append(np.abs(got.astype(np.int16) - ref).mean())
                blurred.append(np.abs(cv2.GaussianBlur(got, (9, 9), 2).astype(np.int16)
                                      - cv2.GaussianBlur(ref, (9, 9), 2)).mean())
        assert max(errors) <= limit, f"{codec}: mean abs error up to {max(errors):.2f} grey levels"
        assert max(blurred) <= blurred_limit, f"{codec}: blurred error up to {max(blurred):.2f}"
