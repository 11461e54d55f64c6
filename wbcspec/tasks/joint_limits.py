"""`joint_limits`: a one-sided barrier within a margin of each joint limit [rad]."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from wbcspec.state import RobotState
from wbcspec.tasks.base import ACTIVATION_ZONE, Indices, Task
from wbcspec.tasks.posture import PostureTask
from wbcspec.trajectories import smoothstep_array


class JointLimitTask(Task):
    """One-sided quadratic barrier at each joint limit, acting only within ``margin`` of it.

    With d the distance to the nearer limit, each joint's coordinate is the penetration
    p = margin − d into the margin (positive inside), signed so that e points away from the limit;
    U = ½ K_p Σ p² over the joints inside their margin. A row's activation rises smoothly from 0
    at the edge of the margin to 1 at `ACTIVATION_ZONE` of the margin inside, so the barrier enters the
    hierarchy without a torque jump.

    Args:
        q_indices, v_indices: the joints' indices in q and v.
        lower, upper: the joints' limits.
        margin: width of the zone in which the barrier acts [rad or m].
    """

    type_name = "joint_limits"
    unit = "rad"

    def __init__(
        self,
        name: str,
        q_indices: Indices,
        v_indices: Indices,
        lower: ArrayLike,
        upper: ArrayLike,
        margin: float,
        nv: int,
        **kwargs,
    ) -> None:
        super().__init__(name, len(q_indices), **kwargs)
        self.q_indices = np.asarray(q_indices, dtype=int)
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        self.margin = margin
        self._posture = PostureTask(name, q_indices, v_indices, nv, stiffness=0.0, damping=0.0)

    def compute_jacobian(self, state: RobotState) -> np.ndarray:
        return self._posture.compute_jacobian(state)

    def compute_drift(self, state: RobotState) -> np.ndarray:
        return self._posture.compute_drift(state)

    def _penetrations(self, state: RobotState) -> tuple[np.ndarray, np.ndarray]:
        q = state.q[self.q_indices]
        into_lower = np.maximum(0.0, self.lower + self.margin - q)
        into_upper = np.maximum(0.0, q - (self.upper - self.margin))
        return into_lower, into_upper

    def compute_error(self, state: RobotState, reference: np.ndarray | None) -> np.ndarray:
        into_lower, into_upper = self._penetrations(state)
        return into_lower - into_upper

    def compute_row_activation(self, state: RobotState) -> np.ndarray:
        into_lower, into_upper = self._penetrations(state)
        return smoothstep_array(
            np.maximum(into_lower, into_upper) / (ACTIVATION_ZONE * self.margin)
        )
