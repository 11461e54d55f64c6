"""Compile a behavior file against its robot into the controller core's task stack.

Structure is checked by the pydantic schema (`wbcspec.behavior_file.schema`); this module checks
what needs the robot: names of frames, joints, bodies, keyframes and obstacles, joint-limit violations of
targets, gains too stiff for the control rate, and levels shadowed by higher ones at the initial
state. Each behavior type's builder is its module's (`wbcspec.tasks`), found in the registry;
the supports of a floating base are built in `contacts`, the control rate and the gains against
it checked in `rates`.

(About 550 lines: `compile_behavior` and the stack it builds, with the checks that walk the
file and the robot together, are kept side by side; each step is a function of its own.)
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from wbcspec.behavior_file.checks import start_problems
from wbcspec.behavior_file.contacts import (
    build_supports,
    check_support_gaps,
    contact_entries,
    contact_names,
    has_ground,
    support_bodies,
    support_settings,
)
from wbcspec.behavior_file.messages import located as _error
from wbcspec.behavior_file.phases import resolve as resolve_phases
from wbcspec.behavior_file.rates import (
    allowed_rates,
    check_gains,
    control_substeps,
    default_rate,
    sampled_loop_unstable,
)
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
    SpecError,
    in_file_order,
    unknown_name_message,
)
from wbcspec.qp_controllers import QP_CONTROLLERS, QPController
from wbcspec.robot import ObstacleGeometry, Robot, RobotError, load_robot
from wbcspec.scenario import DEFAULT_CONTACTS, Push, Scenario
from wbcspec.state import RobotState
from wbcspec.supports import (
    GRAVITY,
    capture_bounds,
    support_polygon,
)
from wbcspec.tasks import Task, behavior_type
from wbcspec.tasks.building import BuildContext
from wbcspec.trajectories import Schedule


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
        return contact_names(self.spec) if self.robot.floating else []

    @property
    def support_rows(self) -> int:
        """Rows of the supports' level: 6 per flat support (position and orientation), 3 per
        point contact (position)."""
        if not self.robot.floating:
            return 0
        return sum(3 if kind == "point" else 6 for _, kind, _ in contact_entries(self.spec))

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
    supports = build_supports(spec, robot, document, errors)
    if errors:
        raise SpecError(str(path), errors)
    levels = [Level(priority, by_priority[priority]) for priority in sorted(by_priority)]
    return levels, supports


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
    if robot.floating and not has_ground(robot):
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
        check_support_gaps(robot, supports, q, spec, document, errors)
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
    gain_problems = check_gains(spec, rate, document)
    start = start_problems(compiled, document, compiled.contacts, supports)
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
        from wbcspec.behavior_file.sequence_checks import check_sequence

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
    "sampled_loop_unstable",
    "support_bodies",
    "support_settings",
]
