"""`distance`: the distance between points on two frames [m]."""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from pydantic import Field

from wbcspec.state import RobotState
from wbcspec.tasks.base import FramePoint, Task
from wbcspec.tasks.building import BuildContext, common, find_frame
from wbcspec.tasks.fields import (
    BodyOffset,
    Name,
    Positive,
    Problem,
)
from wbcspec.tasks.registry import BehaviorType, FiniteDifferenceCase, TypeDoc, register
from wbcspec.tasks.spec import BehaviorBase, _max_speed
from wbcspec.tasks.targets import (
    VectorTarget,
    VectorValueTarget,
    VectorWaypointsTarget,
    vector_trajectory,
)

# The spec's tagged unions are built at run time (`wbcspec.tasks.fields._tagged_union`): a
# static checker sees values, so their use in annotations is not checked here.
# pyright: reportInvalidTypeForm=false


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


# --- the spec: what a behavior file may say --------------------------------------------------


class DistanceBehavior(BehaviorBase):
    """Keep the distance between points on two robot frames at a target [m]."""

    type: Literal["distance"] = Field(description="Kind of behavior.")
    max_speed: Positive | None = _max_speed("m/s", 1.0)
    frame: Name = Field(description="Name of the first robot site or body.")
    point: BodyOffset = Field(
        default=[0.0, 0.0, 0.0], description="The point on the first frame, as an offset [m]."
    )
    to: Name = Field(description="Name of the second robot site or body.")
    to_point: BodyOffset = Field(
        default=[0.0, 0.0, 0.0], description="The point on the second frame, as an offset [m]."
    )
    target: VectorTarget = Field(
        default="hold",
        description="Target distance [m]: 'value' is [d]; offsets, sine amplitudes and "
        "waypoints are one number each.",
    )

    def _target_layout(self) -> tuple[int, str, int, str]:
        return 1, "a distance [m]", 1, "a distance [m]"

    def _problems(self) -> list[Problem]:
        problems = super()._problems()
        if self.frame == self.to and self.point == self.to_point:
            problems.append((("to",), "the two points are the same: their distance is always 0"))
        values = []
        if isinstance(self.target, VectorValueTarget):
            values = [(("target", "value", 0), self.target.value)]
        elif isinstance(self.target, VectorWaypointsTarget) and not self.target.relative:
            values = [
                (("target", "waypoints", index, "value", 0), waypoint.value)
                for index, waypoint in enumerate(self.target.waypoints)
            ]
        problems += [
            (loc, f"a distance must be positive (it has no direction at 0), got {value[0]:g}")
            for loc, value in values
            if len(value) == 1 and value[0] <= 0.0
        ]
        return problems


def build_distance(behavior: DistanceBehavior, context: BuildContext) -> Task | None:
    frame_id = find_frame(behavior, context)
    robot = context.robot
    if not context.known_name(("to",), "frame", behavior.to, robot.frame_names) or (
        frame_id is None
    ):
        return None
    return DistanceTask(
        behavior.name,
        frame_id,
        robot.frame_id(behavior.to),
        np.asarray(behavior.point, dtype=float),
        np.asarray(behavior.to_point, dtype=float),
        target=vector_trajectory(behavior.target, 1),
        **common(behavior),
    )


_GAINS: dict[str, Any] = {"stiffness": 100.0, "damping": 20.0}  # of the finite-difference cases

register(
    BehaviorType(
        name="distance",
        spec=DistanceBehavior,
        task=DistanceTask,
        build=build_distance,
        finite_difference_case=FiniteDifferenceCase(
            {
                "distance": lambda robot: DistanceTask(
                    "distance", robot.frame_id("left_hand"), robot.frame_id("right_hand"), **_GAINS
                ),
                "distance_offset": lambda robot: DistanceTask(
                    "distance_offset",
                    robot.frame_id("left_forearm_link"),
                    robot.frame_id("right_hand"),
                    np.array([0.02, 0.04, -0.1]),
                    np.array([0.0, 0.05, 0.0]),
                    **_GAINS,
                ),
            }
        ),
        doc=TypeDoc(
            coordinates="distance between a point on `frame` and one on `to` [m], 1 coordinate",
            potential="½ K_p (d_ref − d)²",
            target="hold, value, offset, sine, waypoints (1-vectors)",
        ),
    )
)
