"""`distance`: the distance between points on two frames [m]."""

from __future__ import annotations

import numpy as np

from wbcspec.state import RobotState
from wbcspec.tasks.base import FramePoint, Task


class DistanceTask(Task):
    """Distance between two points on two frames [m]: 1 coordinate.

    With p_a, p_b the points (world), d = p_b − p_a, r = ‖d‖ and u = d / r:

    * ṙ = uᵀ ḋ, so ``J = uᵀ (J_b − J_a)``;
    * r̈ = uᵀ d̈ + ‖P ḋ‖² / r with P = I − u uᵀ, so at zero joint acceleration
      ``J̇ v = uᵀ (a_b − a_a) + ‖P ḋ‖² / r`` (a the points' drifts).

    The error is x_ref − r. The distance has no direction, and no derivative, at r = 0.

    Args:
        frame_id, point: the first frame and the point on it (its coordinates) [m].
        other_frame_id, other_point: the second.
    """

    type_name = "distance"
    default_max_speed = 1.0
    unit = "m"

    def __init__(
        self,
        name: str,
        frame_id: int,
        other_frame_id: int,
        point: np.ndarray | None = None,
        other_point: np.ndarray | None = None,
        **kwargs,
    ) -> None:
        super().__init__(name, 1, **kwargs)
        self.first = FramePoint(frame_id, point)
        self.second = FramePoint(other_frame_id, other_point)

    def _offset(self, state: RobotState) -> tuple[np.ndarray, float]:
        offset = self.second.position(state) - self.first.position(state)
        distance = float(np.linalg.norm(offset))
        return offset / distance, distance

    def distance(self, state: RobotState) -> float:
        return self._offset(state)[1]

    def start_value(self, state: RobotState) -> np.ndarray:
        return np.array([self.distance(state)])

    def compute_jacobian(self, state: RobotState) -> np.ndarray:
        direction, _ = self._offset(state)
        return (direction @ (self.second.jacobian(state) - self.first.jacobian(state)))[None]

    def compute_drift(self, state: RobotState) -> np.ndarray:
        direction, distance = self._offset(state)
        offset_rate = self.second.velocity(state) - self.first.velocity(state)
        sliding = offset_rate - direction * float(direction @ offset_rate)
        acceleration = self.second.drift(state) - self.first.drift(state)
        return np.array([float(direction @ acceleration) + float(sliding @ sliding) / distance])

    def compute_error(self, state: RobotState, reference: np.ndarray) -> np.ndarray:
        return reference - self.distance(state)
