"""`effort`: least joint torque in the freedom the levels above leave [N m]."""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from wbcspec.state import RobotState
from wbcspec.tasks.base import Task
from wbcspec.tasks.building import BuildContext, common
from wbcspec.tasks.registry import BehaviorType, FiniteDifferenceCase, TypeDoc, register
from wbcspec.tasks.spec import BehaviorBase
from wbcspec.tasks.targets import (
    AnyGains,
)

# The spec's tagged unions are built at run time (`wbcspec.tasks.fields._tagged_union`): a
# static checker sees values, so their use in annotations is not checked here.
# pyright: reportInvalidTypeForm=false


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


# --- the spec: what a behavior file may say --------------------------------------------------


class EffortBehavior(BehaviorBase):
    """Keep joint torques small (a regularization, usually at the lowest priority)."""

    type: Literal["effort"] = Field(description="Kind of behavior.")
    gains: AnyGains | None = Field(default=None, description="Ignored: effort has no feedback.")


def build_effort(behavior: EffortBehavior, context: BuildContext) -> Task | None:
    # Effort has no feedback: gains given in the file are ignored.
    return EffortTask(
        behavior.name,
        context.robot.nv,
        stiffness=0.0,
        damping=0.0,
        **common(behavior, gains=False),
    )


register(
    BehaviorType(
        name="effort",
        spec=EffortBehavior,
        task=EffortTask,
        build=build_effort,
        finite_difference_case=FiniteDifferenceCase(
            {"effort": lambda robot: EffortTask("effort", robot.nv, stiffness=0.0, damping=0.0)},
            checks=("inverse_dynamics",),
        ),
        doc=TypeDoc(
            coordinates="joint torque [N m]",
            potential="½ ‖Γ‖² in the remaining freedom",
            target="—",
        ),
        has_gains=False,
        has_error=False,
    )
)
