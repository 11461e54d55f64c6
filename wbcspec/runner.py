"""Simulate a compiled behavior: the control loop around the controller, and its metrics."""

from __future__ import annotations

import math
import time as wall_clock
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from wbcspec.controller import ControllerName, ControlOutput, Stack
from wbcspec.simulator import Simulator
from wbcspec.spec.compiler import CompiledBehavior

# Joint speeds above this are taken as divergence [rad/s]: no humanoid joint moves that fast.
MAX_JOINT_SPEED = 100.0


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
        interrupted: the run was stopped by Ctrl-C.
    """

    metrics: dict
    times: list[float]
    behaviors: list[BehaviorSeries]
    interrupted: bool = False


StepObserver = Callable[[float, Simulator, ControlOutput], None]


def run_behavior(
    compiled: CompiledBehavior,
    controller: ControllerName | None = None,
    duration: float | None = None,
    observer: StepObserver | None = None,
    progress: Callable[[float, float], None] | None = None,
) -> RunResult:
    """Simulate the behavior under a controller at the control rate.

    Args:
        compiled: the compiled behavior file.
        controller: controller name, default the file's.
        duration: simulated time [s], default the file's.
        observer: called after every tick with (time, simulator, output), before stepping
            (the recorder).
        progress: called about ten times a second of wall time with (simulated time, wall time).

    Returns:
        The run's metrics and error series; a run stopped by divergence or Ctrl-C still returns
        what it simulated.
    """
    robot = compiled.robot
    controller_name = controller or compiled.spec.controller
    stack = Stack(robot, compiled.build_controller(controller_name))
    substeps = round(compiled.control_dt / robot.mj_model.opt.timestep)
    simulator = Simulator(robot, substeps=substeps)
    simulator.reset(compiled.initial_q, compiled.initial_v)
    duration = compiled.duration if duration is None else duration
    ticks = max(1, round(duration / compiled.control_dt))
    series = [
        BehaviorSeries(task.name, task.type_name, level.priority, task.unit)
        for level in stack.controller.levels
        for task in level.tasks
    ]
    times: list[float] = []
    tick_times = np.zeros(ticks)
    saturated_ticks = 0
    diverged = False
    interrupted = False
    root = robot.mj_body_id(robot.root_body)
    initial_height = float(simulator.data.xpos[root, 2])
    lowest_height = initial_height
    worst_friction = 0.0
    unilateral_ticks = 0
    pushes = compiled.pushes
    started = wall_clock.perf_counter()
    last_report = started
    done = 0
    try:
        for tick in range(ticks):
            now = simulator.time
            q, v = simulator.state()
            if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))) or (
                np.max(np.abs(v[6:] if robot.floating else v)) > MAX_JOINT_SPEED
            ):
                diverged = True
                break
            began = wall_clock.perf_counter()
            output = stack.tick(q, v, now)
            tick_times[tick] = wall_clock.perf_counter() - began
            if output.saturated.any():
                saturated_ticks += 1
            if output.supports is not None:
                worst_friction = max(worst_friction, float(np.max(output.supports.friction_ratio)))
                unilateral_ticks += int(output.supports.unilateral_violation.any())
            times.append(now)
            for behavior in series:
                evaluation = output.evaluations.get(behavior.name)
                behavior.errors.append(
                    math.nan if evaluation is None else float(np.linalg.norm(evaluation.error))
                )
            if pushes:
                _apply_pushes(simulator, pushes, now)
            if observer is not None:
                observer(now, simulator, output)
            simulator.step(output.torque)
            lowest_height = min(lowest_height, float(simulator.data.xpos[root, 2]))
            done = tick + 1
            if progress is not None and (wall := wall_clock.perf_counter()) - last_report > 0.1:
                last_report = wall
                progress(simulator.time, wall - started)
    except KeyboardInterrupt:
        interrupted = True
    wall_time = wall_clock.perf_counter() - started
    if progress is not None:
        progress(simulator.time, wall_time)
    simulated = done * compiled.control_dt
    measured = tick_times[:done] * 1e6 if done else np.zeros(1)
    metrics = {
        "behavior_file": str(compiled.path),
        "robot": robot.name,
        "base": robot.base,
        "controller": controller_name,
        "duration_s": simulated,
        "control_dt_s": compiled.control_dt,
        "ticks": done,
        "wall_time_s": wall_time,
        "realtime_factor": simulated / wall_time if wall_time > 0 else math.inf,
        "diverged": diverged,
        "fell": bool(robot.floating and lowest_height < 0.5 * initial_height),
        "interrupted": interrupted,
        "tick_time_us": {
            "median": float(np.median(measured)),
            "p99": float(np.percentile(measured, 99)),
        },
        "saturated_ticks": saturated_ticks,
        "behaviors": [_behavior_metrics(behavior) for behavior in series],
    }
    if robot.floating:
        metrics["supports"] = {
            "max_friction_ratio": worst_friction,
            "unilateral_violation_ticks": unilateral_ticks,
        }
    return RunResult(metrics, times, series, interrupted)


def _apply_pushes(simulator: Simulator, pushes: list, now: float) -> None:
    forces: dict[str, np.ndarray] = {}
    for push in pushes:
        force = forces.setdefault(push.body, np.zeros(3))
        if push.start <= now < push.start + push.duration:
            force += push.force
    for body, force in forces.items():
        simulator.apply_wrench(body, force)


def _behavior_metrics(behavior: BehaviorSeries) -> dict:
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
    }
