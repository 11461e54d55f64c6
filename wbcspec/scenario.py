"""A scenario: what one simulation runs, between a behavior file and the run loop.

The robot, its initial state, the control period and the simulator steps in it, the supports a
floating base stands on, the pushes, the duration, and a sequence's phases. The file layer
(`wbcspec.behavior_file`) compiles a file into one (`CompiledBehavior.scenario`);
`wbcspec.runner.simulate` runs one under a controller; a test builds one directly
(`Scenario.at_keyframe`). Nothing here reads a behavior file.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import mujoco
import numpy as np

from wbcspec.controller import ControlOutput, PrioritizedController
from wbcspec.qp_controllers import QPController
from wbcspec.robot import Robot
from wbcspec.state import RobotState

Controller = PrioritizedController | QPController
"""The controllers a scenario runs under: the paper's two and the QP formulations."""

PUSH_TIME_TOLERANCE = 1e-9
"""[s]"""

# The supports of a floating base whose file names no `contacts`.
DEFAULT_CONTACTS = ("left_foot", "right_foot")


@dataclass(frozen=True)
class Push:
    """An external force on a body over a time window.

    Attributes:
        body: the pushed body.
        force: force in world axes [N].
        start: when it starts [s].
        duration: how long it acts [s].
        point: point of application in the body's frame [m].
    """

    body: str
    force: np.ndarray
    start: float
    duration: float
    point: np.ndarray

    def active(self, time: float) -> bool:
        """Whether the push acts at ``time`` [s]: start included, end excluded.

        Times are compared to within a nanosecond, so that a simulated clock summing its steps
        gives the push exactly duration / step ticks.
        """
        return (
            self.start - PUSH_TIME_TOLERANCE
            <= time
            < self.start + self.duration - (PUSH_TIME_TOLERANCE)
        )


class PhaseDriver(Protocol):
    """A sequence's phases during one run (`wbcspec.sequence.SequenceRun`): stepped after every
    controller tick, before the simulator steps; the run ends when it has `finished`."""

    finished: bool

    def step(self, time: float, output: ControlOutput, state: RobotState, data) -> None: ...

    def metrics(self, end_time: float, reason: str) -> dict: ...


def frame_body(robot: Robot, frame: str) -> int:
    """MuJoCo body carrying a frame: a site's body, or the body of the frame's name."""
    model = robot.mj_model
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, frame)
    if site >= 0:
        return int(model.site_bodyid[site])
    return robot.mj_body_id(frame)


@dataclass(frozen=True, eq=False)
class Scenario:
    """What one simulation runs, whatever controller runs it.

    Attributes:
        robot: the robot (its MuJoCo model is simulated, its Pinocchio model controlled).
        initial_q, initial_v: the state at time 0 (Pinocchio convention).
        control_dt: the control period [s]: ``substeps`` simulator steps.
        substeps: simulator steps per control period.
        duration: simulated time [s]; the run has ``round(duration / control_dt)`` ticks (at
            least one).
        pushes: external forces, applied by the run loop.
        supports: the frames a floating base stands on: their bodies touching the ground is
            standing, any other robot body touching it is a fall.
        sequence: for a file with phases, makes the run's `PhaseDriver` for its controller.
        source: where the scenario comes from (the behavior file), named in the metrics.
    """

    robot: Robot
    initial_q: np.ndarray
    initial_v: np.ndarray
    control_dt: float
    substeps: int
    duration: float
    pushes: tuple[Push, ...] = ()
    supports: tuple[str, ...] = ()
    sequence: Callable[[Controller], PhaseDriver] | None = None
    source: str = ""

    @classmethod
    def at_keyframe(
        cls,
        robot: Robot,
        keyframe: str,
        duration: float,
        substeps: int = 1,
        supports: tuple[str, ...] = (),
    ) -> Scenario:
        """The robot started in a keyframe of its model (its q and v), run for `duration` [s] at
        a control period of `substeps` of the model's simulator steps."""
        q, v = robot.keyframe(keyframe)
        timestep = float(robot.mj_model.opt.timestep)
        return cls(robot, q, v, substeps * timestep, substeps, duration, supports=supports)

    @property
    def ticks(self) -> int:
        """Control ticks in `duration`."""
        return max(1, round(self.duration / self.control_dt))

    def with_duration(self, duration: float) -> Scenario:
        """The same scenario run for another simulated time [s]."""
        return dataclasses.replace(self, duration=duration)

    def support_bodies(self) -> list[int]:
        """MuJoCo bodies of the supports, in their order."""
        return [frame_body(self.robot, frame) for frame in self.supports]
