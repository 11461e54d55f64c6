"""`orientation`: a frame's rotation, errors as rotation vectors in world axes [rad]."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from wbcspec.state import RobotState
from wbcspec.tasks.base import Task


class OrientationTask(Task):
    """Orientation of a frame; errors are rotation vectors in world axes [rad].

    The target trajectory is a rotation vector r(τ) applied on the left of the start
    orientation, R_ref = exp(r) R_start, or a constant absolute orientation. The angular velocity
    reference is taken as ṙ, exact when r keeps its direction (rotation about one axis).

    Args:
        frame_id: Pinocchio frame.
        absolute: constant absolute target orientation (3 x 3), replacing the trajectory.
    """

    type_name = "orientation"
    unit = "rad"
    default_max_speed = 3.0

    def __init__(
        self, name: str, frame_id: int, absolute: np.ndarray | None = None, **kwargs
    ) -> None:
        super().__init__(name, 3, **kwargs)
        self.frame_id = frame_id
        self.absolute = absolute
        self.start_rotation: np.ndarray | None = None

    def start_value(self, state: RobotState) -> np.ndarray:
        self.start_rotation = state.frame_placement(self.frame_id).rotation.copy()
        return np.zeros(3)

    def reference_rotation(self, reference: np.ndarray) -> np.ndarray:
        if self.absolute is not None:
            return self.absolute
        assert self.start_rotation is not None, "start_value binds the start rotation"
        if not reference.any():
            # A held orientation (the common case) needs no exponential.
            return self.start_rotation
        return pin.exp3(reference) @ self.start_rotation

    def compute_jacobian(self, state: RobotState) -> np.ndarray:
        return state.frame_jacobian(self.frame_id)[3:]

    def compute_drift(self, state: RobotState) -> np.ndarray:
        return state.frame_drift(self.frame_id)[3:]

    def compute_error(self, state: RobotState, reference: np.ndarray) -> np.ndarray:
        rotation = state.frame_placement(self.frame_id).rotation
        return pin.log3(self.reference_rotation(reference) @ rotation.T)
