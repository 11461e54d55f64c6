"""Admissible contact wrenches on a floating base (`wbcspec.supports`).

Notation: J_s the supports' stacked Jacobian, f the planned wrenches (`SupportForces.wrenches`),
τ the commanded torque; the robot accelerates as v̇ = A⁻¹ (τ + J_sᵀ f − h) while its feet hold.
Each bound is checked on f itself, in the sole's axes, with the margins of `wbcspec.supports`.
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from wbcspec.behavior_file.compiler import Push, compile_behavior
from wbcspec.bounds import BoundSettings
from wbcspec.controller import ControllerSettings, Level, PrioritizedController, Stack
from wbcspec.errors import SpecError
from wbcspec.runner import run_behavior
from wbcspec.state import RobotState
from wbcspec.supports import (
    BOUND_MARGIN,
    FRICTION_MARGIN,
    Sole,
    SoleError,
    capture_bounds,
    find_sole,
    support_polygon,
)
from wbcspec.tasks import ComTask, PostureTask
from wbcspec.trajectories import Hold

ROOT = Path(__file__).resolve().parent.parent
STANDING = ROOT / "behaviors" / "standing"
FEET = ("left_foot", "right_foot")


def assert_admissible(output, state, controller, tolerance=1e-6):
    """Every support's planned wrench inside its bounds (friction pyramid, minimum normal force,
    centre of pressure in the shrunk sole, yaw moment), in its sole's axes."""
    split = controller._support_split
    forces = output.supports
    for index, sole in enumerate(split.soles):
        rotation = split._contact_axes(state)[index]
        force = rotation.T @ forces.wrenches[index, :3]
        moment = rotation.T @ forces.wrenches[index, 3:]
        normal = force[2]
        scale = tolerance * max(1.0, abs(normal))
        mu = FRICTION_MARGIN * sole.friction / math.sqrt(2.0)
        assert normal >= controller.settings.min_normal_force - scale, (index, force)
        assert abs(force[0]) <= mu * normal + scale and abs(force[1]) <= mu * normal + scale
        if sole.kind == "flat":
            (x, y), (cx, cy) = sole.half_size, sole.centre
            pressure = np.array([-moment[1], moment[0]]) / normal
            assert abs(pressure[0] - cx) <= BOUND_MARGIN * x + 1e-6, (index, pressure)
            assert abs(pressure[1] - cy) <= BOUND_MARGIN * y + 1e-6, (index, pressure)
            assert abs(moment[2]) <= mu * BOUND_MARGIN * min(x, y) * normal + scale


def balance_levels(robot, helpers):
    """CoM at priority 0, then a posture over every joint (balance.yaml as a stack)."""
    q_indices, v_indices = helpers.joint_indices(robot)
    return [
        Level(0, [ComTask("com", stiffness=100.0, damping=20.0, target=Hold())]),
        Level(
            1,
            [
                PostureTask(
                    "posture",
                    q_indices,
                    v_indices,
                    robot.nv,
                    stiffness=40.0,
                    damping=12.0,
                    target=Hold(),
                )
            ],
        ),
    ]


def pushed_state(robot, rng, speed):
    """The `stand` keyframe with the base moving as after a push (speed [m/s], random heading)
    and small joint velocities."""
    q, v = robot.keyframe("stand")
    heading = rng.uniform(0.0, 2.0 * math.pi)
    v = v.copy()
    v[:3] = speed * np.array([math.cos(heading), math.sin(heading), 0.0])
    v[6:] = 0.05 * rng.normal(size=robot.nv - 6)
    return q, v


def test_least_norm_split_is_kept_whenever_admissible():
    """On the states of a standing file's run, the bounded controller's torques equal the
    least-norm split's (bounds off) to 1e-9 of the torque's scale on every tick where no bound
    is active, and such ticks are most of them."""
    compiled = compile_behavior(STANDING / "multitask.yaml")
    states = []
    run_behavior(
        compiled,
        duration=0.6,
        observer=lambda time, simulator, output: states.append((*simulator.state(), time)),
    )
    bounded = Stack(compiled.robot, compiled.build_controller())
    unbounded = Stack(
        compiled.robot,
        compiled.build_controller(
            settings=ControllerSettings(
                contact_bounds=False,
                support_moment_arm=compiled.build_controller().settings.support_moment_arm,
            )
        ),
    )
    inactive = 0
    for q, v, time in states:
        with_bounds = bounded.tick(q, v, time)
        without = unbounded.tick(q, v, time)
        if with_bounds.bounds_active:
            continue
        inactive += 1
        scale = np.linalg.norm(without.commanded)
        assert np.linalg.norm(with_bounds.commanded - without.commanded) <= 1e-9 * scale, time
        np.testing.assert_array_equal(with_bounds.supports.wrenches, without.supports.wrenches)
    assert inactive >= 0.9 * len(states), (inactive, len(states))


@pytest.mark.parametrize("speed", [0.3, 0.6, 1.0])
def test_wrenches_stay_admissible_after_random_pushes(humanoid_floating, helpers, speed):
    """From the keyframe with the CoM moving as after a push (random heading), the planned
    wrench is inside every bound, and a bound is active once the push is large enough."""
    robot = humanoid_floating
    rng = np.random.default_rng(int(speed * 10))
    active = 0
    for _ in range(6):
        stack = PrioritizedController(
            robot, balance_levels(robot, helpers), supports=helpers.feet(robot)
        )
        state = RobotState(robot)
        state.update(*robot.keyframe("stand"), 0.0)
        stack.compute(state)
        state.update(*pushed_state(robot, rng, speed), 0.001)
        output = stack.compute(state)
        assert_admissible(output, state, stack)
        active += output.bounds_active
    if speed >= 0.6:
        assert active > 0


def test_levels_that_do_not_give_way_keep_their_accelerations(humanoid_floating, helpers):
    """With a bound active and levels giving way, the supports and every level above the first
    that gave way get exactly the accelerations of the unbounded hierarchy (to 1e-9): the force
    of a level lies in the null space of the levels above it and of the supports."""
    robot = humanoid_floating
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(8):
        levels = helpers.hands_com_posture_levels(robot)
        # The contact bounds alone: these pushed states also break torque limits, whose bounded
        # solve (tests/test_bounds.py) would change the reference too.
        paper = BoundSettings(enforce=False)
        bounded = PrioritizedController(
            robot, levels, supports=helpers.feet(robot), settings=ControllerSettings(bounds=paper)
        )
        reference = PrioritizedController(
            robot,
            helpers.hands_com_posture_levels(robot),
            supports=helpers.feet(robot),
            settings=ControllerSettings(contact_bounds=False, bounds=paper),
        )
        state = RobotState(robot)
        state.update(*robot.keyframe("stand"), 0.0)
        bounded.compute(state)
        reference.compute(state)
        state.update(*pushed_state(robot, rng, 1.2), 0.001)
        output = bounded.compute(state)
        expected = reference.compute(state)
        given_way = output.supports.given_way
        assert_admissible(output, state, bounded)
        if given_way is None or not given_way.any():
            continue
        # Levels in the controller's order, the supports first; those above the first given way.
        kept = int(np.argmax(given_way))
        assert kept >= 1
        support_jacobian = np.vstack([output.evaluations[f"support/{n}"].jacobian for n in FEET])
        accelerations = []
        for result in (output, expected):
            force = result.commanded + support_jacobian.T @ result.supports.wrenches.ravel()
            accelerations.append(state.inverse_mass_matrix @ (force - state.bias))
        tasks = [bounded.supports] + [level.tasks for level in bounded.levels]
        for index in range(kept):
            for task in tasks[index]:
                evaluation = output.evaluations[task.name]
                got, want = (evaluation.jacobian @ a + evaluation.drift for a in accelerations)
                size = np.linalg.norm(evaluation.jacobian, 2) * np.linalg.norm(accelerations[1])
                assert np.linalg.norm(got - want) <= 1e-9 * size, (task.name, got, want)
        checked += 1
    assert checked >= 3, checked


@pytest.mark.slow
def test_a_pushed_run_keeps_every_bound_at_every_tick():
    """A pelvis push of half the capture-point bound in a random direction: at every tick the
    planned wrenches are admissible, and the robot stands with its feet in place."""
    compiled = compile_behavior(STANDING / "balance.yaml")
    controller = compiled.build_controller()
    state = RobotState(compiled.robot)
    state.update(compiled.initial_q, compiled.initial_v, 0.0)
    mass = sum(inertia.mass for inertia in compiled.robot.model.inertias)
    polygon = support_polygon(controller._support_split.footprint(state))
    angle = float(np.random.default_rng(7).uniform(0.0, 360.0))
    (bound,) = capture_bounds(mass, state.com, polygon, angles=(angle,))
    direction = np.array([math.cos(math.radians(angle)), math.sin(math.radians(angle)), 0.0])
    force = 0.5 * bound.impulse / 0.2 * direction
    compiled.pushes = [Push("pelvis_link", force, 0.3, 0.2, np.zeros(3))]
    checks = {"ticks": 0, "active": 0}

    def check(time, simulator, output):
        assert_admissible(output, controller_state(simulator), controller)
        checks["ticks"] += 1
        checks["active"] += output.bounds_active

    own_state = RobotState(compiled.robot)

    def controller_state(simulator):
        own_state.update(*simulator.state(), 0.0)
        return own_state

    metrics = run_behavior(compiled, controller, duration=1.5, observer=check).metrics
    assert checks["ticks"] == 1500 and checks["active"] > 0
    assert metrics["fell"] is False
    assert metrics["supports"]["unilateral_violation_ticks"] == 0
    assert max(metrics["supports"]["max_displacement_m"].values()) < 0.01


# --- validated supports ---------------------------------------------------------------------

POINT_FEET = ROOT / "tests" / "models" / "point_feet.xml"
POINT_FEET_NAMES = ("front_left_foot", "front_right_foot", "hind_left_foot", "hind_right_foot")


def point_feet_file(tmp_path, kind: str | None, duration: float = 10.0) -> Path:
    """A standing file for the four-legged test robot; its feet listed as point contacts (kind
    "point"), or by name alone (flat, the default)."""
    if kind is None:
        contacts = "".join(f"  - {name}\n" for name in POINT_FEET_NAMES)
    else:
        contacts = "".join(f"  - {{frame: {name}, type: {kind}}}\n" for name in POINT_FEET_NAMES)
    path = tmp_path / "point_feet.yaml"
    path.write_text(
        f"name: point_feet\nrobot: {POINT_FEET}\nbase: floating\nduration: {duration}\n"
        "initial: {keyframe: stand}\ncontacts:\n" + contacts + "behaviors:\n"
        "  - {name: balance, type: com, priority: 0, target: hold}\n"
        "  - name: posture\n    type: posture\n    priority: 1\n"
        "    gains: {frequency: 1.0, damping_ratio: 1.0}\n    target: hold\n"
    )
    return path


def check_errors(path) -> list[str]:
    with pytest.raises(SpecError) as raised:
        compile_behavior(path)
    return str(raised.value).splitlines()


def test_sphere_feet_are_refused_as_flat_supports(tmp_path):
    lines = check_errors(point_feet_file(tmp_path, None))
    assert len(lines) == 4, lines
    for line, name in zip(lines, POINT_FEET_NAMES, strict=True):
        assert f"contacts.{POINT_FEET_NAMES.index(name)}: support '{name}'" in line, line
        assert "a sphere geom" in line and "type: point" in line, line
        assert line.startswith(f"{tmp_path / 'point_feet.yaml'}:"), line


@pytest.mark.slow
def test_a_point_feet_robot_stands_ten_seconds_on_point_contacts(tmp_path):
    compiled = compile_behavior(point_feet_file(tmp_path, "point"))
    controller = compiled.build_controller()
    assert [sole.kind for sole in controller._support_split.soles] == ["point"] * 4
    assert compiled.support_rows == 12
    metrics = run_behavior(compiled, controller).metrics
    assert metrics["duration_s"] == pytest.approx(10.0)
    assert not metrics["fell"] and not metrics["diverged"], metrics
    assert metrics["supports"]["unilateral_violation_ticks"] == 0
    assert metrics["supports"]["max_friction_ratio"] < 1.0
    assert max(metrics["supports"]["max_displacement_m"].values()) < 0.005


def humanoid_file(tmp_path, contacts: str = "", initial: str = "") -> Path:
    path = tmp_path / "stand.yaml"
    path.write_text(
        "name: stand\nrobot: humanoid\nbase: floating\nduration: 1.0\n"
        f"initial:\n  keyframe: stand\n{initial}{contacts}"
        "behaviors:\n  - {name: balance, type: com, priority: 0, target: hold}\n"
    )
    return path


def test_the_sole_bounds_at_a_depth_are_those_of_the_moment_about_the_sole():
    """A sole d below its frame: the centre-of-pressure rows of `Sole.local_bounds` hold exactly
    when p = (−m_s,y / f_z, m_s,x / f_z), with m_s = m + d e_z × f the moment about the sole's
    point under the frame, lies in the shrunk rectangle (random wrenches at the frame)."""
    rng = np.random.default_rng(3)
    sole = Sole("flat", 1.0, (0.1, 0.05), (0.02, -0.01), depth=0.035)
    matrix, limits = sole.local_bounds(0.0)
    x, y = (BOUND_MARGIN * size for size in sole.half_size)
    (cx, cy), d = sole.centre, sole.depth
    inside_seen = outside_seen = 0
    for _ in range(2000):
        force = np.array([*rng.uniform(-5.0, 5.0, 2), rng.uniform(10.0, 100.0)])
        moment = np.array([*rng.uniform(-15.0, 15.0, 2), 0.0])
        sole_moment = moment + d * np.cross([0.0, 0.0, 1.0], force)
        pressure = np.array([-sole_moment[1], sole_moment[0]]) / force[2]
        inside = abs(pressure[0] - cx) <= x and abs(pressure[1] - cy) <= y
        rows = matrix[5:9] @ np.concatenate([force, moment]) <= limits[5:9]
        assert bool(np.all(rows)) == inside, (force, moment)
        inside_seen += inside
        outside_seen += not inside
    assert inside_seen > 100 and outside_seen > 100


def test_an_ankle_frame_stands_on_the_sole_below_it(tmp_path):
    """The feet's bodies have their frames at the ankles, 80 mm above the soles: the soles are
    found below them and the supports' bounds and footprint are taken there."""
    compiled = compile_behavior(
        humanoid_file(tmp_path, "contacts: [left_foot_link, right_foot_link]\n")
    )
    controller = compiled.build_controller()
    soles = controller._support_split.soles
    assert [sole.depth for sole in soles] == pytest.approx([0.08, 0.08])
    state = RobotState(compiled.robot)
    state.update(compiled.initial_q, compiled.initial_v)
    footprint = controller._support_split.footprint(state)
    assert footprint[:, 2] == pytest.approx(0.0, abs=2e-3)  # on the floor, not at the ankles


@pytest.mark.slow
def test_the_humanoid_stands_on_its_ankle_frames(tmp_path):
    metrics = run_behavior(
        compile_behavior(humanoid_file(tmp_path, "contacts: [left_foot_link, right_foot_link]\n"))
    ).metrics
    assert not metrics["fell"] and not metrics["diverged"], metrics
    assert metrics["supports"]["unilateral_violation_ticks"] == 0
    assert max(metrics["supports"]["max_displacement_m"].values()) < 0.002
    assert metrics["behaviors"][0]["max_error"] < 0.002


FOOT_XML = """
<mujoco>
  <worldbody>
    <geom name="floor" type="plane" size="2 2 0.1"/>
    <body name="foot" pos="0 0 0.3">
      <freejoint/>
      <geom name="sole" type="box" pos="0.03 0 {offset}" size="0.1 0.05 0.01" mass="1"/>
    </body>
  </worldbody>
</mujoco>
"""


@pytest.mark.parametrize(
    ("offset", "message"),
    [
        (-0.21, "support frame 'foot' is 220.0 mm above its sole"),
        (0.03, "support frame 'foot' is 20.0 mm below its sole"),
    ],
)
def test_a_support_frame_far_above_or_below_its_sole_is_refused(offset, message):
    model = mujoco.MjModel.from_xml_string(FOOT_XML.format(offset=offset))
    with pytest.raises(SoleError) as raised:
        find_sole(model, "foot")
    assert message in str(raised.value) and "'sole'" in str(raised.value)


def test_a_support_frame_on_its_sole_has_no_depth():
    model = mujoco.MjModel.from_xml_string(FOOT_XML.format(offset=0.0105))
    sole = find_sole(model, "foot")
    assert sole.depth == 0.0
    assert sole.half_size == pytest.approx((0.1, 0.05)) and sole.centre == pytest.approx((0.03, 0))


def test_supports_off_the_floor_are_refused_with_the_gap(tmp_path, humanoid_floating):
    q, _ = humanoid_floating.keyframe("stand")
    raised = f"  base_position: [0.0, 0.0, {q[2] + 0.04:.6f}]\n"
    lines = check_errors(humanoid_file(tmp_path, initial=raised))
    assert len(lines) == 2, lines
    for line, name in zip(lines, FEET, strict=True):
        assert f"support '{name}' starts 40.0 mm above the floor" in line, line
    # Sunk into the floor is refused too; on it (the keyframe) is not.
    sunk = f"  base_position: [0.0, 0.0, {q[2] - 0.006:.6f}]\n"
    assert "6.0 mm into the floor" in check_errors(humanoid_file(tmp_path, initial=sunk))[0]
    compile_behavior(humanoid_file(tmp_path))


def test_wbc_check_prints_the_capture_point_bound_of_a_standing_file(humanoid_floating):
    """The bound per direction is m ω₀ d, d from the CoM's ground projection to the soles'
    polygon edge: backwards to the heels, sideways to the outer sole edge (24 x 10 cm soles)."""
    from typer.testing import CliRunner

    from wbcspec import cli

    result = CliRunner().invoke(cli.app, ["check", str(STANDING / "balance.yaml")])
    assert result.exit_code == 0, result.output
    (line,) = [line for line in result.output.splitlines() if "capture-point bound" in line]
    robot = humanoid_floating
    state = RobotState(robot)
    state.update(*robot.keyframe("stand"), 0.0)
    left = state.frame_placement(robot.frame_id("left_foot")).translation
    mass = sum(inertia.mass for inertia in robot.model.inertias)
    omega = math.sqrt(9.81 / (state.com[2] - left[2]))
    backwards = mass * omega * (state.com[0] - (left[0] - 0.12))
    forwards = mass * omega * (left[0] + 0.12 - state.com[0])
    sideways = mass * omega * (left[1] + 0.05 - state.com[1])
    assert f"180° {backwards:.1f}" in line and f"0° {forwards:.1f}," in line, line
    assert f"90° {sideways:.1f}" in line and f"270° {sideways:.1f}" in line, line
    assert 17.0 < backwards < 18.0 and 29.0 < sideways < 31.0 and 34.0 < forwards < 36.0
    assert f"ω0 {omega:.2f} 1/s" in line


def test_runs_report_the_capture_margin_and_friction_violations():
    """Standing still, the capture point stays where the CoM stands: its margin is the CoM's
    distance to the nearest polygon edge (the heels); no tick leaves the friction cone."""
    compiled = compile_behavior(STANDING / "balance.yaml")
    metrics = run_behavior(compiled, duration=0.3).metrics
    state = RobotState(compiled.robot)
    state.update(compiled.initial_q, compiled.initial_v, 0.0)
    controller = compiled.build_controller()
    polygon = support_polygon(controller._support_split.footprint(state))
    normals, offsets = polygon
    standing = float(np.min(offsets - normals @ state.com[:2]))
    assert metrics["supports"]["capture_margin_min"] == pytest.approx(standing, abs=1e-3)
    assert metrics["supports"]["friction_violation_ticks"] == 0


@pytest.mark.parametrize("angle", range(0, 360, 45))
def test_push_hold_holds_sixty_percent_of_the_bound_from_every_direction(angle):
    """`standing/push_hold.yaml`, its push turned to each of 8 directions at 60 % of that
    direction's capture-point bound: the robot stands, its feet move less than 1 cm, and no
    planned wrench pulls on the floor or leaves the friction cone."""
    from wbcspec.behavior_file.compiler import capture_bounds_at_start
    from wbcspec.push_bound import RUN_DURATION, holds

    compiled = compile_behavior(STANDING / "push_hold.yaml")
    (push,) = compiled.pushes
    bounds, _, _ = capture_bounds_at_start(compiled)
    bound = next(bound for bound in bounds if bound.angle == angle)
    if angle == 0:
        # The file's own push is the forward one.
        assert push.force[0] * push.duration == pytest.approx(0.6 * bound.impulse, rel=0.01)
    assert RUN_DURATION >= 2.0
    assert holds(compiled, angle, 0.6 * bound.impulse)


@pytest.mark.parametrize("name", sorted(path.name for path in STANDING.glob("*.yaml")))
def test_every_shipped_standing_file_keeps_its_wrenches_admissible(name):
    """At every tick of each shipped standing file (its first 2 s, pushes included): every
    support's planned wrench is inside its friction, unilateral, centre-of-pressure and yaw
    bounds."""
    compiled = compile_behavior(STANDING / name)
    controller = compiled.build_controller()
    own_state = RobotState(compiled.robot)
    ticks = []

    def check(time, simulator, output):
        own_state.update(*simulator.state(), time)
        assert_admissible(output, own_state, controller)
        ticks.append(time)

    metrics = run_behavior(compiled, controller, duration=2.0, observer=check).metrics
    assert len(ticks) == metrics["ticks"] == 2000
    assert metrics["supports"]["friction_violation_ticks"] == 0


@pytest.mark.parametrize(("offset", "outside"), [(0.4, True), (0.03, False)])
def test_a_com_target_beyond_the_supports_warns(tmp_path, offset, outside):
    """`wbc check` warns, at the target's line, of a centre-of-mass target whose ground point no
    stance on the feet holds; one over the feet passes."""
    path = tmp_path / "lean.yaml"
    path.write_text(
        "name: lean\nrobot: humanoid\nbase: floating\nduration: 1.0\n"
        "initial: {keyframe: stand}\nbehaviors:\n"
        f"  - {{name: balance, type: com, priority: 0, target: {{offset: [{offset}, 0, 0]}}}}\n"
    )
    warnings = [str(w) for w in compile_behavior(path).warnings if "polygon" in w.message]
    if not outside:
        assert warnings == []
        return
    assert len(warnings) == 1, warnings
    assert ":7:" in warnings[0] and "behaviors.0.target.offset" in warnings[0], warnings
    assert "mm outside the supports' polygon" in warnings[0]


@pytest.mark.parametrize(("force", "warned"), [(1000.0, True), (60.0, False)])
def test_a_push_beyond_the_capture_bound_warns(tmp_path, force, warned):
    """A 0.2 s push whose impulse exceeds the start stance's capture-point bound in its
    direction (34.8 N s forwards at `stand`) is a warning at its force; a smaller one is not."""
    path = tmp_path / "shove.yaml"
    path.write_text(
        "name: shove\nrobot: humanoid\nbase: floating\nduration: 1.0\n"
        "initial: {keyframe: stand}\npushes:\n"
        f"  - {{body: torso_link, force: [{force}, 0, 0], start: 0.5, duration: 0.2}}\n"
        "behaviors:\n  - {name: balance, type: com, priority: 0, target: hold}\n"
    )
    warnings = [str(w) for w in compile_behavior(path).warnings if "capture-point" in w.message]
    assert len(warnings) == int(warned), warnings
    if warned:
        assert "pushes.0.force" in warnings[0] and "200 N s" in warnings[0], warnings
