"""`orientation`: a frame's rotation, errors as rotation vectors in world axes [rad]."""

from __future__ import annotations

from typing import Any, ClassVar, Literal

import numpy as np
import pinocchio as pin
from pydantic import Field

from wbcspec.state import RobotState
from wbcspec.tasks.base import Task
from wbcspec.tasks.building import BuildContext, common, find_frame
from wbcspec.tasks.fields import (
    Name,
    Positive,
)
from wbcspec.tasks.registry import BehaviorType, FiniteDifferenceCase, TypeDoc, register
from wbcspec.tasks.spec import BehaviorBase, _max_speed
from wbcspec.tasks.targets import (
    VectorTarget,
    target_kind,
    vector_trajectory,
)
from wbcspec.trajectories import Constant, Hold, Trajectory

# The spec's tagged unions are built at run time (`wbcspec.tasks.fields._tagged_union`): a
# static checker sees values, so their use in annotations is not checked here.
# pyright: reportInvalidTypeForm=false


class OrientationTask(Task):
    """Orientation of a frame; errors are rotation vectors in world axes [rad].

    The target trajectory is a rotation vector r(τ) applied on the left of the start
    orientation, R_ref = exp(r) R_start, or a constant absolute orientation. The angular velocity
    reference is taken as ṙ, exact when r keeps its direction (rotation about one axis).

    Args:
        frame_id: Pinocchio frame.
        absolute: constant absolute target orientation (3 x 3), replacing the trajectory.
    """

    type_name = "orientation"
    unit = "rad"
    default_max_speed = 3.0

    def __init__(
        self, name: str, frame_id: int, absolute: np.ndarray | None = None, **kwargs
    ) -> None:
        super().__init__(name, 3, **kwargs)
        self.frame_id = frame_id
        self.absolute = absolute
        self.start_rotation: np.ndarray | None = None

    def start_value(self, state: RobotState) -> np.ndarray:
        self.start_rotation = state.frame_placement(self.frame_id).rotation.copy()
        return np.zeros(3)

    def reference_rotation(self, reference: np.ndarray) -> np.ndarray:
        if self.absolute is not None:
            return self.absolute
        assert self.start_rotation is not None, "start_value binds the start rotation"
        if not reference.any():
            # A held orientation (the common case) needs no exponential.
            return self.start_rotation
        return pin.exp3(reference) @ self.start_rotation

    def compute_jacobian(self, state: RobotState) -> np.ndarray:
        return state.frame_jacobian(self.frame_id)[3:]

    def compute_drift(self, state: RobotState) -> np.ndarray:
        return state.frame_drift(self.frame_id)[3:]

    def compute_error(self, state: RobotState, reference: np.ndarray) -> np.ndarray:
        rotation = state.frame_rotation(self.frame_id)
        return pin.log3(self.reference_rotation(reference) @ rotation.T)


# --- the spec: what a behavior file may say --------------------------------------------------


class OrientationBehavior(BehaviorBase):
    """Turn a robot frame to a target orientation in world."""

    type: Literal["orientation"] = Field(description="Kind of behavior.")
    max_speed: Positive | None = _max_speed("rad/s", 3.0)
    frame: Name = Field(description="Name of a robot site or body.")
    target: VectorTarget = Field(
        default="hold",
        description="Target orientation: 'value' is a quaternion [w, x, y, z]; offsets, sine "
        "amplitudes and waypoints are rotation vectors [rad] in world axes.",
    )

    QUATERNION_AT: ClassVar[int | None] = 0

    def _target_layout(self) -> tuple[int, str, int, str]:
        return 4, "a quaternion [w, x, y, z]", 3, "a rotation vector [rad]"


def rotation_target(behavior, dim: int) -> tuple[Trajectory, np.ndarray | None]:
    """The trajectory of an orientation (dim 3) or pose (dim 6) behavior, and the absolute
    orientation of a `value` target, whose last four numbers are a w, x, y, z quaternion (the
    schema has checked and normalised it); a pose's position part is the trajectory's."""
    target = behavior.target
    if target_kind(target) != "value":
        return vector_trajectory(target, dim), None
    *position, w, x, y, z = (float(number) for number in target.value)
    absolute = pin.Quaternion(w, x, y, z).matrix()
    if not position:
        return Hold(), absolute
    return Constant(np.concatenate((position, np.zeros(3)))), absolute


def build_orientation(behavior: OrientationBehavior, context: BuildContext) -> Task | None:
    frame = find_frame(behavior, context)
    if frame is None:
        return None
    target, absolute = rotation_target(behavior, 3)
    return OrientationTask(
        behavior.name, frame, absolute=absolute, target=target, **common(behavior)
    )


_GAINS: dict[str, Any] = {"stiffness": 100.0, "damping": 20.0}  # of the finite-difference cases

register(
    BehaviorType(
        name="orientation",
        spec=OrientationBehavior,
        task=OrientationTask,
        build=build_orientation,
        # Its Jacobian is checked against rotation differences (tests/test_tasks.py).
        finite_difference_case=FiniteDifferenceCase(
            {
                "orientation": lambda robot: OrientationTask(
                    "orientation", robot.frame_id("head"), **_GAINS
                )
            },
            checks=("drift",),
        ),
        doc=TypeDoc(
            coordinates="frame rotation, rotation vector [rad]",
            potential="½ K_p ‖log(R_ref Rᵀ)‖²",
            target="hold, value (quaternion), offset, sine, waypoints",
        ),
    )
)
