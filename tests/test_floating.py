"""The standing humanoid: support-consistent control on a floating base, and simulated runs.

Notation: A mass matrix, h bias, J_s the stacked support Jacobian (both feet, 12 x 35), f the
contact wrenches the controller expects (`SupportForces.wrenches`), τ the actuator torques
(`ControlOutput.commanded`, zero on the six base coordinates), Γ_k the generalized force of
level k. The robot accelerates as v̇ = A⁻¹ (τ + J_sᵀ f − h) while its feet hold, so every
acceleration property is checked on that v̇: it is also the check that Γ = Sᵀτ + J_sᵀ f.
"""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
from rerun.chunk import RrdReader

from wbcspec.behavior_file.compiler import compile_behavior
from wbcspec.bounds import BoundSettings
from wbcspec.controller import ControllerSettings, Level, PrioritizedController
from wbcspec.errors import SpecError
from wbcspec.recording import Recording, controller_metadata, convex_hull_2d
from wbcspec.runner import run_behavior
from wbcspec.state import RobotState
from wbcspec.tasks import ComTask
from wbcspec.trajectories import Hold

ROOT = Path(__file__).resolve().parent.parent
STANDING = ROOT / "behaviors" / "standing"
DC = "dynamically_consistent"
EQ28 = "non_dynamically_consistent"
SEEDS = range(12)
BASE = slice(0, 6)


def standing_stack(
    robot, helpers, controller=DC, support_tasks=None, levels=None, contact_bounds=False
):
    """Feet as supports; left hand, right hand, CoM and posture below them, one per level.

    The random states of these tests ask for wrenches far outside the contact bounds; without
    them (``contact_bounds`` False) the split is the paper's, which is what most tests check.
    """
    if levels is None:
        levels = helpers.hands_com_posture_levels(robot)
    # The paper's equations: these random states break torque limits now and then.
    settings = ControllerSettings(
        contact_bounds=contact_bounds, bounds=BoundSettings(enforce=contact_bounds)
    )
    return PrioritizedController(
        robot, levels, controller, supports=support_tasks or helpers.feet(robot), settings=settings
    )


def standing_state(robot, helpers, rng, speed=0.5, time=0.0):
    """A state near `stand`: joints perturbed, random joint and base velocities."""
    q, v = helpers.near_keyframe(robot, rng, spread=0.1, speed=speed)
    v[BASE] = speed * rng.normal(size=6)
    state = RobotState(robot)
    state.update(q, v, time)
    return state


def bound_and_evaluated(robot, helpers, seed, controller=DC):
    """Targets bound at one random standing state, the torque computed at another."""
    rng = np.random.default_rng(seed)
    stack = standing_stack(robot, helpers, controller)
    stack.compute(standing_state(robot, helpers, rng, speed=0.0))
    state = standing_state(robot, helpers, rng, time=0.01)
    return stack.compute(state), state, stack


def acceleration(output, state):
    """v̇ = A⁻¹ (τ + J_sᵀ f − h) with the commanded torque and the expected wrenches."""
    support_jacobian = np.vstack(
        [output.evaluations[f"support/{name}"].jacobian for name in ("left_foot", "right_foot")]
    )
    force = output.commanded + support_jacobian.T @ output.supports.wrenches.ravel()
    return state.inverse_mass_matrix @ (force - state.bias), force


def task_names(controller):
    return [[task.name for task in controller.supports]] + [
        [task.name for task in level.tasks] for level in controller.levels
    ]


@pytest.mark.parametrize("controller", [DC, EQ28])
def test_lower_levels_accelerate_neither_higher_levels_nor_supports(
    humanoid_floating, helpers, controller
):
    """‖J_i A⁻¹ Γ_j‖ ≤ 1e-9 ‖J_i‖ ‖A⁻¹‖ ‖Γ_j‖ for every level j below level i, the supports
    (level 0) included, and for what no level controls (the rest of Γ = Sᵀτ + J_sᵀ f, taken as
    lowest)."""
    robot = humanoid_floating
    for seed in SEEDS:
        output, state, stack = bound_and_evaluated(robot, helpers, seed, controller)
        inverse = state.inverse_mass_matrix
        inverse_norm = np.linalg.norm(inverse, 2)
        _, total = acceleration(output, state)
        torques = [level.torque for level in output.levels]
        torques.append(total - sum(torques))
        for i, names in enumerate(task_names(stack)):
            jacobian = np.vstack([output.evaluations[name].jacobian for name in names])
            for j in range(i + 1, len(torques)):
                induced = np.linalg.norm(jacobian @ inverse @ torques[j])
                # The rest is a difference taken from Γ: its round-off is relative to ‖Γ‖.
                size = np.linalg.norm(torques[j])
                if j == len(torques) - 1:
                    size = max(size, 1e-3 * np.linalg.norm(total))
                scale = np.linalg.norm(jacobian, 2) * inverse_norm * size
                assert induced <= 1e-9 * scale + 1e-300, (
                    f"seed {seed}: level {j} accelerates level {i} by {induced:.3e} "
                    f"(scale {scale:.3e})"
                )


def test_full_rank_levels_and_supports_get_their_command(humanoid_floating, helpers):
    """ẍ = J v̇ + J̇ v = F* for the supports and the full-rank levels (hands, CoM), with the
    torque realized by the actuators alone plus the contact wrenches: the base gets nothing."""
    robot = humanoid_floating
    for seed in SEEDS:
        output, state, _ = bound_and_evaluated(robot, helpers, seed)
        assert np.all(output.commanded[BASE] == 0.0) and np.all(output.torque[BASE] == 0.0)
        v_dot, total = acceleration(output, state)
        for level in output.levels[:4]:
            assert level.rank == level.dim and level.dropped == 0, f"seed {seed}: {level}"
        for name in ("support/left_foot", "support/right_foot", "left_hand", "right_hand", "com"):
            evaluation = output.evaluations[name]
            assert np.linalg.norm(evaluation.error) > 0.0, "targets must be bound elsewhere"
            reached = evaluation.jacobian @ v_dot + evaluation.drift
            scale = (
                np.linalg.norm(evaluation.jacobian, 2)
                * np.linalg.norm(state.inverse_mass_matrix, 2)
                * (np.linalg.norm(total) + np.linalg.norm(state.bias))
                + np.linalg.norm(evaluation.drift)
                + np.linalg.norm(evaluation.command)
            )
            miss = np.linalg.norm(reached - evaluation.command)
            assert miss <= 1e-8 * scale, f"seed {seed}, {name}: miss {miss:.3e}, scale {scale:.3e}"


def test_supports_at_rest_do_not_accelerate(humanoid_floating, helpers):
    """Feet where they stand and not moving (v in the null space of J_s): ‖J_s v̇ + J̇_s v‖
    stays below 1e-8 of its scale, whatever the behaviors below ask."""
    robot = humanoid_floating
    for seed in SEEDS:
        rng = np.random.default_rng(seed)
        behaviors = standing_stack(robot, helpers)
        behaviors.compute(standing_state(robot, helpers, rng, speed=0.0))
        state = standing_state(robot, helpers, rng, time=0.01)
        support_jacobian = np.vstack(
            [state.frame_jacobian(task.translation.frame_id) for task in helpers.feet(robot)]
        )
        _, _, vt = np.linalg.svd(support_jacobian)
        v = vt[12:].T @ (vt[12:] @ state.v)
        state.update(state.q, v, 0.01)
        # Fresh supports bind where the feet are now; the other behaviors keep their targets.
        stack = standing_stack(robot, helpers, levels=behaviors.levels)
        output = stack.compute(state)
        v_dot, total = acceleration(output, state)
        foot_acceleration = support_jacobian @ v_dot + np.concatenate(
            [output.evaluations[task.name].drift for task in stack.supports]
        )
        scale = (
            np.linalg.norm(support_jacobian, 2)
            * np.linalg.norm(state.inverse_mass_matrix, 2)
            * (np.linalg.norm(total) + np.linalg.norm(state.bias))
        )
        assert np.linalg.norm(output.evaluations["com"].command) > 0.0
        assert np.linalg.norm(foot_acceleration) <= 1e-8 * scale, (
            f"seed {seed}: ‖J_s v̇ + J̇_s v‖ = {np.linalg.norm(foot_acceleration):.3e}, "
            f"scale {scale:.3e}"
        )


def test_contact_wrenches_are_the_sole_weighted_least_norm(humanoid_floating, helpers):
    """Among all wrenches that carry the base rows (the accelerations above check that f does),
    f has the least Σ ‖f_i‖² + ‖m_i‖² / ℓ²: its weighted gradient is orthogonal to every
    internal wrench (the null space of J_s,baseᵀ)."""
    robot = humanoid_floating
    for seed in SEEDS:
        output, _, stack = bound_and_evaluated(robot, helpers, seed)
        support_jacobian = np.vstack(
            [output.evaluations[task.name].jacobian for task in stack.supports]
        )
        wrench = output.supports.wrenches.ravel()
        arm = stack.settings.support_moment_arm
        weights = np.tile([1.0, 1.0, 1.0, arm**-2, arm**-2, arm**-2], 2)
        _, _, vt = np.linalg.svd(support_jacobian[:, BASE].T)
        internal = vt[6:]
        gradient = weights * wrench
        assert np.linalg.norm(internal @ gradient) <= 1e-9 * np.linalg.norm(gradient), seed


def test_friction_ratios_are_the_tangential_over_the_normal_force(humanoid_floating, helpers):
    """Each support's ratio is ‖f_t‖ / (μ f_n) of its expected wrench in the sole's axes (the
    support frame's), with μ the model's friction, where it pushes on the floor; NaN, and a
    violation, where it pulls."""
    for seed in SEEDS:
        output, state, stack = bound_and_evaluated(humanoid_floating, helpers, seed)
        rotations = [
            state.frame_placement(task.translation.frame_id).rotation for task in stack.supports
        ]
        forces = np.array(
            [
                rotation.T @ wrench[:3]
                for rotation, wrench in zip(rotations, output.supports.wrenches, strict=True)
            ]
        )
        # The bundled humanoid's soles and floor: μ = 1.
        assert [sole.friction for sole in stack._support_split.soles] == [1.0, 1.0]
        pushing = forces[:, 2] > 0.0
        tangential = np.linalg.norm(forces[:, :2], axis=1)
        expected = np.where(pushing, tangential / forces[:, 2], np.nan)
        np.testing.assert_allclose(output.supports.friction_ratio, expected, rtol=1e-12)
        np.testing.assert_array_equal(output.supports.unilateral_violation, ~pushing)


def test_a_sideways_moment_moves_load_between_the_feet(humanoid_floating, helpers):
    """Asked to push the CoM sideways, the feet carry the moment mostly by unequal normal
    forces (lever: the stance), not by rolling each sole on its edge (lever: ℓ)."""
    robot = humanoid_floating
    q, v = robot.keyframe("stand")
    state = RobotState(robot)
    state.update(q, v, 0.0)
    # No speed bound: the command must stay the fixed −30 m/s² of the error below.
    com = ComTask("com", stiffness=100.0, damping=20.0, target=Hold(), max_speed=math.inf)
    stack = standing_stack(robot, helpers, levels=[Level(0, [com])])
    stack.compute(state)
    com.target = None  # from now on a fixed acceleration command: F* = K_p e with e below
    com.compute_error = lambda state, reference: np.array([0.0, 0.05, 0.0])
    output = stack.compute(state)
    wrenches = output.supports.wrenches
    left, right = wrenches
    moment_by_load = 0.09 * abs(left[2] - right[2])
    moment_by_soles = abs(left[3] + right[3])
    assert moment_by_load > 2.0 * moment_by_soles, wrenches


def test_a_centre_of_mass_sent_down_faster_than_gravity_pulls_on_the_floor(
    humanoid_floating, helpers
):
    """A CoM accelerated downwards at more than g needs feet that pull: both supports report
    the violation, and a friction ratio only where a foot pushes (none here)."""
    robot = humanoid_floating
    state = RobotState(robot)
    state.update(*robot.keyframe("stand"), 0.0)
    # No speed bound: the command must stay the fixed −30 m/s² of the error below.
    com = ComTask("com", stiffness=100.0, damping=20.0, target=Hold(), max_speed=math.inf)
    stack = standing_stack(robot, helpers, levels=[Level(0, [com])])
    stack.compute(state)
    com.target = None  # a fixed acceleration command from now on: F* = K_p e = −30 m/s² in z
    com.compute_error = lambda state, reference: np.array([0.0, 0.0, -0.3])
    supports = stack.compute(state).supports
    assert (supports.wrenches[:, 2] < 0.0).all(), supports.wrenches
    assert supports.unilateral_violation.tolist() == [True, True]
    assert np.isnan(supports.friction_ratio).all()


@pytest.mark.slow
def test_a_run_that_asks_the_feet_to_pull_counts_its_ticks_or_gives_way(tmp_path):
    """A CoM sent down at 3 g: with the contact bounds off the run counts the ticks on which the
    expected wrenches pull on the floor; with them on (the default) no wrench pulls, and the CoM
    level gives way instead (the supports never do)."""
    text = (STANDING / "balance.yaml").read_text()
    text = text.replace("duration: 10.0", "duration: 0.2").replace(
        "    target: hold\n  - name: posture",
        "    gains: {stiffness: 400, damping: 40}\n"
        "    target: {offset: [0.0, 0.0, -0.3]}\n  - name: posture",
    )
    assert "offset: [0.0, 0.0, -0.3]" in text and "duration: 0.2" in text
    path = tmp_path / "drop.yaml"
    path.write_text(text.replace("../../schema", str(ROOT / "schema")))
    compiled = compile_behavior(path)
    unbounded = compiled.build_controller(settings=ControllerSettings(contact_bounds=False))
    metrics = run_behavior(compiled, unbounded).metrics
    assert metrics["supports"]["unilateral_violation_ticks"] > 0
    ticks = []
    metrics = run_behavior(
        compiled, observer=lambda time, simulator, output: ticks.append(output.supports.given_way)
    ).metrics
    assert metrics["supports"]["unilateral_violation_ticks"] == 0
    given_way = [levels for levels in ticks if levels is not None and levels.any()]
    assert given_way, "no tick gave way"
    assert not any(levels[0] for levels in given_way)
    assert any(levels[1] for levels in given_way)


def test_convex_hull_of_contact_corners():
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    inside_and_on_edges = np.array([[0.5, 0.5], [1.0, 0.5 + 1e-6], [0.5, 0.0], [0.0, 0.0]])
    hull = convex_hull_2d(np.vstack((square, inside_and_on_edges)))
    assert {tuple(point) for point in hull} == {tuple(point) for point in square}
    # Counter-clockwise: positive signed area.
    x, y = hull[:, 0], hull[:, 1]
    assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) == pytest.approx(1.0)


def test_floating_base_without_ground_is_an_error(tmp_path):
    behavior = tmp_path / "no_floor.yaml"
    behavior.write_text(
        f"name: no_floor\nrobot: {ROOT / 'robots' / 'humanoid' / 'humanoid.xml'}\n"
        "base: floating\nduration: 1.0\n"
        "behaviors:\n  - {name: balance, type: com, priority: 0, target: hold}\n"
    )
    with pytest.raises(SpecError) as raised:
        compile_behavior(behavior)
    lines = str(raised.value).splitlines()
    assert any(":2:" in line and "robot" in line and "ground" in line for line in lines), lines


# --- simulated in MuJoCo at 1 kHz -----------------------------------------------------------


def behavior_metrics(metrics: dict) -> dict:
    return {behavior["name"]: behavior for behavior in metrics["behaviors"]}


def assert_stood(metrics: dict) -> None:
    assert not metrics["diverged"] and not metrics["fell"], metrics
    assert metrics["supports"]["unilateral_violation_ticks"] == 0
    assert metrics["supports"]["max_friction_ratio"] < 1.0
    assert metrics["saturated_ticks"] == 0


@pytest.mark.slow
def test_balance_stands_ten_seconds_with_feet_still():
    compiled = compile_behavior(STANDING / "balance.yaml")
    metrics = run_behavior(compiled).metrics
    assert metrics["duration_s"] == pytest.approx(10.0)
    assert_stood(metrics)
    assert max(metrics["supports"]["max_displacement_m"].values()) < 1e-3
    assert behavior_metrics(metrics)["balance"]["max_error"] < 1e-3


@pytest.mark.slow
def test_reach_tracks_both_hands_within_a_centimetre():
    compiled = compile_behavior(STANDING / "reach.yaml")
    metrics = run_behavior(compiled).metrics
    assert_stood(metrics)
    behaviors = behavior_metrics(metrics)
    for hand in ("left_hand", "right_hand"):
        assert behaviors[hand]["rms_error"] < 0.01, behaviors[hand]
    assert max(metrics["supports"]["max_displacement_m"].values()) < 2e-3


@pytest.mark.slow
def test_standing_multitask_keeps_hands_within_a_centimetre():
    compiled = compile_behavior(STANDING / "multitask.yaml")
    assert compiled.robot.floating
    metrics = run_behavior(compiled).metrics
    assert_stood(metrics)
    behaviors = behavior_metrics(metrics)
    for hand in ("left_hand", "right_hand"):
        assert behaviors[hand]["max_error"] < 0.01, behaviors[hand]


@pytest.mark.slow
def test_push_is_applied_recorded_and_survived(tmp_path):
    """100 N sideways at the pelvis for 0.2 s: the pelvis gains about F t / m in y, the run
    records the push arrows and the support polygon, and the robot stays up."""
    compiled = compile_behavior(STANDING / "push.yaml")
    (push,) = compiled.pushes
    path = tmp_path / "push.rrd"
    recording = Recording(path)
    tasks, levels = controller_metadata(compiled.build_controller())
    recorder = recording.run("", compiled.robot, tasks, levels)
    try:
        result = run_behavior(
            compiled,
            observer=lambda now, simulator, output: recorder.log_step(now, simulator.data, output),
        )
    finally:
        recording.close()
    metrics = result.metrics
    assert_stood(metrics)
    (measured,) = metrics["pushes"]
    ticks = round(push.duration / compiled.control_dt)
    assert measured["applied_ticks"] == ticks
    mass = float(compiled.robot.mj_model.body_subtreemass[0])
    # The push's impulse spread over the whole robot; the pelvis itself moves at least as much.
    velocity_change = measured["body_velocity_change_mps"]
    assert velocity_change[1] > 0.5 * np.linalg.norm(push.force) * push.duration / mass
    assert measured["max_body_displacement_m"] > 0.01

    rows = defaultdict(list)
    for chunk in RrdReader(path).stream().to_chunks():
        if not chunk.is_static:
            rows[chunk.entity_path].append(chunk.to_record_batch())
    pushes = [
        row for batch in rows["/pushes"] for row in batch.column("Arrows3D:vectors").to_pylist()
    ]
    shown = [row for row in pushes if row]
    assert len(shown) == ticks and len(pushes) == ticks + 1  # then one empty row clears it
    np.testing.assert_allclose(
        np.array(shown[0][0]) / np.array(push.force)[1], [0.0, 2e-3, 0.0], atol=1e-9
    )
    polygons = [
        row
        for batch in rows["/support/polygon"]
        for row in batch.column("LineStrips3D:strips").to_pylist()
    ]
    com = [
        row
        for batch in rows["/support/com"]
        for row in batch.column("Points3D:positions").to_pylist()
    ]
    assert len(polygons) == len(com) > 0
    strip = np.array(polygons[-1][0])
    # Both soles: the hull spans the stance width, and the CoM's projection lies inside it.
    assert np.ptp(strip[:, 1]) > 0.4
    point = np.array(com[-1][0])
    assert strip[:, 1].min() < point[1] < strip[:, 1].max()
    assert strip[:, 0].min() < point[0] < strip[:, 0].max()

    # The controller's expected support wrenches, every tick: the feet carry the robot's weight,
    # inside the friction cone, never pulling on the floor (as the metrics say).
    def series(entity: str) -> np.ndarray:
        return np.array(
            [
                row[0]
                for batch in rows[entity]
                for row in batch.column("Scalars:scalars").to_pylist()
            ]
        )

    feet = ("left_foot", "right_foot")
    normal = [series(f"/supports/{foot}/normal_force") for foot in feet]
    assert len(normal[0]) == len(normal[1]) == metrics["ticks"]
    weight = mass * 9.81
    np.testing.assert_allclose(np.median(normal[0] + normal[1]), weight, rtol=0.05)
    ratios = np.concatenate([series(f"/supports/{foot}/friction_ratio") for foot in feet])
    assert np.nanmax(ratios) == pytest.approx(metrics["supports"]["max_friction_ratio"])
    pulling = np.concatenate([series(f"/supports/{foot}/pulling") for foot in feet])
    assert pulling.sum() == metrics["supports"]["unilateral_violation_ticks"] == 0
    assert metrics["supports"]["friction_violation_ticks"] == 0
    # Each sole's centre of pressure lies inside it: within its half width (5 cm) of the sole's
    # centre line, which stands 21 cm from the middle in this wide stance.
    for foot, side in zip(feet, (1.0, -1.0), strict=True):
        lateral = series(f"/supports/{foot}/centre_of_pressure_y")
        assert len(lateral) == metrics["ticks"]
        assert np.all(np.abs(lateral - side * 0.21) < 0.05), foot
        moment = series(f"/supports/{foot}/moment_x")
        force = series(f"/supports/{foot}/normal_force")
        # p_y ≈ y_frame + m_x / f_z in a nearly level sole: the moment and the CoP agree.
        assert np.corrcoef(moment / force, lateral)[0, 1] > 0.9
        assert set(series(f"/supports/{foot}/bound_active").tolist()) <= {0.0, 1.0}
    # The capture point stayed inside the polygon, never farther from its edge than where the
    # robot stood still (the CoM's distance to the heels; the sideways push had room to spare).
    state = RobotState(compiled.robot)
    state.update(compiled.initial_q, compiled.initial_v, 0.0)
    still = compiled.build_controller()._support_split.capture_point(state)[1]
    assert 0.0 < metrics["supports"]["capture_margin_min"] <= still + 1e-6


def test_a_force_off_the_centre_of_mass_comes_with_its_moment(humanoid_floating):
    """add_force at a point p of the body: MuJoCo gets f and (p − c) × f about the CoM c."""
    from wbcspec.simulator import Simulator

    simulator = Simulator(humanoid_floating)
    simulator.reset_keyframe("stand")
    body = humanoid_floating.mj_body_id("pelvis_link")
    force, point = np.array([0.0, 100.0, 0.0]), np.array([0.1, 0.0, 0.2])
    simulator.add_force("pelvis_link", force, point)
    simulator.add_force("pelvis_link", force)
    data = simulator.data
    world_point = data.xpos[body] + data.xmat[body].reshape(3, 3) @ point
    np.testing.assert_allclose(data.xfrc_applied[body, :3], 2.0 * force)
    np.testing.assert_allclose(
        data.xfrc_applied[body, 3:], np.cross(world_point - data.xipos[body], force), atol=1e-12
    )
    assert np.linalg.norm(data.xfrc_applied[body, 3:]) > 1.0
    simulator.clear_wrenches()
    assert not data.xfrc_applied.any()


@pytest.mark.slow
def test_the_same_push_tips_over_the_narrow_stance_without_contact_bounds(tmp_path):
    """From the `stand` keyframe's 18 cm stance the push of push.yaml (20 N s, two thirds of the
    capture-point bound sideways) tips the robot over with the least-norm split, after the push
    began (so `fell` can be true; the run may stop first as diverged, a joint thrown past its
    speed bound while the robot goes down); with admissible wrenches it stands, feet in place."""
    text = (STANDING / "push.yaml").read_text()
    stance = text[text.index("  base_position:") : text.index("pushes:")]
    assert "left_hip_roll: 0.15" in stance
    path = tmp_path / "push_narrow.yaml"
    path.write_text(text.replace(stance, "").replace("../../schema", str(ROOT / "schema")))
    compiled = compile_behavior(path)
    (push,) = compiled.pushes
    # Without any bound (the torque and joint bounds off too): the paper's torque as it is.
    unbounded = compiled.build_controller(
        settings=ControllerSettings(contact_bounds=False, bounds=BoundSettings(enforce=False))
    )
    metrics = run_behavior(compiled, unbounded).metrics
    assert metrics["fell"] or metrics["diverged"]
    assert (metrics["fell_at_s"] or metrics["diverged_time_s"]) > push.start
    metrics = run_behavior(compiled).metrics
    assert metrics["fell"] is False
    assert metrics["supports"]["unilateral_violation_ticks"] == 0
    assert max(metrics["supports"]["max_displacement_m"].values()) < 0.02


def test_a_step_target_under_joint_limits_keeps_standing(tmp_path):
    """Joint limits at the top, the CoM held, a hand sent 15 cm at 4 Hz: the torque the file asks
    for is about twelve times the actuators' limits at the start. The bounded solve keeps the
    least-norm wrench admissible (its contact rows), so the supports realize the torque it
    bounded: the robot stands and no tick's torque is clipped. (Bounding the least-norm split's
    torque alone, the supports found that wrench inadmissible, let the joint limits give way,
    realized a torque 1.3-3.4 times the limits, and the clipped run diverged at 0.22 s.)"""
    path = tmp_path / "step.yaml"
    path.write_text(
        "name: step\nrobot: humanoid\nbase: floating\nduration: 1.0\n"
        "initial: {keyframe: stand}\n"
        "behaviors:\n"
        "  - {name: joint_limits, type: joint_limits, priority: 0}\n"
        "  - {name: balance, type: com, axes: xy, priority: 1, target: hold}\n"
        "  - {name: right_hand, type: position, frame: right_hand, priority: 2,\n"
        "     gains: {frequency: 4.0, damping_ratio: 1.0}, target: {offset: [0.1, -0.05, 0.1]}}\n"
        "  - {name: posture, type: posture, priority: 3,\n"
        "     gains: {frequency: 1.0, damping_ratio: 1.0}, target: hold}\n"
    )
    metrics = run_behavior(compile_behavior(path)).metrics
    assert not metrics["diverged"], metrics["diverged_reason"]
    assert not metrics["fell"]
    assert metrics["constraint_active_fraction"] > 0.1  # the bounded solve did act
    assert metrics["saturated_ticks"] == 0
