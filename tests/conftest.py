"""Shared fixtures: run the real `kagami` command as a process, with deadlines on everything."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TOY_PIPELINE = ROOT / "tests" / "runtime" / "toy_pipeline.yaml"


def kagami_cmd(*args: str) -> list[str]:
    return [sys.executable, "-m", "kagami.cli.main", *args]


class Proc:
    """A `kagami ...` child process whose output is collected; killed at teardown."""

    def __init__(self, *args: str, env: dict | None = None):
        self.args = args
        self.proc = subprocess.Popen(kagami_cmd(*args), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     env={**os.environ, **(env or {})}, start_new_session=True, text=True)

    def wait(self, timeout: float) -> tuple[int, str]:
        try:
            out, _ = self.proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.kill()
            out, _ = self.proc.communicate()
            raise AssertionError(f"kagami {' '.join(self.args)} did not finish in {timeout} s:\n{out}")
        return self.proc.returncode, out

    def kill(self) -> None:
        """SIGTERM (so `kagami up` stops its children and frees their ports), SIGKILL after 8 s."""
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGTERM)
                self.proc.wait(timeout=8)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


@pytest.fixture
def kagami():
    """Start `kagami ...` processes; every one is killed at the end of the test."""
    procs: list[Proc] = []

    def start(*args: str, env: dict | None = None) -> Proc:
        p = Proc(*args, env=env)
        procs.append(p)
        return p

    yield start
    for p in procs:
        p.kill()


def run_kagami(*args: str, timeout: float = 60, env: dict | None = None) -> tuple[int, str]:
    """Run `kagami ...` to completion (fails the test if it hangs)."""
    return Proc(*args, env=env).wait(timeout)


def wait_for(predicate, timeout: float, interval: float = 0.05, what: str = "condition"):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(interval)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")
