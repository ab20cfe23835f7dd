"""Where the project's config/ and schemas/ are.

The package is installed in editable mode from the repository (``pip install -e .``), so they sit
beside services/; ``KAGAMI_HOME`` points elsewhere (a container, a deployment).
"""
from __future__ import annotations

import os
from pathlib import Path

from .errors import ConfigError


def project_root() -> Path:
    env = os.environ.get("KAGAMI_HOME")
    if env:
        root = Path(env)
    else:
        root = Path(__file__).resolve().parents[2]
    if not (root / "config" / "pipeline.yaml").is_file():
        raise ConfigError(f"{root}: no config/pipeline.yaml here; install kagami with `pip install -e .` "
                          "from its repository or set KAGAMI_HOME to the repository root")
    return root


def config_dir() -> Path:
    return project_root() / "config"


def schemas_dir() -> Path:
    return project_root() / "schemas"
