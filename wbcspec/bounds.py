"""The torque and joint bounds inside the hierarchy, now in `wbcspec.control.bounds`; this module
keeps the old import path."""

from wbcspec.control.bounds import (
    BoundedHierarchy,
    BoundedLevel,
    BoundedResult,
    BoundSettings,
    JointBounds,
)

__all__ = ["BoundSettings", "BoundedHierarchy", "BoundedLevel", "BoundedResult", "JointBounds"]
