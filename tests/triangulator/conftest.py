"""Fixtures of the triangulator tests (helpers live in tri_helpers.py)."""
from tri_helpers import rig2, rig4  # noqa: F401  (pytest fixtures)
