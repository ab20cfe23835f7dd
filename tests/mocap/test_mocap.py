"""kagami.mocap: BVH and ASF/AMC read into kagami's world, placement, resampling, refusals."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kagami.mocap import JOINTS, MotionFileError, load

DATA = Path(__file__).resolve().parent / "clips"
ASF, AMC = DATA / "cmu_playground.asf", DATA / "cmu_playground_excerpt.amc"

# A Y-up BVH in centimetres, facing +Z, of a person whose left elbow is bent 90 degrees forward
# in frame 1 (the left forearm turns about the upper arm's local X axis).
BVH = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Spine
  {
    OFFSET 0 25 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT Neck
    {
      OFFSET 0 28 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      JOINT Head
      {
        OFFSET 0 8 0
        CHANNELS 3 Zrotation Xrotation Yrotation
        End Site
        {
          OFFSET 0 16 0
        }
      }
    }
    JOINT LeftShoulder
    {
      OFFSET 0 25 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      JOINT LeftArm
      {
        OFFSET 18 0 0
        CHANNELS 3 Zrotation Xrotation Yrotation
        JOINT LeftForeArm
        {
          OFFSET 0 -29 0
          CHANNELS 3 Zrotation Xrotation Yrotation
          JOINT LeftHand
          {
            OFFSET 0 -25 0
            CHANNELS 3 Zrotation Xrotation Yrotation
            End Site
            {
              OFFSET 0 -10 0
            }
          }
        }
      }
    }
    JOINT RightShoulder
    {
      OFFSET 0 25 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      JOINT RightArm
      {
        OFFSET -18 0 0
        CHANNELS 3 Zrotation Xrotation Yrotation
        JOINT RightForeArm
        {
          OFFSET 0 -29 0
          CHANNELS 3 Zrotation Xrotation Yrotation
          JOINT RightHand
          {
            OFFSET 0 -25 0
            CHANNELS 3 Zrotation Xrotation Yrotation
            End Site
            {
              OFFSET 0 -10 0
            }
          }
        }
      }
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.04
"""
ZERO = [0.0] * 39
BENT = list(ZERO)
BENT[0:3] = [100.0, 90.0, -50.0]          # the hips moved (cm, clip axes)
BENT[6 + 3 * 5 + 1] = -90.0               # LeftForeArm Xrotation: the forearm swings forward (+Z)


def _write_bvh(tmp_path, frames=(ZERO, BENT), text=BVH) -> Path:
    p = tmp_path / "clip.bvh"
    p.write_text(text + "".join(" ".join(f"{v:g}" for v in f) + "\n" for f in frames))
    return p


def test_bvh_is_read_into_kagamis_world(tmp_path):
    m = load(_write_bvh(tmp_path))
    assert m.n_frames == 2 and m.fps == pytest.approx(25.0) and m.names == JOINTS
    f0 = m.frame(0)
    # centimetres became metres, Y-up became Z-up, the person's left is +X and the face is toward -Y
    assert f0["neck"] - f0["pelvis"] == pytest.approx([0.0, 0.0, 0.53])
    assert f0["left_shoulder"][0] > 0.15 and f0["right_shoulder"][0] < -0.15
    assert f0["head"] == pytest.approx(f0["pelvis"] + [0.0, 0.0, 0.61 + 0.08])   # middle of the head bone
    assert f0["face"][1] < f0["head"][1] - 0.05
    # the palm centre lies PALM_FROM_WRIST_M below the wrist of the hanging arm
    assert f0["left_hand"] - f0["left_elbow"] == pytest.approx([0.0, 0.0, -0.25 - 0.045])
    f1 = m.frame(1)
    forearm = f1["left_hand"] - f1["left_elbow"]
    assert forearm == pytest.approx([0.0, -0.295, 0.0], abs=1e-9)     # bent forward: toward -Y
    assert f1["pelvis"] - f0["pelvis"] == pytest.approx([1.0, 0.5, 0.9])   # clip +Z (forward) is world -Y


def test_cmu_excerpt_links_hold_and_pose_is_human():
    m = load(ASF, AMC)
    assert m.n_frames == 360 and m.fps == 120.0
    links = m.link_lengths()
    for name in ("neck-left_shoulder", "left_shoulder-left_elbow", "right_shoulder-right_elbow"):
        a, b = name.split("-")
        d = np.linalg.norm(m.joint(a) - m.joint(b), axis=1)
        assert np.ptp(d) < 1e-6 and d[0] == pytest.approx(links[name])     # rigid bones stay rigid
    assert 0.22 < links["left_shoulder-left_elbow"] < 0.36 and 0.22 < links["left_elbow-left_hand"] < 0.40
    r = m.rooted()
    up = r.joint("head")[:, 2] - r.joint("pelvis")[:, 2]
    assert np.all(up > 0.3)                                  # upright, metres
    assert np.all(r.joint("left_shoulder")[:, 0] > r.joint("right_shoulder")[:, 0])   # faces -Y
    assert np.all(r.face[:, 1] < r.joint("head")[:, 1])


def test_amc_alone_finds_its_asf(tmp_path):
    (tmp_path / "s.asf").write_text(ASF.read_text())
    (tmp_path / "c.amc").write_text(AMC.read_text())
    assert load(tmp_path / "c.amc").n_frames == 360


def test_resample_and_segment_keep_the_motion():
    m = load(ASF, AMC)
    r = m.resample(30.0)
    assert r.fps == 30.0 and r.n_frames == 90
    assert r.positions[10] == pytest.approx(m.positions[40])          # 30 fps frame 10 = 120 fps frame 40
    half = m.resample(240.0)
    mid = 0.5 * (m.positions[7] + m.positions[8])
    assert half.positions[15] == pytest.approx(mid)
    assert m.segment(1.0, 2.0).n_frames == 120


def test_placed_and_rooted():
    m = load(ASF, AMC)
    p = m.placed(0.5, -1.0, yaw_rad=np.pi / 2)
    assert p.positions[0, 0, :2] == pytest.approx([0.5, -1.0])
    assert p.headings()[0] == pytest.approx(np.pi / 2)
    # the shape of the body is unchanged by a rigid move
    assert np.linalg.norm(p.positions[5] - p.positions[5, 0], axis=1) == \
        pytest.approx(np.linalg.norm(m.positions[5] - m.positions[5, 0], axis=1))
    r = m.rooted(pelvis=(0.0, 0.0, 0.5))
    assert r.joint("pelvis") == pytest.approx(np.tile([0.0, 0.0, 0.5], (m.n_frames, 1)))
    assert r.headings() == pytest.approx(np.zeros(m.n_frames), abs=1e-9)


def test_skeleton_takes_the_clips_lengths():
    m = load(ASF, AMC)
    sk = m.skeleton()
    links = m.link_lengths()
    assert [sk.lengths[i] for i in range(len(sk.links))] == pytest.approx([links[n] for n in sk.links])
    assert np.abs(sk.link_errors(sk.rest)).max() < 1e-9


@pytest.mark.parametrize("text,frames,words", [
    (BVH.replace("OFFSET 18 0 0", "OFFSET 18 zero 0"), (ZERO,), ["clip.bvh:30", "number", "'zero'"]),
    (BVH.replace("Frames: 2", "Frames: 3"), (ZERO, BENT), ["truncated"]),
    (BVH.replace("CHANNELS 3 Zrotation Xrotation Yrotation\n      JOINT LeftArm",
                 "CHANNELS 3 Zrotation Xrotation Wrotation\n      JOINT LeftArm"), (ZERO,), ["unknown channel"]),
    ("hello", (), ["clip.bvh:1", "HIERARCHY"]),
])
def test_bad_bvh_is_refused_naming_file_and_line(tmp_path, text, frames, words):
    with pytest.raises(MotionFileError) as exc:
        load(_write_bvh(tmp_path, frames, text))
    for w in words:
        assert w in str(exc.value)


def test_bad_amc_is_refused_naming_file_and_line(tmp_path):
    lines = AMC.read_text().splitlines()
    k = next(i for i, l in enumerate(lines) if l.startswith("lhumerus"))
    lines[k] = "lhumerus 1.0 oops 3.0"
    bad = tmp_path / "bad.amc"
    bad.write_text("\n".join(lines))
    with pytest.raises(MotionFileError, match=rf"bad.amc:{k + 1}: expected numbers"):
        load(ASF, bad)
    lines[k] = "lhumerus 1.0 2.0"
    bad.write_text("\n".join(lines))
    with pytest.raises(MotionFileError, match=rf"bad.amc:{k + 1}: expected 3 numbers"):
        load(ASF, bad)
    with pytest.raises(MotionFileError, match="cannot read"):
        load(ASF, tmp_path / "missing.amc")
    with pytest.raises(MotionFileError, match="unknown motion format"):
        load(tmp_path / "x.txt")
