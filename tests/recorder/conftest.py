"""Recorder tests: a pipeline file on ports of its own (other pipelines may be running here)."""
from __future__ import annotations

import os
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


@pytest.fixture
def pipeline(tmp_path):
    """A pipeline file whose ports no other test (or engineer) uses: 20000 + 1000 * (pid % 20)."""
    return shifted_pipeline(tmp_path, 14000 + 1000 * (os.getpid() % 20))
