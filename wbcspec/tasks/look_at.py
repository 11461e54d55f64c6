"""`look_at`: a frame's axis pointed at a world point or at a point on another frame."""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np
from pydantic import Field

from wbcspec.state import RobotState
from wbcspec.tasks.base import FramePoint, Task, cross, skew, tangent_basis
from wbcspec.tasks.building import BuildContext, common, find_frame
from wbcspec.tasks.fields import (
    BodyOffset,
    Name,
    Positive,
    Problem,
    Vec3,
    _normalised,
    _tagged_union,
)
from wbcspec.tasks.registry import BehaviorType, FiniteDifferenceCase, TypeDoc, register
from wbcspec.tasks.spec import BehaviorBase, _max_speed

# The spec's tagged unions are built at run time (`wbcspec.tasks.fields._tagged_union`): a
# static checker sees values, so their use in annotations is not checked here.
# pyright: reportInvalidTypeForm=false


def _perpendicular_basis(axis: np.ndarray) -> np.ndarray:
    """Two orthonormal columns spanning the plane perpendicular to the unit ``axis`` (3 x 2)."""
    return tangent_basis(axis).T


class LookAtTask(Task):
    """A frame's axis pointed at a world point or at a point on another frame: 2 coordinates.

    Notation (world axes unless said): R the frame's rotation, ω its angular velocity, a the
    pointing axis and B = [b₁ b₂] two unit axes perpendicular to it (both in the frame's
    coordinates), o the frame's origin, p the target point, d = p − o, r = ‖d‖ [m],
    u = d / r the direction to the target and P = I − u uᵀ.

    The coordinates are the target's direction seen from the frame, off the pointing axis:
    ``x = Bᵀ Rᵀ u`` (the sines of the two angles between a and u, about [rad] when small), and
    the error is e = −x: the potential U = ½ K_p ‖x‖² = ½ K_p sin²θ is least with the axis on
    the target (θ the angle between them; a start more than 90° away turns the axis' back to it).

    * u̇ = P ḋ / r with ḋ = ṗ − ȯ; d/dt (Rᵀ u) = Rᵀ z with z = u̇ − ω × u, so
      ``J = Bᵀ Rᵀ (P (J_p − J_o) / r + [u]× J_ω)``.
    * At zero joint acceleration (a_p, a_o the points' drifts, α the frame's angular drift):
      ``J̇ v = Bᵀ Rᵀ (ż − ω × z)`` with ż = ü − α × u − ω × u̇,
      ü = (P d̈ − (u̇ uᵀ + u u̇ᵀ) ḋ) / r − u̇ ṙ / r, d̈ = a_p − a_o and ṙ = uᵀ ḋ.

    The direction is undefined with the target at the frame's origin (r = 0).

    Args:
        frame_id: the frame whose axis points.
        axis: the pointing axis in the frame's coordinates (normalized here).
        point: a fixed target point in world [m] (with ``target_frame`` None), or the target
            point in ``target_frame``'s coordinates.
        target_frame: a frame carrying the target point, or None for a fixed world point.
    """

    type_name = "look_at"
    # Its coordinates are sines of the angles off the target, ≈ rad near it: ≈ 3 rad/s.
    default_max_speed = 3.0
    unit = "rad"

    def __init__(
        self,
        name: str,
        frame_id: int,
        axis: np.ndarray,
        point: np.ndarray,
        target_frame: int | None = None,
        **kwargs,
    ) -> None:
        super().__init__(name, 2, **kwargs)
        self.origin = FramePoint(frame_id)
        self.axis = np.asarray(axis, float) / np.linalg.norm(axis)
        self.basis = _perpendicular_basis(self.axis)
        self.world_point: np.ndarray | None = (
            None if target_frame is not None else np.asarray(point, float)
        )
        self.goal = None if target_frame is None else FramePoint(target_frame, point)

    def _goal(self, state: RobotState) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
        """Target point p [m], its Jacobian (None when fixed), its velocity [m/s]."""
        if self.world_point is not None:
            return self.world_point, None, np.zeros(3)
        assert self.goal is not None, "a world point or a goal frame"
        return self.goal.position(state), self.goal.jacobian(state), self.goal.velocity(state)

    def _direction(self, state: RobotState):
        p, goal_jacobian, goal_velocity = self._goal(state)
        offset = p - self.origin.position(state)
        distance = float(np.linalg.norm(offset))
        direction = offset / distance
        return direction, distance, goal_jacobian, goal_velocity

    def _frame_axes(self, state: RobotState) -> np.ndarray:
        """R B: the two perpendicular axes in world (3 x 2)."""
        return state.frame_rotation(self.origin.frame_id) @ self.basis

    def coordinates(self, state: RobotState) -> np.ndarray:
        direction, *_ = self._direction(state)
        return self._frame_axes(state).T @ direction

    def compute_jacobian(self, state: RobotState) -> np.ndarray:
        direction, distance, goal_jacobian, _ = self._direction(state)
        frame_jacobian = state.frame_jacobian(self.origin.frame_id)
        offset_jacobian = -frame_jacobian[:3]
        if goal_jacobian is not None:
            offset_jacobian = offset_jacobian + goal_jacobian
        projector = np.eye(3) - np.outer(direction, direction)
        rate = projector @ offset_jacobian / distance + skew(direction) @ frame_jacobian[3:]
        return self._frame_axes(state).T @ rate

    def compute_drift(self, state: RobotState) -> np.ndarray:
        direction, distance, _, goal_velocity = self._direction(state)
        frame_id = self.origin.frame_id
        twist = state.frame_velocity(frame_id)
        omega = twist[3:]
        frame_drift = state.frame_drift(frame_id)
        goal_drift = np.zeros(3) if self.goal is None else self.goal.drift(state)
        offset_rate = goal_velocity - twist[:3]
        offset_acceleration = goal_drift - frame_drift[:3]
        distance_rate = float(direction @ offset_rate)
        direction_rate = (offset_rate - direction * distance_rate) / distance
        direction_acceleration = (
            offset_acceleration
            - direction * float(direction @ offset_acceleration)
            - direction_rate * distance_rate
            - direction * float(direction_rate @ offset_rate)
        ) / distance - direction_rate * distance_rate / distance
        z = direction_rate - cross(omega, direction)
        z_rate = (
            direction_acceleration
            - cross(frame_drift[3:], direction)
            - cross(omega, direction_rate)
        )
        return self._frame_axes(state).T @ (z_rate - cross(omega, z))

    def compute_error(self, state: RobotState, reference: np.ndarray | None) -> np.ndarray:
        return -self.coordinates(state)


# --- the spec: what a behavior file may say --------------------------------------------------


def _look_at_form(value: Any) -> str | None:
    if isinstance(value, list):
        return "point"
    return "frame" if isinstance(value, str) else None


LookAtGoal = _tagged_union(
    {"point": Vec3, "frame": Name},
    _look_at_form,
    expected="a point [x, y, z] in world [m] or the name of a robot site or body",
)


class LookAtBehavior(BehaviorBase):
    """Point an axis of a robot frame at a world point or at a point on another frame."""

    type: Literal["look_at"] = Field(description="Kind of behavior.")
    max_speed: Positive | None = _max_speed("1/s, about rad/s", 3.0)
    frame: Name = Field(description="Name of the robot site or body whose axis points.")
    axis: Vec3 = Field(
        default=[1.0, 0.0, 0.0],
        description="The pointing axis in the frame's coordinates (normalised on load).",
    )
    at: LookAtGoal = Field(
        description="What to point at: a point [x, y, z] in world [m], or the name of a robot "
        "site or body (its origin, or 'at_point' on it)."
    )
    at_point: BodyOffset = Field(
        default=[0.0, 0.0, 0.0],
        description="With 'at' a frame: the point looked at, as an offset in that frame [m].",
    )

    def _problems(self) -> list[Problem]:
        problems = super()._problems()
        normalised = _normalised(self.axis)
        if normalised is None:
            problems.append((("axis",), "the axis must not be zero"))
        else:
            self.axis = normalised
        if isinstance(self.at, list) and "at_point" in self.model_fields_set:
            problems.append(
                (("at_point",), "applies when 'at' names a frame, not when it is a point")
            )
        if isinstance(self.at, str) and self.at == self.frame:
            problems.append(
                (
                    ("at",),
                    f"'{self.frame}' cannot look at a point fixed on itself: the direction to "
                    "it never changes",
                )
            )
        return problems


def build_look_at(behavior: LookAtBehavior, context: BuildContext) -> Task | None:
    frame_id = find_frame(behavior, context)
    target_frame = None
    if isinstance(behavior.at, str):
        robot = context.robot
        if not context.known_name(("at",), "frame", behavior.at, robot.frame_names):
            return None
        target_frame = robot.frame_id(behavior.at)
        point = np.asarray(behavior.at_point, dtype=float)
    else:
        point = np.asarray(behavior.at, dtype=float)
    if frame_id is None:
        return None
    return LookAtTask(
        behavior.name,
        frame_id,
        np.asarray(behavior.axis, dtype=float),
        point,
        target_frame,
        **common(behavior),
    )


def looks_away(robot, data, behavior) -> list[tuple[tuple[str | int, ...], str]]:
    """`wbc check`'s warning for a target more than 90° off the axis at the start: the
    potential, ½ K_p sin²θ, is least facing away too, so the axis would turn its back to it."""
    names = robot.frame_names
    if behavior.frame not in names:
        return []
    if isinstance(behavior.at, str):
        if behavior.at not in names:
            return []
        target = robot.frame_point(data, behavior.at, behavior.at_point)[1]
    else:
        target = np.asarray(behavior.at, dtype=float)
    origin = robot.frame_point(data, behavior.frame, (0.0, 0.0, 0.0))[1]
    ahead = robot.frame_point(data, behavior.frame, behavior.axis)[1] - origin
    offset = target - origin
    distance = float(np.linalg.norm(offset))
    if distance == 0.0:
        return []
    angle = math.degrees(math.acos(float(np.clip(ahead @ offset / distance, -1.0, 1.0))))
    if angle <= 90.0:
        return []
    return [
        (
            ("at",),
            f"the target is {angle:.0f}° off the axis at the start: beyond 90° the behavior "
            "turns the axis' back to it (its error is least facing away too); start closer "
            "or turn the frame first",
        )
    ]


_GAINS: dict[str, Any] = {"stiffness": 100.0, "damping": 20.0}  # of the finite-difference cases

register(
    BehaviorType(
        name="look_at",
        start_check=looks_away,
        spec=LookAtBehavior,
        task=LookAtTask,
        build=build_look_at,
        finite_difference_case=FiniteDifferenceCase(
            {
                # A point in front of the head, at about a metre: never at the head's origin.
                "look_at_point": lambda robot: LookAtTask(
                    "look_at_point",
                    robot.frame_id("head"),
                    np.array([1.0, 0.2, 0.0]),
                    np.array([3.0, 0.5, 1.8]),
                    **_GAINS,
                ),
                "look_at_frame": lambda robot: LookAtTask(
                    "look_at_frame",
                    robot.frame_id("head"),
                    np.array([0.0, 0.0, 1.0]),
                    np.array([0.02, 0.0, -0.05]),
                    target_frame=robot.frame_id("right_hand"),
                    **_GAINS,
                ),
            }
        ),
        doc=TypeDoc(
            coordinates="a frame's `axis` pointed at a world point or another frame (`at`): the target's direction seen from the frame, off the axis, 2 coordinates [sin of the angles, ≈ rad]",
            potential="½ K_p sin²θ, θ the angle off the target",
            target="— (the point or frame of `at`)",
        ),
    )
)
