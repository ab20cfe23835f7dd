"""The one YAML loader: a file's map, or an error that names the file, the line and the key.

Every configuration file of kagami (the graph, cameras, skeleton, panel, scenes, skin models) is
read through :func:`load_yaml`, so a user who mistyped one always learns which file, where, and what
to do about it.
"""
from __future__ import annotations

from pathlib import Path
from typing import Iterable

import yaml

from .errors import ConfigError


def load_yaml(path: str | Path, what: str, required: Iterable[str] = (), error: type = ConfigError,
              hint: str = "") -> dict:
    """Read ``path`` as a YAML map.

    Args:
        path: the file.
        what: what the file is, for messages ("the skeleton", "the marker panel").
        required: top-level keys it must have.
        error: the KagamiError subclass to raise (ConfigError by default).
        hint: what to do, appended to "not found" messages (e.g. "run `kagami calibrate`").
    Raises:
        ``error`` naming the file: not found, not YAML (with the line and column), not a map, or
        missing required keys.
    """
    path = Path(path)
    if not path.is_file():
        raise error(f"{path}: {what} not found" + (f"; {hint}" if hint else ""))
    try:
        doc = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise error(f"{path}: cannot read {what} ({exc})") from exc
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f", line {mark.line + 1} column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise error(f"{path}{where}: {what} is not valid YAML ({problem})") from exc
    if not isinstance(doc, dict):
        raise error(f"{path}: {what} must be a YAML map of key: value, got {type(doc).__name__}")
    missing = [k for k in required if k not in doc]
    if missing:
        raise error(f"{path}: {what} lacks {', '.join(missing)}")
    return doc
