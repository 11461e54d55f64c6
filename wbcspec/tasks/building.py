"""What a behavior type's builder gets, and the pieces builders share.

A builder (`wbcspec.tasks.registry.Builder`) turns a validated spec into a task against the
robot. It checks what needs the robot (frame, joint and body names), reporting each problem at
its node below the behavior through `BuildContext.error`; the compiler gathers them into the
file's diagnostics.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from wbcspec.errors import unknown_name_message
from wbcspec.robot import JointInfo, Robot
from wbcspec.tasks.fields import YamlPath
from wbcspec.trajectories import Schedule


@dataclass
class BuildContext:
    """One behavior being built.

    Attributes:
        robot: the robot, with the file's obstacles.
        report: records a problem at a location below the behavior, with its message.
    """

    robot: Robot
    report: Callable[[YamlPath, str], None]

    def error(self, loc: YamlPath, message: str) -> None:
        self.report(loc, message)

    def known_name(self, loc: YamlPath, kind: str, name: str, choices: Sequence[str]) -> bool:
        """Whether ``name`` is among the robot's ``kind`` names; if not, an error at ``loc``
        that lists the nearest ones."""
        if name in choices:
            return True
        self.error(loc, unknown_name_message(kind, name, choices))
        return False


def common(behavior, gains: bool = True) -> dict:
    """The task arguments every behavior has: weight and schedule, the bound on its command's
    speed when its type has one, and its gains (stiffness, damping) unless ``gains`` is False."""
    arguments = {
        "weight": behavior.weight,
        "schedule": Schedule(behavior.start, behavior.stop, behavior.blend),
    }
    # Tracking behaviors bound the speed their command asks for (None: the type's default).
    if "max_speed" in type(behavior).model_fields:
        arguments["max_speed"] = behavior.max_speed
    if gains:
        stiffness, damping = behavior.gains.stiffness_damping()
        arguments.update(stiffness=stiffness, damping=damping)
    return arguments


def find_frame(behavior, context: BuildContext) -> int | None:
    """The Pinocchio frame of the behavior's ``frame``, or None (reported) when unknown."""
    robot = context.robot
    if not context.known_name(("frame",), "frame", behavior.frame, robot.frame_names):
        return None
    return robot.frame_id(behavior.frame)


def find_joints(behavior, context: BuildContext) -> list[JointInfo] | None:
    """The joints of the behavior's ``joints`` ('all', or names), or None (reported) when one is
    unknown."""
    robot = context.robot
    if behavior.joints == "all":
        return list(robot.joints)
    found = []
    for position, name in enumerate(behavior.joints):
        if context.known_name(("joints", position), "joint", name, robot.joint_names):
            found.append(robot.joint(name))
    return found if len(found) == len(behavior.joints) else None
