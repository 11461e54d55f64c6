"""`com`: the whole robot's centre of mass, all or selected world axes [m]."""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from pydantic import Field

from wbcspec.state import RobotState
from wbcspec.tasks.base import Task, axis_indices
from wbcspec.tasks.building import BuildContext, common
from wbcspec.tasks.fields import (
    Axes,
    Positive,
)
from wbcspec.tasks.registry import BehaviorType, FiniteDifferenceCase, TypeDoc, register
from wbcspec.tasks.spec import BehaviorBase, _axes_layout, _max_speed
from wbcspec.tasks.targets import (
    VectorTarget,
    vector_trajectory,
)

# The spec's tagged unions are built at run time (`wbcspec.tasks.fields._tagged_union`): a
# static checker sees values, so their use in annotations is not checked here.
# pyright: reportInvalidTypeForm=false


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


# --- the spec: what a behavior file may say --------------------------------------------------


class ComBehavior(BehaviorBase):
    """Move the robot's center of mass to a target position in world."""

    type: Literal["com"] = Field(description="Kind of behavior.")
    max_speed: Positive | None = _max_speed("m/s", 0.3)
    axes: Axes = Field(default="xyz", description="World axes that are controlled.")
    target: VectorTarget = Field(
        default="hold", description="Target position [m] of the controlled axes."
    )

    def _target_layout(self) -> tuple[int, str, int, str]:
        return _axes_layout(self.axes)


def build_com(behavior: ComBehavior, context: BuildContext) -> Task | None:
    target = vector_trajectory(behavior.target, len(behavior.axes))
    return ComTask(behavior.name, behavior.axes, target=target, **common(behavior))


_GAINS: dict[str, Any] = {"stiffness": 100.0, "damping": 20.0}  # of the finite-difference cases

register(
    BehaviorType(
        name="com",
        targets_com=True,
        spec=ComBehavior,
        task=ComTask,
        build=build_com,
        finite_difference_case=FiniteDifferenceCase(
            {
                "com": lambda robot: ComTask("com", **_GAINS),
                "com_xz": lambda robot: ComTask("com_xz", axes="xz", **_GAINS),
            }
        ),
        doc=TypeDoc(
            coordinates="centre of mass, selected axes [m]",
            potential="½ K_p ‖x_ref − x‖²",
            target="as `position`",
        ),
        draws_target=True,
    )
)
