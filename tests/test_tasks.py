"""Task Jacobians, drifts and errors against finite differences; reference trajectories.

Jacobians: column i is the central difference of the task's value along velocity direction i,
``(x(q ⊕ h eᵢ) − x(q ⊖ h eᵢ)) / 2h`` with Pinocchio's ``integrate``; for tasks with an error
``e = x_ref − x``, ``x`` is read as ``−e`` at a fixed reference; orientations use
``log3(R(q ⊕ h eᵢ) R(q ⊖ h eᵢ)ᵀ) / 2h`` (world-axes angular velocity).

Drifts: along ``q(t) = integrate(q, v t)`` with v constant (zero joint acceleration)
``J̇ v = d/dt (J(q(t)) v)``, taken as a central difference of ``J v`` (points, CoM, orientations)
or as the second difference ``(x(h) − 2 x(0) + x(−h)) / h²`` of the value (obstacle distances).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import pytest

from wbcspec.controller import Level, PrioritizedController
from wbcspec.robot import ObstacleGeometry
from wbcspec.state import RobotState
from wbcspec.tasks import (
    ACTIVATION_ZONE,
    EffortTask,
    JointLimitTask,
    ObstacleTask,
    OrientationTask,
    PointTask,
    PostureTask,
)
from wbcspec.tasks.registry import FINITE_DIFFERENCE_CHECKS, behavior_types, unregister
from wbcspec.trajectories import Constant, Hold, MinimumJerk, Schedule, Sine

JACOBIAN_STEP = 1e-6
DRIFT_STEP = 1e-6
SECOND_DIFFERENCE_STEP = 1e-4
JACOBIAN_TOLERANCE = 1e-7
DRIFT_TOLERANCE = 1e-6
STATES_PER_TASK = 6
GAINS = {"stiffness": 100.0, "damping": 20.0}


# --- finite differences --------------------------------------------------------------------


def numeric_jacobian(state: RobotState, q, v, value, angular: bool = False) -> np.ndarray:
    """Central differences of value(state) along each velocity direction."""
    model = state.model
    columns = []
    for index in range(state.nv):
        step = np.zeros(state.nv)
        step[index] = JACOBIAN_STEP
        state.update(pin.integrate(model, q, step), v)
        plus = np.array(value(state), dtype=float)
        state.update(pin.integrate(model, q, -step), v)
        minus = np.array(value(state), dtype=float)
        if angular:
            columns.append(pin.log3(plus @ minus.T) / (2.0 * JACOBIAN_STEP))
        else:
            columns.append((plus - minus) / (2.0 * JACOBIAN_STEP))
    state.update(q, v)
    return np.column_stack(columns)


def numeric_rate(state: RobotState, q, v, value, step: float = DRIFT_STEP) -> np.ndarray:
    """d/dt value(state(t)) at t = 0 along q(t) = integrate(q, v t)."""
    model = state.model
    state.update(pin.integrate(model, q, step * v), v)
    plus = np.array(value(state), dtype=float)
    state.update(pin.integrate(model, q, -step * v), v)
    minus = np.array(value(state), dtype=float)
    state.update(q, v)
    return (plus - minus) / (2.0 * step)


def numeric_second_derivative(state: RobotState, q, v, value, step=SECOND_DIFFERENCE_STEP):
    """(x(h) − 2 x(0) + x(−h)) / h² along q(t) = integrate(q, v t)."""
    model = state.model
    samples = []
    for time in (step, 0.0, -step):
        state.update(pin.integrate(model, q, time * v), v)
        samples.append(np.array(value(state), dtype=float))
    state.update(q, v)
    return (samples[0] - 2.0 * samples[1] + samples[2]) / step**2


def task_velocity(task):
    return lambda state: task.compute_jacobian(state) @ state.v


# --- robots and states ---------------------------------------------------------------------


@pytest.fixture(params=["fixed", "floating"], scope="module")
def humanoid(request, helpers):
    return helpers.robot("humanoid", request.param)


def task_states(robot, helpers, seed: int, count: int = STATES_PER_TASK):
    """Random states over the whole joint ranges (random base pose when floating)."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        yield helpers.random_state(robot, rng, speed=1.0)


def make_tasks(robot, helpers) -> dict:
    """One task of each kinematic type, with the options the checks must cover: the
    finite-difference variants every registered type declares (`FiniteDifferenceCase`), those
    that need no obstacle in the scene."""
    tasks = {}
    for kind in behavior_types().values():
        case = kind.finite_difference_case
        if not case.obstacles:
            tasks.update({name: build(robot) for name, build in case.variants.items()})
    return tasks


def finite_difference_params(check: str) -> list:
    """(type, variant) of every registered type whose case lists ``check``, by variant name."""
    return [
        pytest.param(kind.name, variant, id=variant)
        for kind in behavior_types().values()
        if check in kind.finite_difference_case.checks
        for variant in kind.finite_difference_case.variants
    ]


def case_task(humanoid, helpers, type_name: str, variant: str):
    """The variant's task on the humanoid of the fixture's base, with the case's obstacles."""
    case = behavior_types()[type_name].finite_difference_case
    base = "floating" if humanoid.floating else "fixed"
    robot = helpers.robot("humanoid", base, case.obstacles)
    return robot, case, case.variants[variant](robot)


def case_states(robot, helpers, case, seed: int):
    """The case's states: over the whole joint ranges, or near the `stand` keyframe."""
    if case.near_keyframe:
        return obstacle_states(robot, helpers, seed)
    return task_states(robot, helpers, seed)


def pushing_rows(task, state, error: np.ndarray) -> np.ndarray | slice:
    """Rows whose Jacobian is −∂e/∂q: all of them, or those of a barrier that pushes (a row
    outside its threshold or margin has e = 0 whatever q)."""
    if task.compute_row_activation(state) is None:
        return slice(None)
    return np.flatnonzero(error != 0.0)


POSITION_TASKS = [
    param.values[1]
    for param in finite_difference_params("error_jacobian")
    if not behavior_types()[param.values[0]].finite_difference_case.obstacles
]
DRIFT_TASKS = [
    param.values[1]
    for param in finite_difference_params("drift")
    if not behavior_types()[param.values[0]].finite_difference_case.obstacles
]


def test_every_type_has_a_finite_difference_case() -> None:
    """A registered type is checked against finite differences, by checks the suite knows."""
    variants: list[str] = []
    for name, kind in behavior_types().items():
        case = kind.finite_difference_case
        assert case.variants, f"{name}: no finite-difference variant"
        assert case.checks, f"{name}: no finite-difference check"
        assert set(case.checks) <= set(FINITE_DIFFERENCE_CHECKS), name
        variants += case.variants
    assert len(variants) == len(set(variants)), "variant names are the tests' ids"


def fixed_reference(task, state) -> np.ndarray:
    return np.full(task.dim, 0.3)


@pytest.mark.parametrize(("type_name", "kind"), finite_difference_params("error_jacobian"))
def test_jacobian_of_error_tasks(humanoid, helpers, type_name, kind):
    robot, case, task = case_task(humanoid, helpers, type_name, kind)
    state = RobotState(robot)
    checked = 0
    for seed, (q, v) in enumerate(case_states(robot, helpers, case, seed=10)):
        state.update(q, v)
        reference = fixed_reference(task, state) + 0.01 * seed

        def value(s, reference=reference):
            return -task.compute_error(s, reference)

        expected = numeric_jacobian(state, q, v, value)
        rows = pushing_rows(task, state, task.compute_error(state, reference))
        checked += len(expected[rows])
        helpers.assert_relative(
            task.compute_jacobian(state)[rows],
            expected[rows],
            JACOBIAN_TOLERANCE * case.tolerance,
            1.0,
            kind,
        )
    assert checked, f"{kind}: no state where the task pushes"


@pytest.mark.parametrize("kind", ["point", "point_offset", "point_offset_xz"])
def test_point_jacobian_matches_position_differences(humanoid, helpers, kind):
    task = make_tasks(humanoid, helpers)[kind]
    state = RobotState(humanoid)
    for q, v in task_states(humanoid, helpers, seed=11, count=3):
        state.update(q, v)
        expected = numeric_jacobian(state, q, v, lambda s: task.position(s)[task.rows])
        helpers.assert_relative(
            task.compute_jacobian(state), expected, JACOBIAN_TOLERANCE, 1.0, kind
        )
        assert task.start_value(state) == pytest.approx(task.position(state)[task.rows])


def test_point_offset_is_the_offset_point(humanoid_fixed, helpers):
    robot = humanoid_fixed
    state = RobotState(robot)
    q, v = robot.keyframe("stand")
    state.update(q, v)
    point = np.array([0.03, -0.02, 0.05])
    task = PointTask("offset", robot.frame_id("right_hand"), point, axes="xz", **GAINS)
    placement = state.frame_placement(robot.frame_id("right_hand"))
    assert task.position(state) == pytest.approx(placement.act(point))
    assert task.start_value(state) == pytest.approx(placement.act(point)[[0, 2]])
    assert task.dim == 2


def test_orientation_jacobian_matches_rotation_differences(humanoid, helpers):
    robot = humanoid
    tasks = make_tasks(robot, helpers)
    orientation, pose = tasks["orientation"], tasks["pose"]
    state = RobotState(robot)
    for q, v in task_states(robot, helpers, seed=12):
        state.update(q, v)
        rotation = numeric_jacobian(
            state, q, v, lambda s: s.frame_placement(orientation.frame_id).rotation, angular=True
        )
        helpers.assert_relative(
            orientation.compute_jacobian(state), rotation, JACOBIAN_TOLERANCE, 1.0, "orientation"
        )
        frame = robot.frame_id("right_hand")
        pose_rotation = numeric_jacobian(
            state, q, v, lambda s, frame=frame: s.frame_placement(frame).rotation, angular=True
        )
        pose_translation = numeric_jacobian(state, q, v, lambda s: pose.translation.position(s))
        expected = np.vstack([pose_translation, pose_rotation])
        helpers.assert_relative(
            pose.compute_jacobian(state), expected, JACOBIAN_TOLERANCE, 1.0, "pose"
        )


def test_orientation_error_is_the_rotation_to_the_reference(humanoid_fixed, helpers):
    """e = log3(R_ref Rᵀ): rotating the frame by exp(e) about world axes reaches R_ref."""
    robot = humanoid_fixed
    state = RobotState(robot)
    rng = np.random.default_rng(13)
    task = OrientationTask("orientation", robot.frame_id("left_hand"), **GAINS, target=Hold())
    q, v = helpers.random_state(robot, rng)
    state.update(q, v)
    task.start_value(state)
    reference = np.array([0.2, -0.1, 0.3])
    error = task.compute_error(state, reference)
    rotation = state.frame_placement(task.frame_id).rotation
    target = pin.exp3(reference) @ task.start_rotation
    np.testing.assert_allclose(pin.exp3(error) @ rotation, target, atol=1e-12)
    np.testing.assert_allclose(error, reference, atol=1e-12)  # start rotation is R itself
    absolute = OrientationTask("absolute", task.frame_id, absolute=np.eye(3), **GAINS)
    np.testing.assert_allclose(
        pin.exp3(absolute.compute_error(state, None)) @ rotation, np.eye(3), atol=1e-12
    )


@pytest.mark.parametrize(("type_name", "kind"), finite_difference_params("drift"))
def test_drift_is_the_rate_of_task_velocity(humanoid, helpers, type_name, kind):
    robot, case, task = case_task(humanoid, helpers, type_name, kind)
    state = RobotState(robot)
    for q, v in case_states(robot, helpers, case, seed=14):
        state.update(q, v)
        drift = task.compute_drift(state)
        expected = numeric_rate(state, q, v, task_velocity(task))
        helpers.assert_relative(drift, expected, DRIFT_TOLERANCE * case.tolerance, 1.0, kind)


@pytest.mark.parametrize(("type_name", "kind"), finite_difference_params("inverse_dynamics"))
def test_jacobian_is_the_torque_rate_of_acceleration(humanoid, helpers, type_name, kind):
    """An effort-like task: J = ∂Γ/∂v̇ of the inverse dynamics Γ(q, v, v̇) (Pinocchio's RNEA),
    by central differences along each acceleration direction."""
    robot, case, task = case_task(humanoid, helpers, type_name, kind)
    state = RobotState(robot)
    data = robot.model.createData()
    for q, v in case_states(robot, helpers, case, seed=15):
        state.update(q, v)
        columns = []
        for index in range(robot.nv):
            step = np.zeros(robot.nv)
            step[index] = JACOBIAN_STEP
            plus = pin.rnea(robot.model, data, q, v, step)
            minus = pin.rnea(robot.model, data, q, v, -step)
            columns.append((plus - minus) / (2.0 * JACOBIAN_STEP))
        expected = np.column_stack(columns)
        helpers.assert_relative(
            task.compute_jacobian(state), expected, JACOBIAN_TOLERANCE * case.tolerance, 1.0, kind
        )


def test_point_drift_is_the_second_derivative_of_position(humanoid, helpers):
    """The same check through positions: ẍ at zero joint acceleration."""
    tasks = make_tasks(humanoid, helpers)
    state = RobotState(humanoid)
    for q, v in task_states(humanoid, helpers, seed=15, count=3):
        state.update(q, v)
        for kind in ("point", "point_offset_xz"):
            task = tasks[kind]
            expected = numeric_second_derivative(
                state, q, v, lambda s, task=task: task.position(s)[task.rows]
            )
            helpers.assert_relative(task.compute_drift(state), expected, 1e-4, 1.0, kind)
        expected = numeric_second_derivative(state, q, v, lambda s: s.com)
        helpers.assert_relative(state.com_drift, expected, 1e-4, 1.0, "com")


def test_posture_subset(humanoid, helpers):
    robot = humanoid
    names = ["waist_pitch", "left_elbow", "right_knee", "neck_yaw"]
    q_indices, v_indices = helpers.joint_indices(robot, names)
    task = PostureTask("posture", q_indices, v_indices, robot.nv, **GAINS)
    state = RobotState(robot)
    for q, v in task_states(robot, helpers, seed=16, count=2):
        state.update(q, v)
        jacobian = task.compute_jacobian(state)
        assert jacobian.shape == (4, robot.nv)
        np.testing.assert_array_equal(jacobian @ v, v[v_indices])
        assert not task.compute_drift(state).any()
        np.testing.assert_array_equal(task.start_value(state), q[q_indices])
        second = numeric_second_derivative(state, q, v, lambda s: s.q[q_indices])
        np.testing.assert_allclose(second, 0.0, atol=1e-6)


def test_evaluation_assembles_the_command(humanoid_fixed, helpers):
    """F* = ẍ_ref + K_p e + K_d (ẋ_ref − J v), ẋ = J v, U = ½ K_p ‖e‖²."""
    robot = humanoid_fixed
    rng = np.random.default_rng(17)
    target = Sine([0.02, 0.03, 0.0], [0.5, 1.0, 2.0], [0.1, 0.0, 0.3], [0.01, 0.0, -0.02])
    task = helpers.left_hand(robot, target)
    state = RobotState(robot)
    q0, v0 = helpers.near_keyframe(robot, rng)
    state.update(q0, v0, 0.0)
    start = task.position(state).copy()
    task.evaluate(state)
    q, v = helpers.near_keyframe(robot, rng)
    state.update(q, v, 0.7)
    evaluation = task.evaluate(state)
    x_ref, xd_ref, xdd_ref = target.sample(0.7)
    assert target.origin == pytest.approx(start)
    jacobian = task.compute_jacobian(state)
    error = x_ref - task.position(state)
    np.testing.assert_allclose(evaluation.error, error, atol=1e-14)
    np.testing.assert_allclose(evaluation.velocity, jacobian @ v, atol=1e-13)
    expected = xdd_ref + 400.0 * error + 40.0 * (xd_ref - jacobian @ v)
    np.testing.assert_allclose(evaluation.command, expected, atol=1e-10)
    assert evaluation.potential == pytest.approx(0.5 * 400.0 * error @ error)
    assert evaluation.activation is None
    np.testing.assert_allclose(evaluation.reference, x_ref)


# --- joint limits --------------------------------------------------------------------------


def test_joint_limit_task(humanoid, helpers):
    robot = humanoid
    names = ["left_elbow", "right_knee", "waist_yaw"]
    q_indices, v_indices = helpers.joint_indices(robot, names)
    lower, upper = robot.joint_limit_arrays()
    joint_rows = [robot.joint_names.index(name) for name in names]
    lower, upper = lower[joint_rows], upper[joint_rows]
    margin = 0.2
    task = JointLimitTask("limits", q_indices, v_indices, lower, upper, margin, robot.nv, **GAINS)
    posture = PostureTask("selection", q_indices, v_indices, robot.nv, **GAINS)
    state = RobotState(robot)
    q, v = helpers.near_keyframe(robot, np.random.default_rng(18))

    def at(values):
        configuration = q.copy()
        configuration[q_indices] = values
        state.update(configuration, v)
        return configuration

    # Inside the margin of the lower limit for joint 0, of the upper for 1, outside for 2.
    inside = np.array(
        [lower[0] + 0.3 * margin, upper[1] - 0.5 * margin, 0.5 * (lower[2] + upper[2])]
    )
    configuration = at(inside)
    np.testing.assert_array_equal(task.compute_jacobian(state), posture.compute_jacobian(state))
    assert not task.compute_drift(state).any()
    error = task.compute_error(state, None)
    assert error[0] > 0.0, "the lower-limit barrier must push the joint up"
    assert error[1] < 0.0, "the upper-limit barrier must push the joint down"
    assert error[2] == 0.0
    assert error[[0, 1]] == pytest.approx([0.7 * margin, -0.5 * margin])
    # Where the barrier acts, J = −∂e/∂q: F* = K_p e is the negative gradient of U.
    expected = numeric_jacobian(state, configuration, v, lambda s: -task.compute_error(s, None))
    np.testing.assert_allclose(expected[:2], task.compute_jacobian(state)[:2], atol=1e-7)
    activation = task.compute_row_activation(state)
    assert activation == pytest.approx([1.0, 1.0, 0.0])
    evaluation = task.evaluate(state)
    assert evaluation.activation == pytest.approx([1.0, 1.0, 0.0])
    command = 100.0 * error - 20.0 * (task.compute_jacobian(state) @ v)
    np.testing.assert_allclose(evaluation.command, command, atol=1e-12)

    # Sweep joint 0 from its lower limit out of the margin (and joint 1 from its upper limit):
    # activation in [0, 1], 1 deep inside, 0 outside, non-increasing away from the limit, and
    # continuous: refining the sweep ten times shrinks the largest step about ten times.
    for row, limit, direction in ((0, lower[0], 1.0), (1, upper[1], -1.0)):

        def sweep(count, row=row, limit=limit, direction=direction):
            distances = np.linspace(0.0, 1.5 * margin, count)
            values = []
            for distance in distances:
                sample = inside.copy()
                sample[row] = limit + direction * distance
                at(sample)
                values.append(task.compute_row_activation(state)[row])
            return distances, np.array(values)

        distances, values = sweep(751)
        assert values.min() >= 0.0 and values.max() <= 1.0
        assert np.all(values[distances <= 0.5 * margin] == 1.0)
        assert np.all(values[distances >= margin] == 0.0)
        assert np.all(np.diff(values) <= 1e-15), "activation grows toward the limit"
        coarse = np.abs(np.diff(values)).max()
        fine = np.abs(np.diff(sweep(7501)[1])).max()
        assert fine <= 0.2 * coarse and fine < 0.05, f"activation jumps {fine:.3g}"


# --- obstacle distances --------------------------------------------------------------------

OBSTACLE_GAP = 0.05
OBSTACLE_RADIUS = 0.05
OBSTACLE_BOX = np.array([0.03, 0.04, 0.05])
OBSTACLE_CAPSULE = (0.03, 0.06)
HAND_BOX = (np.array([0.0, 0.0, -0.08]), np.array([0.045, 0.016, 0.08]))
FOREARM = (0.037, -0.02, -0.23)  # radius, axis end points (z) in the forearm's frame
HEAD = (np.array([0.015, 0.0, 0.125]), np.array([0.10, 0.08, 0.115]))


@dataclass(frozen=True)
class Placement:
    """An obstacle at `OBSTACLE_GAP` (or `gap`) from a chosen point of a robot geom.

    Attributes:
        body: robot body.
        point: the point on the geom's surface, body frame [m].
        outward: the surface's outward normal there, body frame.
        along: a tangent direction of the robot feature (edge or axis), body frame; crossed
            obstacle edges and axes are laid perpendicular to it.
        obstacle: "sphere", "box face", "box edge", "box vertex", "capsule side", "capsule cap".
        features: what `ObstacleTask.contact_features` must report.
        gap: signed distance at the keyframe [m] (negative: overlapping).
    """

    body: str
    point: tuple
    outward: tuple
    along: tuple
    obstacle: str
    features: tuple[str, str]
    gap: float = OBSTACLE_GAP


def _hand(offset, outward, along=(0.0, 0.0, 1.0)):
    centre, half = HAND_BOX
    return tuple(centre + half * np.array(offset)), outward, along


def _forearm_side():
    radius, top, bottom = FOREARM
    return (radius, 0.0, 0.5 * (top + bottom)), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)


def _forearm_cap():
    radius, _, bottom = FOREARM
    outward = np.array([np.sin(np.pi / 3), 0.0, -np.cos(np.pi / 3)])
    return tuple(np.array([0.0, 0.0, bottom]) + radius * outward), tuple(outward), (0, 1.0, 0)


def _head():
    centre, axes = HEAD
    direction = np.array([1.0, 0.4, 0.6])
    on_surface = axes * direction / np.linalg.norm(direction)
    outward = on_surface / axes**2
    return tuple(centre + on_surface), tuple(outward / np.linalg.norm(outward)), (0, 1.0, 0)


FACE = _hand((0.0, 1.0, 0.0), (0.0, 1.0, 0.0))
EDGE = _hand((1.0, 1.0, 0.0), (1.0, 1.0, 0.0))
VERTEX = _hand((1.0, 1.0, -1.0), (1.0, 1.0, -1.0))
HAND, FOREARM_LINK, HEAD_LINK = "left_hand_link", "left_forearm_link", "head_link"
PLACEMENTS = {
    "box face · sphere": Placement(HAND, *FACE, "sphere", ("face", "sphere")),
    "box face · sphere, overlapping": Placement(
        HAND, *FACE, "sphere", ("face", "sphere"), gap=-0.01
    ),
    "box edge · sphere": Placement(HAND, *EDGE, "sphere", ("edge", "sphere")),
    "box vertex · sphere": Placement(HAND, *VERTEX, "sphere", ("vertex", "sphere")),
    "box face · box vertex": Placement(HAND, *FACE, "box vertex", ("face", "vertex")),
    "box vertex · box face": Placement(HAND, *VERTEX, "box face", ("vertex", "face")),
    "box edge · box edge": Placement(HAND, *EDGE, "box edge", ("edge", "edge")),
    "box edge · capsule side": Placement(HAND, *EDGE, "capsule side", ("edge", "cylinder")),
    "box face · capsule cap": Placement(HAND, *FACE, "capsule cap", ("face", "sphere")),
    "capsule side · sphere": Placement(
        FOREARM_LINK, *_forearm_side(), "sphere", ("cylinder", "sphere")
    ),
    "capsule side · capsule side": Placement(
        FOREARM_LINK, *_forearm_side(), "capsule side", ("cylinder", "cylinder")
    ),
    "capsule side · box edge": Placement(
        FOREARM_LINK, *_forearm_side(), "box edge", ("cylinder", "edge")
    ),
    "capsule cap · box face": Placement(
        FOREARM_LINK, *_forearm_cap(), "box face", ("sphere", "face")
    ),
    "ellipsoid · sphere": Placement(HEAD_LINK, *_head(), "sphere", ("ellipsoid", "sphere")),
    "ellipsoid · box face": Placement(HEAD_LINK, *_head(), "box face", ("ellipsoid", "face")),
    "ellipsoid · capsule side": Placement(
        HEAD_LINK, *_head(), "capsule side", ("ellipsoid", "cylinder")
    ),
}


def _rotation_taking(local: list, world: list) -> np.ndarray:
    """The rotation mapping two orthonormal local directions onto two world ones."""

    def frame(first, second):
        first, second = np.asarray(first, float), np.asarray(second, float)
        return np.column_stack([first, second, np.cross(first, second)])

    return frame(*world) @ frame(*local).T


def _placed_obstacle(name: str, placement: Placement, hand_pose: pin.SE3) -> ObstacleGeometry:
    """The obstacle whose named feature faces the robot point across the placement's gap."""
    rotation = hand_pose.rotation
    outward = rotation @ np.asarray(placement.outward, float)
    outward /= np.linalg.norm(outward)
    along = rotation @ np.asarray(placement.along, float)
    crossing = np.cross(outward, along)
    crossing /= np.linalg.norm(crossing)
    along = np.cross(crossing, outward)
    nearest = hand_pose.act(np.asarray(placement.point, float)) + placement.gap * outward
    orientation = np.eye(3)
    shape = placement.obstacle.split()[0]
    if placement.obstacle == "sphere":
        centre, size = nearest + OBSTACLE_RADIUS * outward, (OBSTACLE_RADIUS,)
    elif shape == "box":
        size = tuple(OBSTACLE_BOX)
        diagonal = {
            "box face": np.array([0.0, 0.0, 1.0]),
            "box edge": np.array([0.0, 1.0, 1.0]),
            "box vertex": np.array([1.0, 1.0, 1.0]),
        }[placement.obstacle]
        # The feature's corner of the box, local diag ⊙ half sizes, faces the robot along −n;
        # the edge runs along local x, laid across the robot's feature.
        unit = diagonal / np.linalg.norm(diagonal)
        if placement.obstacle == "box vertex":
            side = np.cross(unit, [1.0, 0.0, 0.0])
            orientation = _rotation_taking([unit, side / np.linalg.norm(side)], [-outward, along])
        else:
            orientation = _rotation_taking([unit, [1.0, 0.0, 0.0]], [-outward, crossing])
        centre = nearest - orientation @ (diagonal * OBSTACLE_BOX)
    else:
        radius, half_length = OBSTACLE_CAPSULE
        size = OBSTACLE_CAPSULE
        if placement.obstacle == "capsule side":
            orientation = _rotation_taking([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]], [crossing, -outward])
            centre = nearest + radius * outward
        else:
            orientation = _rotation_taking([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]], [outward, along])
            centre = nearest + (radius + half_length) * outward
    quaternion = pin.Quaternion(orientation).coeffs()  # x, y, z, w
    return ObstacleGeometry(
        name,
        shape,
        tuple(float(x) for x in centre),
        tuple(float(x) for x in size),
        (float(quaternion[3]), *(float(x) for x in quaternion[:3])),
    )


def obstacle_name(placement: str) -> str:
    return "obstacle_" + "".join(c if c.isalnum() else "_" for c in placement)


def obstacle_robot(helpers, base: str):
    """The humanoid with every placement's obstacle, placed at the `stand` keyframe."""
    plain = helpers.robot("humanoid", "fixed")
    state = RobotState(plain)
    state.update(*plain.keyframe("stand"))
    obstacles = []
    for label, placement in PLACEMENTS.items():
        pose = state.frame_placement(plain.model.getFrameId(placement.body, pin.FrameType.BODY))
        obstacles.append(_placed_obstacle(obstacle_name(label), placement, pose))
    return helpers.robot("humanoid", base, tuple(obstacles))


def obstacle_states(robot, helpers, seed: int, count: int = 4):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        q, v = helpers.near_keyframe(robot, rng, spread=0.03, speed=1.0)
        if robot.floating:
            v[:6] = 0.3 * rng.normal(size=6)
        yield q, v


def obstacle_task(robot, placement: str = "box vertex · sphere", body: str | None = None):
    body = body or PLACEMENTS[placement].body
    return ObstacleTask(
        "obstacle", robot, [body], [obstacle_name(placement)], threshold=0.1, **GAINS
    )


@pytest.mark.parametrize("base", ["fixed", "floating"])
@pytest.mark.parametrize("placement", list(PLACEMENTS))
def test_obstacle_distance_jacobian(helpers, base, placement):
    robot = obstacle_robot(helpers, base)
    task = obstacle_task(robot, placement)
    state = RobotState(robot)
    state.update(*robot.keyframe("stand"))
    gap = PLACEMENTS[placement].gap
    assert task.distances(state)[0] == pytest.approx(gap, abs=1e-6)
    assert task.contact_features(state) == [PLACEMENTS[placement].features]
    for q, v in obstacle_states(robot, helpers, seed=19):
        state.update(q, v)
        distance = task.distances(state)[0]
        assert -task.threshold < distance < task.threshold
        expected = numeric_jacobian(state, q, v, task.distances)
        helpers.assert_relative(task.compute_jacobian(state), expected, 1e-5, 1.0, placement)
        error = task.compute_error(state, None)
        assert error == pytest.approx([task.threshold - distance])


@pytest.mark.parametrize("base", ["fixed", "floating"])
@pytest.mark.parametrize("placement", list(PLACEMENTS))
def test_obstacle_distance_drift(helpers, base, placement):
    """d̈ at v̇ = 0 at states where the witness points stay on the placement's features.

    Two references along q(t) = q ⊕ v t: the central difference of ḋ = J v and the second
    difference of d. MuJoCo's convex solver, used for ellipsoids, places witness points only to
    about 1e-7 m (its distances to about 1e-12 m), which leaves a smooth error of ~1e-3 in the
    rate of J v, and noise of ~1e-4 in the second difference at the usual step: ellipsoid
    pairs are checked against the second difference of d alone, at a longer step.
    """
    robot = obstacle_robot(helpers, base)
    task = obstacle_task(robot, placement)
    state = RobotState(robot)
    exact_witness = "ellipsoid" not in PLACEMENTS[placement].features
    failures = []
    for q, v in obstacle_states(robot, helpers, seed=20):
        state.update(q, v)
        assert task.contact_features(state) == [PLACEMENTS[placement].features]
        drift = task.compute_drift(state)
        step = SECOND_DIFFERENCE_STEP if exact_witness else 3.0 * SECOND_DIFFERENCE_STEP
        second = numeric_second_derivative(state, q, v, task.distances, step)
        references = {"d̈ from d": (second, 1e-5 if exact_witness else 3e-5)}
        if exact_witness:
            rate = numeric_rate(state, q, v, task_velocity(task))
            references["d̈ from J v"] = (rate, 1e-5)
        for label, (expected, tolerance) in references.items():
            if helpers.relative_error(drift, expected, 1.0) > tolerance:
                failures.append(f"drift {drift[0]:+.6f} vs {label} {expected[0]:+.6f}")
    assert not failures, f"{placement}: " + "; ".join(failures)


def test_obstacle_activation_and_far_rows(helpers):
    robot = obstacle_robot(helpers, "fixed")
    task = obstacle_task(robot)
    state = RobotState(robot)
    state.update(*robot.keyframe("stand"))
    # 5 cm away with a 10 cm threshold: half way in, fully active (ramp over the outer 2 cm).
    assert task.compute_row_activation(state) == pytest.approx([1.0])
    assert task.compute_error(state, None) == pytest.approx([0.05], abs=1e-6)
    far = obstacle_task(robot, body="right_hand_link")
    # Beyond the zone a row is not measured: it reads as at the zone's edge, with no features.
    assert far.distances(state)[0] == pytest.approx(task.threshold * (1.0 + ACTIVATION_ZONE))
    assert far.contact_features(state) == [None]
    assert not far.compute_jacobian(state).any() and not far.compute_drift(state).any()
    assert far.compute_row_activation(state) == pytest.approx([0.0])
    assert far.compute_error(state, None) == pytest.approx([0.0])
    assert far.evaluate(state).activation == pytest.approx([0.0])


def test_obstacle_overlap_pushes_out(helpers):
    """Overlapping, d < 0 and its gradient still points out of the obstacle: the error grows
    with the overlap and the potential's descent direction J increases d."""
    robot = obstacle_robot(helpers, "fixed")
    placement = "box face · sphere, overlapping"
    task = obstacle_task(robot, placement)
    state = RobotState(robot)
    state.update(*robot.keyframe("stand"))
    assert task.distances(state)[0] == pytest.approx(-0.01, abs=1e-6)
    assert task.compute_error(state, None) == pytest.approx([0.11], abs=1e-6)
    q, v = robot.keyframe("stand")
    step = 1e-3 * task.compute_jacobian(state)[0]
    state.update(pin.integrate(robot.model, q, step), v)
    assert task.distances(state)[0] > -0.01


def test_obstacle_distances_follow_in_place_updates(helpers):
    """A state updated with the same array (modified in place) at the same time is a new state."""
    robot = obstacle_robot(helpers, "fixed")
    task = obstacle_task(robot)
    state = RobotState(robot)
    q, v = robot.keyframe("stand")
    q = q.copy()
    state.update(q, v)
    before = task.distances(state)[0]
    q[robot.joint("left_shoulder_roll").q_index] += 0.1
    state.update(q, v)
    fresh = obstacle_task(robot)
    assert task.distances(state)[0] == pytest.approx(fresh.distances(state)[0], abs=1e-9), (
        f"stale distance {before:.5f} kept after the state changed"
    )


# --- effort --------------------------------------------------------------------------------


def test_effort_task(humanoid_fixed, helpers):
    robot = humanoid_fixed
    task = EffortTask("effort", robot.nv, stiffness=0.0, damping=0.0)
    state = RobotState(robot)
    q, v = helpers.random_state(robot, np.random.default_rng(21))
    state.update(q, v)
    evaluation = task.evaluate(state)
    np.testing.assert_array_equal(evaluation.jacobian, state.mass_matrix)
    assert not evaluation.drift.any()
    np.testing.assert_array_equal(evaluation.error, -state.bias)
    np.testing.assert_array_equal(evaluation.command, -state.bias)
    assert evaluation.potential == pytest.approx(0.5 * state.bias @ state.bias)


def test_effort_level_gives_the_least_generalized_force(humanoid_fixed, helpers):
    """Below a hand task, U = ½‖Γ‖² leaves the smallest Γ that still gives the hand its F*:
    Γ = Mᵀ (M Mᵀ)⁻¹ (F* − J̇v + M h) with M = J A⁻¹."""
    robot = humanoid_fixed
    rng = np.random.default_rng(22)
    for _ in range(3):
        state = RobotState(robot)
        state.update(*helpers.near_keyframe(robot, rng, spread=0.2, speed=0.5))
        hand = helpers.left_hand(robot, Constant([0.02, 0.0, 0.01], relative=True))
        effort = EffortTask("effort", robot.nv, stiffness=0.0, damping=0.0)
        controller = PrioritizedController(robot, [Level(0, [hand]), Level(1, [effort])])
        output = controller.compute(state)
        evaluation = output.evaluations["hand"]
        mapping = evaluation.jacobian @ state.inverse_mass_matrix
        required = evaluation.command - evaluation.drift + mapping @ state.bias
        least = mapping.T @ np.linalg.solve(mapping @ mapping.T, required)
        helpers.assert_relative(output.commanded, least, 1e-9, what="least-effort torque")


# --- trajectories --------------------------------------------------------------------------


def numeric_derivatives(trajectory, tau: float, step: float = 1e-5):
    plus, _, _ = trajectory.sample(tau + step)
    here, _, _ = trajectory.sample(tau)
    minus, _, _ = trajectory.sample(tau - step)
    velocity = (plus - minus) / (2.0 * step)
    acceleration = (plus - 2.0 * here + minus) / step**2
    return velocity, acceleration


def test_sine_derivatives():
    trajectory = Sine([0.04, -0.02, 0.1], [0.5, 1.3, 2.0], [0.0, 0.7, -1.1], [0.0, 0.01, -0.2])
    trajectory.bind(np.array([0.3, -0.1, 0.8]))
    x0, _, _ = trajectory.sample(0.0)
    np.testing.assert_allclose(x0, [0.3, -0.1 + 0.01, 0.8 - 0.2], atol=1e-15)
    for tau in np.linspace(0.0, 3.0, 31):
        _, velocity, acceleration = trajectory.sample(tau)
        numeric_velocity, numeric_acceleration = numeric_derivatives(trajectory, tau)
        np.testing.assert_allclose(velocity, numeric_velocity, atol=1e-8)
        np.testing.assert_allclose(acceleration, numeric_acceleration, atol=1e-4)


@pytest.mark.parametrize("relative", [False, True])
def test_minimum_jerk(relative):
    times = [0.5, 1.2, 2.0]
    values = [[0.1, -0.2], [0.4, 0.0], [0.3, 0.3]]
    trajectory = MinimumJerk(times, values, relative=relative)
    origin = np.array([0.2, 0.1])
    trajectory.bind(origin)
    offset = origin if relative else 0.0
    x, xd, xdd = trajectory.sample(0.0)
    np.testing.assert_allclose(x, origin)
    assert not xd.any() and not xdd.any()
    for time, value in zip(times, values, strict=True):
        x, xd, xdd = trajectory.sample(time)
        np.testing.assert_allclose(x, np.array(value) + offset, atol=1e-15)
        np.testing.assert_allclose(xd, 0.0, atol=1e-15)
        np.testing.assert_allclose(xdd, 0.0, atol=1e-12)
    x, xd, _ = trajectory.sample(5.0)
    np.testing.assert_allclose(x, np.array(values[-1]) + offset)
    assert not xd.any()
    for tau in np.linspace(0.01, 2.4, 97):
        _, velocity, acceleration = trajectory.sample(tau)
        numeric_velocity, numeric_acceleration = numeric_derivatives(trajectory, tau)
        np.testing.assert_allclose(velocity, numeric_velocity, atol=1e-7)
        np.testing.assert_allclose(acceleration, numeric_acceleration, atol=1e-3)


def test_minimum_jerk_from_a_waypoint_at_zero():
    trajectory = MinimumJerk([0.0, 1.0], [[1.0], [2.0]])
    trajectory.bind(np.array([5.0]))  # ignored: the first waypoint is at τ = 0
    assert trajectory.sample(0.0)[0] == pytest.approx([1.0])
    assert trajectory.sample(0.5)[0] == pytest.approx([1.5])
    with pytest.raises(RuntimeError):
        MinimumJerk([1.0], [[0.0]]).sample(0.5)


def test_a_set_point_changed_between_ticks_is_followed(helpers):
    """A constant target is read at every tick: a new value, or a new target, applies at the
    next one."""
    robot = helpers.robot("humanoid", "fixed")
    task = helpers.left_hand(robot, Constant([0.3, 0.2, 1.0]))
    state = RobotState(robot)
    state.update(*robot.keyframe("stand"))
    assert task.evaluate(state).reference == pytest.approx([0.3, 0.2, 1.0])
    task.target.value = np.array([0.3, 0.25, 1.0])
    assert task.evaluate(state).reference == pytest.approx([0.3, 0.25, 1.0])
    task.target = Constant([0.2, 0.2, 0.9])
    assert task.evaluate(state).reference == pytest.approx([0.2, 0.2, 0.9])


def test_hold_and_constant():
    hold = Hold()
    with pytest.raises(RuntimeError):
        hold.sample(0.0)
    hold.bind(np.array([1.0, 2.0]))
    x, xd, xdd = hold.sample(3.0)
    np.testing.assert_array_equal(x, [1.0, 2.0])
    assert not xd.any() and not xdd.any()
    constant = Constant([0.5, -0.5], relative=True)
    constant.bind(np.array([1.0, 2.0]))
    np.testing.assert_array_equal(constant.sample(1.0)[0], [1.5, 1.5])
    absolute = Constant([0.5, -0.5])
    absolute.bind(np.array([1.0, 2.0]))
    np.testing.assert_array_equal(absolute.sample(1.0)[0], [0.5, -0.5])


@pytest.mark.parametrize(
    ("start", "stop", "blend"),
    [(0.5, 2.0, 0.3), (0.0, 1.5, 0.4), (1.0, None, 0.25), (0.2, 0.7, 0.3), (0.5, 3.0, 1e-3)],
)
def test_schedule_activation_is_continuous(start, stop, blend):
    schedule = Schedule(start=start, stop=stop, blend=blend)
    times = np.linspace(-0.5, 4.0, 90001)
    values = np.array([schedule.activation(float(time)) for time in times])
    assert values.min() >= 0.0 and values.max() <= 1.0
    step = times[1] - times[0]
    slope_bound = 1.875 / blend
    # A ramp of duration blend rises by at most its steepest slope times the step; the
    # "from the beginning" rule (start 0) starts at 1 before time 0 would: no ramp to check.
    jumps = np.abs(np.diff(values))
    inside = times[1:] > 0.0 if start <= 0.0 else np.ones(len(jumps), dtype=bool)
    assert jumps[inside].max() <= slope_bound * step * (1.0 + 1e-6) + 1e-12
    assert values[times < start].max(initial=0.0) == 0.0
    if stop is not None:
        assert values[times >= stop].max() == 0.0
        middle = 0.5 * (start + stop)
        if stop - start >= 2 * blend:
            assert schedule.activation(middle) == 1.0
    else:
        assert values[-1] == 1.0


def test_schedule_defaults():
    assert Schedule().activation(0.0) == 1.0
    assert Schedule().activation(100.0) == 1.0
    sharp = Schedule(start=1.0, stop=2.0)
    assert sharp.activation(0.999) == 0.0
    assert sharp.activation(1.0) == 1.0
    assert sharp.activation(2.0) == 0.0


# --- potentials ------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", [*DRIFT_TASKS, "posture", "limits"])
def test_potential_decreases_along_the_error(humanoid, helpers, kind):
    """The command follows the potential's negative gradient: along any motion,
    dU/dt = −K_p eᵀ J v for U = ½ K_p ‖e‖² (exact for rotation vectors too, whose log map
    leaves the rotation axis invariant), compared with a central difference of U."""
    robot = humanoid
    if kind == "limits":
        names = ["left_elbow", "right_knee", "waist_yaw"]
        q_indices, v_indices = helpers.joint_indices(robot, names)
        lower, upper = robot.joint_limit_arrays()
        rows = [robot.joint_names.index(name) for name in names]
        # A margin just under half the narrowest range: most random states put a joint inside
        # one of its two zones, none inside both.
        margin = 0.45 * float(np.min(upper[rows] - lower[rows]))
        task = JointLimitTask(
            "limits", q_indices, v_indices, lower[rows], upper[rows], margin, robot.nv, **GAINS
        )
    else:
        task = make_tasks(robot, helpers)[kind]
    state = RobotState(robot)
    rates = []
    for seed, (q, v) in enumerate(task_states(robot, helpers, seed=30, count=4)):
        state.update(q, v)
        reference = None if kind == "limits" else fixed_reference(task, state) + 0.01 * seed
        if kind in ("orientation", "pose"):
            task.start_value(state)  # the rotation the rotation-vector target is applied to

        def potential(s, reference=reference):
            return task.compute_potential(task.compute_error(s, reference))

        error = task.compute_error(state, reference)
        expected = -task.stiffness * error @ (task.compute_jacobian(state) @ v)
        measured = float(numeric_rate(state, q, v, potential))
        assert measured == pytest.approx(expected, rel=1e-5, abs=1e-8 * task.stiffness), kind
        rates.append(abs(expected))
    assert max(rates) > 1e-3 * task.stiffness, "no state moved the potential"


def test_every_type_module_is_imported_by_the_package() -> None:
    """Importing `wbcspec.tasks` registers every type its modules declare, one per module named
    after it: a type module left out of the package's imports would be missing silently."""
    import importlib
    import pkgutil

    import wbcspec.tasks

    before = behavior_types()
    for info in pkgutil.iter_modules(wbcspec.tasks.__path__):
        if not info.name.startswith("_"):
            importlib.import_module(f"wbcspec.tasks.{info.name}")
    missing = [name for name in behavior_types() if name not in before]
    for name in missing:  # leave the registry as the package makes it for the other tests
        unregister(name)
    assert not missing, f"types not imported by wbcspec/tasks/__init__.py: {missing}"
    assert [kind.build.__module__ for kind in before.values()] == [
        module.__name__ for module in wbcspec.tasks.TYPE_MODULES
    ]
    assert [module.__name__.rsplit(".", 1)[1] for module in wbcspec.tasks.TYPE_MODULES] == list(
        before
    )


# --- a type added as one module ------------------------------------------------------------

HEIGHT_TYPE = '''
"""`height`: the height of a frame's origin above the world's origin [m], 1 coordinate."""

from typing import Literal

import numpy as np
from pydantic import Field

from wbcspec.tasks import Task
from wbcspec.tasks.building import common, find_frame
from wbcspec.tasks.fields import Name
from wbcspec.tasks.registry import BehaviorType, FiniteDifferenceCase, TypeDoc, register
from wbcspec.tasks.spec import BehaviorBase
from wbcspec.tasks.targets import VectorTarget, vector_trajectory


class HeightTask(Task):
    type_name = "height"
    default_max_speed = 1.0

    def __init__(self, name, frame_id, **kwargs):
        super().__init__(name, 1, **kwargs)
        self.frame_id = frame_id

    def start_value(self, state):
        return state.frame_placement(self.frame_id).translation[2:3].copy()

    def compute_jacobian(self, state):
        return state.frame_jacobian(self.frame_id)[2:3]

    def compute_drift(self, state):
        return state.frame_drift(self.frame_id)[2:3]

    def compute_error(self, state, reference):
        return reference - state.frame_placement(self.frame_id).translation[2:3]


class HeightBehavior(BehaviorBase):
    """Keep a frame's origin at a height [m]."""

    type: Literal["height"] = Field(description="Kind of behavior.")
    frame: Name = Field(description="Name of a robot site or body.")
    target: VectorTarget = Field(default="hold", description="Target height [m].")

    def _target_layout(self):
        return 1, "a height [m]", 1, "a height [m]"


def build_height(behavior, context):
    frame = find_frame(behavior, context)
    if frame is None:
        return None
    return HeightTask(
        behavior.name,
        frame,
        target=vector_trajectory(behavior.target, 1),
        **common(behavior),
    )


register(
    BehaviorType(
        name="height",
        spec=HeightBehavior,
        task=HeightTask,
        build=build_height,
        finite_difference_case=FiniteDifferenceCase(
            {
                "height": lambda robot: HeightTask(
                    "height", robot.frame_id("left_hand"), stiffness=100.0, damping=20.0
                )
            }
        ),
        doc=TypeDoc("height of a frame [m]", "½ K_p (z_ref − z)²", "as `distance`"),
    )
)
'''

HEIGHT_FILE = """\
name: lift
duration: 0.01
behaviors:
  - name: lift
    type: height
    frame: left_hand
    priority: 0
    target: {sine: {amplitude: [0.02], frequency: 1.0}}
  - {name: posture, type: posture, priority: 1}
"""


def test_a_type_added_as_one_module(tmp_path, monkeypatch, humanoid_fixed, helpers):
    """A module outside the package that registers a type (spec, task, builder) is seen by
    the schema, the compiler and the finite-difference checks; removing it restores them."""
    import importlib
    import sys

    from wbcspec.behavior_file.compiler import compile_behavior
    from wbcspec.behavior_file.schema import behavior_json_schema
    from wbcspec.controller import Stack
    from wbcspec.errors import SpecError
    from wbcspec.simulator import Simulator
    from wbcspec.tasks import type_names, unregister

    (tmp_path / "height_type.py").write_text(HEIGHT_TYPE, encoding="utf-8")
    (tmp_path / "lift.yaml").write_text(HEIGHT_FILE, encoding="utf-8")
    monkeypatch.syspath_prepend(str(tmp_path))
    before, schema_before = type_names(), behavior_json_schema()
    try:
        importlib.import_module("height_type")
        assert type_names() == (*before, "height")
        assert "HeightBehavior" in behavior_json_schema()["$defs"]
        compiled = compile_behavior(tmp_path / "lift.yaml")
        assert [level.behaviors for level in compiled.summary] == [["lift"], ["posture"]]
        stack = Stack(compiled.robot, compiled.build_controller())
        simulator = Simulator(compiled.robot)
        simulator.reset(compiled.initial_q, compiled.initial_v)
        for _ in range(10):
            output = stack.tick(*simulator.state(), simulator.time)
            simulator.step(output.torque)
        assert np.all(np.isfinite(output.torque)) and np.any(output.torque)
        assert output.evaluations["lift"].reference.shape == (1,)
        test_jacobian_of_error_tasks(humanoid_fixed, helpers, "height", "height")
        test_drift_is_the_rate_of_task_velocity(humanoid_fixed, helpers, "height", "height")
        assert "height" in [param.values[0] for param in finite_difference_params("drift")]
    finally:
        unregister("height")
        sys.modules.pop("height_type", None)
    assert type_names() == before
    assert behavior_json_schema() == schema_before
    (tmp_path / "lift.yaml").write_text(HEIGHT_FILE, encoding="utf-8")
    with pytest.raises(SpecError, match="unknown behavior type 'height'"):
        compile_behavior(tmp_path / "lift.yaml")
