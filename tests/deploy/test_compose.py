"""docker-compose.yml agrees with config/pipeline.yaml, and compose itself accepts it (fast)."""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest
import yaml

from kagami.cli import compose
from kagami.runtime.config import Graph
from kagami.runtime.paths import project_root

ROOT = project_root()


def _graph(tmp_path: Path, services: dict, cameras: str = "config/cameras/studio.yaml") -> Graph:
    doc = {"cameras": str(ROOT / cameras), "services": services}
    path = tmp_path / "pipeline.yaml"
    path.write_text(yaml.safe_dump(doc))
    return Graph.load(path)


def test_committed_compose_files_are_what_the_generator_writes():
    graph = Graph.load()
    for name, text in compose.generated_files(graph).items():
        on_disk = (ROOT / name).read_text()
        assert on_disk == text, f"{name} is stale: run `kagami compose` and commit it"


def test_every_service_has_a_container_reached_by_its_service_name():
    graph = Graph.load()
    doc = yaml.safe_load((ROOT / "docker-compose.yml").read_text())
    built = list(graph.services)
    assert set(doc["services"]) == set(built)
    for name, svc in doc["services"].items():
        spec = graph.service(name)
        env = svc["environment"]
        assert env["KAGAMI_BIND_HOST"] == "0.0.0.0"
        assert all(env[f"KAGAMI_HOST_{n.upper().replace('-', '_')}"] == n for n in built)
        published = {p.rsplit(":", 1)[1] for p in svc["ports"]}
        assert {str(spec.status_port), *(str(o.port) for o in spec.outputs.values())} <= published
        assert all(p.startswith("127.0.0.1:") for p in svc["ports"]), "ports reach outside this host"
        assert svc["restart"] == "on-failure"
        assert svc["healthcheck"]["test"][1:5] == ["kagami", "status", "--service", name]
        assert any(v.endswith(":/data") for v in svc["volumes"])
        command = svc["command"]
        assert command[:3] == ["kagami", "run-service", name]
        assert ("profiles" in svc) == spec.observer  # the recorder runs only when asked


def test_per_camera_replicas_the_web_page_port_and_observers(tmp_path):
    g = _graph(tmp_path, {
        "capture": {"module": "toy_ticker", "status_port": 16690,
                    "outputs": {"frames": {"port": 16600, "per_camera": True}}},
        "tracker": {"module": "toy_echo", "status_port": 16691, "replicas": "per_camera",
                    "inputs": {"frames": None}, "outputs": {"blobs": {"port": 16610, "per_camera": True}}},
        "live-view": {"module": "toy_echo", "status_port": 16695, "inputs": {"blobs": None},
                      "outputs": {}, "options": {"web_port": 8080}},
        "ghost": {"module": "kagami.not_written_yet", "status_port": 16696, "inputs": {"blobs": None}},
    })
    doc = yaml.safe_load(compose.generated_files(g)["docker-compose.yml"])
    assert set(doc["services"]) == {"capture", "tracker-cam0", "tracker-cam1", "live-view", "ghost"}
    cam1 = doc["services"]["tracker-cam1"]
    assert cam1["command"][-2:] == ["--replica", "1"] and "127.0.0.1:16710:16710" in cam1["ports"]
    assert cam1["environment"]["KAGAMI_ENDPOINT_BLOBS"] == "tcp://tracker-cam0:16610,tcp://tracker-cam1:16710"
    assert "127.0.0.1:8080:8080" in doc["services"]["live-view"]["ports"], "a service with web_port serves a page"
    assert doc["services"]["live-view"]["command"][-2:] == ["--options", '{"web_host": "0.0.0.0"}']
    assert not any("8080" in p for p in doc["services"]["capture"]["ports"])


def test_check_reports_a_stale_file(tmp_path, capsys):
    args = type("A", (), {"pipeline": None, "cameras": None, "check": True, "output_dir": str(tmp_path)})
    (tmp_path / "docker-compose.yml").write_text("services: {}\n")
    assert compose.cmd_compose(args) == 1
    assert "run `kagami compose`" in capsys.readouterr().err
    args.check = False
    assert compose.cmd_compose(args) == 0
    args.check = True
    assert compose.cmd_compose(args) == 0


@pytest.mark.skipif(shutil.which("docker-compose") is None,
                    reason="docker-compose is not installed (scripts/ci_compose.sh installs it and checks the file)")
@pytest.mark.parametrize("files", [["docker-compose.yml"], ["docker-compose.yml", "docker-compose.cameras.yml"]])
def test_docker_compose_accepts_the_files(files):
    argv = ["docker-compose"] + [a for f in files for a in ("-f", str(ROOT / f))] + ["config", "-q"]
    env = {"PATH": "/usr/bin:/bin:/usr/local/bin", "KAGAMI_CAMERAS": "/data/cams.yaml"}
    done = subprocess.run(argv, capture_output=True, text=True, timeout=60, env=env, cwd=ROOT)
    assert done.returncode == 0, done.stderr
