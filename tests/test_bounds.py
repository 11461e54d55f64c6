"""The bounds inside the hierarchy (`wbcspec.bounds`): exact where no bound acts, the priorities
kept where one does, and files that ask the impossible run calmly.

Notation as in tests/test_controller.py: v̇ = A⁻¹ (Γ − h) with Γ the commanded torque.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from wbcspec.behavior_file.compiler import compile_behavior
from wbcspec.bounds import BoundSettings, JointBounds
from wbcspec.controller import ControllerSettings, Level, PrioritizedController
from wbcspec.loop import Hooks, Run, Tick, simulate
from wbcspec.runner import run_behavior
from wbcspec.scenario import Scenario
from wbcspec.state import RobotState
from wbcspec.tasks import PointTask, PostureTask
from wbcspec.trajectories import Constant, Hold

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = Path(__file__).resolve().parent / "limits"
PAPER = ControllerSettings(bounds=BoundSettings(enforce=False))


def test_a_joint_running_at_its_limit_is_braked_and_a_joint_past_it_brought_back(helpers):
    robot = helpers.robot("humanoid", "fixed")
    bounds = JointBounds(robot, 1e-3, BoundSettings())
    state = RobotState(robot)
    q, v = robot.keyframe("stand")
    index = bounds.names.index("left_elbow")
    joint = robot.joint("left_elbow")
    settings = bounds.settings
    # At the margin and moving towards the limit: the bound asks for braking.
    q[joint.q_index] = joint.upper - settings.joint_margin
    v[joint.v_index] = 1.0
    state.update(q, v)
    lower, upper = bounds.acceleration_bounds(state)
    assert lower[index] <= upper[index] < 0.0
    # Past the margin at rest: it must come back (a negative acceleration at most).
    q[joint.q_index] = joint.upper - 0.5 * settings.joint_margin
    v[joint.v_index] = 0.0
    state.update(q, v)
    lower, upper = bounds.acceleration_bounds(state)
    assert upper[index] < 0.0 and lower[index] <= upper[index]
    # Far from its limits and slow: the bound is thousands of rad/s², inactive.
    q, v = robot.keyframe("stand")
    state.update(q, v)
    lower, upper = bounds.acceleration_bounds(state)
    assert np.all(upper > 1e3) and np.all(lower < -1e3)
    # At the speed limit, no faster.
    v[joint.v_index] = settings.max_joint_speed
    state.update(q, v)
    _, upper = bounds.acceleration_bounds(state)
    assert upper[index] <= 0.0


def saturating_stack(robot, settings=None):
    """A reachable hand above a posture so stiff that its torque exceeds the actuators' limits."""
    hand = PointTask(
        "hand", robot.frame_id("left_hand"), stiffness=400.0, damping=40.0, target=Hold()
    )
    posture = PostureTask(
        "posture",
        np.array([joint.q_index for joint in robot.joints]),
        np.array([joint.v_index for joint in robot.joints]),
        robot.nv,
        stiffness=1e5,
        damping=600.0,
        target=Constant(np.zeros(len(robot.joints))),
        max_speed=float("inf"),
    )
    levels = [Level(0, [hand]), Level(1, [posture])]
    return PrioritizedController(robot, levels, settings=settings)


def test_a_bound_forced_by_a_lower_level_leaves_the_higher_level_exact(helpers):
    """The posture alone breaks the torque limits: the bounded torque meets them, and the hand
    above keeps exactly the acceleration it commands (what the posture loses, it loses alone)."""
    robot = helpers.robot("humanoid", "fixed")
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, v = helpers.near_keyframe(robot, rng, spread=0.05, speed=0.2)
        state = RobotState(robot)
        state.update(q, v)
        paper = saturating_stack(robot, PAPER).compute(state)
        bounded_controller = saturating_stack(robot)
        output = bounded_controller.compute(state)
        assert paper.saturated.any(), "the posture must break a torque limit"
        assert output.bounds_active and not output.saturated.any()
        limits = robot.torque_limits
        assert np.all(np.abs(output.commanded) <= limits * (1 + 1e-6) + 1e-9)
        inverse = state.inverse_mass_matrix
        hand = output.evaluations["hand"]
        acceleration = hand.jacobian @ inverse @ (output.commanded - state.bias) + hand.drift
        scale = np.linalg.norm(hand.command) + np.linalg.norm(hand.drift) + 1.0
        assert np.linalg.norm(acceleration - hand.command) <= 1e-6 * scale
        # The posture gives way: its acceleration is farther from its command than under the
        # paper's (unclipped, over-limit) torque, which realizes as much of it as the hand allows.
        posture = output.evaluations["posture"]
        missed = [
            np.linalg.norm(
                posture.jacobian @ inverse @ (torque - state.bias) + posture.drift - posture.command
            )
            for torque in (output.commanded, paper.commanded)
        ]
        assert missed[0] > 1.01 * missed[1]


def lockstep(compiled, ticks):
    """Runs the file with the bounds, computing the paper's torque at every same state.

    Returns per tick (bounds active, bounded torque, paper torque).
    """
    robot = compiled.robot
    bounded = compiled.build_controller()
    paper = compiled.build_controller(
        settings=dataclasses.replace(bounded.settings, bounds=BoundSettings(enforce=False))
    )
    paper_state = RobotState(robot)
    rows = []

    def ticked(run: Run, tick: Tick) -> None:
        paper_state.update(tick.q, tick.v, tick.time)
        without = paper.compute(paper_state)
        rows.append((tick.output.bounds_active, tick.output.torque, without.torque))

    # No sequence steps the phases: the paper's controller beside the loop's has no driver, both
    # hold their behaviors' first versions.
    scenario = dataclasses.replace(compiled.scenario, sequence=None)
    run = simulate(scenario.with_duration(ticks * compiled.control_dt), bounded, [Hooks(ticked)])
    assert run.done == ticks, run.health.diverged_reason
    return rows


SHIPPED = sorted(str(path.relative_to(ROOT)) for path in (ROOT / "behaviors").glob("*/*.yaml"))


@pytest.mark.slow
@pytest.mark.parametrize("name", SHIPPED)
def test_where_no_bound_acts_the_torque_is_the_papers(name):
    """On the shipped files, every tick with no bound active gives the paper's torque."""
    compiled = compile_behavior(ROOT / name)
    rows = lockstep(compiled, 300)
    inactive = [row for row in rows if not row[0]]
    assert inactive, "some ticks must have no bound active"
    for _, torque, reference in inactive:
        scale = np.abs(reference).max() + 1.0
        assert np.abs(torque - reference).max() <= 1e-9 * scale


def scenario_metrics(name):
    """Runs one of the files that ask the impossible; joint figures measured here."""
    compiled = compile_behavior(SCENARIOS / name)
    robot = compiled.robot
    lower, upper = robot.joint_limit_arrays()
    q_indices = [joint.q_index for joint in robot.joints]
    v_indices = [joint.v_index for joint in robot.joints]
    figures = {"excursion": 0.0, "speed": 0.0, "saturated": 0, "ticks": 0}

    def observe(now, simulator, output):
        q, v = simulator.state()
        joints = q[q_indices]
        excursion = max(float(np.max(joints - upper)), float(np.max(lower - joints)), 0.0)
        figures["excursion"] = max(figures["excursion"], excursion)
        if now > 0.2:
            figures["speed"] = max(figures["speed"], float(np.max(np.abs(v[v_indices]))))
        figures["saturated"] += int(output.saturated.any())
        figures["ticks"] += 1

    result = run_behavior(compiled, observer=observe)
    errors = {series.name: np.array(series.errors) for series in result.behaviors}
    return result.metrics, errors, figures


@pytest.mark.slow
@pytest.mark.parametrize(
    "name",
    [
        "out_of_reach.yaml",
        "through_box.yaml",
        "hands_held_effort.yaml",
        "tight_margin.yaml",
        "many_stiff.yaml",
        "fast_sine.yaml",
    ],
)
def test_a_file_that_asks_the_impossible_stays_calm(name):
    metrics, errors, figures = scenario_metrics(name)
    assert not metrics["diverged"]
    assert figures["excursion"] <= 0.01, f"a joint {figures['excursion']:.3f} rad past its range"
    assert figures["speed"] < 10.0, f"a joint at {figures['speed']:.1f} rad/s"
    assert figures["saturated"] <= 0.1 * figures["ticks"]
    if name == "hands_held_effort.yaml":
        assert errors["left_hand"].max() <= 2e-3 and errors["right_hand"].max() <= 2e-3
    if name == "through_box.yaml":
        # The barrier's error is its depth into the 4 cm threshold: the box itself is 4 cm in.
        assert errors["clear_box"].max() <= 0.04 + 0.005
    if name == "out_of_reach.yaml":
        reach = errors["reach"]
        # It decreases to a plateau and stays there.
        plateau = reach[-1000:]
        assert plateau.max() - plateau.min() <= 0.01 * plateau.mean()
        assert reach[0] > 2.0 * plateau.mean()


@pytest.mark.parametrize("seed", range(6))
def test_random_stacks_where_no_bound_acts_give_the_papers_torque(humanoid_fixed, helpers, seed):
    """Random stacks run with the bounds; the paper's controller over the same tasks, at every
    same state, gives the same torque on every tick where no bound is reached."""
    from test_controller import random_stack

    robot = humanoid_fixed
    rng = np.random.default_rng(2000 + seed)
    bounded = random_stack(robot, helpers, rng)
    paper = PrioritizedController(
        robot, bounded.levels, controller=bounded.controller, settings=PAPER
    )
    compared = [0]

    def ticked(run: Run, tick: Tick) -> None:
        if not tick.output.bounds_active:
            reference = paper.compute(run.stack.state).torque
            scale = np.abs(reference).max() + 1.0
            assert np.abs(tick.output.torque - reference).max() <= 1e-9 * scale
            compared[0] += 1

    q, v = helpers.near_keyframe(robot, rng, spread=0.05, speed=0.2)
    timestep = robot.mj_model.opt.timestep
    simulate(Scenario(robot, q, v, timestep, 1, 300 * timestep), bounded, [Hooks(ticked)])
    assert compared[0] > 0
