"""Logging set-up shared by every process: one line per record, to stderr."""
from __future__ import annotations

import logging
import os


def setup_logging(level: str | int | None = None) -> None:
    level = level or os.environ.get("KAGAMI_LOG", "INFO")
    logging.basicConfig(level=level if isinstance(level, int) else str(level).upper(),
                        format="%(asctime)s %(levelname)-5s %(name)s: %(message)s", datefmt="%H:%M:%S")
