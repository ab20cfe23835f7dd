"""Recorder tests: a pipeline file on ports of its own (other pipelines may be running here)."""
from __future__ import annotations

import pytest

from kagami.runtime.testing import private_pipeline


@pytest.fixture
def pipeline(tmp_path):
    """A pipeline file on ports nothing else uses now (see kagami.runtime.testing.private_pipeline)."""
    return private_pipeline(tmp_path)
