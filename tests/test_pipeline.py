"""The whole pipeline as a user starts it: `kagami up` on the synthetic studio, every stage that
exists as its own process over real sockets, looked at with `tap` and `status`."""
from __future__ import annotations

import json
import signal

from kagami.runtime.config import Graph
from kagami.runtime.testing import run_kagami

GRAPH = Graph.load()
# the stages a skeleton passes through, in order (a stage not built yet is skipped by `kagami up`)
STAGES = [s for s in ("capture", "blob-tracker", "triangulator", "affordance-engine", "pose-synthesiser")
          if GRAPH.service(s).built]


def test_up_runs_the_synthetic_studio_through_every_stage(kagami):
    up = kagami("up", "--duration", "90", "--no-table", "--scenario", "tea")

    # the skeleton arrives, having passed through every stage in order
    code, out = run_kagami("tap", "skeleton", "--count", "10", "--json", "--timeout", "40", timeout=60)
    assert code == 0, out
    rows = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
    assert len(rows) == 10
    assert [hop[0] for hop in rows[-1]["trace"]] == STAGES
    assert set(rows[-1]["body"]["joints"]) >= {"head", "neck", "left_shoulder", "right_elbow", "left_hand"}

    # every stream of the running graph matches its schema
    code, out = run_kagami("tap", "frames", "truth", "blobs", "markers", "effectors", "skeleton", "status",
                           "--validate", "--quiet", "--count", "120", "--timeout", "20", timeout=60)
    assert code == 0, out
    assert "120 messages checked, 0 invalid, 0 malformed" in out

    # what comes out of the bus is where the performer is (the goals are measured by the benches;
    # these bounds only catch a pipeline that has come apart)
    code, out = run_kagami("accuracy", "--duration", "10", "--json", timeout=40)
    assert code == 0, out
    acc = json.loads(out.strip().splitlines()[-1])
    for point, row in acc["points"].items():
        assert row["n"] > 50 and row["present"] > 0.8 and row["rms_cm"] < 3.0, (point, row)
    for joint in ("left_elbow", "right_elbow"):
        assert acc["joints"][joint]["median_cm"] < 8.0, (joint, acc["joints"][joint])

    # every stage is up, beating, and has seen no malformed input
    code, out = run_kagami("status", "--json", "--wait", "3", timeout=30)
    status = {row["service"]: row for row in json.loads(out)}
    for stage in STAGES:
        assert status[stage]["state"] == "running", status[stage]
        assert status[stage]["malformed"] == 0 and status[stage]["published"] > 0, status[stage]
    # the renderer ends the graph once it is built; until then it is skipped and shown as down
    assert status["renderer"]["state"] == ("running" if GRAPH.service("renderer").built else "down")

    up.proc.send_signal(signal.SIGINT)
    code, out = up.wait(15)
    assert code == 0, out[-3000:]
    assert "pipeline stopped: stopped by SIGINT" in out


def test_one_tracker_process_per_camera(kagami, tmp_path):
    """`replicas: per_camera` runs one blob-tracker process per camera, each reading only its own."""
    import yaml

    from kagami.runtime.paths import config_dir

    doc = yaml.safe_load((config_dir() / "pipeline.yaml").read_text())
    doc["services"]["blob-tracker"]["replicas"] = "per_camera"
    doc["cameras"] = str(config_dir() / "cameras" / "studio.yaml")  # the copy lives elsewhere
    path = tmp_path / "pipeline.yaml"
    path.write_text(yaml.safe_dump(doc))
    kagami("up", "--pipeline", str(path), "--only", "capture,blob-tracker", "--duration", "60", "--no-table")
    code, out = run_kagami("tap", "blobs", "--pipeline", str(path), "--json", "--count", "20", "--timeout", "40",
                           timeout=60)
    assert code == 0, out
    rows = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
    assert {r["topic"] for r in rows} == {"blobs/cam0", "blobs/cam1"}
    hops = {r["topic"]: r["trace"][-1][0] for r in rows}
    assert hops == {"blobs/cam0": "blob-tracker.cam0", "blobs/cam1": "blob-tracker.cam1"}
    code, out = run_kagami("status", "--pipeline", str(path), "--json", "--wait", "3", timeout=30)
    status = {row["service"]: row for row in json.loads(out)}
    for cam in ("cam0", "cam1"):
        row = status[f"blob-tracker.{cam}"]
        assert row["state"] == "running" and list(row["topics_in"]) == [f"frames/{cam}"], row
