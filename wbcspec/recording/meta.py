"""What a recording knows of a run before it starts: the behaviors, levels and joint groups."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco

from wbcspec.controller import PrioritizedController
from wbcspec.robot import Robot

SIDES = ("left", "right")
LIMB_WORDS = {
    "arm": ("shoulder", "elbow", "wrist", "hand"),
    "leg": ("hip", "knee", "ankle", "foot"),
}
"""Words of joint names that name a limb (the kinematic branch gives the grouping itself)."""


@dataclass(frozen=True)
class TaskMeta:
    """What a recording needs to know about one behavior.

    Attributes:
        name: behavior name (the key of ``ControlOutput.evaluations``).
        type_name: the task's ``type_name`` ("position", "com", "posture", ...).
        unit: unit of its error.
        dim: number of task coordinates.
        priority: its level's priority (-1 for the supports of a floating base).
        threshold: a barrier's zone [m or rad], None for other behaviors.
        obstacle_geoms: MuJoCo geoms an obstacle behavior keeps away from.
        trajectory: the behavior's target trajectory (waypoints are drawn from it).
    """

    name: str
    type_name: str
    unit: str
    dim: int
    priority: int
    threshold: float | None = None
    obstacle_geoms: tuple[int, ...] = ()
    trajectory: object | None = None


def controller_metadata(controller: PrioritizedController) -> tuple[list[TaskMeta], list[int]]:
    """Behaviors and level priorities of a controller, in the order it evaluates them.

    Supports (floating base) are level -1.
    """
    levels = [(-1, controller.supports)] if controller.supports else []
    levels += [(level.priority, level.tasks) for level in controller.levels]
    tasks = [
        TaskMeta(
            task.name,
            task.type_name,
            task.unit,
            task.dim,
            priority,
            threshold=getattr(task, "threshold", None),
            obstacle_geoms=tuple(dict.fromkeys(pair[1] for pair in getattr(task, "pairs", ()))),
            trajectory=task.target,
        )
        for priority, level_tasks in levels
        for task in level_tasks
    ]
    return tasks, [priority for priority, _ in levels]


def limb_groups(robot: Robot) -> list[tuple[str, list[str]]]:
    """The robot's joints grouped by limb: (label, joint names), in DOF order.

    A limb is a kinematic branch: the bodies below the nearest ancestor where the tree forks (the
    pelvis for legs and waist, the torso for arms and neck). Its label is "left arm", "right
    leg", ... when its joints' names say so, else its first joint's name.
    """
    m = robot.mj_model
    children: dict[int, int] = {}
    for body in range(1, m.nbody):
        parent = int(m.body_parentid[body])
        children[parent] = children.get(parent, 0) + 1
    groups: dict[int, list[str]] = {}
    for joint in robot.joints:
        body = int(m.jnt_bodyid[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, joint.name)])
        while int(m.body_parentid[body]) > 0 and children[int(m.body_parentid[body])] == 1:
            body = int(m.body_parentid[body])
        groups.setdefault(body, []).append(joint.name)
    labelled = []
    for names in groups.values():
        label = _limb_label(names)
        if any(label == other for other, _ in labelled):
            label = names[0]
        labelled.append((label, names))
    return labelled


def _limb_label(names: list[str]) -> str:
    words = {word for name in names for word in name.lower().split("_")}
    side = next((side for side in SIDES if side in words), None)
    for limb, limb_words in LIMB_WORDS.items():
        if words & set(limb_words):
            return f"{side} {limb}" if side else limb
    first = names[0].split("_")
    return "_".join(first[:-1]) if len(first) > 1 else names[0]
