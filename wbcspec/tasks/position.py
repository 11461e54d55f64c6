"""`position`: a point fixed on a frame, all or selected world axes [m]."""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from pydantic import Field

from wbcspec.state import RobotState
from wbcspec.tasks.base import Task, axis_indices, point_drift, point_jacobian
from wbcspec.tasks.building import BuildContext, common, find_frame
from wbcspec.tasks.fields import (
    Axes,
    BodyOffset,
    Name,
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
        self._lever_stamp: int | None = None
        self._lever_value = np.zeros(3)

    def _lever(self, state: RobotState) -> np.ndarray | None:
        """R p: the point's offset from the frame's origin in world axes [m] (cached per state:
        the Jacobian, the drift and the error all read it)."""
        if self.point is None:
            return None
        stamp = state.revision
        if stamp != self._lever_stamp:
            self._lever_stamp = stamp
            self._lever_value = state.frame_rotation(self.frame_id) @ self.point
        return self._lever_value

    def position(self, state: RobotState) -> np.ndarray:
        translation = state.frame_translation(self.frame_id)
        lever = self._lever(state)
        return translation if lever is None else translation + lever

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


# --- the spec: what a behavior file may say --------------------------------------------------


class PositionBehavior(BehaviorBase):
    """Move a point of a robot frame to a target position in world."""

    type: Literal["position"] = Field(description="Kind of behavior.")
    max_speed: Positive | None = _max_speed("m/s", 1.0)
    frame: Name = Field(description="Name of a robot site or body.")
    point: BodyOffset = Field(
        default=[0.0, 0.0, 0.0], description="The controlled point, as an offset in the frame [m]."
    )
    axes: Axes = Field(default="xyz", description="World axes that are controlled.")
    target: VectorTarget = Field(
        default="hold", description="Target position [m] of the controlled axes."
    )

    def _target_layout(self) -> tuple[int, str, int, str]:
        return _axes_layout(self.axes)


# --- the builder: the validated spec against the robot ----------------------------------------


def build_position(behavior: PositionBehavior, context: BuildContext) -> Task | None:
    frame = find_frame(behavior, context)
    if frame is None:
        return None
    return PointTask(
        behavior.name,
        frame,
        np.asarray(behavior.point, dtype=float),
        behavior.axes,
        target=vector_trajectory(behavior.target, len(behavior.axes)),
        **common(behavior),
    )


# --- the declaration: what the rest of the package knows of the type --------------------------

_GAINS: dict[str, Any] = {"stiffness": 100.0, "damping": 20.0}  # of the finite-difference cases

register(
    BehaviorType(
        name="position",
        reaches_point=True,
        spec=PositionBehavior,
        task=PointTask,
        build=build_position,
        finite_difference_case=FiniteDifferenceCase(
            {
                "point": lambda robot: PointTask("point", robot.frame_id("left_hand"), **_GAINS),
                "point_offset": lambda robot: PointTask(
                    "point_offset",
                    robot.frame_id("right_hand"),
                    np.array([0.03, -0.02, 0.05]),
                    **_GAINS,
                ),
                "point_offset_xz": lambda robot: PointTask(
                    "point_offset_xz",
                    robot.frame_id("left_forearm_link"),
                    np.array([0.02, 0.04, -0.1]),
                    axes="xz",
                    **_GAINS,
                ),
            }
        ),
        doc=TypeDoc(
            coordinates="point on a site/body, selected world axes [m]",
            potential="½ K_p ‖x_ref − x‖²",
            target="hold, value, offset, sine, waypoints",
        ),
        draws_target=True,
    )
)
