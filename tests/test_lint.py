"""The code passes the linter configured in pyproject.toml (`ruff check`), so CI runs it with the tests."""
from __future__ import annotations

import shutil
import subprocess
import sys

import pytest

from kagami.runtime.paths import project_root


def test_ruff_finds_nothing():
    ruff = shutil.which("ruff")
    if ruff is None:
        pytest.skip("ruff is not installed (it is in the test extras: pip install -e '.[test]')")
    root = project_root()
    done = subprocess.run([ruff, "check", "--no-cache", "services", "launch", "tests"], cwd=root,
                          capture_output=True, text=True, timeout=120)
    sys.stdout.write(done.stdout)
    assert done.returncode == 0, f"ruff check found problems (fix them, or `ruff check --fix`):\n{done.stdout}"
