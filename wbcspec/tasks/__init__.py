"""Behavior types, one module each: its spec model, its task and its builder.

A task is coordinates x(q) with an energy potential the controller minimizes: `base` holds what
every type shares (`Task`, `TaskEvaluation`, the barriers' activation zone, point kinematics),
`registry` the registry the type modules fill, `fields`, `targets` and `spec` the pieces of
their spec models, `building` what a builder gets. `position` is the module to copy for a new
type.

Importing the package imports every type module, so the registry is full whenever the package
is; the names other code imports are re-exported here.
"""

# isort: off
# The type modules, in the order the schema, its JSON Schema and the error messages list the
# types: importing a module registers its type.
from wbcspec.tasks import (
    position,
    orientation,
    pose,
    com,
    posture,
    joint_limits,
    obstacle,
    effort,
    look_at,
    distance,
)

# isort: on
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
from wbcspec.tasks.registry import (
    BehaviorType,
    FiniteDifferenceCase,
    TypeDoc,
    behavior_type,
    behavior_types,
    register,
    type_names,
    unregister,
)
from wbcspec.tasks.surface import FEATURE_TOLERANCE

TYPE_MODULES = (
    position,
    orientation,
    pose,
    com,
    posture,
    joint_limits,
    obstacle,
    effort,
    look_at,
    distance,
)
"""The modules of the package's own behavior types (a new one is added here)."""

__all__ = [
    "ACTIVATION_ZONE",
    "AXES",
    "FEATURE_TOLERANCE",
    "TYPE_MODULES",
    "BehaviorType",
    "ComTask",
    "DistanceTask",
    "EffortTask",
    "FiniteDifferenceCase",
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
    "TypeDoc",
    "axis_indices",
    "behavior_type",
    "behavior_types",
    "register",
    "type_names",
    "unregister",
]
