"""Loading a robot: a bundled name or an MJCF or URDF path, a base, obstacles -> `Robot`."""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree
from collections.abc import Sequence
from pathlib import Path

import mujoco

from wbcspec.robot.checks import check_representable
from wbcspec.robot.model import (
    BASE_TYPES,
    ROBOTS_DIR,
    BaseType,
    ObstacleGeometry,
    Robot,
    RobotError,
    first_line,
)
from wbcspec.robot.pinocchio_model import build_robot
from wbcspec.robot.urdf import complete_urdf


def bundled_robots() -> dict[str, Path]:
    """Bundled robot names and the MJCF file each loads (its scene when there is one)."""
    robots = {}
    if ROBOTS_DIR.is_dir():
        for folder in sorted(ROBOTS_DIR.iterdir()):
            scene = folder / "scene.xml"
            model = folder / f"{folder.name}.xml"
            if scene.is_file():
                robots[folder.name] = scene
            elif model.is_file():
                robots[folder.name] = model
    return robots


def resolve_robot_path(robot: str | Path, relative_to: Path | None = None) -> tuple[str, Path]:
    """Find the MJCF file of a bundled robot name or a path.

    Args:
        robot: bundled name (see `bundled_robots`) or a path to an MJCF file.
        relative_to: folder a relative path is resolved against (the behavior file's folder).

    Returns:
        The robot's display name and the file to load.
    """
    robots = bundled_robots()
    text = str(robot)
    if text in robots:
        return text, robots[text]
    path = Path(text).expanduser()
    if not path.is_absolute() and relative_to is not None:
        path = relative_to / path
    if path.is_file():
        return path.stem, path
    if path.suffix.lower() in (".xml", ".urdf") or "/" in text or "\\" in text:
        raise RobotError(f"robot file not found: {path}")
    from wbcspec.errors import unknown_name_message

    raise RobotError(unknown_name_message("robot", text, robots))


def load_robot(
    robot: str | Path,
    base: BaseType = "fixed",
    obstacles: Sequence[ObstacleGeometry] = (),
    relative_to: Path | None = None,
) -> Robot:
    """Load a robot by bundled name or MJCF path.

    Args:
        robot: bundled name or path to an MJCF file.
        base: "floating" keeps the free joint; "fixed" removes it, welding the root body where
            the model places it, and turns off the floor's collisions (a welded robot standing on
            a floor would push on it with forces no controller models).
        obstacles: static shapes to add to the world.
        relative_to: folder a relative robot path is resolved against.

    Raises:
        RobotError: missing or unreadable file, or an element Pinocchio cannot represent.
    """
    if base not in BASE_TYPES:
        raise RobotError(f"unknown base '{base}' (valid: fixed, floating)")
    name, path = resolve_robot_path(robot, relative_to)
    spec = _read_spec(path)
    free_joints = [joint for joint in spec.joints if joint.type == mujoco.mjtJoint.mjJNT_FREE]
    if len(free_joints) > 1:
        raise RobotError(f"{path}: {len(free_joints)} free joints; wbcspec controls one robot")
    if base == "fixed":
        _weld_root(spec, free_joints)
    elif not free_joints:
        raise RobotError(f"{path}: base 'floating' needs a free joint on the root body")
    for obstacle in obstacles:
        _add_obstacle(spec, obstacle)
    try:
        mj_model = spec.compile()
    except Exception as error:  # MuJoCo raises ValueError with its own message
        raise RobotError(f"{path}: MuJoCo cannot compile the model: {first_line(error)}") from None
    check_representable(mj_model, path)
    return build_robot(name, path, base, mj_model, list(obstacles))


def _read_spec(path: Path) -> mujoco.MjSpec:
    """MuJoCo's specification of an MJCF or URDF file (a URDF is completed by `complete_urdf`)."""
    if not path.is_file():
        raise RobotError(f"robot file not found: {path}")
    try:
        root_tag = ElementTree.parse(path).getroot().tag
    except ElementTree.ParseError as error:
        raise RobotError(f"{path}: not an XML file: {error}") from None
    except (OSError, UnicodeDecodeError) as error:
        raise RobotError(f"{path}: cannot read: {error}") from None
    is_urdf = root_tag == "robot"
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except Exception as error:
        kind = "URDF" if is_urdf else "MJCF"
        raise RobotError(f"{path}: not a valid {kind} model: {first_line(error)}") from None
    if is_urdf:
        complete_urdf(spec, path)
    return spec


def _weld_root(spec: mujoco.MjSpec, free_joints: list) -> None:
    for joint in free_joints:
        _keep_parent_contact_filter(spec, joint.parent)
        spec.delete(joint)
    for key in spec.keys:
        # A keyframe written for the floating robot carries the free joint's 7 + 6 numbers.
        qpos = list(key.qpos)
        if free_joints and len(qpos) > 0:
            key.qpos = qpos[7:]
        qvel = list(key.qvel)
        if free_joints and len(qvel) > 0:
            key.qvel = qvel[6:]
    for geom in spec.geoms:
        if geom.type == mujoco.mjtGeom.mjGEOM_PLANE:
            geom.contype = 0
            geom.conaffinity = 0


def _keep_parent_contact_filter(spec: mujoco.MjSpec, root: mujoco.MjsBody) -> None:
    """Keep the contacts the floating model filters out when its root is welded to the world.

    MuJoCo skips contacts between a body and its parent (``filterparent``), counting bodies
    joined without a joint as one; but never for bodies welded to the world. A welded root
    would then collide with its own thighs or spine wherever the model lets their geoms
    overlap (dm_control's CMU humanoid does by 5 cm), pushing on the robot with forces the
    controller knows nothing of. Excluding those pairs keeps the floating model's contacts.
    """
    if spec.option.disableflags & mujoco.mjtDisableBit.mjDSBL_FILTERPARENT:
        return
    welded, jointed, pending = [], [], [root]
    while pending:
        body = pending.pop()
        welded.append(body)
        for child in body.bodies:
            (jointed if child.joints else pending).append(child)
    for body in welded:
        for child in jointed:
            if body.name and child.name:
                exclude = spec.add_exclude()
                exclude.bodyname1 = body.name
                exclude.bodyname2 = child.name


_SHAPES = {
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
}


def _add_obstacle(spec: mujoco.MjSpec, obstacle: ObstacleGeometry) -> None:
    geom = spec.worldbody.add_geom()
    geom.name = obstacle.name
    geom.type = _SHAPES[obstacle.shape]
    size = list(obstacle.size) + [0.0] * (3 - len(obstacle.size))
    geom.size = size
    geom.pos = list(obstacle.position)
    geom.quat = list(obstacle.orientation)
    geom.rgba = list(obstacle.rgba)
    geom.contype = 1
    geom.conaffinity = 1
