"""Properties of the QP controllers (`weighted_qp`, `hierarchical_qp`) on the humanoid.

Notation as in tests/test_controller.py: A mass matrix, h bias; on the fixed base every
coordinate is actuated and the joint accelerations of a tick are v̇ = A⁻¹ (Γ − h), Γ the
commanded torque.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from wbcspec.behavior_file.compiler import compile_behavior
from wbcspec.controller import Level, PrioritizedController
from wbcspec.controller_names import CONTROLLERS
from wbcspec.loop import Hooks, Run, simulate
from wbcspec.qp_controllers import (
    QP_CONTROLLERS,
    HierarchicalQPController,
    QPSettings,
    WeightedQPController,
)
from wbcspec.scenario import Scenario
from wbcspec.state import RobotState
from wbcspec.supports import BOUND_MARGIN, FRICTION_MARGIN
from wbcspec.tasks import PostureTask
from wbcspec.trajectories import Constant, Hold

ROOT = Path(__file__).resolve().parent.parent
# Random states and targets: ten seeds, the same on every run.
SEEDS = range(10)


def humanoid(helpers):
    return helpers.robot("humanoid", "fixed")


def build(name, robot, levels, supports=None, **kwargs):
    """Any of the four controllers by name."""
    if name in QP_CONTROLLERS:
        return QP_CONTROLLERS[name](robot, levels, supports=supports, **kwargs)
    return PrioritizedController(robot, levels, name, supports=supports, **kwargs)


def bound_then_evaluated(robot, helpers, controller, seed, spread=0.1):
    """Targets bound at one state near `stand`; the controller's output at another."""
    rng = np.random.default_rng(seed)
    start = RobotState(robot)
    start.update(*helpers.near_keyframe(robot, rng, spread=spread, speed=0.0))
    controller.compute(start)
    state = RobotState(robot)
    state.update(*helpers.near_keyframe(robot, rng, spread=spread, speed=0.5), time=0.01)
    return controller.compute(state), state


def joint_accelerations(output, state) -> np.ndarray:
    return np.linalg.solve(state.mass_matrix, output.commanded - state.bias)


def posture(robot, helpers, name="posture", joints=None, weight=1.0):
    q_indices, v_indices = helpers.joint_indices(robot, joints)
    return PostureTask(
        name,
        q_indices,
        v_indices,
        robot.nv,
        target=Hold(),
        stiffness=100.0,
        damping=20.0,
        weight=weight,
    )


# --- hierarchical_qp -----------------------------------------------------------------------


@pytest.mark.parametrize("seed", SEEDS)
def test_hierarchical_qp_keeps_lower_levels_from_accelerating_higher_ones(helpers, seed):
    """Each level's task acceleration is the same with and without the levels below it."""
    robot = humanoid(helpers)
    full = HierarchicalQPController(robot, helpers.hands_com_posture_levels(robot))
    output, state = bound_then_evaluated(robot, helpers, full, seed)
    achieved = joint_accelerations(output, state)
    for depth in range(1, len(full.levels)):
        truncated = HierarchicalQPController(robot, helpers.hands_com_posture_levels(robot))
        truncated.levels = truncated.levels[:depth]
        alone, alone_state = bound_then_evaluated(robot, helpers, truncated, seed)
        alone_acceleration = joint_accelerations(alone, alone_state)
        for level in truncated.levels:
            for task in level.tasks:
                jacobian = output.evaluations[task.name].jacobian
                with_lower = jacobian @ achieved
                without = jacobian @ alone_acceleration
                scale = np.linalg.norm(jacobian, 2) * np.linalg.norm(achieved) + 1.0
                assert np.linalg.norm(with_lower - without) <= 1e-7 * scale, (
                    f"levels below {depth} change {task.name}'s acceleration"
                )


@pytest.mark.parametrize("seed", SEEDS)
def test_hierarchical_qp_equals_the_paper_controller_on_one_full_rank_level(helpers, seed):
    """A posture over every joint: J = I, so the whitened and the Euclidean solutions are both
    v̇ = F*, and the two controllers give the same torque."""
    robot = humanoid(helpers)
    paper = PrioritizedController(robot, [Level(0, [posture(robot, helpers)])])
    qp = HierarchicalQPController(robot, [Level(0, [posture(robot, helpers)])])
    expected, _ = bound_then_evaluated(robot, helpers, paper, seed)
    output, _ = bound_then_evaluated(robot, helpers, qp, seed)
    np.testing.assert_allclose(
        output.commanded, expected.commanded, rtol=0, atol=1e-8 * np.abs(expected.commanded).max()
    )


def test_hierarchical_qp_equals_the_paper_controller_on_complementary_levels(helpers):
    """The arm's joints, then every other joint: the levels' acceleration sets are the same in
    both metrics (each level fixes its own joints), so are the torques."""
    robot = humanoid(helpers)
    arm = ["left_shoulder_pitch", "left_shoulder_roll", "left_elbow"]
    rest = [joint.name for joint in robot.joints if joint.name not in arm]

    def levels():
        return [
            Level(0, [posture(robot, helpers, "arm", arm)]),
            Level(1, [posture(robot, helpers, "rest", rest)]),
        ]

    expected, _ = bound_then_evaluated(robot, helpers, PrioritizedController(robot, levels()), 3)
    output, _ = bound_then_evaluated(robot, helpers, HierarchicalQPController(robot, levels()), 3)
    np.testing.assert_allclose(
        output.commanded, expected.commanded, rtol=0, atol=1e-8 * np.abs(expected.commanded).max()
    )


# --- weighted_qp ---------------------------------------------------------------------------


@pytest.mark.parametrize("seed", SEEDS)
def test_weighted_qp_with_one_behavior_is_exact_inverse_dynamics(helpers, seed):
    """A posture over every joint: Γ = A F* + h, to the regularization ε = 10⁻⁴ relative."""
    robot = humanoid(helpers)
    controller = WeightedQPController(robot, [Level(0, [posture(robot, helpers)])])
    output, state = bound_then_evaluated(robot, helpers, controller, seed)
    command = output.evaluations["posture"].command
    expected = state.mass_matrix @ command + state.bias
    np.testing.assert_allclose(
        output.commanded, expected, rtol=0, atol=3e-4 * np.abs(expected).max()
    )


@pytest.mark.parametrize("seed", SEEDS)
def test_weighted_qp_gives_a_lone_hand_its_commanded_acceleration(helpers, seed):
    """As the regularization vanishes (here 10⁻⁹; the default's 10⁻⁴ shifts a direction of
    singular value σ [m/rad] by 10⁻⁴ / σ² relative), J v̇ + J̇ v = F*."""
    robot = humanoid(helpers)
    hand = helpers.left_hand(robot)
    controller = WeightedQPController(
        robot, [Level(0, [hand])], qp_settings=QPSettings(regularization=1e-9)
    )
    output, state = bound_then_evaluated(robot, helpers, controller, seed)
    evaluation = output.evaluations["hand"]
    acceleration = evaluation.jacobian @ joint_accelerations(output, state) + evaluation.drift
    assert np.linalg.norm(evaluation.command) > 0.1, "the target must be bound elsewhere"
    miss = np.linalg.norm(acceleration - evaluation.command)
    assert miss <= 1e-5 * np.linalg.norm(evaluation.command)


@pytest.mark.parametrize("ratio", [100.0, 10.0])
def test_weighted_qp_trades_levels_off_as_a_weighted_least_squares(helpers, ratio):
    """A held hand and a conflicting posture one level below: v̇ is the closed-form minimizer
    of w₀ ‖J₀ v̇ − b₀‖² + w₁ ‖J₁ v̇ − b₁‖² + ε ‖v̇ + K_d v‖², w₁ = weight / ρ."""
    robot = humanoid(helpers)
    hand = helpers.left_hand(robot)
    joints = posture(robot, helpers, weight=3.0)
    joints.target = Constant(np.full(len(robot.joints), 0.3), relative=True)
    qp_settings = QPSettings(level_weight_ratio=ratio)
    controller = WeightedQPController(
        robot, [Level(0, [hand]), Level(1, [joints])], qp_settings=qp_settings
    )
    output, state = bound_then_evaluated(robot, helpers, controller, 5)
    assert not output.bounds_active
    epsilon = qp_settings.regularization / ratio  # ρ^(1−L) with L = 2 levels
    normal = epsilon * np.eye(robot.nv)
    moment = epsilon * (-controller.settings.null_space_damping * state.v)
    for task, weight in ((hand, 1.0), (joints, 3.0 / ratio)):
        evaluation = output.evaluations[task.name]
        jacobian = evaluation.jacobian
        normal += weight * jacobian.T @ jacobian
        moment += weight * jacobian.T @ (evaluation.command - evaluation.drift)
    expected = np.linalg.solve(normal, moment)
    achieved = joint_accelerations(output, state)
    np.testing.assert_allclose(achieved, expected, rtol=0, atol=1e-7 * np.abs(expected).max())
    # The conflict is real: neither behavior gets its command.
    hand_evaluation = output.evaluations["hand"]
    hand_acceleration = hand_evaluation.jacobian @ achieved + hand_evaluation.drift
    assert np.linalg.norm(hand_acceleration - hand_evaluation.command) > 1e-3


# --- bounds --------------------------------------------------------------------------------


@pytest.mark.parametrize("name", CONTROLLERS)
def test_every_controller_respects_the_torque_limits(helpers, name):
    """A hand sent 1 m away with a stiff gain asks for more than the actuators give: every
    controller's torque stays within the limits; the QPs' by an inequality of the problem,
    with no clipping."""
    robot = humanoid(helpers)
    hand = helpers.left_hand(
        robot, Constant([1.0, 0.0, 0.0], relative=True), stiffness=1e4, damping=200.0
    )
    levels = [Level(0, [hand]), Level(1, [posture(robot, helpers)])]
    controller = build(name, robot, levels)
    state = RobotState(robot)
    state.update(*robot.keyframe("stand"), 0.0)
    output = controller.compute(state)
    limits = robot.torque_limits
    assert np.all(np.abs(output.torque) <= limits)
    if name in QP_CONTROLLERS:
        assert output.bounds_active
        assert np.all(np.abs(output.commanded) <= limits + 1e-6)
        assert not output.saturated.any()
        # The bound binds: some joint is at its limit.
        assert np.any(np.abs(np.abs(output.commanded) - limits) < 1e-6)


def standing(robot, helpers):
    return helpers.hands_com_posture_levels(robot), helpers.feet(robot)


@pytest.mark.parametrize("name", sorted(QP_CONTROLLERS))
@pytest.mark.parametrize("seed", [0, 1])
def test_qp_controllers_hold_the_supports_within_admissible_wrenches(helpers, name, seed):
    """On the feet: the supports get their command (J_s v̇ + J̇_s v = F*_s), the base no torque,
    and every contact wrench is inside the friction pyramid, above the least normal force and
    with its centre of pressure inside the sole."""
    robot = helpers.robot("humanoid", "floating")
    levels, feet = standing(robot, helpers)
    controller = QP_CONTROLLERS[name](robot, levels, supports=feet)
    output, state = bound_then_evaluated(robot, helpers, controller, seed, spread=0.05)
    actuated = robot.actuated
    assert np.all(output.commanded[~actuated] == 0.0)
    wrenches = output.supports.wrenches
    # Γ = A v̇ + h − J_sᵀ f on every coordinate, the base's included (its rows are zero).
    jacobian = np.vstack([output.evaluations[task.name].jacobian for task in feet])
    acceleration = np.linalg.solve(
        state.mass_matrix, output.commanded - state.bias + jacobian.T @ wrenches.ravel()
    )
    for task in feet:
        evaluation = output.evaluations[task.name]
        achieved = evaluation.jacobian @ acceleration + evaluation.drift
        np.testing.assert_allclose(achieved, evaluation.command, atol=1e-6)
    assert_admissible(controller, feet, state, wrenches)


def assert_admissible(controller, feet, state, wrenches, tolerance=1e-6) -> None:
    """Each wrench in its sole's axes: f_z ≥ f_min, inside the friction pyramid and with its
    centre of pressure inside the sole, each shrunk by its margin."""
    for task, wrench, sole in zip(feet, wrenches, controller._support_split.soles, strict=True):
        rotation = state.frame_placement(task.translation.frame_id).rotation
        force, moment = rotation.T @ wrench[:3], rotation.T @ wrench[3:]
        mu = FRICTION_MARGIN * sole.friction / np.sqrt(2.0)
        half_x, half_y = (BOUND_MARGIN * size for size in sole.half_size)
        centre_x, centre_y = sole.centre
        assert force[2] >= controller.settings.min_normal_force - tolerance
        assert abs(force[0]) <= mu * force[2] + tolerance
        assert abs(force[1]) <= mu * force[2] + tolerance
        pressure = np.array([-moment[1], moment[0]]) / force[2]
        assert abs(pressure[0] - centre_x) <= half_x + tolerance, pressure
        assert abs(pressure[1] - centre_y) <= half_y + tolerance, pressure


@pytest.mark.parametrize("name", CONTROLLERS)
def test_every_controller_keeps_the_contact_wrenches_admissible(helpers, name):
    """A CoM pulled sideways past what the soles carry: the least-norm split would ask a foot
    for a centre of pressure outside its sole; no controller's wrenches leave the bounds."""
    robot = helpers.robot("humanoid", "floating")
    levels, feet = standing(robot, helpers)
    levels[2].tasks[0].target = Constant([0.0, 0.3, 0.0], relative=True)
    levels[2].tasks[0].stiffness = 400.0
    state = RobotState(robot)
    state.update(*robot.keyframe("stand"), 0.0)
    controller = build(name, robot, levels, feet)
    output = controller.compute(state)
    assert output.bounds_active
    assert_admissible(controller, feet, state, output.supports.wrenches)


def test_qp_controllers_use_joint_acceleration_bounds(helpers):
    """A joint-bounds object's v̇ bounds hold in the solution (any object with `v_indices` and
    `acceleration_bounds`, as `wbcspec.bounds.JointBounds`)."""
    robot = humanoid(helpers)

    @dataclasses.dataclass
    class Bounds:
        limit: float
        v_indices: np.ndarray

        def acceleration_bounds(self, state):
            count = len(self.v_indices)
            return np.full(count, -self.limit), np.full(count, self.limit)

    for controller_class in (WeightedQPController, HierarchicalQPController):
        unbounded = controller_class(
            robot,
            helpers.hands_com_posture_levels(robot),
            joint_bounds=Bounds(0.0, np.zeros(0, dtype=int)),
        )
        free, state = bound_then_evaluated(robot, helpers, unbounded, 2, spread=0.2)
        largest = np.abs(joint_accelerations(free, state)).max()
        bounds = Bounds(0.8 * largest, np.arange(robot.nv))
        controller = controller_class(
            robot, helpers.hands_com_posture_levels(robot), joint_bounds=bounds
        )
        output, state = bound_then_evaluated(robot, helpers, controller, 2, spread=0.2)
        assert output.bounds_active
        assert np.abs(joint_accelerations(output, state)).max() <= bounds.limit * (1 + 1e-6)


@pytest.mark.parametrize("name", CONTROLLERS)
def test_every_controller_keeps_a_joint_off_its_limit(helpers, name):
    """The elbow driven at its upper limit at 3 rad/s, 0.1 rad away: each controller's bounds
    (`wbcspec.bounds.JointBounds`, the same for all four) stop it within its range."""
    robot = humanoid(helpers)
    elbow = robot.joint("left_elbow")
    pushing = posture(robot, helpers, "elbow", ["left_elbow"])
    pushing.target = Constant([elbow.upper + 0.5], relative=False)
    pushing.stiffness, pushing.damping = 400.0, 0.0
    controller = build(name, robot, [Level(0, [pushing])])
    q, v = robot.keyframe("stand")
    q[elbow.q_index] = elbow.upper - 0.1
    v[elbow.v_index] = 3.0
    timestep = robot.mj_model.opt.timestep
    seen = [-np.inf]

    def stepped(run: Run) -> None:
        seen[0] = max(seen[0], float(run.simulator.state()[0][elbow.q_index]))

    simulate(Scenario(robot, q, v, timestep, 1, 300 * timestep), controller, [Hooks(step=stepped)])
    highest = seen[0]
    assert highest <= elbow.upper, f"{name}: the elbow reached {highest:.4f} > {elbow.upper:.4f}"


def test_warm_start_gives_the_cold_solution(helpers):
    """The multipliers of the previous tick only start the active set: the same tick solved
    again (warm) and by a fresh controller (cold) agree."""
    robot = humanoid(helpers)
    for controller_class in (WeightedQPController, HierarchicalQPController):
        hand = helpers.left_hand(
            robot, Constant([1.0, 0.0, 0.0], relative=True), stiffness=1e4, damping=200.0
        )
        controller = controller_class(
            robot, [Level(0, [hand]), Level(1, [posture(robot, helpers)])]
        )
        state = RobotState(robot)
        state.update(*robot.keyframe("stand"), 0.0)
        cold = controller.compute(state).commanded
        assert controller._warm
        warm = controller.compute(state).commanded
        np.testing.assert_allclose(warm, cold, atol=1e-6)


def test_compiled_files_build_the_named_controller():
    compiled = compile_behavior(ROOT / "behaviors" / "paper" / "elbow_oscillation.yaml")
    for name in CONTROLLERS:
        controller = compiled.build_controller(name)
        assert controller.controller == name
    assert isinstance(compiled.build_controller("weighted_qp"), WeightedQPController)
    assert isinstance(compiled.build_controller("hierarchical_qp"), HierarchicalQPController)


# On the feet at `stand` the least-norm internal wrench of the hierarchy's first level already
# leaves a sole's centre-of-pressure bound (the solver then shapes it): no floating case for it.
@pytest.mark.parametrize(
    ("controller_class", "base"),
    [
        (WeightedQPController, "fixed"),
        (HierarchicalQPController, "fixed"),
        (WeightedQPController, "floating"),
    ],
)
def test_the_unconstrained_shortcut_is_the_solvers_solution(
    helpers, monkeypatch, controller_class, base
):
    """Where the unconstrained minimizer keeps every bound it is taken without calling the
    solver: the same torques as daqp's (at `stand` with small joint speeds, where no bound
    binds)."""
    robot = helpers.robot("humanoid", base)

    def commanded() -> tuple[np.ndarray, bool]:
        levels, feet = standing(robot, helpers)
        controller = controller_class(robot, levels, supports=feet if robot.floating else None)
        rng = np.random.default_rng(4)
        state = RobotState(robot)
        state.update(*robot.keyframe("stand"), 0.0)
        controller.compute(state)
        state.update(*helpers.near_keyframe(robot, rng, spread=0.0, speed=0.05), time=0.01)
        output = controller.compute(state)
        return output.commanded, output.bounds_active

    shortcut, active = commanded()
    assert not active
    monkeypatch.setattr(controller_class, "_within_bounds", lambda *args: False)
    solved, _ = commanded()
    scale = np.abs(solved).max()
    np.testing.assert_allclose(shortcut, solved, rtol=0, atol=1e-8 * scale)


def test_a_comparison_plot_takes_a_run_that_stopped_early(tmp_path: Path):
    """eq. (28) diverges on `standing/multitask.yaml` after half a second: the figure of the
    comparison still draws every run, the short one up to where it stopped."""
    from wbcspec.plot import plot_runs
    from wbcspec.recording.reader import BehaviorErrors, RunErrors

    def run(name: str, ticks: int) -> RunErrors:
        times = np.arange(ticks) * 1e-3
        errors = np.where(times < 0.1, 0.0, times)  # a barrier: idle (0) at first
        behavior = BehaviorErrors("keep_away", "obstacle", 0, "mm", times, errors)
        return RunErrors(name, name, (40, 120, 230), [behavior])

    figure = plot_runs("stopped", [run("long", 400), run("short", 150)], tmp_path / "p.png")
    (axis,) = figure.axes
    assert [len(line.get_xdata()) for line in axis.lines] == [400, 150]
    assert axis.patches, "the interval where both runs are idle is shaded"


@pytest.mark.parametrize("name", sorted(QP_CONTROLLERS))
def test_a_file_names_a_qp_controller(tmp_path: Path, monkeypatch, name):
    """`controller: NAME` in a file runs that controller; `wbc check` compiles it."""
    import json

    from typer.testing import CliRunner

    from wbcspec import cli

    text = (ROOT / "behaviors" / "paper" / "elbow_oscillation.yaml").read_text(encoding="utf-8")
    assert "\ncontroller:" not in text
    behavior = tmp_path / "elbow.yaml"
    behavior.write_text(text.replace("\nduration:", f"\ncontroller: {name}\nduration:", 1))
    monkeypatch.chdir(tmp_path)
    runner = CliRunner()
    checked = runner.invoke(cli.app, ["check", str(behavior)])
    assert checked.exit_code == 0, checked.output
    assert name in checked.stdout
    ran = runner.invoke(
        cli.app, ["run", str(behavior), "--duration", "0.02", "--no-record", "--metrics", "m.json"]
    )
    assert ran.exit_code == 0, ran.output
    assert json.loads((tmp_path / "m.json").read_text())["controller"] == name
