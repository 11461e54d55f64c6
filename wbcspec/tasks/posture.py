"""`posture`: joint positions of all or a subset of the one-DOF joints [rad]."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, Literal

import numpy as np
from pydantic import Field

from wbcspec.errors import unknown_name_message
from wbcspec.robot import Robot
from wbcspec.state import RobotState
from wbcspec.tasks.base import Indices, Task
from wbcspec.tasks.building import BuildContext, common, find_joints
from wbcspec.tasks.fields import (
    JointSelection,
    Positive,
    Problem,
    YamlPath,
    _duplicates,
)
from wbcspec.tasks.registry import BehaviorType, FiniteDifferenceCase, TypeDoc, register
from wbcspec.tasks.spec import BehaviorBase, _max_speed
from wbcspec.tasks.targets import (
    JointOffsetTarget,
    JointSineTarget,
    JointValueTarget,
    JointWaypointsTarget,
    PostureTarget,
    _size_problem,
    target_kind,
)
from wbcspec.trajectories import Constant, Hold, MinimumJerk, Sine, Trajectory

# The spec's tagged unions are built at run time (`wbcspec.tasks.fields._tagged_union`): a
# static checker sees values, so their use in annotations is not checked here.
# pyright: reportInvalidTypeForm=false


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

    def compute_velocity(self, state: RobotState, jacobian: np.ndarray) -> np.ndarray:
        # J selects the joints: J v is their velocities, without the product.
        return state.v[self.v_indices]

    def compute_error(self, state: RobotState, reference: np.ndarray | None) -> np.ndarray:
        return reference - state.q[self.q_indices]


# --- the spec: what a behavior file may say --------------------------------------------------


def _joint_values_of(target: Any) -> list[tuple[YamlPath, Any]]:
    """The joint values carried by a posture target, with their location."""
    if isinstance(target, JointValueTarget):
        return [(("target", "value"), target.value)]
    if isinstance(target, JointOffsetTarget):
        return [(("target", "offset"), target.offset)]
    if isinstance(target, JointSineTarget):
        found: list[tuple[YamlPath, Any]] = [
            (("target", "sine", "amplitude"), target.sine.amplitude)
        ]
        if target.offset is not None:
            found.append((("target", "offset"), target.offset))
        return found
    if isinstance(target, JointWaypointsTarget):
        return [
            (("target", "waypoints", index, "value"), waypoint.value)
            for index, waypoint in enumerate(target.waypoints)
        ]
    return []


def posture_value_problems(target: Any, joint_names: Sequence[str]) -> list[Problem]:
    """Sizes and joint names of a posture target's values, for the joints it controls.

    The schema checks a behavior that lists its joints; the compiler checks ``joints: all``
    against the robot's joints, with the same messages at the same places.
    """
    problems: list[Problem] = []
    for loc, values in _joint_values_of(target):
        if isinstance(values, list):
            problems += _size_problem(loc, values, len(joint_names), "one per joint")
            continue
        problems += [
            ((*loc, joint), unknown_name_message("joint", joint, joint_names))
            for joint in values
            if joint not in joint_names
        ]
    return problems


class PostureBehavior(BehaviorBase):
    """Move joints to a target configuration."""

    type: Literal["posture"] = Field(description="Kind of behavior.")
    max_speed: Positive | None = _max_speed("rad/s", 3.0, "the fastest joint")
    joints: JointSelection = Field(
        default="all", description="Controlled joints: 'all' or a list of MuJoCo joint names."
    )
    target: PostureTarget = Field(
        default="hold",
        description="Target configuration [rad]; values are lists (one per joint) or joint "
        "name -> value mappings.",
    )

    def _problems(self) -> list[Problem]:
        problems = super()._problems()
        if self.joints == "all":
            return problems  # the joint count is known only with the robot
        problems += _duplicates(self.joints, ("joints",), "joint")
        return problems + posture_value_problems(self.target, self.joints)


def _joint_vector(values, joints: list, fill: float | None) -> np.ndarray:
    """A posture vector from a list (in the joints' order) or a joint-name mapping, whose sizes
    and names `posture_value_problems` has checked; joints a mapping leaves out get ``fill``
    (None: NaN, held at their start value)."""
    if not isinstance(values, dict):
        return np.asarray(values, dtype=float)
    names = [joint.name for joint in joints]
    vector = np.full(len(joints), np.nan if fill is None else fill)
    for name, value in values.items():
        vector[names.index(name)] = value
    return vector


def _per_joint(values, amplitude, joints: list) -> np.ndarray:
    """A sine's frequency or phase for every joint: one number for all, or one per amplitude
    value, in the amplitude's order (its joint names when it is a mapping)."""
    if not isinstance(values, list):
        return np.full(len(joints), float(values))
    if isinstance(amplitude, dict):
        return _joint_vector(dict(zip(amplitude, values, strict=True)), joints, 0.0)
    return np.asarray(values, dtype=float)


def build_posture(behavior: PostureBehavior, context: BuildContext) -> Task | None:
    joints = find_joints(behavior, context)
    if joints is None:
        return None
    robot = context.robot
    target = behavior.target
    if behavior.joints == "all":
        # The schema checks the values of listed joints; here, all of the robot's.
        problems = posture_value_problems(target, robot.joint_names)
        for loc, message in problems:
            context.error(loc, message)
        if problems:
            return None
    kind = target_kind(target)
    trajectory: Trajectory
    if kind == "keyframe":
        loc = ("target", "keyframe")
        if not context.known_name(loc, "keyframe", target.keyframe, robot.keyframe_names):
            return None
        q, _ = robot.keyframe(target.keyframe)
        trajectory = Constant(q[[joint.q_index for joint in joints]])
    elif kind == "value":
        value = _joint_vector(target.value, joints, None)
        trajectory = Constant(value)
        _check_limits(value, joints, context, ("target", "value"), target.value)
    elif kind == "offset":
        trajectory = Constant(_joint_vector(target.offset, joints, 0.0), relative=True)
    elif kind == "sine":
        sine = target.sine
        offset = (
            np.zeros(len(joints))
            if target.offset is None
            else _joint_vector(target.offset, joints, 0.0)
        )
        trajectory = Sine(
            _joint_vector(sine.amplitude, joints, 0.0),
            _per_joint(sine.frequency, sine.amplitude, joints),
            _per_joint(sine.phase, sine.amplitude, joints),
            offset,
        )
    elif kind == "waypoints":
        # Joints a mapping leaves out stay where the previous waypoint put them (NaN).
        values = [_joint_vector(point.value, joints, None) for point in target.waypoints]
        if not target.relative:
            for number, (value, point) in enumerate(zip(values, target.waypoints, strict=True)):
                loc = ("target", "waypoints", number, "value")
                _check_limits(value, joints, context, loc, point.value)
        trajectory = MinimumJerk(
            [point.time for point in target.waypoints], values, target.relative
        )
    else:
        trajectory = Hold()
    return PostureTask(
        behavior.name,
        [joint.q_index for joint in joints],
        [joint.v_index for joint in joints],
        robot.nv,
        target=trajectory,
        **common(behavior),
    )


def _check_limits(
    values: np.ndarray, joints: list, context: BuildContext, loc: tuple, written
) -> None:
    """An error, at the offending number, for every absolute posture target outside its limits.

    Args:
        values: the target, one value per joint (NaN: not given).
        loc: location of the target's value node, below the behavior.
        written: the value as written (a list or a name mapping), to point at the offending
            entry.
    """
    for position, (value, joint) in enumerate(zip(values, joints, strict=True)):
        if np.isnan(value) or joint.lower <= value <= joint.upper:
            continue
        entry = joint.name if isinstance(written, dict) else position
        context.error(
            (*loc, entry),
            f"target {value:.3f} of joint '{joint.name}' is outside its limits "
            f"[{joint.lower:.3f}, {joint.upper:.3f}]",
        )


def _indices(robot: Robot, names: list[str]) -> tuple[list[int], list[int]]:
    joints = [robot.joint(name) for name in names]
    return [joint.q_index for joint in joints], [joint.v_index for joint in joints]


_GAINS: dict[str, Any] = {"stiffness": 100.0, "damping": 20.0}  # of the finite-difference cases

register(
    BehaviorType(
        name="posture",
        spec=PostureBehavior,
        task=PostureTask,
        build=build_posture,
        finite_difference_case=FiniteDifferenceCase(
            {
                "posture": lambda robot: PostureTask(
                    "posture",
                    *_indices(robot, ["waist_pitch", "left_elbow", "right_knee", "neck_yaw"]),
                    robot.nv,
                    **_GAINS,
                )
            },
            checks=("error_jacobian",),
        ),
        doc=TypeDoc(
            coordinates="joint angles, all or a subset [rad]",
            potential="½ K_p ‖q_ref − q‖²",
            target="hold, keyframe, value, offset, sine, waypoints",
        ),
    )
)
