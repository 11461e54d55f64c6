"""`posture`: joint positions of all or a subset of the one-DOF joints [rad]."""

from __future__ import annotations

import math

import numpy as np

from wbcspec.state import RobotState
from wbcspec.tasks.base import Indices, Task


class PostureTask(Task):
    """Joint positions of all or a subset of the one-DOF joints [rad].

    Args:
        q_indices: the joints' indices in q.
        v_indices: the joints' indices in v.
    """

    type_name = "posture"
    unit = "rad"
    default_max_speed = 3.0

    def __init__(self, name: str, q_indices: Indices, v_indices: Indices, nv: int, **kwargs):
        super().__init__(name, len(q_indices), **kwargs)
        self.q_indices = np.asarray(q_indices, dtype=int)
        self.v_indices = np.asarray(v_indices, dtype=int)
        self._jacobian = np.zeros((len(v_indices), nv))
        self._jacobian[np.arange(len(v_indices)), self.v_indices] = 1.0
        self._drift = np.zeros(len(v_indices))

    def speed_groups(self) -> list[tuple[slice, float, float]]:
        """The fastest joint's speed is bounded [rad/s]: every joint keeps its share."""
        if self.max_speed is None or not math.isfinite(self.max_speed):
            return []
        return [(slice(None), self.max_speed, math.inf)]

    def start_value(self, state: RobotState) -> np.ndarray:
        return state.q[self.q_indices].copy()

    def compute_jacobian(self, state: RobotState) -> np.ndarray:
        return self._jacobian

    def compute_drift(self, state: RobotState) -> np.ndarray:
        return self._drift

    def compute_error(self, state: RobotState, reference: np.ndarray | None) -> np.ndarray:
        return reference - state.q[self.q_indices]
