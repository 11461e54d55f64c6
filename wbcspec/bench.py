"""Benchmark of the controller tick against the Pinocchio calls it cannot avoid, and of the ticks
of whole runs (the multitask files, whose barrier rows blend in and out for much of the run)."""

from __future__ import annotations

import copy
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin

from wbcspec.bounds import BoundSettings
from wbcspec.controller import ControllerSettings, Level, PrioritizedController
from wbcspec.controller_names import ControllerName
from wbcspec.core import DEFAULT_CORE, CoreName, compiled
from wbcspec.loop import Observer, Run, simulate
from wbcspec.loop import Tick as LoopTick
from wbcspec.qp_controllers import QP_CONTROLLERS
from wbcspec.robot import BaseType, load_robot
from wbcspec.scenario import DEFAULT_CONTACTS, Controller, Scenario
from wbcspec.state import RobotState
from wbcspec.supports import support_frame_id
from wbcspec.tasks import ComTask, PointTask, PoseTask, PostureTask, Task
from wbcspec.trajectories import Constant, Hold


def _percentiles(samples: np.ndarray) -> dict[str, float]:
    return {"median": float(np.median(samples)), "p99": float(np.percentile(samples, 99))}


def benchmark_tick(
    base: BaseType = "fixed",
    ticks: int = 3000,
    seed: int = 0,
    controller_name: ControllerName = "dynamically_consistent",
    core: CoreName = DEFAULT_CORE,
) -> dict:
    """Time the 4-level stack (both hands, CoM, joint posture) on the bundled humanoid.

    The state is the `stand` keyframe perturbed by a seeded 0.1 rad / 0.5 rad/s, so that every
    level has work to do; the supports on a floating base are both feet.

    Args:
        base: "fixed" or "floating".
        ticks: timed ticks (after 200 of warm-up).
        seed: seed of the perturbation.
        controller_name: the controller timed (any of `wbcspec.controller_names.CONTROLLERS`).
        core: the numeric core of the paper's controllers (`wbcspec.core`); the other one is
            timed too when the compiled core is built (``other_core``: its ticks in turn with
            the floor after this core's, and its ratio to that floor).

    Returns:
        ``{"tick_us": {"median", "p99"}, "dynamics_floor_us", "ratio", "nv", "levels",
        "controller"}``; the
        floor is the median of the Pinocchio calls alone (mass matrix, bias, kinematics,
        Jacobians and drifts of the tasks' frames), timed in turn with the tick so that both
        run in the same conditions, as the tick's own Pinocchio calls do (data the tick's
        other work evicted from the caches). Also ``dynamics_floor_isolated_us`` and
        ``ratio_isolated``: the floor timed on its own, back to back, with every cache warm
        (the lower bound).
    """
    robot = load_robot("humanoid", base)
    rng = np.random.default_rng(seed)
    q, v = robot.keyframe("stand")
    joints = list(robot.joints)
    q_joint = [joint.q_index for joint in joints]
    q[q_joint] += rng.uniform(-0.1, 0.1, len(joints))
    v = rng.uniform(-0.5, 0.5, robot.nv)
    gains: dict[str, Any] = {"stiffness": 100.0, "damping": 20.0}
    hands = [
        PointTask(side, robot.frame_id(side), target=Hold(), **gains)
        for side in ("left_hand", "right_hand")
    ]
    levels = [
        Level(0, [hands[0]]),
        Level(1, [hands[1]]),
        Level(2, [ComTask("com", target=Hold(), **gains)]),
        Level(
            3,
            [
                PostureTask(
                    "posture",
                    q_joint,
                    [joint.v_index for joint in joints],
                    robot.nv,
                    target=Hold(),
                    **gains,
                )
            ],
        ),
    ]
    supports: list[Task] = []
    if robot.floating:
        supports = [
            PoseTask(f"support/{foot}", robot.frame_id(foot), target=Hold(), **gains)
            for foot in DEFAULT_CONTACTS
        ]
    if controller_name in QP_CONTROLLERS:
        controller = QP_CONTROLLERS[controller_name](robot, levels, supports=supports)
    else:
        controller = PrioritizedController(
            robot,
            levels,
            controller_name,
            supports=supports,
            settings=ControllerSettings(core=core),
        )
    state = RobotState(robot, core=core)
    frames = [robot.frame_id(name) for name in ("left_hand", "right_hand")]
    frames += [support_frame_id(task) for task in supports]

    def tick() -> None:
        state.update(q, v, 0.01)
        controller.compute(state)

    # The other core on the same stack (its own copy of the tasks and its own state), timed in
    # turn with the floor after this one: each core's ticks see only the floor's calls between
    # them, as a tick sees the rest of a control loop, not the other core's.
    other_tick: Callable[[], None] | None = None
    other_core: CoreName = "numpy" if core == "compiled" else "compiled"
    if controller_name not in QP_CONTROLLERS and compiled is not None:
        other_state = RobotState(robot, core=other_core)
        other = PrioritizedController(
            robot,
            copy.deepcopy(levels),
            controller_name,
            supports=copy.deepcopy(supports),
            settings=ControllerSettings(core=other_core),
        )

        def timed_other() -> None:
            other_state.update(q, v, 0.01)
            other.compute(other_state)

        other_tick = timed_other

    model, data = robot.model, state.data

    def floor() -> None:
        pin.crba(model, data, q)
        pin.nonLinearEffects(model, data, q, v)
        pin.forwardKinematics(model, data, q, v, np.zeros(robot.nv))
        pin.computeJointJacobians(model, data)
        pin.updateFramePlacements(model, data)
        pin.centerOfMass(model, data, pin.KinematicLevel.ACCELERATION, False)
        pin.jacobianCenterOfMass(model, data, False)
        for frame in frames:
            pin.getFrameJacobian(model, data, frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            pin.getFrameClassicalAcceleration(
                model, data, frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
            )

    tick_samples, floor_samples = _time_in_turn((tick, floor), ticks)
    isolated_floor = float(np.median(_time_in_turn((floor,), ticks)))
    # The paper's controllers: what their bounded solve costs (the QP controllers have theirs in
    # every tick).
    bounds = (
        None
        if controller_name in QP_CONTROLLERS
        else _bounds_cost(robot, levels, supports, state, q, v, ticks, floor)
    )
    tick_stats = _percentiles(tick_samples)
    dynamics_floor = float(np.median(floor_samples))
    other_stats = None
    if other_tick is not None:
        other_samples, other_floor = _time_in_turn((other_tick, floor), ticks)
        other_tick_stats = _percentiles(other_samples)
        other_stats = {
            "core": other_core,
            "tick_us": other_tick_stats,
            "dynamics_floor_us": float(np.median(other_floor)),
            "ratio": other_tick_stats["median"] / float(np.median(other_floor)),
        }
    return {
        "base": base,
        "controller": controller_name,
        "core": core if controller_name not in QP_CONTROLLERS else None,
        "tick_us": tick_stats,
        "dynamics_floor_us": dynamics_floor,
        "ratio": tick_stats["median"] / dynamics_floor,
        "dynamics_floor_isolated_us": isolated_floor,
        "ratio_isolated": tick_stats["median"] / isolated_floor,
        "nv": robot.nv,
        "levels": len(levels) + (1 if supports else 0),
        "bounds": bounds,
        "other_core": other_stats,
    }


def _bounds_cost(robot, levels, supports, state, q, v, ticks: int, floor) -> dict:
    """What the torque and joint bounds (`wbcspec.bounds`) cost per tick [µs, median and p99].

    ``unchecked``: the bench's stack without the bounds (the paper's torque alone); the bench's
    own tick is the same stack with the bounds checked and, at its state, none reached.
    ``active``: the same stack with the posture 1000 times stiffer, whose torque breaks the
    actuators' limits, so that every tick solves the bounded hierarchy. Each is timed in turn
    with the floor, as the bench's tick is (not with the other, whose cache traffic would be
    in its figures).
    """
    paper = PrioritizedController(
        robot,
        levels,
        supports=supports,
        settings=ControllerSettings(bounds=BoundSettings(enforce=False), core=state.core),
    )
    stiff_posture = levels[-1].tasks[0]
    stiff = PostureTask(
        "posture",
        stiff_posture.q_indices,
        stiff_posture.v_indices,
        robot.nv,
        # The joints' zeros, away from the bench's state: an error for the stiff posture.
        target=Constant(np.zeros(len(stiff_posture.q_indices))),
        stiffness=1000.0 * stiff_posture.stiffness,
        damping=math.sqrt(1000.0) * stiff_posture.damping,
        max_speed=math.inf,
    )
    bounded = PrioritizedController(
        robot,
        [*levels[:-1], Level(levels[-1].priority, [stiff])],
        supports=supports,
        settings=ControllerSettings(core=state.core),
    )
    active = [0, 0]

    def tick(controller, index: int) -> None:
        state.update(q, v, 0.01)
        active[index] += controller.compute(state).bounds_active

    unchecked = _time_in_turn((lambda: tick(paper, 0), floor), ticks)[0]
    active_samples = _time_in_turn((lambda: tick(bounded, 1), floor), ticks)[0]
    return {
        "unchecked_us": _percentiles(unchecked),
        "active_us": _percentiles(active_samples),
        # Ticks (warm-up included) on which the stiff stack's torque or joint bounds acted.
        "active_fraction": active[1] / (200 + ticks),
    }


def _time_in_turn(functions, count: int) -> np.ndarray:
    """Per-call times [µs] of functions called in turn, one row each, so that all of them see
    the same machine (a shared machine's speed drifts over a run of seconds); one function is
    timed back to back."""
    for _ in range(200):
        for function in functions:
            function()
    samples = np.empty((len(functions), count))
    clock = time.perf_counter
    for index in range(count):
        for row, function in enumerate(functions):
            began = clock()
            function()
            samples[row, index] = clock() - began
    return samples * 1e6


class _TickTimes(Observer):
    """Per tick its compute time [µs] and the stacks its descent solved."""

    def __init__(self) -> None:
        self.times: list[float] = []
        self.stacks: list[int] = []

    def on_tick(self, run: Run, tick: LoopTick) -> None:
        self.times.append(tick.compute_time * 1e6)
        self.stacks.append(tick.output.stacks)


def benchmark_run(scenario: Scenario, controller: Controller) -> dict:
    """Simulate a scenario (no recording, no metrics) and time its controller's ticks.

    Returns:
        ``{"ticks", "real_time_factor", "tick_us": {"median", "p99"}, "by_stacks"}``:
        the simulated over the wall time of the whole loop (simulator and checks included),
        and per count of stacks the ticks descended (1, or 2^m while m behaviors or barrier rows
        blend) ``{"ticks", "median_us", "cost"}``, the cost the median over the one-stack
        ticks' median (the blend's cost; None without one-stack ticks).
    """
    times = _TickTimes()
    run = simulate(scenario, controller, [times])
    samples, stacks = np.array(times.times), np.array(times.stacks)
    plain = samples[stacks == 1]
    plain_median = float(np.median(plain)) if len(plain) else None
    by_stacks = {}
    for count in sorted(set(stacks.tolist())):
        median = float(np.median(samples[stacks == count]))
        by_stacks[str(count)] = {
            "ticks": int(np.sum(stacks == count)),
            "median_us": median,
            "cost": None if plain_median is None else median / plain_median,
        }
    return {
        "ticks": len(samples),
        "real_time_factor": run.simulated / run.wall_time if run.wall_time > 0 else None,
        "tick_us": _percentiles(samples),
        "by_stacks": by_stacks,
    }
