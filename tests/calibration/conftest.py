"""Fixtures of the calibration tests (helpers live in calib_helpers.py)."""
from calib_helpers import calib_dir, truth_rig  # noqa: F401  (pytest fixtures)
