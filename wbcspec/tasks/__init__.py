"""Behaviors as tasks: coordinates x(q) with an energy potential the controller minimizes.

`base` holds what every type shares (`Task`, `TaskEvaluation`, the barriers' activation zone,
point kinematics); each behavior type is one module of this package. The names other code
imports are re-exported here.
"""

from wbcspec.tasks.base import (
    ACTIVATION_ZONE,
    AXES,
    Indices,
    Task,
    TaskEvaluation,
    axis_indices,
)
from wbcspec.tasks.com import ComTask
from wbcspec.tasks.distance import DistanceTask
from wbcspec.tasks.effort import EffortTask
from wbcspec.tasks.joint_limits import JointLimitTask
from wbcspec.tasks.look_at import LookAtTask
from wbcspec.tasks.obstacle import ObstacleTask
from wbcspec.tasks.orientation import OrientationTask
from wbcspec.tasks.pose import PoseTask
from wbcspec.tasks.position import PointTask
from wbcspec.tasks.posture import PostureTask
from wbcspec.tasks.surface import FEATURE_TOLERANCE

__all__ = [
    "ACTIVATION_ZONE",
    "AXES",
    "FEATURE_TOLERANCE",
    "ComTask",
    "DistanceTask",
    "EffortTask",
    "Indices",
    "JointLimitTask",
    "LookAtTask",
    "ObstacleTask",
    "OrientationTask",
    "PointTask",
    "PoseTask",
    "PostureTask",
    "Task",
    "TaskEvaluation",
    "axis_indices",
]
