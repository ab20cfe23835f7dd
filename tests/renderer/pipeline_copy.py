"""A copy of config/pipeline.yaml on ports of its own, so a test's pipeline never meets another run."""
from __future__ import annotations

import os
import random
from pathlib import Path

import yaml

from kagami.runtime.paths import config_dir


def shifted_pipeline(folder: Path, offset: int | None = None) -> Path:
    """Write ``folder/pipeline.yaml``: the project's graph with every port moved by ``offset``
    (default: a pseudo-random multiple of 1000 from the pid) and absolute camera paths."""
    offset = offset if offset is not None else 10000 + 1000 * random.Random(os.getpid()).randrange(0, 40)
    doc = yaml.safe_load((config_dir() / "pipeline.yaml").read_text())
    cameras = Path(doc.get("cameras", "cameras/studio.yaml"))
    if not cameras.is_absolute():
        for base in (config_dir(), config_dir().parent):
            if (base / cameras).exists():
                cameras = base / cameras
                break
    doc["cameras"] = str(cameras)
    for spec in doc["services"].values():
        spec["status_port"] = int(spec["status_port"]) + offset
        for out in (spec.get("outputs") or {}).values():
            out["port"] = int(out["port"]) + offset
    path = Path(folder) / "pipeline.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path
