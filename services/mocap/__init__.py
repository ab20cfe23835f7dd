"""Captured motion (BVH, ASF/AMC) in kagami's world frame: ``from kagami.mocap import load, Motion``.

See :mod:`kagami.mocap.motion` for the frame, the joints and the placement helpers.
"""
from .motion import JOINTS, PALM_FROM_WRIST_M, Motion, load
from .tree import MotionFileError

__all__ = ["JOINTS", "PALM_FROM_WRIST_M", "Motion", "MotionFileError", "load"]
