"""`joint_limits`: a one-sided barrier within a margin of each joint limit [rad]."""

from __future__ import annotations

from typing import Annotated, Any, Literal

import numpy as np
from numpy.typing import ArrayLike
from pydantic import Field, FiniteFloat

from wbcspec.robot import Robot
from wbcspec.state import RobotState
from wbcspec.tasks.base import ACTIVATION_ZONE, Indices, Task
from wbcspec.tasks.building import BuildContext, common, find_joints
from wbcspec.tasks.fields import (
    JointSelection,
    Problem,
    _duplicates,
)
from wbcspec.tasks.posture import PostureTask
from wbcspec.tasks.registry import BehaviorType, FiniteDifferenceCase, TypeDoc, register
from wbcspec.tasks.spec import BehaviorBase
from wbcspec.tasks.targets import (
    _BARRIER_GAINS,
    AnyGains,
)
from wbcspec.trajectories import smoothstep_array

# The spec's tagged unions are built at run time (`wbcspec.tasks.fields._tagged_union`): a
# static checker sees values, so their use in annotations is not checked here.
# pyright: reportInvalidTypeForm=false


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
        # The margins' inner edges [rad or m]: a joint inside one is penetrating.
        self._lower_edge = self.lower + self.margin
        self._upper_edge = self.upper - self.margin
        self._stamp: int | None = None
        self._penetration = (np.zeros(len(q_indices)), np.zeros(len(q_indices)))

    def compute_jacobian(self, state: RobotState) -> np.ndarray:
        return self._posture.compute_jacobian(state)

    def compute_drift(self, state: RobotState) -> np.ndarray:
        return self._posture.compute_drift(state)

    def compute_velocity(self, state: RobotState, jacobian: np.ndarray) -> np.ndarray:
        return self._posture.compute_velocity(state, jacobian)

    def _penetrations(self, state: RobotState) -> tuple[np.ndarray, np.ndarray]:
        """Penetrations into the lower and the upper margins (cached per state: the error and
        the activation both read them)."""
        stamp = state.revision
        if stamp != self._stamp:
            q = state.q[self.q_indices]
            into_lower = np.maximum(0.0, self._lower_edge - q)
            into_upper = np.maximum(0.0, q - self._upper_edge)
            self._stamp, self._penetration = stamp, (into_lower, into_upper)
        return self._penetration

    def compute_error(self, state: RobotState, reference: np.ndarray | None) -> np.ndarray:
        into_lower, into_upper = self._penetrations(state)
        return into_lower - into_upper

    def compute_row_activation(self, state: RobotState) -> np.ndarray:
        into_lower, into_upper = self._penetrations(state)
        depth = np.maximum(into_lower, into_upper)
        if not depth.any():
            # No joint inside its margin (the common case): smoothstep(0) = 0 on every row.
            return np.zeros(len(depth))
        return smoothstep_array(depth / (ACTIVATION_ZONE * self.margin))


# --- the spec: what a behavior file may say --------------------------------------------------


class JointLimitsBehavior(BehaviorBase):
    """Keep joints away from their limits."""

    type: Literal["joint_limits"] = Field(description="Kind of behavior.")
    joints: JointSelection = Field(
        default="all", description="Guarded joints: 'all' or a list of MuJoCo joint names."
    )
    margin: Annotated[FiniteFloat, Field(gt=0, le=10)] = Field(
        default=0.15, description="Distance from a limit at which the behavior acts [rad]."
    )
    gains: AnyGains = Field(
        default=_BARRIER_GAINS,
        description="Barrier gains: {stiffness, damping} or {frequency, damping_ratio} "
        "(default 10 Hz, critically damped).",
    )

    def _problems(self) -> list[Problem]:
        problems = super()._problems()
        if self.joints != "all":
            problems += _duplicates(self.joints, ("joints",), "joint")
        return problems


def build_joint_limits(behavior: JointLimitsBehavior, context: BuildContext) -> Task | None:
    joints = find_joints(behavior, context)
    if joints is None:
        return None
    return JointLimitTask(
        behavior.name,
        [joint.q_index for joint in joints],
        [joint.v_index for joint in joints],
        [joint.lower for joint in joints],
        [joint.upper for joint in joints],
        behavior.margin,
        context.robot.nv,
        **common(behavior),
    )


_GAINS: dict[str, Any] = {"stiffness": 100.0, "damping": 20.0}  # of the finite-difference cases


def _finite_difference_task(robot: Robot) -> JointLimitTask:
    """Three joints, with a margin just under half the narrowest range: most random states put
    a joint inside one of its two zones, none inside both."""
    joints = [robot.joint(name) for name in ("left_elbow", "right_knee", "waist_yaw")]
    lower = np.array([joint.lower for joint in joints])
    upper = np.array([joint.upper for joint in joints])
    return JointLimitTask(
        "limits",
        [joint.q_index for joint in joints],
        [joint.v_index for joint in joints],
        lower,
        upper,
        0.45 * float(np.min(upper - lower)),
        robot.nv,
        **_GAINS,
    )


register(
    BehaviorType(
        name="joint_limits",
        spec=JointLimitsBehavior,
        task=JointLimitTask,
        build=build_joint_limits,
        finite_difference_case=FiniteDifferenceCase(
            {"limits": _finite_difference_task}, checks=("error_jacobian",)
        ),
        doc=TypeDoc(
            coordinates="joints within `margin` of a limit [rad]",
            potential="½ K_p Σ (margin − d)², only inside the margin",
            target="—",
        ),
        is_barrier=True,
    )
)
