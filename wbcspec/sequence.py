"""Running a sequence of phases: the schedules that hand one phase's stack over to the next, the
conditions that end a phase, and the checks of a sequence against its robot.

A run's controller holds every version of every behavior of the sequence (see
`wbcspec.behavior_file.phases`); a `PhaseSchedule` on each task says how much of it acts. At the tick
whose state first satisfies an exit (after the controller has computed that tick's torque), the
phase ends: the tasks the next phase does not have start fading out and those it adds start
fading in, each from the activation it has, with the C² smoothstep of the controller's schedule
blends over the new phase's `blend`. The torque is then the controller's interpolation of the
stacks with and without each blending task, continuous across the transition (the activations
are continuous and start moving at the transition tick). A task entering is bound (its `hold`,
offsets and waypoint times start) at the state of the transition tick.

Conditions, read at every tick of a phase:

* ``elapsed``: t − t_phase ≥ the given time [s].
* ``error_below``: ‖e‖ < tolerance for the behavior's version in the phase [m or rad]; for a
  waypoint target, only from its last waypoint's time on (before it, the error is the tracking
  error along the way, not the distance to the goal).
* ``speed_below``: ‖J v‖ < bound [m/s or rad/s].
* ``contact``: the body has a contact with anything (``made``) or none (``lost``), from the
  simulator's contact list (found at the previous step, so up to one control period late).
* ``push_absorbed``: a push has acted during the phase and is over, and the capture point
  ξ = c + ċ / ω₀ (ω₀ = √(g / h), h the CoM's height above the ground contacts) lies at least
  ``margin`` inside the support polygon (the convex hull of the ground contacts): its least
  distance to an edge's line [m], negative outside.

An exit with a ``dwell`` ends the phase once its condition has held for the dwell at every tick
since it began to hold. A phase's ``timeout`` ends it as a failure: the run's sequence is then
reported failed (`wbc run` exits with code `SEQUENCE_FAILED_EXIT_CODE`), whether or not the
timeout's branch goes on to another phase.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, cast

import numpy as np

from wbcspec.behavior_file.phases import resolve, transitions
from wbcspec.controller import ControlOutput, PrioritizedController
from wbcspec.loop import vector_norm
from wbcspec.state import RobotState
from wbcspec.supports import polygon_margin, support_polygon
from wbcspec.tasks import Task, TaskEvaluation

if TYPE_CHECKING:
    from wbcspec.qp_controllers import QPController  # which imports this module
from wbcspec.trajectories import MinimumJerk, Schedule, smoothstep

SEQUENCE_FAILED_EXIT_CODE = 3
"""Exit code of `wbc run` when a phase of the sequence ended on its timeout."""

# Times compared to within this [s]: a clock summing its steps reaches 0.5 s at 0.49999…
TIME_TOLERANCE = 1e-9


class PhaseSchedule:
    """An activation that a run sets as phases change: from its value at the change to a goal
    (0 or 1) over a blend time, along the smoothstep s(u) = u³ (10 − 15 u + 6 u²).

    Attributes:
        start: the time origin of the task's target [s] (when it last entered).
    """

    def __init__(self, active: bool) -> None:
        self.start = 0.0
        self._from = self._to = 1.0 if active else 0.0
        self._since = 0.0
        self._blend = 0.0

    def set(self, time: float, active: bool, blend: float) -> None:
        """Head for ``active`` from ``time`` [s] over ``blend`` [s]."""
        self._from = self.activation(time)
        self._to = 1.0 if active else 0.0
        self._since = time
        self._blend = blend

    def activation(self, time: float) -> float:
        if self._blend <= 0.0 or time >= self._since + self._blend:
            return self._to
        if time <= self._since:
            return self._from
        return self._from + (self._to - self._from) * smoothstep((time - self._since) / self._blend)


class BehaviorSlot(Task):
    """The versions of one behavior at one priority, as one task of the controller.

    A phase that changes a behavior's target, gains or weight (not its priority) hands it from
    one version to the next inside the slot: over the blend, with s the smoothstep of the time
    since the change, the slot's command is ``F* = (1 − s) F*_old + s F*_new`` and its weight
    ``(1 − s) w_old + s w_new``, while its Jacobian, drift and rows are the behavior's, which the
    versions share; its error, velocity and reference are the new version's. The hierarchy sees
    one behavior throughout, so no level below takes over its directions mid-change (two
    versions blended as separate behaviors would leave, at mid-blend, a quarter of the torque to
    the stack with neither). Entering and leaving the stack (a behavior added, removed, or moved
    to another priority) is the slot's schedule, blended by the controller.

    Args:
        name: the slot's name (the behavior's, or ``name@priorityN`` for a later priority).
        versions: version name -> its task (all of one type, frame and dimension).
    """

    schedule: PhaseSchedule  # in place of a `Schedule`: the run sets it phase by phase

    def __init__(self, name: str, versions: dict[str, Task]) -> None:
        first = next(iter(versions.values()))
        super().__init__(
            name,
            first.dim,
            first.stiffness,
            first.damping,
            first.weight,
            None,
            cast(Schedule, PhaseSchedule(False)),  # it answers what the controller asks of one
        )
        self.type_name = first.type_name
        self.unit = first.unit
        self.versions = versions
        self.current = next(iter(versions))
        self.previous: str | None = None
        self._since = 0.0
        self._blend = 0.0

    @property
    def weight(self) -> float:
        return self._weight

    @weight.setter
    def weight(self, value: float) -> None:
        self._weight = value

    @property
    def version(self) -> Task:
        """The current version's task."""
        return self.versions[self.current]

    def select(self, version: str, time: float, state: RobotState | None, blend: float) -> None:
        """Make ``version`` current from ``time`` [s]: fresh (its target starts then, bound at
        ``state``), cross-faded from the current one over ``blend`` [s] while the slot acts."""
        task = self.versions[version]
        task.reset()
        task.schedule = Schedule(start=time)
        if state is not None:
            task.evaluate(state)
        acting = self.activation(time) > 0.0
        self.previous = self.current if acting and version != self.current else None
        self.current = version
        self.weight = task.weight
        self._since, self._blend = time, blend

    def _progress(self, time: float) -> float:
        if self.previous is None or self._blend <= 0.0:
            return 1.0
        return smoothstep((time - self._since) / self._blend)

    def evaluate(self, state: RobotState) -> TaskEvaluation:
        new = self.version.evaluate(state)
        progress = self._progress(state.time)
        if progress >= 1.0 or self.previous is None:
            self.previous = None
            self.weight = self.version.weight
            return new
        old_task = self.versions[self.previous]
        old = old_task.evaluate(state)
        self.weight = (1.0 - progress) * old_task.weight + progress * self.version.weight
        return TaskEvaluation(
            jacobian=new.jacobian,
            drift=new.drift,
            error=new.error,
            velocity=new.velocity,
            command=(1.0 - progress) * old.command + progress * new.command,
            potential=new.potential,
            activation=new.activation,
            reference=new.reference,
        )

    def compute_jacobian(self, state: RobotState) -> np.ndarray:
        return self.version.compute_jacobian(state)

    def compute_drift(self, state: RobotState) -> np.ndarray:
        return self.version.compute_drift(state)

    def compute_error(self, state: RobotState, reference: np.ndarray | None) -> np.ndarray:
        return self.version.compute_error(state, reference)

    def reset(self) -> None:
        for task in self.versions.values():
            task.reset()


def slot_names(resolved) -> dict[str, str]:
    """Version name -> the name of its slot: one slot per behavior and priority, named after
    the behavior for its first priority and ``name@priorityN`` for the others."""
    slots: dict[tuple[str, int], str] = {}
    names: dict[str, str] = {}
    for version in resolved.versions:
        behavior = version.behavior
        key = (behavior.name, behavior.priority)
        if key not in slots:
            taken = any(name == behavior.name for name, _ in slots)
            slots[key] = f"{behavior.name}@priority{behavior.priority}" if taken else behavior.name
        names[version.task_name] = slots[key]
    return names


@dataclass
class PhaseRecord:
    """A phase as it ran: when, how it ended, and its behaviors' error norms per tick."""

    name: str
    start: float
    end: float | None = None
    ended_by: str | None = None
    errors: dict[str, list[float]] = field(default_factory=dict)

    def metrics(self, units: dict[str, str]) -> dict:
        behaviors = []
        for name, values in self.errors.items():
            errors = np.array(values, dtype=float)
            errors = errors[np.isfinite(errors)]
            empty = errors.size == 0
            behaviors.append(
                {
                    "name": name,
                    "unit": units.get(name, ""),
                    "initial_error": None if empty else float(errors[0]),
                    "final_error": None if empty else float(errors[-1]),
                    "rms_error": None if empty else float(np.sqrt(np.mean(errors**2))),
                    "max_error": None if empty else float(np.max(errors)),
                }
            )
        return {
            "name": self.name,
            "start_s": self.start,
            "end_s": self.end,
            "ended_by": self.ended_by,
            "behaviors": behaviors,
        }


def capture_point_margin(state: RobotState, data, static_geoms: np.ndarray, gravity: float):
    """Least distance [m] of the capture point inside the support polygon (negative outside;
    −inf without ground contacts or with fewer than three corners)."""
    count = data.ncon
    if not count:
        return -math.inf
    first = data.contact.geom1[:count]
    second = data.contact.geom2[:count]
    on_ground = static_geoms[first] != static_geoms[second]
    points = np.array(data.contact.pos[:count], dtype=float).reshape(count, 3)[on_ground]
    if len(points) < 3:
        return -math.inf
    try:
        polygon = support_polygon(points)
    except ValueError:  # the contacts' footprint has no area
        return -math.inf
    height = float(state.com[2] - points[:, 2].mean())
    if height <= 0.0:
        return -math.inf
    omega = math.sqrt(gravity / height)
    capture = state.com[:2] + state.com_velocity[:2] / omega
    return polygon_margin(polygon, capture)


class SequenceRun:
    """The phases of one run: call `step` after every controller tick, before the simulator
    steps; `finished` turns true when the sequence has ended.

    Args:
        compiled: the compiled file (with phases).
        controller: the run's controller, built from it (holding every version's task).
    """

    def __init__(self, compiled, controller: PrioritizedController | QPController) -> None:
        spec = compiled.spec
        self.phases = spec.phases
        resolved = resolve(spec)
        slots = slot_names(resolved)
        # Per phase: behavior name -> (its slot, its version).
        self.stacks = [
            {name: (slots[version.task_name], version.task_name) for name, version in stack.items()}
            for stack in resolved.stacks
        ]
        self.graph = transitions(spec)
        # The tasks of a sequence's controller are its behaviors' slots.
        self.slots = {task.name: cast(BehaviorSlot, task) for task in controller.tasks}
        self.units = {}
        for stack in self.stacks:
            for name, (slot, _) in stack.items():
                self.units.setdefault(name, self.slots[slot].unit)
        for slot, version in self.stacks[0].values():
            self.slots[slot].select(version, 0.0, None, 0.0)
            self.slots[slot].schedule = PhaseSchedule(True)
        robot = compiled.robot
        self.robot = robot
        self.pushes = compiled.pushes
        self.gravity = float(np.linalg.norm(robot.mj_model.opt.gravity))
        self.body_ids = {
            exit_.contact.body: robot.mj_body_id(exit_.contact.body)
            for phase in self.phases
            for exit_ in phase.until
            if exit_.kind == "contact"
        }
        self.index = 0
        self.records = [PhaseRecord(self.phases[0].name, 0.0)]
        self.finished = False
        self.failed_phase: str | None = None
        self._holding_since: dict[int, float] = {}
        self._pushed = False

    @property
    def phase(self) -> str:
        return self.phases[self.index].name

    def step(self, time: float, output: ControlOutput, state: RobotState, data) -> None:
        """Read the conditions at this tick's state and change phase if one holds."""
        if self.finished:
            return
        phase = self.phases[self.index]
        stack = self.stacks[self.index]
        record = self.records[-1]
        for name, (slot, _) in stack.items():
            evaluation = output.evaluations.get(slot)
            error = math.nan if evaluation is None else vector_norm(evaluation.error)
            record.errors.setdefault(name, []).append(error)
        if any(push.active(time) for push in self.pushes):
            self._pushed = True
        elapsed = time - record.start
        for number, exit_ in enumerate(phase.until):
            if not self._holds(exit_, elapsed, time, output, state, data):
                self._holding_since.pop(number, None)
                continue
            since = self._holding_since.setdefault(number, time)
            if time - since >= exit_.dwell - TIME_TOLERANCE:
                self._change(self.graph[self.index][number][0], _label(exit_), time, state)
                return
        timeout = phase.timeout
        if timeout is not None and elapsed >= timeout.after - TIME_TOLERANCE:
            self.failed_phase = self.failed_phase or phase.name
            self._change(self.graph[self.index][-1][0], "timeout", time, state)

    def _evaluation(self, name: str, output: ControlOutput, state: RobotState):
        slot = self.stacks[self.index][name][0]
        evaluation = output.evaluations.get(slot)
        # A slot entering at this phase's start has no share of the torque on its first tick.
        return evaluation if evaluation is not None else self.slots[slot].evaluate(state)

    def _holds(self, exit_, elapsed: float, time: float, output, state, data) -> bool:
        kind = exit_.kind
        condition = exit_.condition
        if kind == "elapsed":
            return elapsed >= condition - TIME_TOLERANCE
        if kind == "error_below":
            task = self.slots[self.stacks[self.index][condition.behavior][0]].version
            if isinstance(task.target, MinimumJerk) and (
                time - task.schedule.start < task.target.times[-1] - TIME_TOLERANCE
            ):
                return False  # on the way: the error is the tracking error, not the distance
            evaluation = self._evaluation(condition.behavior, output, state)
            return vector_norm(evaluation.error) < condition.tolerance
        if kind == "speed_below":
            evaluation = self._evaluation(condition.behavior, output, state)
            return vector_norm(evaluation.velocity) < condition.bound
        if kind == "contact":
            touching = self._touching(self.body_ids[condition.body], data)
            return touching if condition.event == "made" else not touching
        # push_absorbed
        if not self._pushed or any(push.active(time) for push in self.pushes):
            return False
        margin = capture_point_margin(state, data, self.robot.static_geoms, self.gravity)
        return margin >= condition.margin

    def _touching(self, body: int, data) -> bool:
        count = data.ncon
        if not count:
            return False
        bodies = self.robot.mj_model.geom_bodyid
        geoms = np.concatenate((data.contact.geom1[:count], data.contact.geom2[:count]))
        return bool(np.any(bodies[geoms] == body))

    def _change(self, target: int | None, ended_by: str, time: float, state: RobotState) -> None:
        record = self.records[-1]
        record.end, record.ended_by = time, ended_by
        if target is None:
            self.finished = True
            return
        leaving = {slot for slot, _ in self.stacks[self.index].values()}
        entering = dict(self.stacks[target].values())
        blend = self.phases[target].blend
        for slot in leaving - set(entering):
            self.slots[slot].schedule.set(time, False, blend)
        for slot, version in entering.items():
            task = self.slots[slot]
            if version != task.current or task.activation(time) <= 0.0:
                # Its target starts now, from the state of this tick; cross-faded from the
                # version it had if it still acts.
                task.select(version, time, state, blend)
            if slot not in leaving:
                task.schedule.set(time, True, blend)
        self.index = target
        self._holding_since = {}
        self._pushed = False
        self.records.append(PhaseRecord(self.phases[target].name, time))

    def metrics(self, end_time: float, reason: str) -> dict:
        """The metrics' `phases` list and `sequence` summary.

        Args:
            end_time: when the run stopped [s].
            reason: why, for a phase still running then: "duration", "diverged" or
                "interrupted".
        """
        last = self.records[-1]
        if last.end is None:
            last.end, last.ended_by = end_time, reason
        if self.failed_phase is not None:
            outcome = "failed"
        elif self.finished:
            outcome = "completed"
        else:
            outcome = "unfinished"
        return {
            "phases": [record.metrics(self.units) for record in self.records],
            "sequence": {"outcome": outcome, "timed_out_phase": self.failed_phase},
        }


def _label(exit_) -> str:
    """How an exit is named in `ended_by`: its condition, and what it watches."""
    condition = exit_.condition
    if exit_.kind in ("error_below", "speed_below"):
        return f"{exit_.kind}:{condition.behavior}"
    if exit_.kind == "contact":
        return f"contact_{condition.event}:{condition.body}"
    return exit_.kind


def phase_line(metrics: dict) -> str | None:
    """One line of the phases a run went through, for the summary (None without phases)."""
    phases = metrics.get("phases")
    if not phases:
        return None
    parts = [
        f"{phase['name']} {phase['start_s']:.3f}-{phase['end_s']:.3f} s ({phase['ended_by']})"
        for phase in phases
    ]
    sequence = metrics["sequence"]
    outcome = sequence["outcome"]
    if outcome == "failed":
        outcome = f"failed: phase '{sequence['timed_out_phase']}' timed out"
    return "phases: " + ", ".join(parts) + f"; {outcome}"


__all__ = [
    "SEQUENCE_FAILED_EXIT_CODE",
    "PhaseSchedule",
    "SequenceRun",
    "capture_point_margin",
    "phase_line",
]
