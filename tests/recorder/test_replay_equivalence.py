"""Replay equivalence: the pipeline run again on a recorded `frames` stream gives back the recorded
downstream messages (same seqs, skeleton within 1e-6 m); a recording replayed in place of one
stage drives the stages after it; `--source mcap:FILE` runs the pipeline on the recorded frames."""
from __future__ import annotations

import signal
import time

import numpy as np
import pytest

from kagami.recorder.reader import Recording
from kagami.runtime.body import load as load_skeleton
from kagami.runtime.config import Graph
from kagami.runtime.recording import StatusWatch
from kagami.runtime.testing import run_kagami

pytestmark = pytest.mark.slow

STAGES = "blob-tracker,triangulator,pose-synthesiser"
TICKS = 40
# Two steps depend on wall-clock time, so on a busy machine they differ from run to run
# (docs/recording.md): the triangulator sends a tick's group when its last view is deadline_ms
# late (40 ms: a camera's blobs that come later are "late_views"), and the pose synthesiser cuts a
# relaxation after time_cap_s (20 ms).  Limits no run reaches make the stages functions of their
# inputs.
NO_TIME_CAP = ("--set", "pose-synthesiser.time_cap_s=10", "--set", "triangulator.deadline_ms=10000")


def _by_seq(path, topic: str) -> dict[int, dict]:
    """seq -> body of the last message of ``topic`` with that seq."""
    return {m.seq: m.body for m in (r.message() for r in Recording(path).records([topic]))}


def _wait_beating(pipeline, services: list[str], timeout: float = 60) -> None:
    graph = Graph.load(pipeline)
    watch = StatusWatch(graph.status_endpoints(["cam0", "cam1"], services).values())
    seen: set[str] = set()
    try:
        deadline = time.monotonic() + timeout
        while not set(services) <= seen:
            assert time.monotonic() < deadline, f"only {sorted(seen)} of {services} started"
            seen |= {b.body["service"] for b in watch.poll()}
            time.sleep(0.1)
    finally:
        watch.close()


def _replay_into(kagami, pipeline, recording, out, services: str, topics: str) -> str:
    """Run ``services`` recording into ``out`` while ``recording``'s ``topics`` are replayed (rate max);
    the replay's and the pipeline's output (to show when the result differs)."""
    up = kagami("up", "--pipeline", str(pipeline), "--only", services, "--record", str(out), "--no-table",
                "--duration", "240", *NO_TIME_CAP)
    _wait_beating(pipeline, services.split(","))
    code, text = run_kagami("replay", str(recording), "--topics", topics, "--rate", "max",
                            "--pipeline", str(pipeline), "--wait", "2", timeout=180)
    assert code == 0, text
    up.proc.send_signal(signal.SIGINT)
    code, up_text = up.wait(30)
    assert code == 0, up_text[-3000:]
    assert Recording(out).complete  # SIGINT: the recorder finished its file (summary, index)
    return f"--- kagami replay:\n{text[-2000:]}\n--- kagami up:\n{up_text[-4000:]}"


def _joints(body: dict) -> np.ndarray:
    return np.array([body["joints"][n] for n in sorted(body["joints"])])


@pytest.mark.timeout(420)  # three pipeline runs; a loaded machine slows them
def test_replayed_frames_give_the_recorded_skeleton(kagami, pipeline, tmp_path):
    first, again, tail = tmp_path / "first.mcap", tmp_path / "again.mcap", tmp_path / "tail.mcap"
    code, out = run_kagami("up", "--pipeline", str(pipeline), "--only", f"capture,{STAGES}", "--record", str(first),
                           "--rate", "max", "--set", f"capture.max_frames={TICKS}", "--no-table", *NO_TIME_CAP,
                           timeout=240)
    assert code == 0, out[-3000:]
    assert "reached the end of its source" in out
    recorded = _by_seq(first, "skeleton")
    assert len(recorded) == TICKS  # rate max: lossless, one skeleton a tick

    # the stages again, on the recorded frames (and truth) replayed in place of capture
    said = _replay_into(kagami, pipeline, first, again, STAGES, "frames,truth")
    replayed = _by_seq(again, "skeleton")
    assert sorted(replayed) == sorted(recorded), f"seqs missing {sorted(set(recorded) - set(replayed))}\n{said}"
    off = {s: float(np.abs(_joints(replayed[s]) - _joints(recorded[s])).max()) for s in recorded}
    worst = max(off.values())
    assert worst < 1e-6, (f"skeleton differs by {worst:.3g} m (from seq {min(s for s in off if off[s] >= 1e-6)}, "
                          f"worst at {max(off, key=off.get)})\n{said}")
    effectors = _by_seq(again, "effectors")
    assert sorted(effectors) == sorted(_by_seq(first, "effectors"))

    # a recording in place of the triangulator: the pose synthesiser alone, from recorded effectors
    _replay_into(kagami, pipeline, first, tail, "pose-synthesiser", "effectors")
    from_effectors = _by_seq(tail, "skeleton")
    assert sorted(from_effectors) == sorted(recorded)
    assert max(np.abs(_joints(from_effectors[s]) - _joints(recorded[s])).max() for s in recorded) < 1e-6

    # and the export of the recording: BVH read back by bvhio, joints where the skeleton put them
    import bvhio

    bvh = tmp_path / "avatar.bvh"
    code, out = run_kagami("export", str(first), "--format", "bvh", "-o", str(bvh), timeout=60)
    assert code == 0, out
    assert "messages" in out and "MB" in out  # the summary
    root = bvhio.readAsHierarchy(str(bvh))
    names = load_skeleton().names
    seqs = sorted(recorded)
    # BVH holds one skeleton, at the last height: the frames drawn at that height come back exactly
    # (the height estimate settles over the first 2 s of stamps; how many ticks that is depends on
    # the machine's speed at rate max)
    final = recorded[seqs[-1]]["height_m"]
    settled = [i for i, s in enumerate(seqs) if recorded[s]["height_m"] == final]
    for frame in (settled[len(settled) // 2], settled[-1]):
        root.loadPose(frame)
        got = {j.Name: np.array(j.PositionWorld) / 100.0 for j, *_ in root.layout()}
        for n in names:
            x, y, z = recorded[seqs[frame]]["joints"][n]
            assert np.allclose(got[n], [x, z, -y], atol=1e-4), (frame, n)  # Y up, metres from cm


@pytest.mark.timeout(300)
def test_mcap_source_runs_the_pipeline_on_recorded_frames(kagami, pipeline, tmp_path):
    first, again = tmp_path / "first.mcap", tmp_path / "again.mcap"
    code, out = run_kagami("up", "--pipeline", str(pipeline), "--only", "capture", "--record", str(first),
                           "--set", "capture.max_frames=15", "--no-table", timeout=120)
    assert code == 0, out[-3000:]
    code, out = run_kagami("up", "--pipeline", str(pipeline), "--only", f"capture,{STAGES}", "--record", str(again),
                           "--source", f"mcap:{first}", "--rate", "max", "--no-table", timeout=180)
    assert code == 0, out[-3000:]
    assert "reached the end of its source" in out
    rec = Recording(again)
    assert sorted(_by_seq(again, "skeleton")) == sorted(_by_seq(first, "frames/cam0")), out[-6000:]
    original = {m.seq: m for m in (r.message() for r in Recording(first).records(["frames/cam1"]))}
    for r in rec.records(["frames/cam1"]):
        m = r.message()
        assert np.array_equal(m.body["image"], original[m.seq].body["image"])  # the recorded pixels, republished
        assert m.stamp_ns == original[m.seq].stamp_ns  # and the recorded capture stamps
