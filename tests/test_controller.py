"""Properties of the prioritized controller (Khatib, Sentis, Park & Warren 2004) on the humanoid.

Notation: A mass matrix, h bias, Γ_k the generalized force of level k (`LevelDiagnostics.torque`),
v̇ = A⁻¹ (Γ − h) with Γ the commanded (unsaturated) torque. The fixed-base humanoid is used
throughout, so every coordinate is actuated and Γ is realized exactly in simulation unless it
saturates.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wbcspec.bounds import BoundSettings
from wbcspec.control import kernels
from wbcspec.control.descent import Carried, Hierarchy, LeadingLevels
from wbcspec.controller import ControllerSettings, Level, PrioritizedController
from wbcspec.loop import Hooks, Run, Tick, simulate
from wbcspec.scenario import Scenario
from wbcspec.state import RobotState
from wbcspec.tasks import (
    ComTask,
    JointLimitTask,
    OrientationTask,
    PointTask,
    PoseTask,
    PostureTask,
)
from wbcspec.trajectories import Constant, Hold, Schedule, Sine

DC = "dynamically_consistent"
EQ28 = "non_dynamically_consistent"
ARM_JOINTS = [
    "left_shoulder_pitch",
    "left_shoulder_roll",
    "left_shoulder_yaw",
    "left_elbow",
    "left_wrist_pitch",
    "left_wrist_roll",
]

# The paper's own equations, without the bounds (`wbcspec.bounds`): the tests of the paper's
# properties use it; the hierarchy's properties are also tested with the bounds enforced.
PAPER = ControllerSettings(bounds=BoundSettings(enforce=False))
seeds = st.integers(min_value=0, max_value=2**32 - 1)
property_settings = settings(derandomize=True, database=None, max_examples=25, deadline=None)
# The random states of the properties that draw nothing else: a fixed list, as many as the
# examples of the hypothesis properties above.
SEEDS = range(25)


# --- the four-level stack ------------------------------------------------------------------


def humanoid(helpers):
    """The fixed-base humanoid (taken from the cache, not a fixture, so that a falsifying
    example hypothesis prints stays short)."""
    return helpers.robot("humanoid", "fixed")


def four_level_stack(robot, helpers, controller=DC, zero_weight_extra=False, bounds=False):
    """Left hand, right hand, CoM, posture over all joints: one behavior per level; the paper's
    equations alone unless `bounds`."""
    levels = helpers.hands_com_posture_levels(robot)
    if zero_weight_extra:
        levels[2].tasks.append(
            PointTask(
                "extra",
                robot.frame_id("head"),
                np.array([0.05, 0.0, 0.02]),
                stiffness=400.0,
                damping=40.0,
                weight=0.0,
                target=Hold(),
            )
        )
    return PrioritizedController(
        robot, levels, controller=controller, settings=None if bounds else PAPER
    )


def bound_and_evaluated(robot, helpers, seed, controller=DC, zero_weight_extra=False, bounds=False):
    """The stack with targets bound at one state near `stand`, computed at another.

    Returns the controller's output, the state it was computed at and the controller.
    """
    rng = np.random.default_rng(seed)
    controller_object = four_level_stack(robot, helpers, controller, zero_weight_extra, bounds)
    start = RobotState(robot)
    start.update(*helpers.near_keyframe(robot, rng, spread=0.1, speed=0.0))
    controller_object.compute(start)  # binds every Hold() target at the start state
    state = RobotState(robot)
    state.update(*helpers.near_keyframe(robot, rng, spread=0.1, speed=0.5), time=0.01)
    return controller_object.compute(state), state, controller_object


def level_jacobians(output, controller) -> list[np.ndarray]:
    return [
        np.vstack([output.evaluations[task.name].jacobian for task in level.tasks])
        for level in controller.levels
    ]


def assert_no_acceleration_of_higher_levels(output, state, controller):
    """‖J_i A⁻¹ Γ_j‖ ≤ 1e-9 ‖J_i‖ ‖A⁻¹‖ ‖Γ_j‖ for every level j below level i."""
    inverse = state.inverse_mass_matrix
    inverse_norm = np.linalg.norm(inverse, 2)
    jacobians = level_jacobians(output, controller)
    remainder = output.commanded - sum(level.torque for level in output.levels)
    torques = [level.torque for level in output.levels]
    for i, jacobian in enumerate(jacobians):
        # The null-space remainder (damping and gravity of free directions) counts as lowest.
        for j, torque in [*list(enumerate(torques))[i + 1 :], (len(torques), remainder)]:
            induced = np.linalg.norm(jacobian @ inverse @ torque)
            scale = np.linalg.norm(jacobian, 2) * inverse_norm * np.linalg.norm(torque)
            assert induced <= 1e-9 * scale + 1e-300, (
                f"level {j} accelerates level {i}: {induced:.3e} (scale {scale:.3e})"
            )


@pytest.mark.parametrize("bounds", [False, True], ids=["paper", "bounded"])
@pytest.mark.parametrize("controller_name", [DC, EQ28])
@pytest.mark.parametrize("seed", SEEDS)
def test_lower_levels_do_not_accelerate_higher_levels(helpers, controller_name, bounds, seed):
    """Both controllers project the lower levels alike (eq. 28 differs in the inertia only),
    with or without the torque and joint bounds (several of these states break a torque
    limit)."""
    output, state, controller = bound_and_evaluated(
        humanoid(helpers), helpers, seed, controller_name, bounds=bounds
    )
    assert_no_acceleration_of_higher_levels(output, state, controller)


def task_acceleration(output, state, name):
    """J v̇ + J̇ v with v̇ = A⁻¹ (Γ_commanded − h), and a round-off scale for it."""
    evaluation = output.evaluations[name]
    jacobian = evaluation.jacobian
    inverse = state.inverse_mass_matrix
    acceleration = jacobian @ inverse @ (output.commanded - state.bias) + evaluation.drift
    scale = (
        np.linalg.norm(jacobian, 2)
        * np.linalg.norm(inverse, 2)
        * (np.linalg.norm(output.commanded) + np.linalg.norm(state.bias))
        + np.linalg.norm(evaluation.drift)
        + np.linalg.norm(evaluation.command)
    )
    return acceleration, scale


@pytest.mark.parametrize("seed", SEEDS)
def test_full_rank_levels_get_their_commanded_acceleration(helpers, seed):
    output, state, _ = bound_and_evaluated(humanoid(helpers), helpers, seed, DC)
    for name, level in zip(["left_hand", "right_hand", "com"], output.levels, strict=False):
        assert level.rank == level.dim == 3 and level.dropped == 0, name
        evaluation = output.evaluations[name]
        assert np.linalg.norm(evaluation.error) > 0.0, "targets must be bound elsewhere"
        acceleration, scale = task_acceleration(output, state, name)
        miss = np.linalg.norm(acceleration - evaluation.command)
        assert miss <= 1e-8 * scale, f"{name}: ‖J v̇ + J̇ v − F*‖ = {miss:.3e}, scale {scale:.3e}"


@pytest.mark.parametrize("seed", SEEDS)
def test_conflicting_posture_level(helpers, seed):
    """The posture over all 29 joints keeps the 20 directions the hands and CoM leave free.

    Its acceleration is the least-squares best that the torques not disturbing the levels above
    can give: the remaining residual is orthogonal to every such achievable acceleration, and the
    level moves the posture's acceleration toward F* (the residual shrinks).
    """
    robot = humanoid(helpers)
    output, state, _ = bound_and_evaluated(robot, helpers, seed, DC)
    posture = output.levels[3]
    above = 9
    assert posture.dim == robot.nv == 29
    assert posture.dropped == posture.dim - (robot.nv - above)
    assert posture.rank == robot.nv - above
    evaluation = output.evaluations["posture"]
    inverse = state.inverse_mass_matrix
    jacobian_above = np.vstack(
        [output.evaluations[n].jacobian for n in ("left_hand", "right_hand", "com")]
    )
    # Torques that do not accelerate the levels above: null space of J_above A⁻¹.
    _, singular, vt = np.linalg.svd(jacobian_above @ inverse)
    assert singular.min() > 1e-6 * singular.max()
    allowed = vt[above:].T
    achievable = evaluation.jacobian @ inverse @ allowed
    torque_above = sum(level.torque for level in output.levels[:3])
    before = evaluation.command - (
        evaluation.jacobian @ inverse @ (torque_above - state.bias) + evaluation.drift
    )
    after = evaluation.command - task_acceleration(output, state, "posture")[0]
    scale = np.linalg.norm(achievable, 2) * np.linalg.norm(before)
    assert np.linalg.norm(achievable.T @ after) <= 1e-9 * scale
    change = before - after
    assert change @ before > 0.0
    assert np.linalg.norm(after) < np.linalg.norm(before)


@pytest.mark.parametrize("seed", SEEDS)
def test_zero_weight_equals_absence(helpers, seed):
    without, _, _ = bound_and_evaluated(humanoid(helpers), helpers, seed, DC)
    with_extra, _, _ = bound_and_evaluated(humanoid(helpers), helpers, seed, DC, True)
    assert "extra" in with_extra.evaluations
    difference = np.linalg.norm(with_extra.commanded - without.commanded)
    assert difference <= 1e-10 * max(np.linalg.norm(without.commanded), 1.0)
    for a, b in zip(with_extra.levels, without.levels, strict=True):
        np.testing.assert_allclose(
            a.torque, b.torque, rtol=0, atol=1e-10 * (1 + np.abs(b.torque).max())
        )


@property_settings
@given(seed=seeds, weights=st.sampled_from([(1.0, 10.0), (3.0, 1.0), (1.0, 1.0)]))
def test_weights_trade_off_conflicting_behaviors_of_one_level(helpers, seed, weights):
    """Two targets for the same hand point in one level cannot both be met: the hand gets the
    weighted mean of their commands, (w₁ F*₁ + w₂ F*₂) / (w₁ + w₂), the least squares of
    Σ w_i ‖ẍ − F*_i‖²."""
    robot = humanoid(helpers)
    rng = np.random.default_rng(seed)
    state = RobotState(robot)
    state.update(*helpers.near_keyframe(robot, rng, spread=0.1, speed=0.3), time=0.01)
    frame = robot.frame_id("left_hand")
    gains = {"stiffness": 200.0, "damping": 28.0}
    tasks = [
        PointTask(f"hand{number}", frame, target=Constant(offset, relative=True), weight=w, **gains)
        for number, (offset, w) in enumerate(
            zip(([0.02, 0, 0], [0, 0.03, 0]), weights, strict=True)
        )
    ]
    output = PrioritizedController(robot, [Level(0, tasks)], settings=PAPER).compute(state)
    commands = [output.evaluations[task.name].command for task in tasks]
    expected = (weights[0] * commands[0] + weights[1] * commands[1]) / sum(weights)
    acceleration, scale = task_acceleration(output, state, "hand0")
    assert np.linalg.norm(commands[0] - commands[1]) > 1.0
    assert np.linalg.norm(acceleration - expected) <= 1e-8 * scale


@property_settings
@given(seed=seeds, factor=st.sampled_from([1e-5, 1e-4, 1e-2, 1e2, 1e5]))
def test_a_common_weight_factor_changes_nothing(helpers, seed, factor):
    """Weights trade behaviors off inside a level: only their ratios matter, and the weight of a
    level's only behavior none at all."""
    robot = humanoid(helpers)
    reference, _, _ = bound_and_evaluated(robot, helpers, seed, DC, True)
    rng = np.random.default_rng(seed)
    controller = four_level_stack(robot, helpers, DC, zero_weight_extra=True)
    for level in controller.levels:
        for task in level.tasks:
            task.weight *= factor
    start = RobotState(robot)
    start.update(*helpers.near_keyframe(robot, rng, spread=0.1, speed=0.0))
    controller.compute(start)
    state = RobotState(robot)
    state.update(*helpers.near_keyframe(robot, rng, spread=0.1, speed=0.5), time=0.01)
    scaled = controller.compute(state)
    difference = np.linalg.norm(scaled.commanded - reference.commanded)
    ranks = [(a.rank, b.rank) for a, b in zip(scaled.levels, reference.levels, strict=True)]
    assert difference <= 1e-9 * np.linalg.norm(reference.commanded), (
        f"weights x{factor:g}: torque changes by {difference:.3g} N m; (rank scaled, rank) {ranks}"
    )


def test_eq28_does_not_give_lower_levels_their_acceleration(humanoid_fixed, helpers):
    """Eq. (28) ignores the acceleration the levels above induce: the property above is specific
    to the dynamically consistent controller (and the check can tell them apart)."""
    misses = []
    for seed in range(5):
        output, state, _ = bound_and_evaluated(humanoid_fixed, helpers, seed, EQ28)
        acceleration, scale = task_acceleration(output, state, "com")
        misses.append(np.linalg.norm(acceleration - output.evaluations["com"].command) / scale)
    assert min(misses) > 1e-4, misses


# --- simulated stability of random stacks --------------------------------------------------

RANDOM_STACKS = 20
RANDOM_STACK_SECONDS = 5.0


def random_stack(robot, helpers, rng):
    """2-5 levels of random behaviors: random frames (sites and bodies, the welded pelvis
    included), duplicate behaviors, posture subsets, conflicting relative targets."""
    frames = robot.frame_names
    joints = robot.joint_names
    built = []

    def target(dim):
        """A factory of one random target, so a duplicate behavior gets its own copy."""
        choice = int(rng.integers(3))
        # A few cm or hundredths of a rad: conflicts between behaviors, not demands that only
        # torques many times the actuator limits could meet (saturation is not under test).
        offset = rng.uniform(-0.03, 0.03, dim)
        amplitude, frequency = rng.uniform(-0.03, 0.03, dim), rng.uniform(0.2, 1.5, dim)
        if choice == 0:
            return Hold
        if choice == 1:
            return lambda: Constant(offset, relative=True)
        return lambda: Sine(amplitude, frequency, np.zeros(dim), np.zeros(dim))

    def gains():
        stiffness = float(rng.uniform(50.0, 400.0))
        return {"stiffness": stiffness, "damping": 2.0 * np.sqrt(stiffness)}

    def behavior(index):
        name = f"b{index}"
        kind = rng.integers(7)
        if built and kind == 6:  # a duplicate of an earlier behavior: a singular stack
            original = built[int(rng.integers(len(built)))]
            return original[0](f"{name}_dup_of_{original[1]}")
        if kind <= 1:
            frame = robot.frame_id(frames[int(rng.integers(len(frames)))])
            axes = ["xyz", "xy", "z", "xz", "y"][int(rng.integers(5))]
            point = rng.uniform(-0.05, 0.05, 3) if rng.random() < 0.5 else None
            parameters = (gains(), target(len(axes)))

            def make(n, frame=frame, axes=axes, point=point, parameters=parameters):
                return PointTask(n, frame, point, axes, target=parameters[1](), **parameters[0])
        elif kind == 2:
            frame = robot.frame_id(frames[int(rng.integers(len(frames)))])
            parameters = gains()

            def make(n, frame=frame, parameters=parameters):
                return OrientationTask(n, frame, target=Hold(), **parameters)
        elif kind == 3:
            frame = robot.frame_id(frames[int(rng.integers(len(frames)))])
            parameters = gains()

            def make(n, frame=frame, parameters=parameters):
                return PoseTask(n, frame, target=Hold(), **parameters)
        elif kind == 4:
            axes = ["xyz", "xy", "z"][int(rng.integers(3))]
            parameters = (gains(), target(len(axes)))

            def make(n, axes=axes, parameters=parameters):
                return ComTask(n, axes, target=parameters[1](), **parameters[0])
        else:
            count = int(rng.integers(1, len(joints) + 1))
            names = list(rng.choice(joints, size=count, replace=False))
            q_indices, v_indices = helpers.joint_indices(robot, names)
            parameters = (gains(), target(count))

            def make(n, q_indices=q_indices, v_indices=v_indices, parameters=parameters):
                return PostureTask(
                    n, q_indices, v_indices, robot.nv, target=parameters[1](), **parameters[0]
                )

        built.append((make, name))
        return make(name)

    levels = []
    index = 0
    if rng.random() < 0.5:
        q_indices, v_indices = helpers.joint_indices(robot)
        lower, upper = robot.joint_limit_arrays()
        levels.append(
            Level(
                0,
                [
                    JointLimitTask(
                        "limits",
                        q_indices,
                        v_indices,
                        lower,
                        upper,
                        0.1,
                        robot.nv,
                        stiffness=200.0,
                        damping=30.0,
                    )
                ],
            )
        )
    for _ in range(int(rng.integers(2, 6))):
        tasks = []
        for _ in range(int(rng.integers(1, 4))):
            tasks.append(behavior(index))
            index += 1
        for task in tasks:
            task.weight = float(rng.choice([0.0, 0.1, 1.0, 10.0]))
        levels.append(Level(len(levels), tasks))
    controller = DC if rng.random() < 0.7 else EQ28
    return PrioritizedController(robot, levels, controller=controller)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(RANDOM_STACKS + 1))
def test_random_stacks_stay_finite_and_slow(humanoid_fixed, helpers, seed):
    robot = humanoid_fixed
    rng = np.random.default_rng(1000 + seed)
    controller = random_stack(robot, helpers, rng)
    q, v = helpers.near_keyframe(robot, rng, spread=0.05, speed=0.2)
    scenario = Scenario(robot, q, v, robot.mj_model.opt.timestep, 1, RANDOM_STACK_SECONDS)
    fastest = [0.0]

    def stepped(run: Run) -> None:
        data = run.simulator.data
        fastest[0] = max(fastest[0], float(np.abs(data.qvel).max()))
        assert np.all(np.isfinite(data.qpos)), f"NaN state at t={data.time:.3f}"

    run = simulate(scenario, controller, [Hooks(step=stepped)])
    # The loop stops at a torque or a state that is not finite, or a joint past its speed bound.
    assert run.health.diverged_reason is None, run.health.diverged_reason
    assert run.done == scenario.ticks
    assert fastest[0] < 50.0, f"joint speed reached {fastest[0]:.1f} rad/s"
    data = run.simulator.data
    warnings = [int(data.warning[i].number) for i in range(len(data.warning))]
    assert not any(warnings), f"MuJoCo warnings {warnings}"


# --- the paper's experiments ---------------------------------------------------------------


def run_elbow_oscillation(robot, helpers, controller, seconds=4.0):
    """Level 0 hand held, level 1 elbow oscillating along y, level 2 posture held."""
    q_indices, v_indices = helpers.joint_indices(robot)
    hand = helpers.left_hand(robot)
    elbow = PointTask(
        "elbow",
        robot.frame_id("left_elbow"),
        axes="y",
        stiffness=400.0,
        damping=40.0,
        target=Sine([0.04], [0.5], [0.0], [0.0]),
    )
    posture = PostureTask(
        "posture", q_indices, v_indices, robot.nv, stiffness=100.0, damping=20.0, target=Hold()
    )
    stack = PrioritizedController(
        robot,
        [Level(0, [hand]), Level(1, [elbow]), Level(2, [posture])],
        controller=controller,
        settings=PAPER,
    )
    errors, hand_positions, saturated = [], [], [0]

    def ticked(run: Run, tick: Tick) -> None:
        errors.append(float(tick.output.evaluations["elbow"].error[0]))
        hand_positions.append(hand.position(run.stack.state).copy())
        saturated[0] += bool(tick.output.saturated.any())

    run = simulate(Scenario.at_keyframe(robot, "stand", seconds), stack, [Hooks(tick=ticked)])
    assert run.health.diverged_reason is None, run.health.diverged_reason
    rms = float(np.sqrt(np.mean(np.square(errors))))
    return rms, largest_motion(hand_positions), saturated[0]


def largest_motion(positions: list[np.ndarray]) -> float:
    """Largest distance of a point from where it was at the first tick [m]."""
    return float(np.linalg.norm(np.array(positions) - positions[0], axis=1).max())


@pytest.mark.slow
def test_paper_elbow_oscillation_with_the_hand_fixed(humanoid_fixed, helpers):
    consistent = run_elbow_oscillation(humanoid_fixed, helpers, DC)
    eq28 = run_elbow_oscillation(humanoid_fixed, helpers, EQ28)
    report = (
        f"elbow RMS error: dynamically consistent {consistent[0] * 1e3:.3f} mm, "
        f"eq. 28 {eq28[0] * 1e3:.3f} mm; hand motion {consistent[1] * 1e3:.3f} / "
        f"{eq28[1] * 1e3:.3f} mm; saturated ticks {consistent[2]} / {eq28[2]}"
    )
    assert consistent[0] <= 0.25 * eq28[0], report
    assert consistent[1] < 2e-3 and eq28[1] < 2e-3, report


def run_conflicting_posture(robot, helpers, controller, seconds=3.0):
    """Level 0 hand held, level 1 posture with a target that conflicts with the hand."""
    q_indices, v_indices = helpers.joint_indices(robot)
    q_stand, _ = robot.keyframe("stand")
    goal = q_stand.copy()
    for name in ARM_JOINTS:
        joint = robot.joint(name)
        # +0.4 rad on every left-arm joint, except the elbow (0.05 rad from its upper limit).
        goal[joint.q_index] += -0.4 if name == "left_elbow" else 0.4
        assert joint.lower < goal[joint.q_index] < joint.upper
    hand = helpers.left_hand(robot)
    posture = PostureTask(
        "posture",
        q_indices,
        v_indices,
        robot.nv,
        stiffness=100.0,
        damping=20.0,
        target=Constant(goal[q_indices]),
    )
    stack = PrioritizedController(
        robot, [Level(0, [hand]), Level(1, [posture])], controller=controller, settings=PAPER
    )
    errors, hand_positions = [], []

    def ticked(run: Run, tick: Tick) -> None:
        errors.append(float(np.linalg.norm(tick.output.evaluations["posture"].error)))
        hand_positions.append(hand.position(run.stack.state).copy())

    run = simulate(Scenario.at_keyframe(robot, "stand", seconds), stack, [Hooks(tick=ticked)])
    assert run.health.diverged_reason is None, run.health.diverged_reason
    return errors[0], errors[-1], largest_motion(hand_positions)


@pytest.mark.slow
def test_paper_conflicting_posture_below_the_hand(humanoid_fixed, helpers):
    start, consistent_end, consistent_hand = run_conflicting_posture(humanoid_fixed, helpers, DC)
    _, eq28_end, eq28_hand = run_conflicting_posture(humanoid_fixed, helpers, EQ28)
    report = (
        f"posture error: start {start:.4f} rad, end {consistent_end:.4f} (dynamically "
        f"consistent), {eq28_end:.4f} (eq. 28); hand motion {consistent_hand * 1e3:.3f} / "
        f"{eq28_hand * 1e3:.3f} mm"
    )
    assert consistent_end < start, report
    assert consistent_end < eq28_end, report
    assert consistent_hand < 2e-3, report


# --- schedule blends -------------------------------------------------------------------------
#
# A behavior whose schedule activation a lies in (0, 1) gives Γ(a) = (1 − a) Γ(stack without it)
# + a Γ(stack with it fully active). The schedules below are swapped on the same task objects, so
# the stacks compared share every bound target.

ABSENT = Schedule(start=1e9)
ALWAYS = Schedule()
BLEND_START, BLEND_TIME = 1.0, 1.0
# The state the blends are computed at, after the targets were bound elsewhere.
BLEND_STATE_TIME = 5.0


def blend_setup(helpers, seed):
    """The four-level stack, targets bound at one state near `stand`, and a second state."""
    robot = humanoid(helpers)
    rng = np.random.default_rng(seed)
    controller = four_level_stack(robot, helpers, DC)
    tasks = {task.name: task for task in controller.tasks}
    start = RobotState(robot)
    start.update(*helpers.near_keyframe(robot, rng, spread=0.1, speed=0.0))
    controller.compute(start)  # binds every Hold() target at the start state
    state = RobotState(robot)
    state.update(*helpers.near_keyframe(robot, rng, spread=0.1, speed=0.5), time=BLEND_STATE_TIME)
    return controller, tasks, state


def compute_with(controller, state, tasks, schedules):
    """The controller's output with the named tasks' schedules replaced (then restored)."""
    saved = {name: tasks[name].schedule for name in schedules}
    try:
        for name, schedule in schedules.items():
            tasks[name].schedule = schedule
        return controller.compute(state)
    finally:
        for name, schedule in saved.items():
            tasks[name].schedule = schedule


def entering_at(activation_time):
    """A schedule entering over BLEND_TIME that is `activation_time` into its blend at the
    state's time (0 ≤ activation_time ≤ 1 in units of the blend)."""
    return Schedule(start=BLEND_STATE_TIME - activation_time * BLEND_TIME, blend=BLEND_TIME)


def acceleration_from(torque, state, evaluation):
    """J A⁻¹ (Γ − h) + J̇ v of one behavior under a commanded torque."""
    inverse = state.inverse_mass_matrix
    return evaluation.jacobian @ inverse @ (torque - state.bias) + evaluation.drift


@property_settings
@given(seed=seeds, progress=st.floats(min_value=0.02, max_value=0.98))
def test_blending_task_gets_the_interpolated_acceleration(helpers, seed, progress):
    """ẍ = a F* + (1 − a) ẍ_without for the entering right hand (full rank at level 1)."""
    controller, tasks, state = blend_setup(helpers, seed)
    schedule = entering_at(progress)
    activation = schedule.activation(state.time)
    assert 0.0 < activation < 1.0
    blended = compute_with(controller, state, tasks, {"right_hand": schedule})
    without = compute_with(controller, state, tasks, {"right_hand": ABSENT})
    full = compute_with(controller, state, tasks, {"right_hand": ALWAYS})
    evaluation = blended.evaluations["right_hand"]
    assert np.linalg.norm(evaluation.error) > 0.0, "the target must be bound elsewhere"
    acceleration, scale = task_acceleration(blended, state, "right_hand")
    # Fully active, the hand gets F*: the interpolation is between F* and what the rest gives.
    full_acceleration = acceleration_from(full.commanded, state, evaluation)
    assert np.linalg.norm(full_acceleration - evaluation.command) <= 1e-8 * scale
    without_acceleration = acceleration_from(without.commanded, state, evaluation)
    # The blend is a real one: without the hand the stack gives it something else than F*.
    assert np.linalg.norm(without_acceleration - evaluation.command) > 1e-3 * np.linalg.norm(
        evaluation.command
    )
    expected = activation * evaluation.command + (1.0 - activation) * without_acceleration
    miss = np.linalg.norm(acceleration - expected)
    assert miss <= 1e-8 * scale, f"a = {activation:.3f}: miss {miss:.3e}, scale {scale:.3e}"


@property_settings
@given(seed=seeds, progress=st.floats(min_value=0.02, max_value=0.98))
def test_higher_levels_are_unaffected_by_a_blending_level(helpers, seed, progress):
    """The left hand above the entering right hand keeps its torque and its F*, and nothing
    below it (the blending levels included) accelerates it."""
    controller, tasks, state = blend_setup(helpers, seed)
    blended = compute_with(controller, state, tasks, {"right_hand": entering_at(progress)})
    full = compute_with(controller, state, tasks, {"right_hand": ALWAYS})
    top = blended.levels[0]
    np.testing.assert_allclose(
        top.torque, full.levels[0].torque, rtol=0, atol=1e-12 * np.abs(top.torque).max()
    )
    acceleration, scale = task_acceleration(blended, state, "left_hand")
    command = blended.evaluations["left_hand"].command
    assert np.linalg.norm(acceleration - command) <= 1e-8 * scale
    below = blended.commanded - top.torque
    jacobian = blended.evaluations["left_hand"].jacobian
    inverse = state.inverse_mass_matrix
    induced = np.linalg.norm(jacobian @ inverse @ below)
    bound = 1e-9 * np.linalg.norm(jacobian, 2) * np.linalg.norm(inverse, 2) * np.linalg.norm(below)
    assert induced <= bound, f"the levels below accelerate the left hand: {induced:.3e}"


@pytest.mark.parametrize("seed", SEEDS)
def test_blend_ends_are_absence_and_the_unscheduled_stack(helpers, seed):
    """a = 0 is the stack without the behavior, a = 1 the unscheduled one, and Γ(a) tends to
    both as a approaches its ends."""
    controller, tasks, state = blend_setup(helpers, seed)
    robot = humanoid(helpers)
    without_level = PrioritizedController(
        robot,
        [Level(0, [tasks["left_hand"]]), Level(1, []), *controller.levels[2:]],
        controller=DC,
        settings=PAPER,
    )
    absent = without_level.compute(state)
    unscheduled = compute_with(controller, state, tasks, {"right_hand": ALWAYS})
    scale = np.linalg.norm(unscheduled.commanded) + np.linalg.norm(absent.commanded)
    gap = np.linalg.norm(unscheduled.commanded - absent.commanded)
    assert gap > 1e-3 * scale, "the right hand must matter"
    at_zero = compute_with(controller, state, tasks, {"right_hand": entering_at(0.0)})
    at_one = compute_with(controller, state, tasks, {"right_hand": entering_at(1.0)})
    assert np.linalg.norm(at_zero.commanded - absent.commanded) <= 1e-12 * scale
    assert np.linalg.norm(at_one.commanded - unscheduled.commanded) <= 1e-12 * scale
    # One hundredth of a millisecond into the blend, or from its end, of a 1 s blend.
    for progress, reference in ((1e-5, absent), (1.0 - 1e-5, unscheduled)):
        schedule = entering_at(progress)
        activation = schedule.activation(state.time)
        distance = activation if reference is absent else 1.0 - activation
        assert 0.0 < distance < 1e-12
        near = compute_with(controller, state, tasks, {"right_hand": schedule})
        difference = np.linalg.norm(near.commanded - reference.commanded)
        assert difference <= 2.0 * distance * gap + 1e-12 * scale


def softly_removed_stack(robot, helpers):
    """Hands, head and CoM entering together from t = 0.01 s over 0.1 s (the CoM beyond
    `MAX_BLENDS`: soft removal), then a left-elbow point and a posture over all joints."""
    gains = {"stiffness": 200.0, "damping": 28.0}

    def entering() -> dict:
        # Each behavior its own target (bound to its own start) and schedule.
        return {"target": Hold(), "schedule": Schedule(start=0.01, blend=0.1), **gains}

    points = [("left", "left_hand"), ("right", "right_hand"), ("head", "head")]
    levels = [
        Level(priority, [PointTask(name, robot.frame_id(frame), **entering())])
        for priority, (name, frame) in enumerate(points)
    ]
    levels.append(Level(3, [ComTask("com", "xy", **entering())]))
    levels.append(
        Level(4, [PointTask("elbow", robot.frame_id("left_elbow"), target=Hold(), **gains)])
    )
    q_indices, v_indices = helpers.joint_indices(robot)
    posture = PostureTask("posture", q_indices, v_indices, robot.nv, target=Hold(), **gains)
    levels.append(Level(5, [posture]))
    return PrioritizedController(robot, levels, settings=PAPER)


@pytest.mark.parametrize("seed", SEEDS)
def test_levels_below_a_softly_removed_behavior_keep_the_hierarchy(helpers, seed):
    """Four behaviors entering at once: the fourth is beyond `MAX_BLENDS` and enters by soft
    removal, controlled only in part, so the free space below it is no longer an orthogonal
    projector. The fully controlled elbow level under it is still unaffected by the posture
    below it and by the damping of the free space (a blending level is not: it gets the
    blend of the stacks with and without it, by design)."""
    robot = humanoid(helpers)
    controller = softly_removed_stack(robot, helpers)
    rng = np.random.default_rng(seed)
    state = RobotState(robot)
    state.update(*helpers.near_keyframe(robot, rng, spread=0.2, speed=0.5), time=0.05)
    output = controller.compute(state)
    assert 0.0 < controller.levels[3].tasks[0].activation(state.time) < 1.0
    elbow = output.evaluations["elbow"].jacobian
    inverse = state.inverse_mass_matrix
    posture_torque = output.levels[5].torque
    remainder = output.commanded - sum(level.torque for level in output.levels)
    for torque in (posture_torque, remainder):
        induced = np.linalg.norm(elbow @ inverse @ torque)
        scale = np.linalg.norm(elbow, 2) * np.linalg.norm(inverse, 2) * np.linalg.norm(torque)
        assert induced <= 1e-9 * scale + 1e-12, (induced, scale)


def test_two_blending_tasks_interpolate_the_four_stacks(helpers):
    """Two behaviors partly active at one tick (right hand at level 1, CoM at level 2): Γ is
    the bilinear interpolation of the four stacks with each absent or fully active."""
    for seed in range(3):
        controller, tasks, state = blend_setup(helpers, seed)
        hand_schedule, com_schedule = entering_at(0.3), entering_at(0.7)
        a_hand = hand_schedule.activation(state.time)
        a_com = com_schedule.activation(state.time)
        blended = compute_with(
            controller, state, tasks, {"right_hand": hand_schedule, "com": com_schedule}
        )
        expected = np.zeros(len(blended.commanded))
        for hand_on, com_on in ((0, 0), (0, 1), (1, 0), (1, 1)):
            corner = compute_with(
                controller,
                state,
                tasks,
                {
                    "right_hand": ALWAYS if hand_on else ABSENT,
                    "com": ALWAYS if com_on else ABSENT,
                },
            )
            weight = (a_hand if hand_on else 1.0 - a_hand) * (a_com if com_on else 1.0 - a_com)
            expected += weight * corner.commanded
        helpers.assert_relative(blended.commanded, expected, 1e-12, what="bilinear blend")
        # Each level's torque is its share of the blend: the levels above the blends are exact.
        helpers.assert_relative(
            blended.levels[0].torque, corner.levels[0].torque, 1e-12, what="level 0 torque"
        )
        # The diagnostics are those of the stack with both fully active.
        full = compute_with(controller, state, tasks, {"right_hand": ALWAYS, "com": ALWAYS})
        assert [(level.dim, level.rank, level.dropped) for level in blended.levels] == [
            (level.dim, level.rank, level.dropped) for level in full.levels
        ]


def run_entering_hand(robot, helpers, seconds=1.5):
    """Level 0 right-hand pose with a 10 cm forward step, entering at 0.2 s over 0.5 s and
    leaving over [0.9, 1.4] s; level 1 a posture holding every joint. Fixed base, 1 kHz.

    Returns per tick: time [s], torque (n), hand displacement from the blend's start (3) [m].
    """
    q_indices, v_indices = helpers.joint_indices(robot)
    hand = PoseTask(
        "hand",
        robot.frame_id("right_hand"),
        stiffness=400.0,
        damping=40.0,
        target=Constant([0.10, 0.0, 0.0, 0.0, 0.0, 0.0], relative=True),
        schedule=Schedule(start=0.2, stop=1.4, blend=0.5),
    )
    posture = PostureTask(
        "posture", q_indices, v_indices, robot.nv, stiffness=100.0, damping=20.0, target=Hold()
    )
    stack = PrioritizedController(robot, [Level(0, [hand]), Level(1, [posture])], settings=PAPER)
    times, torques, positions = [], [], []

    def ticked(run: Run, tick: Tick) -> None:
        times.append(tick.time)
        torques.append(tick.output.torque.copy())
        positions.append(hand.translation.position(run.stack.state).copy())

    simulate(Scenario.at_keyframe(robot, "stand", seconds), stack, [Hooks(tick=ticked)])
    times, positions = np.array(times), np.array(positions)
    start = positions[np.searchsorted(times, 0.2 - 1e-9)]
    return times, np.array(torques), positions - start


def test_entering_hand_moves_during_the_blend_without_a_torque_step(humanoid_fixed, helpers):
    """The blend shapes the hand's entry: it is under way by mid-blend and the torque changes
    smoothly, entering and leaving.

    The bound on the per-tick torque change: the blend alone changes Γ at the rate ȧ ΔΓ, with
    max ȧ = 1.875 / 0.5 s and ΔΓ the hand's full torque, a few tens of N m for 10 cm at
    K_p = 400/s², i.e. about 0.1-0.3 N m per 1 ms tick. 1 N m leaves room for the state-driven
    change (the previous soft removal made an 11 N m step here at the end of the blend).
    """
    times, torques, displacement = run_entering_hand(humanoid_fixed, helpers)
    forward = displacement[:, 0]
    mid_blend = forward[np.searchsorted(times, 0.45 - 1e-9)]
    blend_end = forward[np.searchsorted(times, 0.7 - 1e-9)]
    held = forward[np.searchsorted(times, 0.9 - 1e-9)]
    steps = np.abs(np.diff(torques, axis=0)).max(axis=1)[times[1:] > 0.2]
    report = (
        f"hand forward at mid-blend {mid_blend * 100:.2f} cm, at blend end {blend_end * 100:.2f}"
        f" cm, held {held * 100:.2f} cm of 10; largest per-tick torque change {steps.max():.3f} N m"
    )
    assert mid_blend > 0.01, report
    assert blend_end > 0.05, report
    assert abs(held - 0.10) < 0.01, report
    assert steps.max() < 1.0, report


# --- scale, continuity and saturation ---------------------------------------------------------


def scaled_robot(robot, factor: float):
    """The same robot with every mass, inertia and armature multiplied by ``factor``."""
    model = pin.Model(robot.model)
    for index in range(model.njoints):
        inertia = model.inertias[index]
        model.inertias[index] = pin.Inertia(
            factor * inertia.mass, inertia.lever, factor * inertia.inertia
        )
    model.armature = factor * model.armature
    return dataclasses.replace(robot, model=model, joint_damping=factor * robot.joint_damping)


@pytest.mark.parametrize("factor", [1e-3, 50.0])
def test_rank_decisions_do_not_depend_on_the_inertia_scale(helpers, factor):
    """A robot k times heavier: A and h scale by k, the normalized spectra and the rank
    decisions do not change, and the torque scales by k."""
    robot = humanoid(helpers)
    heavy = scaled_robot(robot, factor)
    rng = np.random.default_rng(3)
    q, v = helpers.near_keyframe(robot, rng, spread=0.1, speed=0.5)
    outputs = []
    for model_robot in (robot, heavy):
        controller = four_level_stack(model_robot, helpers)
        state = RobotState(model_robot)
        state.update(q, v, 0.01)
        outputs.append(controller.compute(state))
    light, scaled = outputs
    for before, after in zip(light.levels, scaled.levels, strict=True):
        assert (before.rank, before.dropped) == (after.rank, after.dropped)
        assert after.min_singular_value == pytest.approx(before.min_singular_value, rel=1e-9)
    np.testing.assert_allclose(
        scaled.commanded,
        factor * light.commanded,
        atol=1e-9 * factor * np.abs(light.commanded).max(),
    )


def test_torque_is_continuous_through_a_rank_change(helpers):
    """The left hand driven by its shoulder pitch and elbow alone (every other joint held by a
    higher posture level) loses a direction where the elbow is straight: sweeping the elbow
    through it, the largest torque step shrinks with the sweep's step, as for a continuous
    function, and the hand's rank goes from 2 to 1 and back."""
    robot = humanoid(helpers)
    arm = ["left_shoulder_pitch", "left_elbow"]
    others = [joint.name for joint in robot.joints if joint.name not in arm]
    q_indices, v_indices = helpers.joint_indices(robot, others)
    hold = PostureTask(
        "hold", q_indices, v_indices, robot.nv, stiffness=100.0, damping=20.0, target=Hold()
    )
    hand = helpers.left_hand(robot, Constant([0.0, 0.0, 0.0], relative=True))
    controller = PrioritizedController(robot, [Level(0, [hold]), Level(1, [hand])], settings=PAPER)
    q, v = robot.keyframe("stand")
    elbow = robot.joint("left_elbow").q_index
    state = RobotState(robot)
    q[elbow] = -0.3
    state.update(q, v, 0.0)
    controller.compute(state)  # binds the targets at a bent elbow

    def sweep(count: int) -> tuple[float, set[int]]:
        largest, ranks, previous = 0.0, set(), None
        for angle in np.linspace(-0.02, 0.02, count):
            q[elbow] = angle
            state.update(q, v, 0.01)
            output = controller.compute(state)
            ranks.add(output.levels[1].rank)
            if previous is not None:
                largest = max(largest, float(np.abs(output.commanded - previous).max()))
            previous = output.commanded.copy()
        return largest, ranks

    coarse, ranks = sweep(41)
    fine, _ = sweep(401)
    assert ranks == {1, 2}, ranks
    assert fine < 0.2 * coarse, (coarse, fine)


def test_saturated_torques_are_clipped_and_reported(helpers):
    """A hand sent 1 m away with a stiff gain asks for more than the actuators give: the torque
    is the command clipped to the limits, and exactly the clipped joints are reported."""
    robot = humanoid(helpers)
    hand = helpers.left_hand(
        robot, Constant([1.0, 0.0, 0.0], relative=True), stiffness=1e4, damping=200.0
    )
    controller = PrioritizedController(robot, [Level(0, [hand])], settings=PAPER)
    state = RobotState(robot)
    state.update(*robot.keyframe("stand"), 0.0)
    output = controller.compute(state)
    limits = robot.torque_limits
    over = np.abs(output.commanded) > limits
    assert over.any()
    np.testing.assert_array_equal(output.saturated, over)
    np.testing.assert_allclose(output.torque, np.clip(output.commanded, -limits, limits))


# --- the shortcuts of full-rank levels -----------------------------------------------------


def level_by_level(monkeypatch) -> None:
    """Turn off the shortcuts, so that the descent decomposes every level on its own and treats
    the free space as a general square root Z (no rank known, so never an orthogonal
    projector whose products it could skip): the controller's plain algorithm."""
    monkeypatch.setattr(
        Hierarchy,
        "exact_leading_levels",
        lambda self, tick, start, carried, choices: LeadingLevels(
            start, [], Carried(carried.free, None, carried.whitened_force)
        ),
    )


def standing_stack(robot, helpers):
    return PrioritizedController(
        robot, helpers.hands_com_posture_levels(robot), supports=helpers.feet(robot), settings=PAPER
    )


def well_posed_stack(robot, helpers, rng):
    """2-4 levels of hands, feet, head, elbows and CoM, 1-2 weighted behaviors a level, over a
    posture of all or some joints: stacks the shortcuts take where the state allows."""
    frames = ["left_hand", "right_hand", "left_foot", "right_foot", "head", "left_elbow"]
    gains = {"stiffness": 200.0, "damping": 28.0}
    levels = []
    for priority in range(int(rng.integers(2, 5))):
        tasks = []
        for number in range(int(rng.integers(1, 3))):
            name = f"l{priority}b{number}"
            weight = float(rng.choice([0.1, 1.0, 10.0]))
            target = Constant(rng.uniform(-0.02, 0.02, 3), relative=True)
            if rng.random() < 0.2:
                task = ComTask(name, target=target, weight=weight, **gains)
            else:
                frame = robot.frame_id(frames[int(rng.integers(len(frames)))])
                task = PointTask(name, frame, target=target, weight=weight, **gains)
            tasks.append(task)
        levels.append(Level(priority, tasks))
    names = None if rng.random() < 0.5 else ARM_JOINTS
    q_indices, v_indices = helpers.joint_indices(robot, names)
    posture = PostureTask("posture", q_indices, v_indices, robot.nv, target=Hold(), **gains)
    levels.append(Level(len(levels), [posture]))
    return PrioritizedController(robot, levels, settings=PAPER)


CASES = ["four levels", "standing", "soft removal", *[f"random {i}" for i in range(8)]]
CASES += [f"well-posed {i}" for i in range(8)] + ["blending"]


@pytest.mark.parametrize("core", ["numpy", "compiled"])
@pytest.mark.parametrize("case", CASES)
def test_shortcuts_give_the_level_by_level_torques(helpers, monkeypatch, case, core):
    """Leading exact levels solved together, and a level that fills the free space solved by
    one Cholesky factorization, give the torques and diagnostics of the numpy descent's
    level-by-level eigendecompositions (to 1e-9 of the torque's scale) at states near `stand`,
    in either numeric core (`wbcspec.core`; the compiled one descends the whole stack itself). The four-level and standing stacks take both shortcuts; the
    random stacks (zero weights, duplicates, barriers) mostly show that the shortcuts step aside
    when they do not apply."""
    rng = np.random.default_rng(CASES.index(case))
    if case == "standing":
        robot = helpers.robot("humanoid", "floating")
        controller = standing_stack(robot, helpers)
    else:
        robot = humanoid(helpers)
        number = int(case.split()[-1]) if case[-1].isdigit() else 0
        if case == "four levels":
            controller = four_level_stack(robot, helpers)
        elif case == "blending":
            # The right hand (level 1) and the CoM (level 2) leaving at every state: the
            # branches of the blends solve their exact levels together below level 0.
            controller = four_level_stack(robot, helpers)
            tasks = {task.name: task for task in controller.tasks}
            tasks["right_hand"].schedule = Schedule(stop=0.6, blend=1.0)
            tasks["com"].schedule = Schedule(stop=0.3, blend=1.0)
        elif case == "soft removal":
            controller = softly_removed_stack(robot, helpers)
        elif case.startswith("random"):
            controller = random_stack(robot, helpers, np.random.default_rng(2000 + number))
        else:
            controller = well_posed_stack(robot, helpers, np.random.default_rng(3000 + number))
    controller = PrioritizedController(
        robot,
        controller.levels,
        controller.controller,
        controller.supports,
        dataclasses.replace(controller.settings, core=core),
    )
    states = []
    for time in (0.0, 0.01, 0.02):
        q, v = helpers.near_keyframe(robot, rng, spread=0.1, speed=0.0 if time == 0.0 else 0.5)
        state = RobotState(robot, core=core)
        state.update(q, v, time)
        states.append(state)
    taken = {"leading": 0, "fill": 0, "in a branch": 0}
    leading, fill = Hierarchy.exact_leading_levels, kernels.fills_free_space

    def counted_leading(self, tick, start, *args):
        result = leading(self, tick, start, *args)
        taken["leading"] += result.start - start
        taken["in a branch"] += start > 0 and result.start > start
        return result

    def counted_fill(*args):
        result = fill(*args)
        taken["fill"] += result is not None
        return result

    with monkeypatch.context() as patch:
        patch.setattr(Hierarchy, "exact_leading_levels", counted_leading)
        patch.setattr(kernels, "fills_free_space", counted_fill)
        fast = [controller.compute(state) for state in states]
    compiled = controller._hierarchy._compiled
    if compiled is not None:
        # The compiled descent (`wbcspec._core.DescentStack`) counts its own shortcuts.
        taken["leading"], taken["in a branch"], taken["fill"] = compiled.shortcuts
    # The reference: the numpy descent, level by level.
    reference = PrioritizedController(
        robot,
        controller.levels,
        controller.controller,
        controller.supports,
        dataclasses.replace(controller.settings, core="numpy"),
    )
    numpy_states = []
    for state in states:
        numpy_state = RobotState(robot, core="numpy")
        numpy_state.update(state.q, state.v, state.time)
        numpy_states.append(numpy_state)
    with monkeypatch.context() as patch:
        level_by_level(patch)
        slow = [reference.compute(state) for state in numpy_states]
    if case == "blending":
        assert taken["in a branch"] >= 3 * len(states), taken
    if case in ("four levels", "standing"):
        assert taken["leading"] >= 3 * len(states) and taken["fill"] == len(states), taken
    for shortcut, reference in zip(fast, slow, strict=True):
        scale = np.abs(reference.commanded).max() + 1.0
        np.testing.assert_allclose(shortcut.commanded, reference.commanded, atol=1e-9 * scale)
        for ours, theirs in zip(shortcut.levels, reference.levels, strict=True):
            assert (ours.priority, ours.dim, ours.rank, ours.dropped) == (
                theirs.priority,
                theirs.dim,
                theirs.rank,
                theirs.dropped,
            )
            np.testing.assert_allclose(ours.torque, theirs.torque, atol=1e-9 * scale)
            assert abs(ours.min_singular_value - theirs.min_singular_value) < 1e-6


@pytest.mark.parametrize("core", ["numpy", "compiled"])
def test_a_blend_stacks_and_evaluates_each_level_once_per_decision(helpers, monkeypatch, core):
    """Two behaviors blending at one tick (right hand at level 1, CoM at level 2): every
    behavior is evaluated once and four stacks are descended, in either core; in numpy's, a
    level is stacked once per blend decision on its own behaviors (the blending levels three
    times: undecided, absent, present), and the levels below them once for all four branches
    (the compiled core stacks inside its own descent)."""
    from wbcspec.control import descent
    from wbcspec.tasks import Task

    controller, tasks, state = blend_setup(helpers, 0)
    controller = PrioritizedController(
        controller.robot,
        controller.levels,
        controller.controller,
        settings=dataclasses.replace(controller.settings, core=core),
    )
    core_state = RobotState(controller.robot, core=core)
    core_state.update(state.q, state.v, state.time)
    state = core_state
    stacked: dict[int, int] = {}
    evaluated: dict[str, int] = {}
    stack_level, evaluate = descent.stack_level, Task.evaluate

    def counted_stack(level, *args):
        stacked[level.priority] = stacked.get(level.priority, 0) + 1
        return stack_level(level, *args)

    def counted_evaluate(self, *args):
        evaluated[self.name] = evaluated.get(self.name, 0) + 1
        return evaluate(self, *args)

    monkeypatch.setattr(descent, "stack_level", counted_stack)
    monkeypatch.setattr(Task, "evaluate", counted_evaluate)
    schedules = {"right_hand": entering_at(0.3), "com": entering_at(0.7)}
    output = compute_with(controller, state, tasks, schedules)
    assert evaluated == {name: 1 for name in output.evaluations}, evaluated
    assert output.stacks == 4
    if core == "compiled":
        return
    blending = {controller.levels[1].priority, controller.levels[2].priority}
    for level in controller.levels:
        expected = 3 if level.priority in blending else 1
        assert stacked[level.priority] == expected, (level.priority, stacked)
