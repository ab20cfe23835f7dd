"""Shared fixtures: run the real `kagami` command as a process, with deadlines on everything."""
from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

# Toy services for the runtime's process-level tests (tests/fixtures/toy_*.py) are importable here
# and in every process a test starts (`kagami up` children inherit PYTHONPATH).
FIXTURES = str(Path(__file__).resolve().parent / "fixtures")
sys.path.insert(0, FIXTURES)
os.environ["PYTHONPATH"] = os.pathsep.join(p for p in (FIXTURES, os.environ.get("PYTHONPATH")) if p)

from kagami.runtime.testing import KagamiProcess  # noqa: E402 - after the fixture path is set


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
        # pytest shows this only when the test failed: what each process said, to see why
        print(f"--- kagami {' '.join(p.args)} (exit {p.proc.returncode}) printed:\n{p.output()[-6000:]}")
