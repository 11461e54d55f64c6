"""`com`: the whole robot's centre of mass, all or selected world axes [m]."""

from __future__ import annotations

import numpy as np

from wbcspec.state import RobotState
from wbcspec.tasks.base import Task, axis_indices


class ComTask(Task):
    """Centre of mass of the whole robot, all or selected world axes [m]."""

    type_name = "com"
    unit = "m"
    default_max_speed = 0.3

    def __init__(self, name: str, axes: str = "xyz", **kwargs) -> None:
        super().__init__(name, len(axes), **kwargs)
        self.rows = axis_indices(axes)

    def start_value(self, state: RobotState) -> np.ndarray:
        return state.com[self.rows].copy()

    def compute_jacobian(self, state: RobotState) -> np.ndarray:
        return state.com_jacobian[self.rows]

    def compute_drift(self, state: RobotState) -> np.ndarray:
        return state.com_drift[self.rows]

    def compute_error(self, state: RobotState, reference: np.ndarray) -> np.ndarray:
        return reference - state.com[self.rows]
