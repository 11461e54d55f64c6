"""The supports of a floating base in a behavior file: their tasks and soles, the check that
each stands on the floor at the start, and the controller settings they imply."""

from __future__ import annotations

import dataclasses
from typing import Any

import mujoco
import numpy as np

from wbcspec.behavior_file.checks import INSIDE_STATIC
from wbcspec.behavior_file.messages import located as _error
from wbcspec.behavior_file.schema import BehaviorFile
from wbcspec.behavior_file.yaml_source import YamlDocument
from wbcspec.controller import ControllerSettings
from wbcspec.errors import Diagnostic, format_name_list, nearest_names, quoted
from wbcspec.robot import Robot
from wbcspec.scenario import DEFAULT_CONTACTS, frame_body
from wbcspec.state import RobotState
from wbcspec.supports import SoleError, SupportKind, find_sole, sole_corners, support_frame_id
from wbcspec.tasks import PointTask, PoseTask, Task
from wbcspec.trajectories import Hold

# The supports' own level: stiff enough to hold a sole where it stands.
SUPPORT_STIFFNESS = 100.0
SUPPORT_DAMPING = 20.0


def contact_names(spec: BehaviorFile) -> list[str]:
    return [name for name, _, _ in contact_entries(spec)]


def contact_entries(spec: BehaviorFile) -> list[tuple[str, SupportKind, float | None]]:
    """Per support (frame name, "flat" or "point", friction or None for the model's)."""
    entries = spec.contacts if spec.contacts is not None else DEFAULT_CONTACTS
    return [
        (entry, "flat", None)
        if isinstance(entry, str)
        else (entry.frame, entry.type, entry.friction)
        for entry in entries
    ]


def build_supports(
    spec: BehaviorFile, robot: Robot, document: YamlDocument, errors: list[Diagnostic]
) -> list[Task]:
    if not robot.floating:
        if spec.contacts:
            errors.append(
                _error(
                    document,
                    ("contacts",),
                    "contacts apply to a floating base only (base: floating)",
                )
            )
        return []
    names = contact_names(spec)
    if not names:
        errors.append(
            _error(
                document,
                ("contacts",),
                "a floating base needs at least one support: list the frames in flat contact "
                f"with the floor ({_frame_kinds(robot)})",
            )
        )
    missing_defaults = [name for name in names if name not in robot.frame_names]
    if spec.contacts is None and missing_defaults:
        # No `contacts` key: the defaults are the file's only in spirit, say so where it is.
        errors.append(
            _error(
                document,
                ("base",),
                f"a floating base stands on the default contacts {', '.join(DEFAULT_CONTACTS)}, "
                f"but {robot.name} has no frame {quoted(missing_defaults[0])}: list the frames "
                f"its feet stand on under 'contacts' ({_frame_kinds(robot)})",
            )
        )
        return []
    supports = []
    for position, (name, kind, friction) in enumerate(contact_entries(spec)):
        # A default support is placed at the file's base; a listed one at its entry.
        where = ("contacts", position) if spec.contacts is not None else ("base",)
        if name not in robot.frame_names:
            hint = nearest_names(name, robot.frame_names)
            words = f"did you mean {' or '.join(map(quoted, hint))}?" if hint else ""
            errors.append(
                _error(
                    document,
                    where,
                    f"unknown frame {quoted(name)} ({words or _frame_kinds(robot)})",
                )
            )
            continue
        try:
            sole = find_sole(robot.mj_model, name, kind, friction)
        except SoleError as error:
            errors.append(_error(document, where, str(error)))
            continue
        frame_id = robot.frame_id(name)
        gains: dict[str, Any] = {
            "target": Hold(),
            "stiffness": SUPPORT_STIFFNESS,
            "damping": SUPPORT_DAMPING,
        }
        task: Task
        if kind == "point":
            task = PointTask(f"support/{name}", frame_id, **gains)
        else:
            task = PoseTask(f"support/{name}", frame_id, **gains)
        # The controller reads the support's contact from its task (`PrioritizedController`).
        task.sole = sole
        supports.append(task)
    return supports


def _frame_kinds(robot: Robot) -> str:
    """The robot's frames by kind, for a message: its sites, then its bodies."""
    sites = format_name_list(robot.site_names) or "none"
    return f"sites: {sites}; bodies: {format_name_list(robot.body_names)}"


# A support farther than this from the floor at the initial state is refused [m].
SUPPORT_GAP_TOLERANCE = 0.003


def _ground_gap(robot: Robot, point: np.ndarray) -> float | None:
    """Height [m] of a world point above the static geometry nearest to it in height (negative:
    inside it); None with nothing under it. A plane's signed distance, or a ray cast down from
    0.1 m above the point onto any other static geom."""
    model = robot.mj_model
    gaps = []
    for geom in np.flatnonzero(robot.static_geoms).tolist():
        # A welded base's own geoms are no floor; nor is what collides with nothing.
        if model.geom_bodyid[geom] != 0 or not (
            model.geom_contype[geom] or model.geom_conaffinity[geom]
        ):
            continue
        rotation = np.zeros(9)
        mujoco.mju_quat2Mat(rotation, model.geom_quat[geom])
        rotation = rotation.reshape(3, 3)
        size = model.geom_size[geom]
        if model.geom_type[geom] == mujoco.mjtGeom.mjGEOM_PLANE:
            local = rotation.T @ (point - model.geom_pos[geom])
            inside = all(size[axis] <= 0 or abs(local[axis]) <= size[axis] for axis in (0, 1))
            if inside:
                gaps.append(float(local[2]))
            continue
        start = point + np.array([0.0, 0.0, 0.1])
        down = mujoco.mju_rayGeom(
            model.geom_pos[geom],
            rotation.ravel(),
            size,
            start,
            np.array([0.0, 0.0, -1.0]),
            model.geom_type[geom],
        )
        if down >= 0.0:
            gaps.append(float(down - 0.1))
    return min(gaps, key=abs) if gaps else None


def check_support_gaps(
    compiled_robot: Robot,
    supports: list[Task],
    q: np.ndarray,
    spec: BehaviorFile,
    document: YamlDocument,
    errors: list[Diagnostic],
) -> None:
    """Every support touches the floor at the initial state (its footprint's corners within
    `SUPPORT_GAP_TOLERANCE` of the ground below them)."""
    state = RobotState(compiled_robot, with_com=False)
    state.update(q, np.zeros(compiled_robot.nv), 0.0)
    for position, task in enumerate(supports):
        sole = task.sole
        placement = state.frame_placement(support_frame_id(task))
        corners = sole_corners(sole, placement.rotation, placement.translation)
        gaps = [_ground_gap(compiled_robot, corner) for corner in corners]
        name = task.name.removeprefix("support/")
        where = ("contacts", position) if spec.contacts is not None else ("initial",)
        if any(gap is None for gap in gaps):
            errors.append(
                _error(
                    document, where, f"support '{name}' has no floor under it at the initial state"
                )
            )
            continue
        worst = max((gap for gap in gaps if gap is not None), key=abs)  # none is None here
        # Deeper in the floor, the start check (`checks.INSIDE_STATIC`) refuses the whole robot.
        if abs(worst) > SUPPORT_GAP_TOLERANCE and worst >= -INSIDE_STATIC:
            side = "above" if worst > 0 else "into"
            errors.append(
                _error(
                    document,
                    where,
                    f"support '{name}' starts {abs(worst) * 1e3:.1f} mm {side} the floor at the "
                    f"initial state (a support must touch it within "
                    f"{SUPPORT_GAP_TOLERANCE * 1e3:g} mm): move the base (initial.base_position) "
                    "or the joints so that it stands on the floor",
                )
            )


def _colliding_geoms(model, body: int) -> list[int]:
    """Geoms of a body that collide with something (non-zero contype or conaffinity)."""
    return [
        geom
        for geom in range(model.ngeom)
        if model.geom_bodyid[geom] == body
        and (model.geom_contype[geom] or model.geom_conaffinity[geom])
    ]


def has_ground(robot: Robot) -> bool:
    """Whether some geom fixed to the world can collide with some geom of the robot."""
    model = robot.mj_model
    static = np.flatnonzero(robot.static_geoms).tolist()
    moving = np.flatnonzero(~robot.static_geoms).tolist()
    return any(
        (model.geom_contype[a] & model.geom_conaffinity[b])
        or (model.geom_contype[b] & model.geom_conaffinity[a])
        for a in static
        for b in moving
    )


def support_body(robot: Robot, task: Task) -> int:
    """MuJoCo body carrying a support's frame (a site, or a body of the frame's name)."""
    return frame_body(robot, robot.model.frames[support_frame_id(task)].name)


def support_bodies(robot: Robot, supports: list[Task]) -> list[int]:
    """MuJoCo bodies of the supports, in their order."""
    return [support_body(robot, task) for task in supports]


def support_settings(robot: Robot, supports: list[Task]) -> ControllerSettings:
    """Controller settings whose support moment arm is the narrowest sole's half width.

    A sole is a support body's colliding box (its smaller horizontal half size) or sphere,
    capsule or cylinder (its radius); without one the default arm stands.
    """
    settings = ControllerSettings()
    model = robot.mj_model
    widths = []
    for task in supports:
        body = support_body(robot, task)
        for geom in _colliding_geoms(model, body) if body >= 0 else []:
            size = model.geom_size[geom]
            if model.geom_type[geom] == mujoco.mjtGeom.mjGEOM_BOX:
                widths.append(float(min(size[0], size[1])))
            elif model.geom_type[geom] in _ROUND_GEOMS:
                widths.append(float(size[0]))
    if not widths:
        return settings
    return dataclasses.replace(settings, support_moment_arm=min(widths))


_ROUND_GEOMS = (
    mujoco.mjtGeom.mjGEOM_SPHERE,
    mujoco.mjtGeom.mjGEOM_CAPSULE,
    mujoco.mjtGeom.mjGEOM_CYLINDER,
)
