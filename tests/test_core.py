"""The compiled numeric core (`wbcspec._core`) against its numpy reference (`wbcspec.core`).

Kernel by kernel on random inputs: random mass matrices, random levels chained as the descent
chains them (each level's Z from the one above, the numpy results fed forward so both cores see
the same inputs), rank-deficient and nearly singular rows so that every branch (the shortcut
that fills the free space, the rank blend, the singular floor, barrier activations, eq. (28))
is taken. Agreement is to 1e-9 of each result's scale.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from types import SimpleNamespace
from unittest import mock

import numpy as np
import pytest

from wbcspec import core
from wbcspec.behavior_file.compiler import compile_behavior
from wbcspec.bounds import BoundSettings
from wbcspec.controller import ControllerSettings, PrioritizedController, Stack
from wbcspec.runner import run_behavior
from wbcspec.state import RobotState
from wbcspec.trajectories import Schedule

ROOT = Path(__file__).resolve().parent.parent
DC = "dynamically_consistent"
EQ28 = "non_dynamically_consistent"

TOLERANCE = 1e-9
# Z removes a direction of controlled fraction c by s = 1 − √(1 − c): at c = 1 − δ (a fully active
# barrier row's involvement Σ v_i² a_i, one up to rounding) a rounding δ of 1e-16 moves s by √δ,
# 1e-8, in either implementation. The levels below see such a remainder as a direction of
# normalized singular value 1e-8, far under the rank band: dropped, no torque.
FREE_SPACE_TOLERANCE = 1e-7
compiled = core.kernels("compiled")
reference = core.kernels("numpy")


def test_the_compiled_core_is_built() -> None:
    """CI proves the extension is built and imports: the default core is the compiled one."""
    assert core.compiled is not None, core.COMPILED_ERROR
    assert core.DEFAULT_CORE == "compiled"


def close(a, b, tolerance: float = TOLERANCE) -> bool:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape, (a.shape, b.shape)
    scale = max(1.0, float(np.abs(b).max(initial=0.0)))
    return bool(np.abs(a - b).max(initial=0.0) <= tolerance * scale)


def spd(rng: np.random.Generator, n: int) -> np.ndarray:
    """A mass-matrix-like SPD matrix with eigenvalues spread over four decades."""
    basis, _ = np.linalg.qr(rng.standard_normal((n, n)))
    return (basis * np.logspace(-2, 2, n)) @ basis.T


def band(threshold: float = 1e-3, floor: float = 0.05):
    low, high = threshold**2, (10 * threshold) ** 2
    return low, high, 10 * threshold**2, floor**2, max(floor**2, high)


def random_rows(rng: np.random.Generator, dim: int, n: int) -> np.ndarray:
    """Rows of mixed scales, with a rank-deficient or nearly singular block at times."""
    rows = rng.standard_normal((dim, n)) * rng.uniform(0.1, 10.0, (dim, 1))
    kind = rng.integers(4)
    if kind == 1 and dim > 1:  # a duplicate row: exactly singular
        rows[-1] = rows[0] * rng.uniform(0.5, 2.0)
    elif kind == 2 and dim > 1:  # nearly singular: inside or around the rank band
        rows[-1] = rows[0] + 10.0 ** rng.uniform(-5, -1) * rng.standard_normal(n)
    return rows


def segments(rng: np.random.Generator, dim: int) -> tuple[list[int], list[float]]:
    """One or several behaviors over `dim` rows, with relative √weights (a zero one at times)."""
    cuts = (
        sorted(
            set(
                rng.choice(
                    np.arange(1, dim), size=min(dim - 1, int(rng.integers(3))), replace=False
                ).tolist()
            )
        )
        if dim > 1
        else []
    )
    bounds = [0, *cuts, dim]
    weights = rng.uniform(0.1, 3.0, len(bounds) - 1)
    if len(weights) > 1 and rng.random() < 0.2:
        weights[int(rng.integers(len(weights)))] = 0.0
    return bounds, (weights / weights.max()).tolist()


@pytest.mark.parametrize("seed", range(50))
def test_whiten(seed: int) -> None:
    rng = np.random.default_rng(seed)
    mass = spd(rng, int(rng.integers(3, 40)))
    ok_c, whitening_c, mass_whitening_c = compiled.whiten(mass)
    ok_n, whitening_n, mass_whitening_n = reference.whiten(mass)
    assert ok_c and ok_n
    assert close(whitening_c, whitening_n) and close(mass_whitening_c, mass_whitening_n)
    assert np.allclose(whitening_c @ whitening_c.T, np.linalg.inv(mass), rtol=1e-9, atol=1e-9)
    assert np.allclose(mass @ whitening_c, mass_whitening_c, atol=1e-9)
    assert not compiled.whiten(-mass)[0] and not reference.whiten(-mass)[0]


@pytest.mark.parametrize("seed", range(100))
def test_exact_leading_levels(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(6, 36))
    whitening = np.linalg.cholesky(np.linalg.inv(spd(rng, n)))
    level_bounds, segment_bounds, factors, blocks = [0], [0], [], []
    while level_bounds[-1] < n - 2 and len(level_bounds) < 6:
        dim = int(rng.integers(1, min(7, n - level_bounds[-1])))
        blocks.append(random_rows(rng, dim, n))
        bounds, level_factors = segments(rng, dim)
        segment_bounds += [level_bounds[-1] + b for b in bounds[1:]]
        factors += level_factors
        level_bounds.append(level_bounds[-1] + dim)
    jacobian = np.vstack(blocks)
    rows = len(jacobian)
    # Half the cases below levels above: an orthogonal projector Z onto what they leave (a
    # random subspace of what the rows leave room for) and their force.
    free, force = np.zeros((0, 0)), np.zeros(0)
    taken = int(rng.integers(1, n - rows + 1)) if rows < n else 0
    if seed % 2 and taken:
        basis, _ = np.linalg.qr(rng.standard_normal((n, taken)))
        free, force = np.eye(n) - basis @ basis.T, rng.standard_normal(n)
    arguments = (
        jacobian,
        whitening,
        rng.standard_normal(n),
        rng.standard_normal(rows),
        rng.standard_normal(rows),
        segment_bounds,
        factors,
        level_bounds,
        band()[4],
        free,
        force,
    )
    done_c, forces_c, free_c, smallest_c = compiled.exact_leading_levels(*arguments)
    done_n, forces_n, free_n, smallest_n = reference.exact_leading_levels(*arguments)
    assert done_c == done_n
    if done_n:
        assert close(forces_c, forces_n) and close(free_c, free_n)
        assert close(smallest_c, smallest_n)


def chained_levels(seed: int, compensated_levels: bool):
    """Levels drawn one after the other, each run by both cores from the numpy state above."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(6, 36))
    whitening = np.linalg.cholesky(np.linalg.inv(spd(rng, n)))
    bias_whitened = rng.standard_normal(n)
    free, free_rank, force = np.zeros((0, 0)), n, np.zeros(n)
    kinds = set()
    for index in range(int(rng.integers(2, 7))):
        # A level of many rows (a posture) at times, so that one may fill the free space.
        dim = int(rng.integers(n // 2, n + 3)) if rng.random() < 0.3 else int(rng.integers(1, 7))
        jacobian = random_rows(rng, dim, n)
        bounds, factors = segments(rng, dim)
        activation = np.zeros(0)
        if rng.random() < 0.3:  # a barrier's rows, some in their ramp
            activation = np.where(rng.random(dim) < 0.5, 1.0, rng.uniform(0.01, 1.0, dim))
        arguments = (
            jacobian,
            whitening,
            rng.standard_normal(dim),
            rng.standard_normal(dim),
            activation,
            bounds,
            factors,
            force,
            bias_whitened,
            free,
            free_rank,
            compensated_levels or index == 0,
        )
        result_c = compiled.descend_level(*arguments, compiled.Band(*band()))
        result_n = reference.descend_level(*arguments, reference.Band(*band()))
        yield result_c, result_n
        kind, level_force, new_free, free_rank = result_n[:4]
        kinds.add(kind)
        force = force + level_force
        if kind == 1:
            free = np.zeros((n, n))
            break
        if kind == 2:
            free = new_free


@pytest.mark.parametrize("compensated", [True, False], ids=["consistent", "eq28"])
@pytest.mark.parametrize("seed", range(200))
def test_descend_level(seed: int, compensated: bool) -> None:
    for result_c, result_n in chained_levels(seed, compensated):
        kind_c, force_c, free_c, rank_c, *outcome_c = result_c
        kind_n, force_n, free_n, rank_n, *outcome_n = result_n
        assert (kind_c, rank_c) == (kind_n, rank_n)
        assert close(force_c, force_n)
        if kind_n == 2:
            assert close(free_c, free_n, FREE_SPACE_TOLERANCE)
        assert outcome_c[:2] == outcome_n[:2]
        # The smallest singular value as λ = σ²: a singular level's σ is the root of rounding.
        assert close(outcome_c[2] ** 2, outcome_n[2] ** 2)


def test_the_descent_takes_every_branch() -> None:
    """The random levels above reach each outcome: nothing kept, the free space filled, a
    general step; else the comparison would not cover them."""
    kinds = {
        result_n[0]
        for seed in range(200)
        for _, result_n in chained_levels(seed, compensated_levels=True)
    }
    assert kinds == {0, 1, 2}


@pytest.mark.parametrize("seed", range(50))
def test_least_norm_wrench(seed: int) -> None:
    rng = np.random.default_rng(seed)
    supports = int(rng.integers(1, 3))
    base_columns = rng.standard_normal((6 * supports, 6))
    metric = np.tile([1.0, 1.0, 1.0, 0.05, 0.05, 0.05], supports)
    base_force = rng.standard_normal(6) * 100.0
    ok_c, wrench_c = compiled.least_norm_wrench(base_columns, metric, base_force)
    ok_n, wrench_n = reference.least_norm_wrench(base_columns, metric, base_force)
    assert ok_c and ok_n and close(wrench_c, wrench_n)
    # It realizes the base's force.
    assert np.allclose(base_columns.T @ wrench_c, base_force, atol=1e-8)
    singular = np.zeros((6, 6))
    assert not compiled.least_norm_wrench(singular, metric[:6], base_force)[0]
    assert not reference.least_norm_wrench(singular, metric[:6], base_force)[0]


@pytest.mark.parametrize("seed", range(50))
def test_joint_acceleration_bounds(helpers, seed: int) -> None:
    """At random states near `stand`, some joints past their margins and fast: the same bounds."""
    from wbcspec.control.bounds import JointBounds

    robot = helpers.robot("humanoid", "fixed")
    rng = np.random.default_rng(seed)
    q, v = helpers.near_keyframe(robot, rng, spread=1.0, speed=5.0)
    state = RobotState(robot, core="numpy")
    state.update(q, v, 0.0)
    period = float(rng.choice([1e-3, 3e-3]))
    bounds = [
        JointBounds(robot, period, BoundSettings(), core=core_name)
        for core_name in ("numpy", "compiled")
    ]
    (lower_n, upper_n), (lower_c, upper_c) = (b.acceleration_bounds(state) for b in bounds)
    assert close(lower_c, lower_n) and close(upper_c, upper_n)
    # The states reach the bounds' every branch between them: past a margin, braking capped.
    assert np.all(lower_n <= upper_n)


def bounds_case(seed: int) -> tuple:
    """The arguments of `breaks_bounds` for one seed: a random whitening, actuated rows, torque
    limits, a commanded torque (beyond them on some 30 % of seeds) and joint bounds around the
    acceleration the whitened force gives."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(6, 36))
    whitening = np.linalg.cholesky(np.linalg.inv(spd(rng, n)))
    rows = np.sort(rng.choice(n, size=int(rng.integers(0, n)), replace=False))
    limits = rng.uniform(10.0, 100.0, n)
    commanded = limits * rng.uniform(-1.0, 1.0, n) * (1.0 if rng.random() < 0.7 else 1.2)
    total, bias = rng.standard_normal(n), rng.standard_normal(n)
    acceleration = whitening[rows] @ (total - bias)
    width = rng.uniform(0.5, 3.0) * np.abs(acceleration).max(initial=1.0)
    lower = -width * rng.uniform(0.5, 1.0, len(rows))
    upper = width * rng.uniform(0.5, 1.0, len(rows))
    return (commanded, limits, whitening, rows, total, bias, lower, upper)


@pytest.mark.parametrize("seed", range(100))
def test_breaks_bounds(seed: int) -> None:
    arguments = bounds_case(seed)
    assert compiled.breaks_bounds(*arguments) == reference.breaks_bounds(*arguments)


def test_bounds_check_is_the_two_steps(helpers) -> None:
    """The compiled controller's one-call check (`BoundsCheck`: the joints' acceleration bounds
    at the state, then `breaks_bounds`) decides as the numpy reference's two steps, at random
    states near `stand` with the paper's torque inside and outside the bounds."""
    from wbcspec.control.bounds import JointBounds

    robot = helpers.robot("humanoid", "fixed")
    period = 2e-3
    joint_bounds = JointBounds(robot, period, BoundSettings(), core="numpy")
    limits = robot.torque_limits
    check = joint_bounds.compiled_check(limits)
    assert check is not None
    decisions = []
    for seed in range(80):
        rng = np.random.default_rng(seed)
        q, v = helpers.near_keyframe(robot, rng, spread=1.0, speed=float(rng.uniform(0.0, 5.0)))
        state = RobotState(robot, core="numpy")
        state.update(q, v, 0.0)
        bias_whitened = state.whitening.T @ state.bias
        # The torque of a small acceleration, at times past a limit.
        acceleration = rng.standard_normal(robot.nv) * float(rng.choice([0.1, 10.0, 300.0]))
        whitened_total = state.mass_whitening.T @ acceleration + bias_whitened
        commanded = state.mass_matrix @ acceleration + state.bias
        lower, upper = joint_bounds.acceleration_bounds(state)
        expected = reference.breaks_bounds(
            commanded,
            limits,
            state.whitening,
            joint_bounds.v_indices,
            whitened_total,
            bias_whitened,
            lower,
            upper,
        )
        decided = check.breaks(
            q,
            v,
            state.mass_matrix,
            state.bias,
            commanded,
            state.whitening,
            whitened_total,
            bias_whitened,
        )
        assert decided == expected, seed
        decisions.append(decided)
    # Both outcomes met.
    assert 0 < sum(decisions) < len(decisions)


@pytest.mark.parametrize("seed", range(200))
def test_task_command(seed: int) -> None:
    """The compiled command and potential are `Task.command` and `Task.compute_potential`: set
    points and trajectories, no speed bound, one over every row (2-norm), a posture's (∞-norm)
    and a pose's two groups, each group's speed below or above its limit."""
    from wbcspec.tasks import PointTask, PoseTask, PostureTask

    rng = np.random.default_rng(seed)
    gains = {
        "stiffness": rng.uniform(1.0, 400.0),
        "damping": rng.uniform(0.0, 40.0) * (seed % 7 > 0),
    }
    limit = float(rng.choice([np.inf, rng.uniform(0.01, 2.0)]))
    task = [
        PointTask("point", 0, max_speed=limit, **gains),
        PoseTask("pose", 0, max_speed=limit, max_angular_speed=rng.uniform(0.01, 2.0), **gains),
        PostureTask("posture", [0, 1, 2, 3], [0, 1, 2, 3], 4, max_speed=limit, **gains),
    ][seed % 3]
    dim = task.dim
    error, velocity = rng.standard_normal(dim) * 0.3, rng.standard_normal(dim)
    trajectory = seed % 2 == 0
    xd = rng.standard_normal(dim) if trajectory else None
    xdd = rng.standard_normal(dim) * 5.0 if trajectory else None
    expected = task.command(None, None, None, error, velocity, xd, xdd)
    task._bounded_groups()
    empty = np.zeros(0)
    command, potential = core.compiled.task_command(
        error,
        velocity,
        empty if xd is None else xd,
        empty if xdd is None else xdd,
        task.stiffness,
        task.damping,
        task._group_rows,
    )
    assert close(command, expected)
    assert close(potential, task.compute_potential(error))


def test_task_command_takes_every_branch() -> None:
    """The cases above bound some commands and leave others (the seeds reach both)."""
    from wbcspec.tasks import PointTask

    task = PointTask("point", 0, max_speed=0.5, stiffness=100.0, damping=20.0)
    task._bounded_groups()
    empty = np.zeros(0)
    for error, bounded in ((np.full(3, 0.01), False), (np.full(3, 1.0), True)):
        plain = 100.0 * error
        command, _ = core.compiled.task_command(
            error, np.zeros(3), empty, empty, 100.0, 20.0, task._group_rows
        )
        assert (not np.allclose(command, plain)) == bounded
    with pytest.raises(ValueError, match="sizes"):
        core.compiled.task_command(np.zeros(3), np.zeros(2), empty, empty, 1.0, 1.0, [])


# --- the controller with either core ----------------------------------------------------------

STACKS_PER_CASE = 100  # 400 random stacks: both bases, both of the paper's controllers


def twin_controllers(robot, helpers, seed: int, controller_name: str, overrides: dict):
    """The same random stack (`tests/test_controller.random_stack`, feet as supports on a
    floating base) built twice from one seed, with the numpy core and with the compiled one."""
    import test_controller

    def levels_only(robot, levels, controller):
        """random_stack's levels, without the controller it builds (one with no supports)."""
        return SimpleNamespace(levels=levels, settings=ControllerSettings())

    built = []
    for core_name in ("numpy", "compiled"):
        with mock.patch.object(test_controller, "PrioritizedController", levels_only):
            drawn = test_controller.random_stack(robot, helpers, np.random.default_rng(seed))
        supports = helpers.feet(robot) if robot.floating else None
        settings = dataclasses.replace(drawn.settings, core=core_name, **overrides)
        built.append(
            PrioritizedController(robot, drawn.levels, controller_name, supports, settings)
        )
    return built


def agree(compiled_output, reference_output) -> float:
    """The largest difference of the two outputs' torques (commanded, and each level's) over
    the torque scale, after checking that the levels' diagnostics are the same."""
    scale = np.abs(reference_output.commanded).max() + 1.0
    error = np.abs(compiled_output.commanded - reference_output.commanded).max()
    for ours, theirs in zip(compiled_output.levels, reference_output.levels, strict=True):
        assert (ours.priority, ours.dim, ours.rank, ours.dropped) == (
            theirs.priority,
            theirs.dim,
            theirs.rank,
            theirs.dropped,
        )
        error = max(error, np.abs(ours.torque - theirs.torque).max())
    return float(error / scale)


PAPER_ONLY = {"bounds": BoundSettings(enforce=False), "contact_bounds": False}


@pytest.mark.parametrize("controller_name", [DC, EQ28], ids=["consistent", "eq28"])
@pytest.mark.parametrize("base", ["fixed", "floating"])
def test_random_stacks_give_the_same_torques_with_either_core(helpers, base, controller_name):
    """The paper's torque (no bound enforced) agrees to 1e-9 of the torque scale at every
    state; with the bounds enforced, at every state where none acts.

    Where a bound acts the bounded solve (`wbcspec.bounds`, daqp's active set) is not
    continuous at rounding level: the numpy core alone moves its torque by 1e-3 of the torque
    scale for a change of 1e-15 rad in q at some of these states, so no two implementations
    can agree there to 1e-9; its inputs, the paper's torques and rows, are compared instead.
    """
    robot = helpers.robot("humanoid", base)
    worst, bounded = 0.0, 0
    for seed in range(STACKS_PER_CASE):
        pairs = [
            twin_controllers(robot, helpers, 5000 + seed, controller_name, overrides)
            for overrides in ({}, PAPER_ONLY)
        ]
        rng = np.random.default_rng(seed)
        for time in (0.0, 0.02):
            q, v = helpers.near_keyframe(robot, rng, spread=0.1, speed=0.5)
            for index, (reference_controller, compiled_controller) in enumerate(pairs):
                outputs = []
                for controller, core_name in (
                    (reference_controller, "numpy"),
                    (compiled_controller, "compiled"),
                ):
                    state = RobotState(robot, core=core_name)
                    state.update(q, v, time)
                    outputs.append(controller.compute(state))
                reference_output, compiled_output = outputs
                if index == 0 and reference_output.bounds_active:
                    bounded += 1
                    continue
                error = agree(compiled_output, reference_output)
                worst = max(worst, error)
                assert error <= TOLERANCE, (seed, time, index, error)
    states = 2 * STACKS_PER_CASE
    print(f"{base} {controller_name}: largest difference {worst:.1e}, {bounded}/{states} bounded")


def partly_active(reference, compiled, rng: np.random.Generator, time: float) -> None:
    """The twin stacks' behaviors (not the supports) made partly active at `time`, the same in
    both: some entering or leaving (a schedule activation strictly between 0 and 1), some
    with rows partly active as a barrier's in its ramp (each row 0, 1 or in between)."""
    blend = 0.2
    for reference_task, compiled_task in zip(reference.tasks, compiled.tasks, strict=True):
        draw = rng.random()
        if draw < 0.25:  # entering
            schedule = (time - rng.uniform(0.02, 0.98) * blend, None)
        elif draw < 0.4:  # leaving
            schedule = (0.0, time + rng.uniform(0.02, 0.98) * blend)
        else:
            schedule = None
        if schedule is not None:
            for task in (reference_task, compiled_task):
                task.schedule = Schedule(start=schedule[0], stop=schedule[1], blend=blend)
        if rng.random() < 0.3:
            kinds = rng.integers(3, size=reference_task.dim)
            activation = np.where(kinds == 0, 0.0, 1.0)
            activation[kinds == 2] = rng.uniform(0.01, 0.99, int(np.sum(kinds == 2)))
            for task in (reference_task, compiled_task):
                task.compute_row_activation = lambda state, rows=activation: rows.copy()


BLEND_CASES = 60


@pytest.mark.parametrize("base", ["fixed", "floating"])
def test_blends_give_the_same_torques_with_either_core(helpers, base):
    """Random stacks whose behaviors enter, leave and have rows in their activation ramp (up
    to eight stacks a tick, and beyond `MAX_BLENDS` partial activations the rest softly
    removed): the compiled descent's stacking, branches and interpolation give numpy's
    torques to 1e-9 of the torque scale, its diagnostics and the same count of stacks."""
    robot = helpers.robot("humanoid", base)
    stacks = []
    for seed in range(BLEND_CASES):
        rng = np.random.default_rng(7000 + seed)
        reference, compiled = twin_controllers(robot, helpers, 6000 + seed, DC, PAPER_ONLY)
        time = 1.0
        partly_active(reference, compiled, rng, time)
        q, v = helpers.near_keyframe(robot, rng, spread=0.1, speed=0.5)
        outputs = []
        for controller, core_name in ((reference, "numpy"), (compiled, "compiled")):
            state = RobotState(robot, core=core_name)
            state.update(q, v, time)
            outputs.append(controller.compute(state))
        reference_output, compiled_output = outputs
        assert compiled_output.stacks == reference_output.stacks, seed
        error = agree(compiled_output, reference_output)
        assert error <= TOLERANCE, (seed, error)
        stacks.append(reference_output.stacks)
    # Every kind of tick drawn: no blend, one, two, three (and more, softly removed).
    assert {1, 2, 4, 8} <= set(stacks), sorted(set(stacks))


SHIPPED = sorted(
    path
    for path in (ROOT / "behaviors").rglob("*.yaml")
    if "phases:" not in path.read_text()  # a sequence drives its controller's schedules
)
SHIPPED_TICKS = 300


@pytest.mark.slow
@pytest.mark.parametrize("path", SHIPPED, ids=lambda path: f"{path.parent.name}/{path.stem}")
def test_shipped_files_give_the_same_torques_with_either_core(path):
    """The file simulated with the numpy core; at every tick the compiled core's stack, fed the
    same state, commands the same torque to 1e-9 of the torque scale."""
    compiled_file = compile_behavior(path)
    default = compiled_file.build_controller()
    if not isinstance(default, PrioritizedController):
        pytest.skip("a QP controller: it has no numeric core")
    reference_controller = compiled_file.build_controller(
        settings=dataclasses.replace(default.settings, core="numpy")
    )
    twin = Stack(
        compiled_file.robot,
        compiled_file.build_controller(
            settings=dataclasses.replace(default.settings, core="compiled")
        ),
    )
    worst, bounded = [0.0], [0]

    def compare(time, simulator, output):
        q, v = simulator.state()
        compiled_output = twin.tick(q, v, time)
        if output.bounds_active:  # not continuous at rounding level (see the test above)
            bounded[0] += 1
            return
        error = agree(compiled_output, output)
        worst[0] = max(worst[0], error)
        assert error <= TOLERANCE, (time, error)

    result = run_behavior(
        compiled_file,
        reference_controller,
        duration=SHIPPED_TICKS * compiled_file.control_dt,
        observer=compare,
    )
    assert len(result.times) >= SHIPPED_TICKS
    assert bounded[0] < len(result.times) / 2, "too few ticks compared"
    print(f"{path.name}: largest difference {worst[0]:.1e}, {bounded[0]} ticks bounded")


@pytest.mark.parametrize(
    ("asked", "expected", "error"),
    [
        ("", "compiled", ""),
        ("numpy", "numpy", ""),
        ("compiled", "compiled", ""),
        ("fast", "compiled", "WBCSPEC_CORE: unknown core 'fast' (valid: compiled, numpy)"),
    ],
)
def test_the_environment_picks_the_default_core(monkeypatch, asked, expected, error) -> None:
    monkeypatch.setenv("WBCSPEC_CORE", asked)
    assert core._default_core() == (expected, error)


def test_a_core_that_cannot_be_used_is_a_one_line_error(monkeypatch) -> None:
    from typer.testing import CliRunner

    from wbcspec.cli import app

    monkeypatch.setattr(core, "CORE_ERROR", "WBCSPEC_CORE: unknown core 'fast' (valid: x)")
    result = CliRunner().invoke(app, ["schema"])
    assert result.exit_code == 2
    assert result.output.strip() == "error: WBCSPEC_CORE: unknown core 'fast' (valid: x)"


def test_the_bounds_check_cases_break_and_hold() -> None:
    """The random cases of `test_breaks_bounds` include ticks that break a bound and ticks that
    do not."""
    outcomes = {reference.breaks_bounds(*bounds_case(seed)) for seed in range(100)}
    assert outcomes == {True, False}
