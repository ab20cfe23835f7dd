"""The pose synthesiser on captured motion: the swivel model, paper vs ours, ``--motion``, options."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from kagami.mocap import load
from kagami.pose_synthesiser import bench, swivel
from kagami.pose_synthesiser.bench_motion import evaluate_motion, motion_frames
from kagami.pose_synthesiser.synthesis import SWITCHES, PoseSynthesiser
from kagami.runtime.errors import ConfigError

CLIPS = Path(__file__).resolve().parents[1] / "mocap" / "clips"
CMU = f"{CLIPS / 'cmu_playground.asf'}:{CLIPS / 'cmu_playground_excerpt.amc'}"
FRAME = ((1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, 1.0))     # rows left, forward, up: facing -Y


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_swivel_angle_and_elbow_are_inverse(sign):
    rng = np.random.default_rng(3)
    l1, l2 = 0.29, 0.27
    for _ in range(50):
        S = rng.normal(0, 0.1, 3) + [0.19 * sign, 0, 1.05]
        H = S + rng.normal(0, 1, 3) * 0.0 + (u := rng.normal(0, 1, 3)) / np.linalg.norm(u) * rng.uniform(0.1, 0.5)
        phi = rng.uniform(-math.pi, math.pi)
        E, used = swivel.elbow(list(S), list(H), l1, l2, FRAME, sign, None, phi=phi)
        E = np.array(E)
        assert used == phi
        assert np.linalg.norm(E - S) == pytest.approx(l1) and np.linalg.norm(H - E) == pytest.approx(l2)
        mirror = np.array([sign, -1.0, 1.0])                    # world -> (outward, forward, up)
        assert swivel.angle(S * mirror, E * mirror, H * mirror) == pytest.approx(phi)


def test_swivel_outward_is_negative_and_mirrored():
    # the hand straight in front of the shoulder: phi = -90 deg puts the elbow out to that arm's side
    for sign in (1.0, -1.0):
        S = [0.19 * sign, 0.0, 1.05]
        H = [0.19 * sign, -0.4, 1.05]
        E, _ = swivel.elbow(S, H, 0.29, 0.27, FRAME, sign, None, phi=-math.pi / 2)
        assert E[0] * sign > 0.19 + 0.1 and abs(E[2] - 1.05) < 1e-9


def test_fitted_model_beats_any_constant_angle():
    m = load(*CMU.split(":")).resample(30.0).rooted()
    X, phi = swivel.samples(m)
    W = swivel.fit(X, phi)
    pred = np.array([swivel.predict(W.tolist(), x[1:4]) for x in X])
    err = np.abs(np.remainder(pred - phi + np.pi, 2 * np.pi) - np.pi)
    mean = math.atan2(np.sin(phi).mean(), np.cos(phi).mean())
    err0 = np.abs(np.remainder(mean - phi + np.pi, 2 * np.pi) - np.pi)
    assert np.median(err) < 0.8 * np.median(err0)


@pytest.fixture(scope="module")
def cmu_runs():
    asf, amc = CMU.split(":")
    frames, sk = motion_frames(asf, amc=amc)
    return evaluate_motion(frames, sk)


def test_on_captured_motion_ours_beats_the_paper_and_stays_exact(cmu_runs):
    paper, ours, fabrik = (cmu_runs[k].summary() for k in ("paper", "ours", "fabrik"))
    assert ours["frames"] == 90
    assert ours["elbow_cm"] < 0.9 * paper["elbow_cm"] and ours["elbow_p90_cm"] < paper["elbow_p90_cm"]
    assert ours["elbow_cm"] < fabrik["elbow_cm"]
    assert ours["shoulder_cm"] < 6.0
    for s in (paper, ours):
        assert s["nan"] == 0 and s["link_err_mm"] <= 1.0


def test_bench_motion_prints_the_table_and_the_picture(capsys, tmp_path):
    code = bench.main(["--motion", CMU, "--seconds", "1", "--draw", str(tmp_path / "p.jpg")])
    out = capsys.readouterr().out
    assert code == 0
    for word in ("paper", "ours", "fabrik", "elbow cm", "shoulder cm", "us/frame"):
        assert word in out
    assert (tmp_path / "p.jpg").stat().st_size > 5000
    assert bench.main(["--motion", str(tmp_path / "none.bvh")]) == 1


def test_fit_swivel_prints_a_model(capsys):
    assert bench.main(["--fit-swivel", CMU]) == 0
    W = np.array(eval(capsys.readouterr().out.strip()))         # a YAML flow list is a Python list
    assert W.shape == (swivel.N_FEATURES, 2) and np.all(np.isfinite(W))


def test_switches_and_a_bad_model_are_checked(tmp_path):
    on = PoseSynthesiser({"height_m": 1.7, **{k: True for k in SWITCHES}})
    default = PoseSynthesiser({"height_m": 1.7})
    paper = PoseSynthesiser({"height_m": 1.7, **{k: False for k in SWITCHES}})
    assert on.params.swivel_model is not None and on.params.swivel_follow < 1.0
    assert on.params.reach_fraction == pytest.approx(0.98)
    for off in (default, paper):                                      # config/skeleton.yaml: all off
        assert off.params.swivel_model is None and off.params.swivel_follow == 1.0
        assert off.params.reach_fraction is None
    text = (Path(__file__).resolve().parents[2] / "config" / "skeleton.yaml").read_text()
    bad = tmp_path / "skeleton.yaml"
    bad.write_text(text.replace("swivel_model: [[", "swivel_model: [[1.0, 2.0, 3.0], ["))
    with pytest.raises(ConfigError, match="swivel_model"):
        PoseSynthesiser({"height_m": 1.7, "skeleton": str(bad)})
    with pytest.raises(ConfigError, match="swivel"):
        PoseSynthesiser({"height_m": 1.7, "swivel": "sideways"})
    bad.write_text(text.replace("reach_fraction: 0.98", "reach_fraction: 1.5"))
    with pytest.raises(ConfigError, match="reach_fraction"):
        PoseSynthesiser({"height_m": 1.7, "skeleton": str(bad)})


def _solve(pts, **switches):
    s = PoseSynthesiser({"height_m": 1.7, **switches})
    for i in range(5):
        res, _, _ = s.solve(pts, i / 30)
    return s, res.pose


def test_a_hand_beyond_reach_turns_the_shoulder_toward_it():
    """reach on: a hand 15 cm beyond the arm's length (straight forward at shoulder height) pulls the
    left shoulder forward, by at most reach_max_deg about the neck; the hand then lands nearer its
    target, every link exact; a hand within reach leaves the shoulder where the paper has it."""
    face = np.array([0.0, -0.095, 1.21])
    far = {"face": face, "left_hand": np.array([0.19, -0.56 - 0.15, 1.05]),
           "right_hand": np.array([-0.25, -0.35, 0.85])}
    s, on = _solve(far, reach=True)
    _, off = _solve(far, reach=False)
    ix = s.ix
    ls, rs, lh, neck = ix["left_shoulder"], ix["right_shoulder"], ix["left_hand"], ix["neck"]
    assert on[ls][1] < off[ls][1] - 0.01                                # toward the hand (-Y)
    target = far["left_hand"]
    assert np.linalg.norm(on[lh] - target) < np.linalg.norm(off[lh] - target) - 0.01
    u, v = on[ls] - on[neck], off[ls] - off[neck]
    angle = math.degrees(math.acos(np.clip(u @ v / np.linalg.norm(u) / np.linalg.norm(v), -1, 1)))
    assert 1.0 < angle <= s.synthesis["reach_max_deg"] + 0.5
    assert np.linalg.norm(on[rs] - off[rs]) < 1e-6                      # the other arm is in reach
    assert np.abs(s.sk.link_errors(on)).max() <= 1e-3 and np.all(np.isfinite(on))
    near = {**far, "left_hand": np.array([0.25, -0.35, 0.85])}
    _, on = _solve(near, reach=True)
    _, off = _solve(near, reach=False)
    assert np.abs(on - off).max() < 1e-6
