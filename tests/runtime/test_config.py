"""The graph: endpoints derived from config/pipeline.yaml, environment overrides, refusals."""
import copy

import pytest
import yaml

from kagami.runtime.config import Graph
from kagami.runtime.context import resolve_options
from kagami.runtime.errors import ConfigError
from kagami.runtime.paths import config_dir


@pytest.fixture
def doc():
    return yaml.safe_load((config_dir() / "pipeline.yaml").read_text())


def test_endpoints_follow_the_file(doc):
    g = Graph(doc)
    assert g.connect_endpoints("frames", ["cam0", "cam1"]) == ["tcp://127.0.0.1:5600"]
    assert g.publisher_of("effectors").name == "triangulator"
    assert g.sink_families(["capture", "blob-tracker", "triangulator"]) == ["effectors"]
    # occasional messages (events) say nothing about how far the ticks have got
    assert "events" not in g.sink_families(["capture", "blob-tracker", "triangulator", "affordance-engine"])


def test_per_camera_replicas_get_their_own_ports(doc):
    doc["services"]["blob-tracker"]["replicas"] = "per_camera"
    g = Graph(doc)
    assert g.connect_endpoints("blobs", ["cam0", "cam1", "cam2"]) == [
        "tcp://127.0.0.1:5610", "tcp://127.0.0.1:5710", "tcp://127.0.0.1:5810"]
    names = [i.name for i in g.instances(g.service("blob-tracker"), ["cam0", "cam1"])]
    assert names == ["blob-tracker.cam0", "blob-tracker.cam1"]


def test_environment_overrides_hosts_and_endpoints(doc, monkeypatch):
    g = Graph(doc)
    monkeypatch.setenv("KAGAMI_HOST_BLOB_TRACKER", "tracker-box")
    monkeypatch.setenv("KAGAMI_BIND_HOST", "0.0.0.0")
    assert g.connect_endpoints("blobs", ["cam0"]) == ["tcp://tracker-box:5610"]
    assert g.bind_endpoint(g.instances(g.service("capture"), [])[0], "frames") == "tcp://0.0.0.0:5600"
    monkeypatch.setenv("KAGAMI_ENDPOINT_EFFECTORS", "tcp://a:1, tcp://b:2")
    assert g.connect_endpoints("effectors", []) == ["tcp://a:1", "tcp://b:2"]


def test_bad_graphs_are_refused_with_the_reason(doc):
    bad = copy.deepcopy(doc)
    bad["services"]["capture"]["colour"] = "blue"
    with pytest.raises(ConfigError, match="colour"):
        Graph(bad)
    bad = copy.deepcopy(doc)
    bad["services"]["triangulator"]["outputs"]["frames"] = {"port": 5999}
    with pytest.raises(ConfigError, match="two publishers"):
        Graph(bad)
    bad = copy.deepcopy(doc)
    bad["services"]["triangulator"]["outputs"]["effectors"]["port"] = 5600
    with pytest.raises(ConfigError, match="port 5600"):
        Graph(bad)
    bad = copy.deepcopy(doc)
    bad["services"]["triangulator"]["inputs"]["nothing"] = {}
    with pytest.raises(ConfigError, match="no service publishes"):
        Graph(bad)


def test_unknown_option_is_refused_naming_the_known_ones():
    with pytest.raises(ConfigError, match=r"unknown option 'sped'.*known options: speed"):
        resolve_options("capture", {"speed": 1}, {"sped": 2})
    assert resolve_options("capture", {"speed": 1, "x": 0}, {"speed": 2}) == {"speed": 2, "x": 0}


def test_a_copied_graph_finds_its_cameras_beside_it(tmp_path):
    """Relative paths in pipeline.yaml resolve against the file's own folder, not the repository."""
    import shutil

    from kagami.runtime.paths import config_dir
    (tmp_path / "cameras").mkdir()
    shutil.copy(config_dir() / "cameras" / "studio.yaml", tmp_path / "cameras" / "mine.yaml")
    text = (config_dir() / "pipeline.yaml").read_text()
    (tmp_path / "pipeline.yaml").write_text(text.replace("cameras: cameras/studio.yaml", "cameras: cameras/mine.yaml"))
    g = Graph.load(tmp_path / "pipeline.yaml")
    assert g.resolve_path(g.default_cameras) == tmp_path / "cameras" / "mine.yaml"


def test_opencv_threads_default_to_one_per_process_and_a_service_may_override(doc):
    """`opencv_threads:` sizes OpenCV's pool in every service process (1 unless the file says
    otherwise), a service's own key wins, and a bad count is refused naming the key."""
    g = Graph(doc)
    assert {s.opencv_threads for s in g.services.values()} == {1}
    doc["opencv_threads"] = 0
    doc["services"]["renderer"]["opencv_threads"] = 3
    g = Graph(doc)
    assert g.service("blob-tracker").opencv_threads == 0 and g.service("renderer").opencv_threads == 3
    doc["services"]["renderer"]["opencv_threads"] = -1
    with pytest.raises(ConfigError, match="opencv_threads"):
        Graph(doc)


def test_a_process_told_one_opencv_thread_starts_no_worker_threads():
    """What `opencv_threads: 1` buys: OpenCV's parallel operations run in the calling thread, so no
    pool of workers (which spin when idle) is started beside the service's own threads."""
    import subprocess
    import sys
    code = ("import os, cv2, numpy as np\n"
            "from kagami.runtime.service_main import use_opencv_threads\n"
            "use_opencv_threads(1)\n"
            "before = len(os.listdir('/proc/self/task'))\n"
            "img = np.zeros((960, 1280, 3), np.uint8)\n"
            "for _ in range(20):\n"
            "    cv2.resize(img, (640, 480), interpolation=cv2.INTER_AREA); cv2.cvtColor(img, cv2.COLOR_BGR2HSV)\n"
            "print(cv2.getNumThreads(), len(os.listdir('/proc/self/task')) - before)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["1", "0"]
