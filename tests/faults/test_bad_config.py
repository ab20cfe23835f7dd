"""Bad configuration stops `kagami up` with exit code 2 and an error naming the file and the key,
before any process starts (the supervisor logs ``started <service>`` for each one it starts)."""
from __future__ import annotations

import socket

import pytest

from kagami.runtime.testing import run_kagami

from faultkit import write_pipeline

pytestmark = pytest.mark.slow

PORT_OFFSET = 16500   # ports 22100-22496


def _up(path, *extra):
    code, out = run_kagami("up", "--pipeline", str(path), "--duration", "5", "--no-table", *extra, timeout=60)
    assert code == 2, out[-2000:]
    assert "started " not in out, f"a process was started before the error:\n{out[-2000:]}"
    return out


def _set(service, key, value):
    def edit(doc):
        doc["services"][service].setdefault("options", {})[key] = value
    return edit


@pytest.mark.parametrize("service, key, value, complaint", [
    ("triangulator", "deadline_msx", 40, "unknown option 'deadline_msx'"),
    ("blob-tracker", "min_area_px", "big", "'big' is not a number"),
    ("triangulator", "deadline_ms", "soon", "'soon' is not a number"),   # a service with untyped OPTIONS
    ("capture", "loop", "sometimes", "'sometimes' is none of bool"),
])
def test_a_bad_option_in_the_file_names_the_file_and_the_key(tmp_path, service, key, value, complaint):
    path = write_pipeline(tmp_path / "pipeline.yaml", PORT_OFFSET, edit=_set(service, key, value))
    out = _up(path)
    assert str(path) in out and f"'{key}'" in out and complaint in out and f"'{service}'" in out, out[-2000:]


def test_a_missing_camera_file_names_the_pipeline_file_its_key_and_the_missing_file(tmp_path):
    path = write_pipeline(tmp_path / "pipeline.yaml", PORT_OFFSET, cameras=str(tmp_path / "nothere.yaml"))
    out = _up(path)
    assert f"{path}: cameras: {tmp_path / 'nothere.yaml'}" in out and "not found" in out, out[-2000:]


def test_a_missing_pipeline_file_is_named(tmp_path):
    out = _up(tmp_path / "missing.yaml")
    assert f"{tmp_path / 'missing.yaml'}: the pipeline file not found" in out, out[-2000:]


def test_an_unknown_key_at_the_top_of_the_file_is_named(tmp_path):
    path = write_pipeline(tmp_path / "pipeline.yaml", PORT_OFFSET, edit=lambda d: d.update(heartbeat_sx=1.0))
    out = _up(path)
    assert str(path) in out and "'heartbeat_sx' was unexpected" in out, out[-2000:]


def test_two_services_on_one_port_are_named(tmp_path):
    def clash(doc):
        doc["services"]["triangulator"]["outputs"]["effectors"]["port"] = \
            doc["services"]["blob-tracker"]["outputs"]["blobs"]["port"]
    path = write_pipeline(tmp_path / "pipeline.yaml", PORT_OFFSET, edit=clash)
    out = _up(path)
    assert str(path) in out and "is used by both blob-tracker blobs and triangulator effectors" in out, out[-2000:]


def test_a_port_already_taken_on_this_machine_is_named_before_anything_starts(tmp_path):
    path = write_pipeline(tmp_path / "pipeline.yaml", PORT_OFFSET)
    port = 5620 + PORT_OFFSET   # the triangulator's effectors
    with socket.socket() as squatter:
        squatter.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        squatter.bind(("127.0.0.1", port))
        squatter.listen()
        out = _up(path)
    assert str(path) in out and f"triangulator effectors port {port} is already in use" in out, out[-2000:]
