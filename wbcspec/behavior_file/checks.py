"""Checks of a compiled file's start state and targets that need the robot's geometry.

`wbc check` reports them before a run: joints at or past their limits at the start, robot
bodies interpenetrating, the robot starting inside the floor or an obstacle, and position or
pose targets beyond the reach of the kinematic chain that moves them.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from wbcspec.behavior_file.yaml_source import YamlDocument
from wbcspec.errors import Diagnostic, Severity
from wbcspec.robot import Robot
from wbcspec.state import RobotState
from wbcspec.supports import (
    capture_bounds,
    polygon_margin,
    sole_corners,
    support_frame_id,
    support_polygon,
)
from wbcspec.tasks import behavior_types

# A joint within this of a limit at the start is at it [rad or m].
AT_LIMIT = 1e-3
# Robot bodies overlapping by more than this at the start are reported [m]: geoms that touch at
# a joint overlap by design, but not by millimetres between bodies that are not linked.
OVERLAP = 1e-3
# The robot starting this deep in the floor or an obstacle is refused [m]: a standing robot's
# soles rest a fraction of a millimetre inside MuJoCo's soft floor, not centimetres.
INSIDE_STATIC = 0.01

__all__ = ["AT_LIMIT", "INSIDE_STATIC", "OVERLAP", "start_problems"]


@dataclass
class _Problems:
    document: YamlDocument
    found: list[Diagnostic]

    def add(self, loc: tuple, message: str, severity: Severity = "warning") -> None:
        if not self.document.has(loc):
            # A default (a keyframe or contact the file does not write) is reported at the
            # nearest written node, or the file's first line.
            while loc and not self.document.has(loc):
                loc = loc[:-1]
        field = ".".join(map(str, loc))
        self.found.append(Diagnostic(self.document.location(loc), field, message, severity))


def _start_data(robot: Robot, q: np.ndarray, v: np.ndarray) -> mujoco.MjData:
    data = mujoco.MjData(robot.mj_model)
    data.qpos[:], data.qvel[:] = robot.to_mujoco(q, v)
    mujoco.mj_forward(robot.mj_model, data)
    return data


def _geom_name(model, geom: int) -> str:
    return mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, geom) or f"geom {geom}"


def _body_name(model, body: int) -> str:
    return mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body) or f"body {body}"


def start_problems(
    compiled, document: YamlDocument, supports: list[str], support_tasks: Sequence = ()
) -> list[Diagnostic]:
    """Everything these checks find in a compiled file, warnings and errors.

    Args:
        compiled: the `CompiledBehavior` (robot, initial state, spec).
        document: the file, for locations.
        supports: the frames a floating base stands on.
        support_tasks: their tasks, each with the sole it stands on.
    """
    problems = _Problems(document, [])
    robot = compiled.robot
    data = _start_data(robot, compiled.initial_q, compiled.initial_v)
    _joints_at_limits(robot, compiled.initial_q, compiled.spec, problems)
    _overlapping_bodies(robot, data, problems)
    _inside_static(robot, data, compiled.spec, problems)
    _targets_out_of_reach(robot, data, compiled.spec, supports, problems)
    _type_checks(robot, data, compiled.spec, problems)
    stance = _stance_at_start(compiled, support_tasks) if support_tasks else None
    if stance is not None:
        state, polygon, ground = stance
        _com_beyond_supports(state, polygon, compiled.spec, problems)
        _pushes_beyond_capture(robot, state, polygon, ground, compiled.spec, problems)
    return problems.found


def _initial_loc(spec, joint: str | None = None) -> tuple:
    """Where the start state of a joint (or the whole start state) is written."""
    if joint is not None and joint in spec.initial.joints:
        return ("initial", "joints", joint)
    if spec.initial.keyframe is not None:
        return ("initial", "keyframe")
    return ("initial",)


def _joints_at_limits(robot: Robot, q: np.ndarray, spec, problems: _Problems) -> None:
    for joint in robot.joints:
        value = float(q[joint.q_index])
        for bound, side in ((joint.lower, "lower"), (joint.upper, "upper")):
            if not np.isfinite(bound):
                continue
            past = value - bound if side == "upper" else bound - value
            if past > -AT_LIMIT:
                where = "at" if abs(past) <= AT_LIMIT else f"{past:.3g} past"
                problems.add(
                    _initial_loc(spec, joint.name),
                    f"joint '{joint.name}' starts {where} its {side} limit ({value:.4g}, range "
                    f"[{joint.lower:.4g}, {joint.upper:.4g}]): MuJoCo's limit constraint acts "
                    "from the first step, a force no behavior knows of",
                )


def _robot_geoms(model) -> list[int]:
    """Geoms on the robot's moving bodies that have a collision shape."""
    return [
        geom
        for geom in range(model.ngeom)
        if (model.geom_contype[geom] or model.geom_conaffinity[geom])
        and model.body_weldid[model.geom_bodyid[geom]] != 0
    ]


def _linked(model, first: int, second: int) -> bool:
    """Bodies that are one, or parent and child (their geoms meet at the joint by design)."""
    weld_first, weld_second = model.body_weldid[first], model.body_weldid[second]
    return (
        weld_first == weld_second
        or model.body_weldid[model.body_parentid[weld_first]] == weld_second
        or model.body_weldid[model.body_parentid[weld_second]] == weld_first
    )


def _overlapping_bodies(robot: Robot, data, problems: _Problems) -> None:
    """Robot bodies interpenetrating at the start, by MuJoCo's signed geom distance (whether
    or not the model lets them collide)."""
    model = robot.mj_model
    overlaps: dict[tuple[str, str], tuple[float, bool]] = {}
    for first, second in itertools.combinations(_robot_geoms(model), 2):
        body_first, body_second = int(model.geom_bodyid[first]), int(model.geom_bodyid[second])
        if _linked(model, body_first, body_second):
            continue
        distance = mujoco.mj_geomDistance(model, data, first, second, 0.0, None)
        if distance < -OVERLAP:
            pair = (_body_name(model, body_first), _body_name(model, body_second))
            collide = bool(
                model.geom_contype[first] & model.geom_conaffinity[second]
                or model.geom_contype[second] & model.geom_conaffinity[first]
            )
            depth, collides = overlaps.get(pair, (0.0, False))
            overlaps[pair] = (max(depth, -distance), collides or collide)
    if overlaps:
        listed = ", ".join(
            f"{first}/{second} {depth * 1e3:.1f} mm{' (they collide)' if collides else ''}"
            for (first, second), (depth, collides) in sorted(
                overlaps.items(), key=lambda item: -item[1][0]
            )
        )
        problems.add(
            ("initial",),
            f"robot bodies interpenetrate at the start: {listed}; MuJoCo pushes colliding "
            "bodies apart from the first step, the others pass through each other",
        )


def _inside_static(robot: Robot, data, spec, problems: _Problems) -> None:
    """The robot starting deep inside the floor or an obstacle: refused, with the depth."""
    model = robot.mj_model
    static = robot.static_geoms
    deepest: dict[str, tuple[float, str]] = {}
    for index in range(data.ncon):
        contact = data.contact[index]
        first, second = int(contact.geom1), int(contact.geom2)
        if static[first] == static[second]:
            continue
        world, body_geom = (first, second) if static[first] else (second, first)
        depth = -float(contact.dist)
        name = _geom_name(model, world)
        if depth > deepest.get(name, (0.0, ""))[0]:
            body = _body_name(model, int(model.geom_bodyid[body_geom]))
            deepest[name] = (depth, body)
    for name, (depth, body) in deepest.items():
        if depth > INSIDE_STATIC:
            loc = ("initial", "base_position") if spec.initial.base_position else _initial_loc(spec)
            problems.add(
                loc,
                f"the robot starts {depth:.3g} m inside '{name}' ({body}): start it above the "
                "floor and clear of obstacles",
                "error",
            )


# --- reach -----------------------------------------------------------------------------------


def _type_checks(robot: Robot, data, spec, problems: _Problems) -> None:
    """Each behavior type's own warnings at the start state (`BehaviorType.start_check`)."""
    types = behavior_types()
    for index, behavior in enumerate(spec.behaviors):
        check = types[behavior.type].start_check
        if check is None:
            continue
        for loc, message in check(robot, data, behavior):
            problems.add(("behaviors", index, *loc), message)


def _ancestors(model, body: int) -> list[int]:
    """The body and its ancestors up to the world (body 0), nearest first."""
    chain = [body]
    while chain[-1] != 0:
        chain.append(int(model.body_parentid[chain[-1]]))
    return chain


def _path_joints(model, start: int, end: int) -> list[int] | None:
    """Joints on the tree path from body ``start`` to body ``end``, in order along it; None
    when a free joint is on it (no bound on what it reaches)."""
    up, down = _ancestors(model, start), _ancestors(model, end)
    common = next(body for body in up if body in down)
    bodies_up = up[: up.index(common)]  # their joints link them to their parents: all on the way
    bodies_down = list(reversed(down[: down.index(common)]))
    joints = []
    for body in bodies_up + bodies_down:
        first, count = int(model.body_jntadr[body]), int(model.body_jntnum[body])
        body_joints = list(range(first, first + count))
        if any(model.jnt_type[joint] == mujoco.mjtJoint.mjJNT_FREE for joint in body_joints):
            return None
        joints += body_joints
    return joints


@dataclass
class _Reach:
    """A ball a frame's point cannot leave: centre [m, world] and radius [m]."""

    centre: np.ndarray
    radius: float
    origin: str


def _chain_reach(robot: Robot, data, root_point, root_name, root_body, body, point) -> _Reach:
    """What the chain from a fixed point (on ``root_body``) to ``point`` (on ``body``) sweeps.

    Every link keeps the distance between consecutive joint anchors on it (a hinge's anchor is
    on its axis), so the chain stretched straight bounds how far the point gets from the first
    anchor: the sum of those distances, plus the travel of the slide joints on the way.
    """
    model = robot.mj_model
    joints = _path_joints(model, root_body, body)
    if joints is None:
        return _Reach(np.asarray(root_point), np.inf, root_name)
    points = [data.xanchor[joint].copy() for joint in joints] + [np.asarray(point)]
    if not joints:
        return _Reach(np.asarray(point), 0.0, root_name)
    # The far end of the path sweeps about the first joint, the support's own point about its
    # body's joints: from a fixed root, the ball is centred at the first joint on the way.
    centre = points[0] if root_point is None else np.asarray(root_point)
    if root_point is not None:
        points.insert(0, np.asarray(root_point))
    radius = float(sum(np.linalg.norm(b - a) for a, b in itertools.pairwise(points)))
    for joint in joints:
        if model.jnt_type[joint] == mujoco.mjtJoint.mjJNT_SLIDE:
            low, high = model.jnt_range[joint]
            radius += float(high - low) if model.jnt_limited[joint] else np.inf
    name = root_name or mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, joints[0])
    return _Reach(centre, radius, name or "the first joint")


def _reaches(robot: Robot, data, supports: list[str], body: int, point) -> list[_Reach]:
    """The balls a frame's point stays in: on a fixed base, what the joints from the welded
    root sweep; on a floating base, what the chain from each support (held on the floor) to
    the frame sweeps."""
    model = robot.mj_model
    if not robot.floating:
        root = int(model.body_weldid[_ancestors(model, body)[-2]])  # the welded root body
        return [_chain_reach(robot, data, None, None, root, body, point)]
    reaches = []
    for support in supports:
        support_body, support_point = robot.frame_point(data, support, (0, 0, 0))
        reaches.append(_chain_reach(robot, data, support_point, support, support_body, body, point))
    return reaches


_AXES = {"x": 0, "y": 1, "z": 2}


def _target_points(behavior, start: np.ndarray) -> list[tuple[tuple, np.ndarray]]:
    """The world positions a position or pose target asks for, in its controlled axes, with
    where each is written: values, offsets and waypoints (from the start where relative), a
    sine's farthest excursion from its centre."""
    axes = [_AXES[axis] for axis in getattr(behavior, "axes", "xyz")]
    target = behavior.target
    form = getattr(target, "form", None)
    start = start[axes]

    def part(values) -> np.ndarray:
        return np.asarray(values[: len(axes)], dtype=float)

    if form == "value":
        return [(("target", "value"), part(target.value))]
    if form == "offset":
        return [(("target", "offset"), start + part(target.offset))]
    if form == "waypoints":
        return [
            (
                ("target", "waypoints", index, "value"),
                part(waypoint.value) + (start if target.relative else 0.0),
            )
            for index, waypoint in enumerate(target.waypoints)
        ]
    if form == "sine":
        centre = start + (part(target.offset) if target.offset is not None else 0.0)
        return [(("target", "sine", "amplitude"), centre + np.abs(part(target.sine.amplitude)))]
    return []


def _stance_at_start(compiled, support_tasks: Sequence):
    """(the state at the start, the supports' polygon, the ground's height [m]); None for a
    footprint with no area (point feet on a line)."""
    state = RobotState(compiled.robot)
    state.update(compiled.initial_q, compiled.initial_v)
    corners = np.vstack(
        [
            sole_corners(
                task.sole,
                state.frame_rotation(support_frame_id(task)),
                state.frame_translation(support_frame_id(task)),
            )
            for task in support_tasks
        ]
    )
    try:
        return state, support_polygon(corners), float(corners[:, 2].mean())
    except ValueError:
        return None


def _com_beyond_supports(state, polygon, spec, problems: _Problems) -> None:
    """A centre-of-mass target whose ground projection lies outside the supports' polygon at
    the start: no stance on these supports holds it (the robot falls towards it)."""
    types = behavior_types()
    for index, behavior in enumerate(spec.behaviors):
        axes = getattr(behavior, "axes", "xyz")
        if not types[behavior.type].targets_com or "x" not in axes or "y" not in axes:
            continue
        horizontal = [axes.index("x"), axes.index("y")]
        for loc, target in _target_points(behavior, state.com):
            margin = polygon_margin(polygon, target[horizontal])
            if margin < 0.0:
                problems.add(
                    ("behaviors", index, *loc),
                    f"the target is {-margin * 1e3:.0f} mm outside the supports' polygon at the "
                    "start: no stance on these supports holds the centre of mass there (the "
                    "robot would fall towards it)",
                )
                break


def _pushes_beyond_capture(robot, state, polygon, ground: float, spec, problems) -> None:
    """A push whose horizontal impulse exceeds the capture-point bound of the start stance in
    its direction (`capture_bounds`): absorbing it takes a step, which no behavior makes."""
    mass = sum(inertia.mass for inertia in robot.model.inertias)
    for index, push in enumerate(spec.pushes):
        force = np.asarray(push.force, dtype=float)
        impulse = math.hypot(force[0], force[1]) * push.duration
        if impulse == 0.0:
            continue
        angle = math.degrees(math.atan2(force[1], force[0])) % 360.0
        bound = capture_bounds(mass, state.com, polygon, ground, (angle,))[0]
        if impulse > bound.impulse:
            problems.add(
                ("pushes", index, "force"),
                f"the push's horizontal impulse, {impulse:.3g} N s, exceeds the start stance's "
                f"capture-point bound in its direction, {bound.impulse:.3g} N s: absorbing it "
                "takes a step, and the robot is likely to fall",
            )


def _targets_out_of_reach(robot: Robot, data, spec, supports, problems: _Problems) -> None:
    for index, behavior in enumerate(spec.behaviors):
        reaches_point = behavior_types()[behavior.type].reaches_point
        if not reaches_point or behavior.frame not in robot.frame_names:
            continue
        body, start = robot.frame_point(data, behavior.frame, behavior.point)
        axes = [_AXES[axis] for axis in getattr(behavior, "axes", "xyz")]
        reaches = _reaches(robot, data, supports, body, start)
        for loc, target in _target_points(behavior, start):
            for reach in reaches:
                distance = float(np.linalg.norm(target - reach.centre[axes]))
                if distance > reach.radius * (1 + 1e-9):
                    problems.add(
                        ("behaviors", index, *loc),
                        f"target out of reach: {distance:.3g} m from {reach.origin}, but the "
                        f"chain from {reach.origin} to '{behavior.frame}' is {reach.radius:.3g} "
                        "m long (the sum of its links); the behavior will stop at the boundary",
                    )
                    break
