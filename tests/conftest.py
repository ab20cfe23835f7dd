"""Shared fixtures: run the real `kagami` command as a process, with deadlines on everything."""
from __future__ import annotations

import pytest

from kagami.runtime.testing import KagamiProcess


@pytest.fixture
def kagami():
    """Start `kagami ...` processes; every one is stopped at the end of the test."""
    procs: list[KagamiProcess] = []

    def start(*args: str, env: dict | None = None) -> KagamiProcess:
        p = KagamiProcess(*args, env=env)
        procs.append(p)
        return p

    yield start
    for p in procs:
        p.kill()
