"""The robot: one MJCF or URDF file, a MuJoCo model and a Pinocchio model that are the same robot.

* `model`: `Robot` (the two models, the state map between them, joints, limits, passive forces);
* `loading`: `load_robot` (a bundled name or a path, the base, obstacles);
* `urdf`: a URDF completed for MuJoCo (free joint, floor, actuators, meshes, massless links);
* `checks`: the elements the controller cannot represent, listed all at once;
* `pinocchio_model`: the Pinocchio model built from the compiled MuJoCo model.
"""

from wbcspec.robot.loading import bundled_robots, load_robot, resolve_robot_path
from wbcspec.robot.model import (
    BASE_TYPES,
    ROBOTS_DIR,
    BaseType,
    JointInfo,
    ObstacleGeometry,
    Robot,
    RobotError,
)

__all__ = [
    "BASE_TYPES",
    "ROBOTS_DIR",
    "BaseType",
    "JointInfo",
    "ObstacleGeometry",
    "Robot",
    "RobotError",
    "bundled_robots",
    "load_robot",
    "resolve_robot_path",
]
