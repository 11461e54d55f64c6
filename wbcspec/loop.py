"""The run loop: a scenario simulated under a controller at the control rate, watched by
observers.

Each tick reads the simulator's state (q, v) at time t, computes the controller's torque there,
steps a sequence's phases and applies the pushes acting at t, shows the tick to the observers
(`Observer.on_tick`), then steps the simulator one control period with the torque held
(`Observer.on_step` after it). The loop stops early when the run diverges (`RunHealth`), when
a sequence has finished, when ``stop`` says so, or on Ctrl-C; the observers see the end in every
case (`Observer.on_end`). What a run measured is the observers' (`wbcspec.runner.RunMetrics`):
the loop itself keeps only what decides whether it goes on.
"""

from __future__ import annotations

import gc
import math
import time as wall_clock
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass

import mujoco
import numpy as np

from wbcspec.controller import ControlOutput, Stack
from wbcspec.joint_limits import LimitWatch
from wbcspec.scenario import Controller, PhaseDriver, Push, Scenario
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
class Tick:
    """One control tick, as the observers see it (before the simulator steps).

    Attributes:
        index: the tick's number, from 0.
        time: simulation time [s].
        q, v: the state the controller computed at (Pinocchio convention).
        output: the controller's output.
        compute_time: wall time the controller took [s].
    """

    index: int
    time: float
    q: np.ndarray
    v: np.ndarray
    output: ControlOutput
    compute_time: float


@dataclass
class Run:
    """A simulation under way, and at its end how far it got.

    Attributes:
        scenario: what is simulated.
        controller: the controller driving it.
        stack: the controller with the state it computes at (`stack.state`).
        simulator: the MuJoCo simulation.
        health: the divergence checks and the joint figures measured by them.
        sequence: a sequence's phases, None without phases.
        pushes: the scenario's pushes with what each did.
        ticks: ticks the scenario asks for.
        started: wall clock at the start (`time.perf_counter`) [s].
        done: ticks simulated (those whose step was taken).
        interrupted: stopped by Ctrl-C or by ``stop``.
        wall_time: wall time of the whole loop [s], set at the end.
    """

    scenario: Scenario
    controller: Controller
    stack: Stack
    simulator: Simulator
    health: RunHealth
    sequence: PhaseDriver | None
    pushes: list[PushRecord]
    ticks: int
    started: float
    done: int = 0
    interrupted: bool = False
    wall_time: float = 0.0

    @property
    def simulated(self) -> float:
        """Simulated time [s]: the ticks done times the control period."""
        return self.done * self.scenario.control_dt


class Observer:
    """Watches a run: the metrics, a recorder, a progress line. Every hook does nothing unless
    overridden; an observer reads the run, it never changes the simulation."""

    def on_start(self, run: Run) -> None:
        """Before the first tick, the simulator at the initial state."""

    def on_tick(self, run: Run, tick: Tick) -> None:
        """After the controller's tick, the sequence's step and the pushes, before the
        simulator steps with ``tick.output.torque``."""

    def on_step(self, run: Run) -> None:
        """After the simulator stepped without diverging (``run.simulator.time`` is the next
        tick's)."""

    def on_end(self, run: Run) -> None:
        """After the last tick, however the run ended (``run.wall_time`` is set)."""


class Hooks(Observer):
    """An observer made of functions: ``tick(run, tick)`` at every tick, before the simulator
    steps, and ``step(run)`` after every step; either may be left out."""

    def __init__(
        self,
        tick: Callable[[Run, Tick], None] | None = None,
        step: Callable[[Run], None] | None = None,
    ) -> None:
        self.tick = tick
        self.step = step

    def on_tick(self, run: Run, tick: Tick) -> None:
        if self.tick is not None:
            self.tick(run, tick)

    def on_step(self, run: Run) -> None:
        if self.step is not None:
            self.step(run)


def simulate(
    scenario: Scenario,
    controller: Controller,
    observers: Sequence[Observer] = (),
    stop: Callable[[], bool] | None = None,
) -> Run:
    """Simulate the scenario under the controller at the control rate.

    Args:
        scenario: what to simulate.
        controller: a controller built for the scenario's robot (and for its sequence's
            behaviors, when it has phases).
        observers: told of the start, of every tick and step, and of the end, in their order.
        stop: asked before every tick; True ends the run there as Ctrl-C does (`interrupted`).

    Returns:
        The run as it ended: a run stopped by divergence or Ctrl-C still returns what it
        simulated.
    """
    robot = scenario.robot
    stack = Stack(robot, controller)
    # A sequence sets its tasks' schedules phase by phase (`wbcspec.sequence`).
    sequence = scenario.sequence(controller) if scenario.sequence is not None else None
    simulator = Simulator(robot, substeps=scenario.substeps)
    simulator.reset(scenario.initial_q, scenario.initial_v)
    health = RunHealth(robot, simulator.data)
    pushes = [PushRecord(push, robot.mj_body_id(push.body)) for push in scenario.pushes]
    run = Run(
        scenario,
        controller,
        stack,
        simulator,
        health,
        sequence,
        pushes,
        scenario.ticks,
        wall_clock.perf_counter(),
    )
    for observer in observers:
        observer.on_start(run)
    # The hooks an observer overrides, looked up once: the base class's do nothing.
    on_tick = [o.on_tick for o in observers if type(o).on_tick is not Observer.on_tick]
    on_step = [o.on_step for o in observers if type(o).on_step is not Observer.on_step]
    # The per-tick calls bound once (an attribute lookup each is a tenth of a microsecond).
    clock = wall_clock.perf_counter
    state, compute, step = simulator.state, stack.tick, simulator.step
    check_state, check_torque = health.check_state, health.check_torque
    check_simulator = health.check_simulator
    try:
        with steady_collector():
            for index in range(run.ticks):
                if stop is not None and stop():
                    run.interrupted = True
                    break
                now = simulator.time
                q, v = state()
                # Also watches the joints' limits (`RunHealth.limits`).
                if check_state(q, v, now):
                    break
                began = clock()
                try:
                    output = compute(q, v, now)
                except np.linalg.LinAlgError as error:
                    health.diverge(f"the controller failed ({error})", now)
                    break
                compute_time = clock() - began
                if check_torque(output, now):
                    break
                if sequence is not None:
                    sequence.step(now, output, stack.state, simulator.data)
                if pushes:
                    _apply_pushes(simulator, pushes, now)
                tick = Tick(index, now, q, v, output, compute_time)
                for hook in on_tick:
                    hook(run, tick)
                step(output.torque)
                run.done = index + 1
                if check_simulator(simulator, now):
                    break
                for hook in on_step:
                    hook(run)
                if sequence is not None and sequence.finished:
                    break
    except KeyboardInterrupt:
        run.interrupted = True
    run.wall_time = wall_clock.perf_counter() - run.started
    for observer in observers:
        observer.on_end(run)
    return run


def vector_norm(vector: np.ndarray) -> float:
    """``np.linalg.norm`` of a vector: what it computes for a 1-D float array (√(x · x) of the
    flattened array), without its checks and dispatch (a microsecond a call, some per tick);
    anything else goes to it."""
    if isinstance(vector, np.ndarray) and vector.ndim == 1 and vector.dtype == np.float64:
        flat = vector.ravel(order="K")
        return math.sqrt(flat.dot(flat))
    return float(np.linalg.norm(vector))


@contextmanager
def steady_collector() -> Iterator[None]:
    """Python's cyclic garbage collector kept out of a timed loop, restored after it (also on an
    exception or Ctrl-C).

    `gc.freeze` moves every object made so far (the modules, the models, the controller) out of
    the collector's generations, so that a collection walks only what was made after it; the
    automatic collector is off meanwhile, so that no collection (a full one walks some 10⁵
    objects, milliseconds) lands inside a tick. A tick frees its temporaries by reference
    counting and makes no reference cycles (measured on the shipped files: the objects a
    collection finds after a run are the same few hundred, made while setting it up, whatever
    its length), so nothing accumulates while the collector is off.
    """
    enabled = gc.isenabled()
    gc.freeze()
    gc.disable()
    try:
        yield
    finally:
        gc.unfreeze()
        if enabled:
            gc.enable()


@dataclass
class PushRecord:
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
            self.largest_displacement = max(self.largest_displacement, vector_norm(offset))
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


def _apply_pushes(simulator: Simulator, pushes: list[PushRecord], now: float) -> None:
    """Apply the pushes acting now (the loop is the only source of external forces)."""
    simulator.clear_wrenches()
    for record in pushes:
        if record.update(simulator.data, now):
            push = record.push
            simulator.add_force(push.body, push.force, push.point)


class _WarningTally:
    """MuJoCo's warnings counted over a run, per kind.

    MuJoCo counts each warning kind in ``data.warning``, but its automatic reset after a bad
    acceleration clears the other counts: the tally adds what each step raised.
    """

    def __init__(self, data) -> None:
        self.names = [mujoco.mjtWarning(index).name for index in range(len(data.warning))]
        self.seen = np.array(data.warning.number, dtype=int)
        self.totals = self.seen.copy()
        # The counts as a live view of the data's memory, and their bytes at the last update:
        # a step that raised nothing leaves them unchanged, which one comparison of bytes tells.
        self.data = data
        self.live = data.warning.number
        self.seen_bytes = self.live.tobytes()

    def update(self, data) -> list[str]:
        """Count the warnings raised since the last update; returns the kinds raised."""
        if data is self.data:
            counts = self.live.tobytes()
            if counts == self.seen_bytes:
                return []
            self.seen_bytes = counts
        else:
            self.seen_bytes = b""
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


class RunHealth:
    """The checks that make a run `diverged`, and the joint figures measured on the way.

    A run diverges at the first tick whose state (q, v) or torque is not finite, whose step made
    MuJoCo warn of a bad value (`DIVERGENCE_WARNINGS`), or where a joint turns faster than its
    bound: the model's velocity limit, else `DEFAULT_JOINT_SPEED_LIMIT`.

    Attributes:
        diverged_reason: why the run diverged, None while it has not.
        diverged_time: simulation time of the tick that diverged [s].
        limit_violation: largest excursion of a joint past its range so far [rad or m].
        fastest: largest joint speed so far [rad/s or m/s].
        limits: when each joint reached a limit of its range (updated by the loop).
        warnings: MuJoCo's warnings over the run.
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
        self.limits = LimitWatch(self.names, self.lower, self.upper)
        self.diverged_reason: str | None = None
        self.diverged_time: float | None = None
        self.limit_violation = 0.0
        self.fastest = 0.0
        # Per tick: the joints' coordinates as slices where they are contiguous (views, no
        # copy); the limits as two rows, so that one subtraction gives both sides' distances;
        # the smallest speed bound, below which no joint is over its own.
        self._q_joints = _as_slice(self.q_index)
        self._v_joints = _as_slice(self.v_index)
        self._bounds = np.vstack((self.lower, self.upper))
        self._slowest_bound = float(self.speed_limits.min()) if self.names else math.inf

    def diverge(self, reason: str, time: float) -> bool:
        self.diverged_reason = reason
        self.diverged_time = time
        return True

    def check_state(self, q: np.ndarray, v: np.ndarray, time: float) -> bool:
        """Measure the state and watch the joints' limits (`limits`); whether the state makes
        the run diverge (the limits are not watched on a tick that does)."""
        if not _all_finite(q, v):
            return self.diverge("the state (q, v) is not finite", time)
        if not self.names:
            return False
        positions = q[self._q_joints]
        # Rows lower − q and upper − q: the excursion past the range is the larger of
        # lower − q and −(upper − q) = q − upper (negation is exact). Unlimited joints have
        # infinite bounds: their excursion is never positive.
        distances = self._bounds - positions
        excursion = max(float(distances[0].max()), -float(distances[1].min()))
        if excursion > self.limit_violation:
            self.limit_violation = excursion
        speeds = np.abs(v[self._v_joints])
        fastest = float(speeds.max())
        if fastest > self.fastest:
            self.fastest = fastest
        if fastest > self._slowest_bound:
            over = speeds > self.speed_limits
            if over.any():
                index = int(np.argmax(np.where(over, speeds / self.speed_limits, 0.0)))
                return self.diverge(
                    f"joint '{self.names[index]}' moves at {speeds[index]:.3g}, faster than its "
                    f"bound {self.speed_limits[index]:g} (rad/s, or m/s for a slide joint)",
                    time,
                )
        self.limits.update(time, positions, excursion)
        return False

    def check_torque(self, output: ControlOutput, time: float) -> bool:
        """Whether the controller's torque makes the run diverge (a NaN or an infinity)."""
        if _all_finite(output.commanded, output.torque):
            return False
        return self.diverge("the controller's torque is not finite", time)

    def check_simulator(self, simulator: Simulator, time: float) -> bool:
        """Whether the step just taken made MuJoCo warn of a bad value (it then resets the
        state or zeroes the controls)."""
        raised = self.warnings.update(simulator.data)
        if not raised:
            return False
        bad = [name for name in raised if name in DIVERGENCE_WARNINGS]
        if not bad:
            return False
        return self.diverge(
            f"MuJoCo warned {', '.join(bad)} (a NaN, infinite or huge value; it resets the "
            "state or zeroes the controls) in the step from this time",
            time,
        )


def _all_finite(first: np.ndarray, second: np.ndarray) -> bool:
    """Whether every element of both vectors is finite."""
    return bool(np.isfinite(first).all() and np.isfinite(second).all())


def _as_slice(index: np.ndarray) -> slice | np.ndarray:
    """The index array as the slice it is when its entries are consecutive (indexing by a slice
    is a view, by an array a copy), else the array itself."""
    if len(index) and np.array_equal(index, np.arange(index[0], index[0] + len(index))):
        return slice(int(index[0]), int(index[0]) + len(index))
    return index
