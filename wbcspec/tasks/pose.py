"""`pose`: a point on a frame and the frame's orientation, [position; rotation vector]."""

from __future__ import annotations

import math
from typing import Any, ClassVar, Literal

import numpy as np
import pinocchio as pin
from pydantic import Field

from wbcspec.state import RobotState
from wbcspec.tasks.base import Task
from wbcspec.tasks.building import BuildContext, common, find_frame
from wbcspec.tasks.fields import (
    BodyOffset,
    Name,
    Positive,
)
from wbcspec.tasks.orientation import OrientationTask, rotation_target
from wbcspec.tasks.position import PointTask
from wbcspec.tasks.registry import BehaviorType, FiniteDifferenceCase, TypeDoc, register
from wbcspec.tasks.spec import BehaviorBase, _max_speed
from wbcspec.tasks.targets import (
    VectorTarget,
)

# The spec's tagged unions are built at run time (`wbcspec.tasks.fields._tagged_union`): a
# static checker sees values, so their use in annotations is not checked here.
# pyright: reportInvalidTypeForm=false


class PoseTask(Task):
    """Position of a point on a frame and the frame's orientation: [position; rotation vector].

    Args:
        frame_id: Pinocchio frame.
        point: the point in the frame's coordinates [m].
        absolute: optional constant absolute orientation (3 x 3); the position part of such a
            target is the trajectory's.
    """

    type_name = "pose"
    unit = "m+rad"
    default_max_speed = PointTask.default_max_speed

    def __init__(
        self,
        name: str,
        frame_id: int,
        point: np.ndarray | None = None,
        absolute: np.ndarray | None = None,
        max_angular_speed: float | None = None,
        **kwargs,
    ) -> None:
        super().__init__(name, 6, **kwargs)
        self.max_angular_speed = (
            OrientationTask.default_max_speed if max_angular_speed is None else max_angular_speed
        )
        gains = {"stiffness": self.stiffness, "damping": self.damping}
        self.translation = PointTask(name, frame_id, point, "xyz", **gains)
        self.rotation = OrientationTask(name, frame_id, absolute, **gains)

    def speed_groups(self) -> list[tuple[slice, float, float]]:
        """The position [m/s] and the rotation [rad/s] are bounded apart."""
        groups = []
        for rows, limit in ((slice(0, 3), self.max_speed), (slice(3, 6), self.max_angular_speed)):
            if limit is not None and math.isfinite(limit):
                groups.append((rows, limit, 2.0))
        return groups

    def start_value(self, state: RobotState) -> np.ndarray:
        return np.concatenate(
            (self.translation.start_value(state), self.rotation.start_value(state))
        )

    def compute_jacobian(self, state: RobotState) -> np.ndarray:
        if self.translation.point is None:
            # The frame's own [linear; angular] Jacobian, in one call (supports use this).
            return state.frame_jacobian(self.translation.frame_id)
        return np.vstack(
            (self.translation.compute_jacobian(state), self.rotation.compute_jacobian(state))
        )

    def compute_drift(self, state: RobotState) -> np.ndarray:
        if self.translation.point is None:
            return state.frame_drift(self.translation.frame_id)
        return np.concatenate(
            (self.translation.compute_drift(state), self.rotation.compute_drift(state))
        )

    def compute_error(self, state: RobotState, reference: np.ndarray) -> np.ndarray:
        if self.translation.point is None:
            # The frame's placement for both parts at once (supports take this path).
            frame_id = self.translation.frame_id
            error = np.empty(6)
            error[:3] = reference[:3] - state.frame_translation(frame_id)
            target = self.rotation.reference_rotation(reference[3:])
            error[3:] = pin.log3(target @ state.frame_rotation(frame_id).T)
            return error
        return np.concatenate(
            (
                self.translation.compute_error(state, reference[:3]),
                self.rotation.compute_error(state, reference[3:]),
            )
        )


# --- the spec: what a behavior file may say --------------------------------------------------


class PoseBehavior(BehaviorBase):
    """Move a point of a robot frame to a target position and orientation in world."""

    type: Literal["pose"] = Field(description="Kind of behavior.")
    max_speed: Positive | None = _max_speed("m/s", 1.0, "the position")
    max_angular_speed: Positive | None = Field(
        default=None,
        le=1e3,
        description="Largest rotation speed the behavior's command asks for [rad/s] (default 3.0).",
    )
    frame: Name = Field(description="Name of a robot site or body.")
    point: BodyOffset = Field(
        default=[0.0, 0.0, 0.0], description="The controlled point, as an offset in the frame [m]."
    )
    target: VectorTarget = Field(
        default="hold",
        description="Target pose: 'value' is [x, y, z, w, qx, qy, qz]; offsets, sine amplitudes "
        "and waypoints are 6-vectors: position [m] then rotation vector [rad].",
    )

    QUATERNION_AT: ClassVar[int | None] = 3

    def _target_layout(self) -> tuple[int, str, int, str]:
        return 7, "[x, y, z, w, qx, qy, qz]", 6, "position then rotation vector"


def build_pose(behavior: PoseBehavior, context: BuildContext) -> Task | None:
    frame = find_frame(behavior, context)
    if frame is None:
        return None
    target, absolute = rotation_target(behavior, 6)
    return PoseTask(
        behavior.name,
        frame,
        np.asarray(behavior.point, dtype=float),
        absolute=absolute,
        max_angular_speed=behavior.max_angular_speed,
        target=target,
        **common(behavior),
    )


_GAINS: dict[str, Any] = {"stiffness": 100.0, "damping": 20.0}  # of the finite-difference cases

register(
    BehaviorType(
        name="pose",
        reaches_point=True,
        spec=PoseBehavior,
        task=PoseTask,
        build=build_pose,
        # Its Jacobian is checked against position and rotation differences (tests/test_tasks.py).
        finite_difference_case=FiniteDifferenceCase(
            {
                "pose": lambda robot: PoseTask(
                    "pose",
                    robot.frame_id("right_hand"),
                    point=np.array([0.0, 0.05, -0.02]),
                    **_GAINS,
                )
            },
            checks=("drift",),
        ),
        doc=TypeDoc(
            coordinates="position and orientation [m, rad]",
            potential="sum of the two",
            target="as above, 6-vectors",
        ),
        draws_target=True,
    )
)
