"""`effort`: least joint torque in the freedom the levels above leave [N m]."""

from __future__ import annotations

import numpy as np

from wbcspec.state import RobotState
from wbcspec.tasks.base import Task


class EffortTask(Task):
    """Least joint effort in whatever freedom the levels above leave: U = ½ ‖Γ‖² [N m].

    Written as a task with J = A and command F* − J̇v = −(b + g): the controller's residual for
    it is then the torque of the levels above, e = −Γ_above, and the level adds the torque in its
    free space that cancels as much of it as possible.
    """

    type_name = "effort"
    unit = "N m"

    def __init__(self, name: str, nv: int, **kwargs) -> None:
        super().__init__(name, nv, **kwargs)
        self._drift = np.zeros(nv)

    def compute_jacobian(self, state: RobotState) -> np.ndarray:
        return state.mass_matrix

    def compute_drift(self, state: RobotState) -> np.ndarray:
        return self._drift

    def compute_error(self, state: RobotState, reference: np.ndarray | None) -> np.ndarray:
        return -state.bias

    def compute_potential(self, error: np.ndarray) -> float:
        return 0.5 * float(error @ error)

    def command(self, state, jacobian, drift, error, velocity, xd_ref, xdd_ref) -> np.ndarray:
        return -state.bias
