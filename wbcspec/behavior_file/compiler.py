"""Compile a behavior file against its robot into the controller core's task stack.

Structure is checked by the pydantic schema (`wbcspec.behavior_file.schema`); this module checks what needs
the robot: names of frames, joints, bodies, keyframes and obstacles, joint-limit violations of
targets, gains too stiff for the control rate, and levels shadowed by higher ones at the initial
state. Each behavior type's builder is its module's (`wbcspec.tasks`), found in the registry.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import yaml

from wbcspec.behavior_file.checks import INSIDE_STATIC, start_problems
from wbcspec.behavior_file.phases import resolve as resolve_phases
from wbcspec.behavior_file.schema import (
    BehaviorFile,
    load_behavior_spec,
    validate_behavior_document,
)
from wbcspec.behavior_file.yaml_source import YamlDocument
from wbcspec.bounds import BoundSettings
from wbcspec.controller import (
    ControllerName,
    ControllerSettings,
    Level,
    PrioritizedController,
)
from wbcspec.controller_names import PAPER_CONTROLLERS
from wbcspec.errors import (
    Diagnostic,
    Severity,
    SpecError,
    format_name_list,
    in_file_order,
    nearest_names,
    quoted,
    unknown_name_message,
)
from wbcspec.qp_controllers import QP_CONTROLLERS, QPController
from wbcspec.robot import ObstacleGeometry, Robot, RobotError, load_robot
from wbcspec.scenario import DEFAULT_CONTACTS, Push, Scenario, frame_body
from wbcspec.state import RobotState
from wbcspec.supports import (
    GRAVITY,
    SoleError,
    SupportKind,
    capture_bounds,
    find_sole,
    sole_corners,
    support_frame_id,
    support_polygon,
)
from wbcspec.tasks import PointTask, PoseTask, Task, behavior_type
from wbcspec.tasks.building import BuildContext
from wbcspec.trajectories import Hold, Schedule

# A controlled level behaves as a unit mass; its discrete-time loop stays well damped while the
# natural frequency is a small fraction of the control rate.
MAX_FREQUENCY_FRACTION_OF_RATE = 0.05
SUPPORT_STIFFNESS = 100.0
SUPPORT_DAMPING = 20.0
# Control rates [Hz]: never below MIN_RATE (a period over 20 ms makes a behavior's feedback a
# coarse staircase); by default the fastest of whole simulator steps not above DEFAULT_MAX_RATE.
MIN_RATE = 50.0
DEFAULT_MAX_RATE = 1000.0
# A level's sampled loop whose error grows by more than this fraction a period is refused.
MAX_GROWTH_PER_PERIOD = 0.01
# A written rate this close (relative) to a whole-step rate is that rate (333.33 Hz for 3 ms).
RATE_TOLERANCE = 1e-4


@dataclass
class LevelSummary:
    """One row of `wbc check`'s table."""

    priority: int
    behaviors: list[str]
    dim: int
    rank: int
    shadowed: str


@dataclass
class CompiledBehavior:
    """A behavior file resolved against its robot, ready to simulate.

    Attributes:
        path: the behavior file.
        text: its text (recorded with each run).
        spec: the validated file.
        robot: the robot with the file's obstacles.
        initial_q, initial_v: initial state (Pinocchio convention).
        control_dt: control period [s].
        substeps: simulator steps per control period.
        pushes: scheduled external forces.
        summary: the compiled stack, one row per level, at the initial state.
        warnings: problems that do not stop a run.
    """

    path: Path
    text: str
    spec: BehaviorFile
    robot: Robot
    initial_q: np.ndarray
    initial_v: np.ndarray
    control_dt: float
    substeps: int
    pushes: list[Push]
    document: YamlDocument
    summary: list[LevelSummary] = field(default_factory=list)
    warnings: list[Diagnostic] = field(default_factory=list)
    # A sequence: per phase its name and its compiled stack at the initial state.
    phase_summaries: list[tuple[str, list[LevelSummary]]] = field(default_factory=list)

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def duration(self) -> float:
        return float(self.spec.duration)

    @property
    def rate(self) -> float:
        """The control rate [Hz]: the file's, or the default for the simulator's step."""
        return 1.0 / self.control_dt

    @property
    def contacts(self) -> list[str]:
        """The frames a floating base stands on (none for a fixed base)."""
        return _contact_names(self.spec) if self.robot.floating else []

    @property
    def support_rows(self) -> int:
        """Rows of the supports' level: 6 per flat support (position and orientation), 3 per
        point contact (position)."""
        if not self.robot.floating:
            return 0
        return sum(3 if kind == "point" else 6 for _, kind, _ in _contact_entries(self.spec))

    @property
    def scenario(self) -> Scenario:
        """What the run loop simulates of this file (`wbcspec.loop.simulate`), made from the
        fields as they are now (a test or a tool may set other `pushes`)."""
        from wbcspec.sequence import SequenceRun

        return Scenario(
            robot=self.robot,
            initial_q=self.initial_q,
            initial_v=self.initial_v,
            control_dt=self.control_dt,
            substeps=self.substeps,
            duration=self.duration,
            pushes=tuple(self.pushes),
            supports=tuple(self.contacts),
            sequence=functools.partial(SequenceRun, self) if self.spec.phases else None,
            source=str(self.path),
        )

    def build_controller(
        self, controller: ControllerName | None = None, settings: ControllerSettings | None = None
    ) -> PrioritizedController | QPController:
        """A fresh controller (fresh tasks, targets unbound) for one run: the paper's two
        (`wbcspec.controller`) or the QP formulations (`wbcspec.qp_controllers`), by name."""
        levels, supports = _build_stack(self.spec, self.robot, self.document, self.path)
        if settings is None:
            limits = self.spec.limits
            settings = dataclasses.replace(
                support_settings(self.robot, supports),
                control_period=self.control_dt,
                bounds=BoundSettings(
                    joint_margin=limits.joint_margin, max_joint_speed=limits.max_joint_speed
                ),
            )
        name = controller or self.spec.controller
        if name in QP_CONTROLLERS:
            return QP_CONTROLLERS[name](self.robot, levels, supports=supports, settings=settings)
        return PrioritizedController(self.robot, levels, name, supports=supports, settings=settings)


def _error(
    document: YamlDocument, loc: tuple, message: str, severity: Severity = "error"
) -> Diagnostic:
    """An error (or warning) at the node ``loc`` of the file; its field path is derived from
    ``loc``."""
    return Diagnostic(document.location(loc), ".".join(map(str, loc)), message, severity)


def _known_name(
    errors: list[Diagnostic],
    document: YamlDocument,
    loc: tuple,
    kind: str,
    name: str,
    choices: Sequence[str],
) -> bool:
    """Whether the robot has ``name`` among its ``kind`` names; if not, an error at ``loc``
    that lists the nearest names."""
    if name in choices:
        return True
    errors.append(_error(document, loc, unknown_name_message(kind, name, choices)))
    return False


def _reporter(document: YamlDocument, where: tuple, errors: list[Diagnostic]):
    """A builder's `BuildContext.report`: an error at a node below the behavior written at
    ``where`` (``behaviors.<i>``, or a phase's change or addition)."""

    def report(loc: tuple, message: str) -> None:
        errors.append(_error(document, (*where, *loc), message))

    return report


def _build_stack(
    spec: BehaviorFile, robot: Robot, document: YamlDocument, path: Path
) -> tuple[list[Level], list[Task]]:
    errors: list[Diagnostic] = []
    by_priority: dict[int, list[Task]] = {}
    # Every version of every behavior of a sequence (just `behaviors` without phases).
    failed: set[str] = set()
    resolved = resolve_phases(spec)
    # A version no phase has (a behavior the first phase changes at once) is checked, not run.
    used = {version.task_name for stack in resolved.stacks for version in stack.values()}
    if spec.phases:
        from wbcspec.sequence import slot_names

        slots = slot_names(resolved)
        slot_versions: dict[str, dict[str, Task]] = {}
    for version in resolved.versions:
        behavior = version.behavior
        if behavior.name in failed:
            continue  # a later version of a behavior already refused, with the same problem
        task = behavior_type(behavior.type).build(
            behavior, BuildContext(robot, _reporter(document, version.loc, errors))
        )
        if task is None:
            failed.add(behavior.name)
            continue
        task.name = version.task_name
        if spec.phases and version.task_name not in used:
            continue
        if spec.phases:
            slot_versions.setdefault(slots[version.task_name], {})[version.task_name] = task
            continue
        by_priority.setdefault(behavior.priority, []).append(task)
    if spec.phases:
        from wbcspec.sequence import BehaviorSlot

        for name, versions in slot_versions.items():
            slot = BehaviorSlot(name, versions)
            priority = next(
                version.behavior.priority
                for version in resolved.versions
                if version.task_name in versions
            )
            by_priority.setdefault(priority, []).append(slot)
    supports = _build_supports(spec, robot, document, errors)
    if errors:
        raise SpecError(str(path), errors)
    levels = [Level(priority, by_priority[priority]) for priority in sorted(by_priority)]
    return levels, supports


def _contact_names(spec: BehaviorFile) -> list[str]:
    return [name for name, _, _ in _contact_entries(spec)]


def _contact_entries(spec: BehaviorFile) -> list[tuple[str, SupportKind, float | None]]:
    """Per support (frame name, "flat" or "point", friction or None for the model's)."""
    entries = spec.contacts if spec.contacts is not None else DEFAULT_CONTACTS
    return [
        (entry, "flat", None)
        if isinstance(entry, str)
        else (entry.frame, entry.type, entry.friction)
        for entry in entries
    ]


def _build_supports(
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
    names = _contact_names(spec)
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
    for position, (name, kind, friction) in enumerate(_contact_entries(spec)):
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


def _check_support_gaps(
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


def _has_ground(robot: Robot) -> bool:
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


# --- the file as a whole -------------------------------------------------------------------


def _obstacles(spec: BehaviorFile) -> list[ObstacleGeometry]:
    obstacles = []
    for obstacle in spec.obstacles:
        extra = {"rgba": tuple(obstacle.rgba)} if getattr(obstacle, "rgba", None) else {}
        obstacles.append(
            ObstacleGeometry(
                name=obstacle.name,
                shape=obstacle.shape,
                position=tuple(obstacle.position),
                size=tuple(obstacle.size),
                orientation=tuple(obstacle.orientation),
                **extra,
            )
        )
    return obstacles


def _initial_state(
    spec: BehaviorFile, robot: Robot, document: YamlDocument, errors: list[Diagnostic]
) -> tuple[np.ndarray, np.ndarray]:
    initial = spec.initial
    keyframe = initial.keyframe
    if keyframe is None and "stand" in robot.keyframe_names:
        keyframe = "stand"
    if keyframe is not None:
        loc = ("initial", "keyframe")
        if _known_name(errors, document, loc, "keyframe", keyframe, robot.keyframe_names):
            q, v = robot.keyframe(keyframe)
        else:
            q, v = robot.neutral()
    else:
        q, v = robot.neutral()
    for name, value in initial.joints.items():
        loc = ("initial", "joints", name)
        if not _known_name(errors, document, loc, "joint", name, robot.joint_names):
            continue
        joint = robot.joint(name)
        if not joint.lower <= value <= joint.upper:
            errors.append(
                _error(
                    document,
                    ("initial", "joints", name),
                    f"{value:.3f} is outside the joint's limits "
                    f"[{joint.lower:.3f}, {joint.upper:.3f}]",
                )
            )
        q[joint.q_index] = value
    base_fields = (
        ("base_position", initial.base_position),
        ("base_orientation", initial.base_orientation),
    )
    for field_name, value in base_fields:
        if value is not None and not robot.floating:
            errors.append(
                _error(
                    document,
                    ("initial", field_name),
                    "applies to a floating base only (base: floating)",
                )
            )
    if robot.floating:
        if initial.base_position is not None:
            q[0:3] = initial.base_position
        if initial.base_orientation is not None:
            w, x, y, z = initial.base_orientation
            q[3:7] = np.array([x, y, z, w]) / math.sqrt(w * w + x * x + y * y + z * z)
    return q, v


def _check_gains(spec: BehaviorFile, rate: float, document: YamlDocument) -> list[Diagnostic]:
    warnings = []
    limit = MAX_FREQUENCY_FRACTION_OF_RATE * rate
    # Critical damping at the highest frequency allowed: 2 ω_max [1/s].
    damping_limit = 2.0 * 2.0 * math.pi * limit
    for index, behavior in enumerate(spec.behaviors):
        if not behavior_type(behavior.type).has_gains:
            continue
        stiffness, damping = behavior.gains.stiffness_damping()
        frequency = math.sqrt(stiffness) / (2.0 * math.pi)
        if sampled_loop_unstable(stiffness, damping, 1.0 / rate):
            warnings.append(
                _error(
                    document,
                    ("behaviors", index, "gains"),
                    f"gains unstable at the {rate:g} Hz control rate: K_p dt² = "
                    f"{stiffness / rate**2:.3g} and K_d dt = {damping / rate:.3g} make the "
                    "level's loop, sampled once a period, diverge (keep the frequency below "
                    f"{limit:.0f} Hz and the damping below {damping_limit:.0f} 1/s)",
                )
            )
        elif frequency > limit or damping > damping_limit:
            warnings.append(
                _error(
                    document,
                    ("behaviors", index, "gains"),
                    f"gains too stiff for the {rate:g} Hz control rate: natural frequency "
                    f"{frequency:.1f} Hz, damping {damping:.0f} 1/s (keep the frequency below "
                    f"{limit:.0f} Hz and the damping below {damping_limit:.0f} 1/s)",
                    "warning",
                )
            )
    return warnings


def sampled_loop_unstable(stiffness: float, damping: float, period: float) -> bool:
    """Whether a unit-mass level with these gains diverges when its command is held over each
    control period (the acceleration a = −K_p e − K_d ė is computed once a period).

    Over a period T the held acceleration moves (e, ė) by the matrix
    [[1 − K_p T²/2, T − K_d T²/2], [−K_p T, 1 − K_d T]]; the loop diverges when an eigenvalue
    leaves the unit circle. Holding the command adds a lag that an undamped loop turns into a
    slow growth at any rate, so the loop counts as diverging when its error grows by more than
    `MAX_GROWTH_PER_PERIOD` a period: critically damped from ω T = 1.004, undamped from
    ω T = 0.2.
    """
    kp, kd = stiffness * period**2, damping * period
    step = np.array([[1.0 - kp / 2.0, 1.0 - kd / 2.0], [-kp, 1.0 - kd]])
    return bool(np.max(np.abs(np.linalg.eigvals(step))) > 1.0 + MAX_GROWTH_PER_PERIOD)


def allowed_rates(timestep: float) -> list[float]:
    """The control rates a simulator step allows [Hz], fastest first: one control period of
    n whole steps, 1 / (n timestep), down to `MIN_RATE`."""
    slowest = max(1, math.floor(1.0 / (MIN_RATE * timestep) + 1e-9))
    return [1.0 / (steps * timestep) for steps in range(1, slowest + 1)]


def default_rate(timestep: float) -> float:
    """The fastest rate of whole simulator steps not above `DEFAULT_MAX_RATE` [Hz]."""
    steps = max(1, math.ceil(1.0 / (DEFAULT_MAX_RATE * timestep) - 1e-9))
    return 1.0 / (steps * timestep)


def _rate_list(rates: list[float]) -> str:
    return ", ".join(f"{rate:.6g}" for rate in rates) + " Hz"


def control_substeps(rate: float | None, timestep: float) -> int:
    """Simulator steps per control period for a rate (None: `default_rate`): the one place
    where a control rate is checked.

    A rate within `RATE_TOLERANCE` (relative) of a whole-step rate is taken as that rate, so
    that 333.33 Hz means three 3 ms steps.

    Raises:
        ValueError: the rate is no whole number of steps, or outside [MIN_RATE, 1 / timestep];
            the message lists the valid rates near it.
    """
    step_words = f"the simulator's {timestep * 1e3:g} ms steps"
    rates = allowed_rates(timestep)
    if 1.0 / timestep < MIN_RATE:
        raise ValueError(
            f"{step_words} allow no control rate of {MIN_RATE:g} Hz or more (one step is "
            f"{1.0 / timestep:.6g} Hz); set a shorter `timestep`"
        )
    if rate is None:
        rate = default_rate(timestep)
    if not rates[-1] * (1 - RATE_TOLERANCE) <= rate <= rates[0] * (1 + RATE_TOLERANCE):
        raise ValueError(
            f"{rate:g} Hz is outside the rates {step_words} allow: from {rates[-1]:.6g} Hz "
            f"({len(rates)} steps) to {rates[0]:.6g} Hz (one step)"
        )
    steps = 1.0 / (rate * timestep)
    nearest = max(1, round(steps))
    if abs(nearest / steps - 1.0) <= RATE_TOLERANCE:
        return nearest
    index = min(range(len(rates)), key=lambda i: abs(rates[i] - rate))
    near = rates[max(0, index - 2) : index + 3]
    raise ValueError(
        f"{rate:g} Hz is {steps:.4g} of {step_words}: a control period must be a whole number "
        f"of them; valid rates near it: {_rate_list(near)}"
    )


def compile_behavior(path: Path | str, document: YamlDocument | None = None) -> CompiledBehavior:
    """Load, validate and compile a behavior file.

    Args:
        path: the behavior file (a robot's MJCF path is relative to its folder).
        document: the file's data to compile instead of reading the file (a sweep's point: the
            file with some values replaced, located where the sweep file set them).

    Raises:
        SpecError: every problem of the file, each with its file:line:col.
    """
    path = Path(path)
    if document is None:
        spec, document = load_behavior_spec(path)
        text = document.text
    else:
        spec = validate_behavior_document(document)
        text = yaml.safe_dump(document.data, sort_keys=False)
    errors: list[Diagnostic] = []
    try:
        robot = load_robot(spec.robot, spec.base, _obstacles(spec), relative_to=path.parent)
    except RobotError as error:
        raise SpecError(str(path), [_error(document, ("robot",), str(error))]) from None
    if spec.timestep is not None:
        # The file's simulator step replaces the model's (the model is this run's own copy).
        robot.mj_model.opt.timestep = spec.timestep
    if robot.floating and not _has_ground(robot):
        errors.append(
            _error(
                document,
                ("robot",),
                f"a floating base needs ground to stand on, but {robot.path.name} has no static "
                "geom the robot collides with (a bundled robot's name, e.g. 'humanoid', loads "
                "its scene with a floor)",
            )
        )
    q, v = _initial_state(spec, robot, document, errors)
    pushes = []
    for index, push in enumerate(spec.pushes):
        _known_name(
            errors, document, ("pushes", index, "body"), "body", push.body, robot.body_names
        )
        pushes.append(
            Push(
                push.body,
                np.asarray(push.force, float),
                push.start,
                push.duration,
                np.asarray(push.point, float),
            )
        )
    try:
        levels, supports = _build_stack(spec, robot, document, path)
    except SpecError as error:
        errors.extend(error.diagnostics)
        levels, supports = [], []
    if supports and not errors:
        _check_support_gaps(robot, supports, q, spec, document, errors)
    timestep = float(robot.mj_model.opt.timestep)
    try:
        substeps = control_substeps(spec.rate, timestep)
    except ValueError as error:
        where = ("rate",) if spec.rate is not None else ("timestep",)
        errors.append(_error(document, where if document.has(where) else ("robot",), str(error)))
        substeps = 1
    rate = 1.0 / (substeps * timestep)
    if errors:
        raise SpecError(str(path), in_file_order(errors))
    compiled = CompiledBehavior(
        path=path,
        text=text,
        spec=spec,
        robot=robot,
        initial_q=q,
        initial_v=v,
        control_dt=1.0 / rate,
        substeps=substeps,
        pushes=pushes,
        document=document,
    )
    gain_problems = _check_gains(spec, rate, document)
    start = start_problems(compiled, document, compiled.contacts)
    refused = [problem for problem in gain_problems + start if problem.severity == "error"]
    if refused:
        raise SpecError(str(path), in_file_order(refused))
    compiled.warnings = [problem for problem in gain_problems + start if problem not in refused]
    try:
        # The stack's ranks at the initial state, for `wbc check`, are the paper controller's
        # under either QP formulation too: the directions a level has left do not depend on
        # the metric.
        controller = PrioritizedController(
            robot,
            levels,
            spec.controller if spec.controller in PAPER_CONTROLLERS else PAPER_CONTROLLERS[0],
            supports=supports,
            settings=support_settings(robot, supports),
        )
    except ValueError as error:
        raise SpecError(str(path), [_error(document, ("base",), str(error))]) from None
    if spec.phases:
        from wbcspec.sequence import check_sequence

        check_sequence(compiled, controller)
        return compiled
    compiled.summary, shadow_warnings = _summarize(controller, compiled)
    compiled.warnings.extend(shadow_warnings)
    return compiled


def capture_bounds_at_start(compiled: CompiledBehavior) -> tuple[list, float, float]:
    """(the capture-point bound per 45° direction, ω₀ [1/s], CoM height [m]) of a standing file
    at its initial state: its supports' footprints' polygon and its centre of mass
    (`wbcspec.supports.capture_bounds`)."""
    controller = compiled.build_controller()
    state = RobotState(compiled.robot)
    state.update(compiled.initial_q, compiled.initial_v, 0.0)
    footprint = controller._support_split.footprint(state)
    ground = float(footprint[:, 2].mean())
    mass = sum(inertia.mass for inertia in compiled.robot.model.inertias)
    bounds = capture_bounds(mass, state.com, support_polygon(footprint), ground)
    height = float(state.com[2] - ground)
    return bounds, math.sqrt(GRAVITY / height), height


def _own_rank(jacobian: np.ndarray, whitening: np.ndarray, threshold: float) -> int:
    """Directions a level with Jacobian ``jacobian`` could control with no level above it.

    Singular values of the mass-whitened Jacobian J W with each row normalized (so that no
    row's scale decides), above ``threshold`` (the controller's rank midpoint).
    """
    jacobian = jacobian @ whitening
    norms = np.linalg.norm(jacobian, axis=1)
    rows = jacobian[norms > 1e-12] / norms[norms > 1e-12, None]
    if rows.size == 0:
        return 0
    return int(np.count_nonzero(np.linalg.svd(rows, compute_uv=False) >= threshold))


def _summarize(
    controller: PrioritizedController,
    compiled: CompiledBehavior,
    locations: dict[str, tuple] | None = None,
    phase: str | None = None,
) -> tuple[list[LevelSummary], list[Diagnostic]]:
    """Ranks of every level at the initial state; warn about fully shadowed levels.

    Args:
        locations: per task name, where its behavior is written (default: its index in
            `behaviors`).
        phase: the phase whose stack the controller holds, named in the warnings.
    """
    state = RobotState(compiled.robot)
    state.update(compiled.initial_q, compiled.initial_v, 0.0)
    # Evaluate every behavior as if it had started, so levels entering later are analysed too.
    for level in controller.levels:
        for task in level.tasks:
            task.schedule = Schedule()
    output = controller.compute(state)
    diagnostics = output.levels[len(output.levels) - len(controller.levels) :]
    summary, warnings = [], []
    if locations is None:
        locations = {
            behavior.name: ("behaviors", i) for i, behavior in enumerate(compiled.spec.behaviors)
        }
    evaluations = output.evaluations
    for level, diagnostic in zip(controller.levels, diagnostics, strict=True):
        jacobian = np.vstack([evaluations[task.name].jacobian for task in level.tasks])
        own = _own_rank(jacobian, state.whitening, controller.rank_midpoint)
        # Directions the level has by itself but the levels above take: what shadowing means.
        # A barrier far from its zone may have no direction at all (an obstacle out of reach of
        # the distance query): it is inactive, not shadowed.
        shadowed_directions = max(0, own - (diagnostic.dim - diagnostic.dropped))
        if diagnostic.dim == 0 or own == 0:
            shadowed = "inactive"
        elif shadowed_directions >= own:
            shadowed = "fully"
        elif diagnostic.rank == 0:
            shadowed = "inactive"
        elif shadowed_directions:
            shadowed = "partly"
        else:
            shadowed = "no"
        summary.append(
            # The level's full dimension: a barrier's rows outside their zone do not act, but
            # they are the behavior's.
            LevelSummary(level.priority, level.names, level.dim, diagnostic.rank, shadowed)
        )
        if shadowed == "fully":
            warnings.append(
                _error(
                    compiled.document,
                    (*locations[level.names[0]], "priority"),
                    ("" if phase is None else f"in phase '{phase}': ")
                    + f"priority {level.priority} ({', '.join(level.names)}) is fully shadowed by "
                    f"higher levels at the initial state: rank 0 of {diagnostic.dim} "
                    f"(smallest normalized singular value {diagnostic.min_singular_value:.1e})",
                    "warning",
                )
            )
    return summary, warnings


__all__ = [
    "DEFAULT_CONTACTS",
    "CompiledBehavior",
    "LevelSummary",
    "Push",
    "allowed_rates",
    "compile_behavior",
    "control_substeps",
    "default_rate",
    "support_bodies",
    "support_settings",
]
