"""Simulate a compiled behavior: the standard observers of the run loop (`wbcspec.loop`), the
metrics and the progress line, and `run_behavior`, which runs a compiled file with them."""

from __future__ import annotations

import math
import time as wall_clock
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from wbcspec.controller import ControllerName, ControlOutput
from wbcspec.loop import (
    DEFAULT_JOINT_SPEED_LIMIT,
    DIVERGENCE_WARNINGS,
    Observer,
    Run,
    Tick,
    simulate,
    vector_norm,
)
from wbcspec.scenario import Controller, Scenario
from wbcspec.simulator import Simulator


@dataclass
class BehaviorSeries:
    """Error norms of one behavior over a run (NaN while it has not started)."""

    name: str
    type_name: str
    priority: int
    unit: str
    errors: list[float] = field(default_factory=list)


@dataclass
class RunResult:
    """What one run measured.

    Attributes:
        metrics: the JSON-ready metrics (see `metrics`).
        times: simulation time of every tick [s].
        behaviors: per behavior its error series.
        interrupted: the run was stopped by Ctrl-C or by ``stop``.
    """

    metrics: dict
    times: list[float]
    behaviors: list[BehaviorSeries]
    interrupted: bool = False


StepObserver = Callable[[float, Simulator, ControlOutput], None]


class CompiledScenario(Protocol):
    """What `run_behavior` runs: a compiled behavior file
    (`wbcspec.behavior_file.compiler.CompiledBehavior`), which gives its scenario and builds
    controllers for it."""

    @property
    def scenario(self) -> Scenario: ...

    def build_controller(self, controller: ControllerName | None = None) -> Controller: ...


def run_behavior(
    compiled: CompiledScenario,
    controller: ControllerName | Controller | None = None,
    duration: float | None = None,
    observer: StepObserver | None = None,
    progress: Callable[[float, float], None] | None = None,
    stop: Callable[[], bool] | None = None,
    observers: Sequence[Observer] = (),
) -> RunResult:
    """Simulate the behavior under a controller at the control rate, with its metrics.

    Args:
        compiled: the compiled behavior file.
        controller: controller name (default the file's), or a controller already built from
            this file (one whose behaviors a recorder was set up for).
        duration: simulated time [s], default the file's.
        observer: called after every tick with (time, simulator, output), before stepping
            (the recorder).
        progress: called about ten times a second of wall time with (simulated time, wall time).
        stop: asked before every tick; True ends the run there as Ctrl-C does (`interrupted`).
        observers: more observers of the run, told after the metrics.

    Returns:
        The run's metrics and error series; a run stopped by divergence or Ctrl-C still returns
        what it simulated.
    """
    if controller is None or isinstance(controller, str):
        controller = compiled.build_controller(controller)
    scenario = compiled.scenario
    if duration is not None:
        scenario = scenario.with_duration(duration)
    metrics = RunMetrics()
    watching: list[Observer] = [metrics, *observers]
    if observer is not None:
        watching.append(StepCallback(observer))
    if progress is not None:
        watching.append(Progress(progress))
    simulate(scenario, controller, watching, stop)
    return metrics.result


class StepCallback(Observer):
    """An observer calling ``callback(time, simulator, output)`` at every tick, before the
    simulator steps."""

    def __init__(self, callback: StepObserver) -> None:
        self.callback = callback

    def on_tick(self, run: Run, tick: Tick) -> None:
        self.callback(tick.time, run.simulator, tick.output)


class Progress(Observer):
    """Reports ``(simulated time, wall time)`` [s] about ten times a second of wall time, and
    once at the end."""

    INTERVAL = 0.1
    """[s] of wall time between reports"""

    def __init__(self, report: Callable[[float, float], None]) -> None:
        self.report = report
        self.last_report = 0.0

    def on_start(self, run: Run) -> None:
        self.last_report = run.started

    def on_step(self, run: Run) -> None:
        if (wall := wall_clock.perf_counter()) - self.last_report > self.INTERVAL:
            self.last_report = wall
            self.report(run.simulator.time, wall - run.started)

    def on_end(self, run: Run) -> None:
        self.report(run.simulator.time, run.wall_time)


# The root below this fraction of its initial height means the robot is down.
FALLEN_HEIGHT = 0.5


class RunMetrics(Observer):
    """The run's metrics (`result`, ready at the end): per behavior its error series and
    figures, the controller's tick times, the bounds' and the supports' activity, whether the
    robot fell, the pushes' effect and a sequence's phases."""

    def __init__(self) -> None:
        self._result: RunResult | None = None

    @property
    def result(self) -> RunResult:
        """The metrics of the run (after it ended)."""
        if self._result is None:
            raise RuntimeError("the run has not ended: its metrics are not ready")
        return self._result

    def on_start(self, run: Run) -> None:
        robot = run.scenario.robot
        controller = run.stack.controller
        self.series = [
            BehaviorSeries(task.name, task.type_name, level.priority, task.unit)
            for level in controller.levels
            for task in level.tasks
        ]
        self.times: list[float] = []
        self.tick_times = np.zeros(run.ticks)
        self.saturated_ticks = 0
        self.constrained_ticks = 0
        self.root = robot.mj_body_id(robot.root_body)
        self.initial_height = float(run.simulator.data.xpos[self.root, 2])
        self.lowest_height = self.initial_height
        self.worst_friction = 0.0
        self.unilateral_ticks = 0
        self.friction_ticks = 0
        self.capture_margin = math.inf
        self.support_split = getattr(controller, "_support_split", None)
        self.supports = controller.supports
        self.support_travel = np.zeros(len(self.supports))
        self.ground = (
            _GroundContacts(robot, run.scenario.support_bodies()) if robot.floating else None
        )
        self.fell_at: float | None = None
        # Bound once: the data (whose arrays are views of MuJoCo's memory, updated in place by
        # every step) and the root's row of its body positions.
        self.data = run.simulator.data
        self.root_position = self.data.xpos[self.root]
        self.floating = robot.floating
        self.fallen_below = FALLEN_HEIGHT * self.initial_height

    def on_tick(self, run: Run, tick: Tick) -> None:
        output, now = tick.output, tick.time
        self.tick_times[tick.index] = tick.compute_time
        saturated = np.count_nonzero(output.saturated) > 0  # `any`'s reduction costs more
        if saturated:
            self.saturated_ticks += 1
        if output.bounds_active or saturated:
            self.constrained_ticks += 1
        evaluations = output.evaluations
        if output.supports is not None:
            # A NaN (a support that does not push) is never the largest.
            ratios = output.supports.friction_ratio.tolist()
            for ratio in ratios:
                if ratio > self.worst_friction:
                    self.worst_friction = ratio
            self.unilateral_ticks += int(output.supports.unilateral_violation.any())
            # A NaN compares false: a support that pulls is counted above, not here.
            self.friction_ticks += int(any(r > 1.0 for r in ratios))
            if self.support_split is not None:
                _, margin = self.support_split.capture_point(run.stack.state)
                self.capture_margin = min(self.capture_margin, margin)
            travel = self.support_travel
            for index, task in enumerate(self.supports):
                # The support's error is its displacement from where it stood at the start.
                moved = vector_norm(evaluations[task.name].error[:3])
                if moved > travel[index]:
                    travel[index] = moved
        if self.fell_at is None and self.ground is not None and self.ground.fallen(self.data):
            self.fell_at = now
        self.times.append(now)
        for behavior in self.series:
            evaluation = evaluations.get(behavior.name)
            behavior.errors.append(
                math.nan if evaluation is None else vector_norm(evaluation.error)
            )

    def on_step(self, run: Run) -> None:
        height = float(self.root_position[2])
        if height < self.lowest_height:
            self.lowest_height = height
        if self.fell_at is None and self.floating and height < self.fallen_below:
            self.fell_at = run.simulator.time

    def on_end(self, run: Run) -> None:
        scenario, health, data = run.scenario, run.health, run.simulator.data
        robot, control_dt, done = scenario.robot, scenario.control_dt, run.done
        simulated = run.simulated
        wall_time = run.wall_time
        measured = self.tick_times[:done] * 1e6 if done else np.zeros(1)
        metrics = {
            "behavior_file": scenario.source,
            "robot": robot.name,
            "base": robot.base,
            "controller": run.controller.controller,
            "duration_s": simulated,
            "control_dt_s": control_dt,
            "ticks": done,
            "wall_time_s": wall_time,
            "realtime_factor": simulated / wall_time if wall_time > 0 else math.inf,
            "diverged": health.diverged_reason is not None,
            "diverged_reason": health.diverged_reason,
            "diverged_time_s": health.diverged_time,
            "fell": self.fell_at is not None,
            "fell_at_s": self.fell_at,
            "lowest_root_height_m": self.lowest_height,
            "interrupted": run.interrupted,
            "tick_time_us": {
                "median": float(np.median(measured)),
                "p99": float(np.percentile(measured, 99)),
            },
            "saturated_ticks": self.saturated_ticks,
            "saturated_fraction": self.saturated_ticks / done if done else 0.0,
            "constraint_active_fraction": self.constrained_ticks / done if done else 0.0,
            "joint_limit_violation_max": health.limit_violation,
            "joint_speed_max": health.fastest,
            "joint_limits_reached": health.limits.events(control_dt),
            "simulator_warnings": health.warnings.counts(data),
            "behaviors": [_behavior_metrics(behavior, control_dt) for behavior in self.series],
        }
        if robot.floating:
            capture_margin = self.capture_margin
            metrics["supports"] = {
                "max_friction_ratio": self.worst_friction,
                "unilateral_violation_ticks": self.unilateral_ticks,
                "friction_violation_ticks": self.friction_ticks,
                # The capture point's smallest distance inside the support polygon's edge
                # (negative: it left the polygon, a push no controller that only moves the CoM
                # absorbs).
                "capture_margin_min": capture_margin if math.isfinite(capture_margin) else None,
                "max_displacement_m": {
                    task.name.removeprefix("support/"): float(travel)
                    for task, travel in zip(self.supports, self.support_travel, strict=True)
                },
            }
        if run.pushes:
            metrics["pushes"] = [push.metrics(data) for push in run.pushes]
        if run.sequence is not None:
            if metrics["diverged"]:
                reason = "diverged"
            else:
                reason = "interrupted" if run.interrupted else "duration"
            metrics.update(run.sequence.metrics(simulated, reason))
        self._result = RunResult(metrics, self.times, self.series, run.interrupted)


class _GroundContacts:
    """Detects a floating robot touching the ground with anything but its supports."""

    def __init__(self, robot, support_body_ids: list[int]) -> None:
        static = robot.static_geoms
        on_support = np.isin(robot.mj_model.geom_bodyid, support_body_ids)
        other = ~static & ~on_support
        # Per geom pair: one is the ground, the other a robot geom that is not a support.
        self._falls = (static[:, None] & other) | (other[:, None] & static)

    def fallen(self, data) -> bool:
        if data.ncon == 0:
            return False
        contact = data.contact
        return bool(self._falls[contact.geom1, contact.geom2].any())


def _behavior_metrics(behavior: BehaviorSeries, control_dt: float) -> dict:
    """A behavior's error figures over the ticks it was active (its evaluation existed)."""
    errors = np.array(behavior.errors, dtype=float)
    active = errors[np.isfinite(errors)]
    if active.size == 0:
        initial = final = rms = largest = None
    else:
        initial = float(active[0])
        final = float(active[-1])
        rms = float(np.sqrt(np.mean(active**2)))
        largest = float(np.max(active))
    return {
        "name": behavior.name,
        "type": behavior.type_name,
        "priority": behavior.priority,
        "unit": behavior.unit,
        "initial_error": initial,
        "final_error": final,
        "rms_error": rms,
        "max_error": largest,
        "active_s": active.size * control_dt,
    }


__all__ = [
    "DEFAULT_JOINT_SPEED_LIMIT",
    "DIVERGENCE_WARNINGS",
    "BehaviorSeries",
    "CompiledScenario",
    "Observer",
    "Progress",
    "Run",
    "RunMetrics",
    "RunResult",
    "StepCallback",
    "StepObserver",
    "Tick",
    "run_behavior",
    "simulate",
]
