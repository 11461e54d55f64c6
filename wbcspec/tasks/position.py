"""`position`: a point fixed on a frame, all or selected world axes [m]."""

from __future__ import annotations

import numpy as np

from wbcspec.state import RobotState
from wbcspec.tasks.base import Task, axis_indices, point_drift, point_jacobian


class PointTask(Task):
    """Position of a point fixed on a frame (site or body), all or selected world axes [m].

    Args:
        frame_id: Pinocchio frame the point is attached to.
        point: the point in the frame's coordinates [m].
        axes: selected world axes, e.g. "xyz" or "z".
    """

    type_name = "position"
    unit = "m"
    default_max_speed = 1.0

    def __init__(
        self,
        name: str,
        frame_id: int,
        point: np.ndarray | None = None,
        axes: str = "xyz",
        **kwargs,
    ) -> None:
        super().__init__(name, len(axes), **kwargs)
        self.frame_id = frame_id
        self.point = None if point is None or not np.any(point) else np.asarray(point, float)
        self.rows = axis_indices(axes)

    def _lever(self, state: RobotState) -> np.ndarray | None:
        if self.point is None:
            return None
        return state.frame_placement(self.frame_id).rotation @ self.point

    def position(self, state: RobotState) -> np.ndarray:
        placement = state.frame_placement(self.frame_id)
        lever = self._lever(state)
        full = placement.translation if lever is None else placement.translation + lever
        return full

    def start_value(self, state: RobotState) -> np.ndarray:
        return self.position(state)[self.rows].copy()

    def compute_jacobian(self, state: RobotState) -> np.ndarray:
        jacobian = state.frame_jacobian(self.frame_id)
        lever = self._lever(state)
        linear = jacobian[:3] if lever is None else point_jacobian(jacobian, lever)
        return linear[self.rows]

    def compute_drift(self, state: RobotState) -> np.ndarray:
        drift = state.frame_drift(self.frame_id)
        lever = self._lever(state)
        if lever is None:
            return drift[:3][self.rows]
        omega = state.frame_velocity(self.frame_id)[3:]
        linear = point_drift(drift, omega, lever)
        return linear[self.rows]

    def compute_error(self, state: RobotState, reference: np.ndarray | None) -> np.ndarray:
        return reference - self.position(state)[self.rows]
