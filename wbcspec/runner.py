"""Simulate a compiled behavior: the control loop around the controller, and its metrics."""

from __future__ import annotations

import math
import time as wall_clock
from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import numpy as np

from wbcspec.behavior_file.compiler import CompiledBehavior, Push, support_bodies
from wbcspec.controller import ControllerName, ControlOutput, PrioritizedController, Stack
from wbcspec.joint_limits import LimitWatch
from wbcspec.qp_controllers import QPController
from wbcspec.sequence import SequenceRun
from wbcspec.simulator import Simulator

# A joint turning faster than this is taken as divergence when the model gives it no velocity
# limit [rad/s; m/s for a slide joint]. Electric humanoids' fastest joints reach about 20-30 rad/s
# at their no-load speed (their motors' speed over the gear ratio), so a faster joint is a
# simulation or a controller gone wrong, not a motion.
DEFAULT_JOINT_SPEED_LIMIT = 30.0
# Pinocchio's velocity limit of a joint built from MJCF, which has none: "no limit".
_UNSET_VELOCITY_LIMIT = 1e6
# MuJoCo warnings that mean a bad simulation: a NaN, infinite or huge value in the position,
# velocity or acceleration (MuJoCo then resets the state) or in the controls (it zeroes them).
DIVERGENCE_WARNINGS = ("mjWARN_BADQPOS", "mjWARN_BADQVEL", "mjWARN_BADQACC", "mjWARN_BADCTRL")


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


def run_behavior(
    compiled: CompiledBehavior,
    controller: ControllerName | PrioritizedController | QPController | None = None,
    duration: float | None = None,
    observer: StepObserver | None = None,
    progress: Callable[[float, float], None] | None = None,
    stop: Callable[[], bool] | None = None,
) -> RunResult:
    """Simulate the behavior under a controller at the control rate.

    Args:
        compiled: the compiled behavior file.
        controller: controller name (default the file's), or a controller already built from
            this file (one whose behaviors a recorder was set up for).
        duration: simulated time [s], default the file's.
        observer: called after every tick with (time, simulator, output), before stepping
            (the recorder).
        progress: called about ten times a second of wall time with (simulated time, wall time).
        stop: asked before every tick; True ends the run there as Ctrl-C does (`interrupted`).

    Returns:
        The run's metrics and error series; a run stopped by divergence or Ctrl-C still returns
        what it simulated.
    """
    robot = compiled.robot
    if controller is None or isinstance(controller, str):
        controller = compiled.build_controller(controller or compiled.spec.controller)
    controller_name = controller.controller
    stack = Stack(robot, controller)
    # A sequence sets its tasks' schedules phase by phase (`wbcspec.sequence`).
    sequence = SequenceRun(compiled, controller) if compiled.spec.phases else None
    simulator = Simulator(robot, substeps=compiled.substeps)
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
    constrained_ticks = 0
    health = _RunHealth(robot, simulator.data)
    limits = LimitWatch(health.names, health.lower, health.upper)
    interrupted = False
    root = robot.mj_body_id(robot.root_body)
    initial_height = float(simulator.data.xpos[root, 2])
    lowest_height = initial_height
    worst_friction = 0.0
    unilateral_ticks = 0
    friction_ticks = 0
    capture_margin = math.inf
    support_split = getattr(stack.controller, "_support_split", None)
    supports = stack.controller.supports
    support_travel = np.zeros(len(supports))
    ground = _GroundContacts(robot, support_bodies(robot, supports)) if robot.floating else None
    fell_at = None
    pushes = [_PushRecord(push, robot.mj_body_id(push.body)) for push in compiled.pushes]
    started = wall_clock.perf_counter()
    last_report = started
    done = 0
    try:
        for tick in range(ticks):
            if stop is not None and stop():
                interrupted = True
                break
            now = simulator.time
            q, v = simulator.state()
            if health.check_state(q, v, now):
                break
            limits.update(now, q[health.q_index])
            began = wall_clock.perf_counter()
            try:
                output = stack.tick(q, v, now)
            except np.linalg.LinAlgError as error:
                health.diverge(f"the controller failed ({error})", now)
                break
            tick_times[tick] = wall_clock.perf_counter() - began
            if health.check_torque(output, now):
                break
            if output.saturated.any():
                saturated_ticks += 1
            if output.bounds_active or output.saturated.any():
                constrained_ticks += 1
            if output.supports is not None:
                # A NaN (a support that does not push) is never the largest.
                for ratio in output.supports.friction_ratio.tolist():
                    if ratio > worst_friction:
                        worst_friction = ratio
                unilateral_ticks += int(output.supports.unilateral_violation.any())
                # A NaN compares false: a support that pulls is counted above, not here.
                friction_ticks += int(any(r > 1.0 for r in output.supports.friction_ratio.tolist()))
                if support_split is not None:
                    _, margin = support_split.capture_point(stack.state)
                    capture_margin = min(capture_margin, margin)
                for index, task in enumerate(supports):
                    # The support's error is its displacement from where it stood at the start.
                    moved = float(np.linalg.norm(output.evaluations[task.name].error[:3]))
                    support_travel[index] = max(support_travel[index], moved)
            if fell_at is None and ground is not None and ground.fallen(simulator.data):
                fell_at = now
            times.append(now)
            for behavior in series:
                evaluation = output.evaluations.get(behavior.name)
                behavior.errors.append(
                    math.nan if evaluation is None else float(np.linalg.norm(evaluation.error))
                )
            if sequence is not None:
                sequence.step(now, output, stack.state, simulator.data)
            if pushes:
                _apply_pushes(simulator, pushes, now)
            if observer is not None:
                observer(now, simulator, output)
            simulator.step(output.torque)
            done = tick + 1
            if health.check_simulator(simulator, now):
                break
            height = float(simulator.data.xpos[root, 2])
            lowest_height = min(lowest_height, height)
            if fell_at is None and robot.floating and height < FALLEN_HEIGHT * initial_height:
                fell_at = simulator.time
            if progress is not None and (wall := wall_clock.perf_counter()) - last_report > 0.1:
                last_report = wall
                progress(simulator.time, wall - started)
            if sequence is not None and sequence.finished:
                break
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
        "diverged": health.diverged_reason is not None,
        "diverged_reason": health.diverged_reason,
        "diverged_time_s": health.diverged_time,
        "fell": fell_at is not None,
        "fell_at_s": fell_at,
        "lowest_root_height_m": lowest_height,
        "interrupted": interrupted,
        "tick_time_us": {
            "median": float(np.median(measured)),
            "p99": float(np.percentile(measured, 99)),
        },
        "saturated_ticks": saturated_ticks,
        "saturated_fraction": saturated_ticks / done if done else 0.0,
        "constraint_active_fraction": constrained_ticks / done if done else 0.0,
        "joint_limit_violation_max": health.limit_violation,
        "joint_speed_max": health.fastest,
        "joint_limits_reached": limits.events(compiled.control_dt),
        "simulator_warnings": health.warnings.counts(simulator.data),
        "behaviors": [_behavior_metrics(behavior, compiled.control_dt) for behavior in series],
    }
    if robot.floating:
        metrics["supports"] = {
            "max_friction_ratio": worst_friction,
            "unilateral_violation_ticks": unilateral_ticks,
            "friction_violation_ticks": friction_ticks,
            # The capture point's smallest distance inside the support polygon's edge (negative:
            # it left the polygon, a push no controller that only moves the CoM absorbs).
            "capture_margin_min": capture_margin if math.isfinite(capture_margin) else None,
            "max_displacement_m": {
                task.name.removeprefix("support/"): float(travel)
                for task, travel in zip(supports, support_travel, strict=True)
            },
        }
    if pushes:
        metrics["pushes"] = [push.metrics(simulator.data) for push in pushes]
    if sequence is not None:
        reason = "diverged" if metrics["diverged"] else "interrupted" if interrupted else "duration"
        metrics.update(sequence.metrics(simulated, reason))
    return RunResult(metrics, times, series, interrupted)


# The root below this fraction of its initial height means the robot is down.
FALLEN_HEIGHT = 0.5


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


@dataclass
class _PushRecord:
    """A scheduled push and what it did: applied time and the pushed body's response."""

    push: Push
    body_id: int
    applied_ticks: int = 0
    start_position: np.ndarray | None = None
    start_velocity: np.ndarray | None = None
    end_velocity: np.ndarray | None = None
    largest_displacement: float = 0.0

    def update(self, data, now: float) -> bool:
        """Track the body at this tick; returns whether the push acts now."""
        active = self.push.active(now)
        if active:
            if self.start_position is None:
                self.start_position = data.xpos[self.body_id].copy()
                self.start_velocity = _body_velocity(data, self.body_id)
            self.applied_ticks += 1
        elif self.start_velocity is not None and self.end_velocity is None:
            self.end_velocity = _body_velocity(data, self.body_id)
        if self.start_position is not None:
            offset = data.xpos[self.body_id] - self.start_position
            self.largest_displacement = max(
                self.largest_displacement, float(np.linalg.norm(offset))
            )
        return active

    def metrics(self, data) -> dict:
        push = self.push
        change = None
        if self.start_velocity is not None:
            end = (
                self.end_velocity
                if self.end_velocity is not None
                else _body_velocity(data, self.body_id)
            )
            change = (end - self.start_velocity).tolist()
        return {
            "body": push.body,
            "force_N": push.force.tolist(),
            "start_s": push.start,
            "duration_s": push.duration,
            "applied_ticks": self.applied_ticks,
            "body_velocity_change_mps": change,
            "max_body_displacement_m": self.largest_displacement,
        }


def _body_velocity(data, body_id: int) -> np.ndarray:
    """Linear velocity of the body's frame origin in world axes [m/s]."""
    velocity = np.zeros(6)
    mujoco.mj_objectVelocity(data.model, data, mujoco.mjtObj.mjOBJ_BODY, body_id, velocity, 0)
    return velocity[3:]


def _apply_pushes(simulator: Simulator, pushes: list[_PushRecord], now: float) -> None:
    """Apply the pushes acting now (the runner is the only source of external forces)."""
    simulator.clear_wrenches()
    for record in pushes:
        if record.update(simulator.data, now):
            push = record.push
            simulator.add_force(push.body, push.force, push.point)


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


class _WarningTally:
    """MuJoCo's warnings counted over a run, per kind.

    MuJoCo counts each warning kind in ``data.warning``, but its automatic reset after a bad
    acceleration clears the other counts: the tally adds what each step raised.
    """

    def __init__(self, data) -> None:
        self.names = [mujoco.mjtWarning(index).name for index in range(len(data.warning))]
        self.seen = np.array(data.warning.number, dtype=int)
        self.totals = self.seen.copy()

    def update(self, data) -> list[str]:
        """Count the warnings raised since the last update; returns the kinds raised."""
        now = np.array(data.warning.number, dtype=int)
        # A count below the last one was reset: all of it is new.
        raised = np.where(now >= self.seen, now - self.seen, now)
        self.totals += raised
        self.seen = now
        return [self.names[index] for index in np.flatnonzero(raised)]

    def counts(self, data) -> dict[str, int]:
        self.update(data)
        return {
            name: int(count) for name, count in zip(self.names, self.totals, strict=True) if count
        }


class _RunHealth:
    """The checks that make a run `diverged`, and the joint figures measured on the way.

    A run diverges at the first tick whose state (q, v) or torque is not finite, whose step made
    MuJoCo warn of a bad value (`DIVERGENCE_WARNINGS`), or where a joint turns faster than its
    bound: the model's velocity limit, else `DEFAULT_JOINT_SPEED_LIMIT`.

    Attributes:
        diverged_reason: why the run diverged, None while it has not.
        diverged_time: simulation time of the tick that diverged [s].
        limit_violation: largest excursion of a joint past its range so far [rad or m].
        fastest: largest joint speed so far [rad/s or m/s].
    """

    def __init__(self, robot, data) -> None:
        joints = robot.joints
        self.names = [joint.name for joint in joints]
        self.q_index = np.array([joint.q_index for joint in joints], dtype=int)
        self.v_index = np.array([joint.v_index for joint in joints], dtype=int)
        self.lower = np.array([joint.lower for joint in joints], dtype=float)
        self.upper = np.array([joint.upper for joint in joints], dtype=float)
        limits = np.asarray(robot.model.velocityLimit, dtype=float)[self.v_index]
        given = np.isfinite(limits) & (limits > 0) & (limits < _UNSET_VELOCITY_LIMIT)
        self.speed_limits = np.where(given, limits, DEFAULT_JOINT_SPEED_LIMIT)
        self.warnings = _WarningTally(data)
        self.diverged_reason: str | None = None
        self.diverged_time: float | None = None
        self.limit_violation = 0.0
        self.fastest = 0.0

    def diverge(self, reason: str, time: float) -> bool:
        self.diverged_reason = reason
        self.diverged_time = time
        return True

    def check_state(self, q: np.ndarray, v: np.ndarray, time: float) -> bool:
        """Measure the state; whether it makes the run diverge."""
        if not (np.isfinite(q).all() and np.isfinite(v).all()):
            return self.diverge("the state (q, v) is not finite", time)
        if not self.names:
            return False
        positions = q[self.q_index]
        # Unlimited joints have infinite bounds: their excursion is never positive.
        excursion = np.maximum(self.lower - positions, positions - self.upper).max()
        self.limit_violation = max(self.limit_violation, float(excursion))
        speeds = np.abs(v[self.v_index])
        self.fastest = max(self.fastest, float(speeds.max()))
        over = speeds > self.speed_limits
        if over.any():
            index = int(np.argmax(np.where(over, speeds / self.speed_limits, 0.0)))
            return self.diverge(
                f"joint '{self.names[index]}' moves at {speeds[index]:.3g}, faster than its bound "
                f"{self.speed_limits[index]:g} (rad/s, or m/s for a slide joint)",
                time,
            )
        return False

    def check_torque(self, output: ControlOutput, time: float) -> bool:
        """Whether the controller's torque makes the run diverge (a NaN or an infinity)."""
        if np.isfinite(output.commanded).all() and np.isfinite(output.torque).all():
            return False
        return self.diverge("the controller's torque is not finite", time)

    def check_simulator(self, simulator: Simulator, time: float) -> bool:
        """Whether the step just taken made MuJoCo warn of a bad value (it then resets the
        state or zeroes the controls)."""
        bad = [name for name in self.warnings.update(simulator.data) if name in DIVERGENCE_WARNINGS]
        if not bad:
            return False
        return self.diverge(
            f"MuJoCo warned {', '.join(bad)} (a NaN, infinite or huge value; it resets the "
            "state or zeroes the controls) in the step from this time",
            time,
        )
