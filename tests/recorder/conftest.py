"""Recorder tests: a pipeline file on ports of its own (other pipelines may be running here)."""
from __future__ import annotations

import os
import socket
from pathlib import Path

import pytest
import yaml

from kagami.runtime.paths import config_dir


def shifted_pipeline(folder: Path, offset: int) -> Path:
    """config/pipeline.yaml with every port moved by ``offset``, written into ``folder``."""
    doc = yaml.safe_load((config_dir() / "pipeline.yaml").read_text())
    cams = Path(doc["cameras"])
    doc["cameras"] = str(cams if cams.is_absolute() else (config_dir() / cams if (config_dir() / cams).is_file()
                                                          else config_dir().parent / cams))
    for spec in doc["services"].values():
        spec["status_port"] += offset
        for out in (spec.get("outputs") or {}).values():
            out["port"] += offset
    path = folder / "pipeline.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def _free(ports) -> bool:
    for port in ports:
        with socket.socket() as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                return False
    return True


@pytest.fixture
def pipeline(tmp_path):
    """A pipeline file on ports nothing else uses now (other pipelines may run on this machine):
    the graph's ports moved by 5000 + 1000 k, below the kernel's ephemeral range (32768+)."""
    doc = yaml.safe_load((config_dir() / "pipeline.yaml").read_text())
    base = [s["status_port"] for s in doc["services"].values()] + [
        o["port"] for s in doc["services"].values() for o in (s.get("outputs") or {}).values()]
    ports = base + [p + 100 for p in base]  # a second replica
    for k in range(20):
        offset = 5000 + 1000 * ((os.getpid() + k) % 20)
        if _free(p + offset for p in ports):
            return shifted_pipeline(tmp_path, offset)
    pytest.skip("no free block of ports for a private pipeline")
