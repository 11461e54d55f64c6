"""Tests of the compiler's robot-dependent checks: ranks and shadowing at the initial state,
unknown names with the nearest valid ones, gains too stiff for the control rate and posture
targets outside joint limits, each with its exact located message."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from wbcspec.behavior_file.compiler import CompiledBehavior, LevelSummary, compile_behavior
from wbcspec.errors import SpecError
from wbcspec.tasks import behavior_types

HEADER = "name: case\nduration: 1\n"
BALL = "obstacles:\n  - {name: ball, shape: sphere, position: [1.0, 0.0, 1.0], size: [0.1]}\n"


def write(tmp_path: Path, behaviors: str, extra: str = "") -> tuple[Path, list[str]]:
    path = tmp_path / "case.yaml"
    text = HEADER + extra + "behaviors:\n" + behaviors
    path.write_text(text, encoding="utf-8")
    return path, text.splitlines()


def compiled(tmp_path: Path, behaviors: str, extra: str = "") -> CompiledBehavior:
    return compile_behavior(write(tmp_path, behaviors, extra)[0])


def refused(tmp_path: Path, behaviors: str, extra: str = "") -> tuple[Path, list[str], list[str]]:
    path, lines = write(tmp_path, behaviors, extra)
    with pytest.raises(SpecError) as caught:
        compile_behavior(path)
    return path, lines, str(caught.value).splitlines()


def at(path: Path, lines: list[str], line_number: int, needle: str) -> str:
    """``FILE:LINE:COL`` of the first ``needle`` on a 1-based line."""
    return f"{path}:{line_number}:{lines[line_number - 1].index(needle) + 1}"


SHADOW = re.compile(
    r"(?P<where>.+): behaviors\.(?P<index>\d+)\.priority: warning: priority (?P<priority>\d+) "
    r"\((?P<names>[^)]*)\) is fully shadowed by higher levels at the initial state: "
    r"rank 0 of (?P<dim>\d+) \(smallest normalized singular value (?P<sigma>[0-9.e+-]+)\)"
)


def shadow_warning(result: CompiledBehavior) -> re.Match:
    (warning,) = result.warnings
    match = SHADOW.fullmatch(str(warning))
    assert match, str(warning)
    return match


# --- ranks and shadowing ------------------------------------------------------------------


@pytest.mark.parametrize(
    ("behaviors", "summary", "needle"),
    [
        pytest.param(
            "  - {name: whole_body, type: posture, priority: 0}\n"
            "  - {name: arm, type: posture, priority: 1, joints: [left_elbow, left_shoulder_pitch]}\n",
            [
                LevelSummary(0, ["whole_body"], 29, 29, "no"),
                LevelSummary(1, ["arm"], 2, 0, "fully"),
            ],
            "1, joints",
            id="a posture below a full posture on the same joints",
        ),
        pytest.param(
            "  - {name: hand_pose, type: pose, frame: left_hand, priority: 0}\n"
            "  - {name: hand, type: position, frame: left_hand, priority: 1}\n",
            [LevelSummary(0, ["hand_pose"], 6, 6, "no"), LevelSummary(1, ["hand"], 3, 0, "fully")],
            "1}",
            id="a hand position below a pose of the same hand",
        ),
    ],
)
def test_a_fully_shadowed_level_warns_at_its_priority(
    tmp_path, behaviors: str, summary: list, needle: str
) -> None:
    result = compiled(tmp_path, behaviors)
    assert result.summary == summary
    match = shadow_warning(result)
    lines = result.path.read_text().splitlines()
    assert match["where"] == at(result.path, lines, 5, needle)
    shadowed = summary[1]
    assert (match["index"], match["priority"], match["names"], match["dim"]) == (
        "1",
        "1",
        ", ".join(shadowed.behaviors),
        str(shadowed.dim),
    )
    # Nothing is left for the level: the figure is rounding noise.
    assert float(match["sigma"]) < 1e-9


# The ball 2 cm from the left hand's box (hand at x ≈ 0.1, box half-depth 4.5 cm).
NEAR_BALL = (
    "obstacles:\n  - {name: ball, shape: sphere, position: [0.26, 0.25, 0.80], size: [0.1]}\n"
)


@pytest.mark.parametrize(
    ("behaviors", "extra", "summary", "warns"),
    [
        pytest.param(
            "  - {name: right, type: position, frame: right_hand, priority: 0}\n"
            "  - {name: left, type: position, frame: left_hand, priority: 1}\n",
            "",
            [LevelSummary(0, ["right"], 3, 3, "no"), LevelSummary(1, ["left"], 3, 3, "no")],
            False,
            id="left hand below the right keeps full rank",
        ),
        pytest.param(
            # The paper's conflicting-posture case: 29 joints, 3 of them taken by the hand.
            "  - {name: hand, type: position, frame: left_hand, priority: 0}\n"
            "  - {name: posture, type: posture, priority: 1}\n",
            "",
            [LevelSummary(0, ["hand"], 3, 3, "no"), LevelSummary(1, ["posture"], 29, 26, "partly")],
            False,
            id="a posture below a hand loses exactly its 3 directions",
        ),
        pytest.param(
            "  - {name: keep_away, type: obstacle, bodies: [left_hand_link], obstacles: [ball],\n"
            "     threshold: 0.05, priority: 0}\n"
            "  - {name: hand, type: position, frame: left_hand, priority: 1}\n",
            BALL,
            [
                LevelSummary(0, ["keep_away"], 1, 0, "inactive"),
                LevelSummary(1, ["hand"], 3, 3, "no"),
            ],
            False,
            id="an obstacle barrier idle at the start is inactive, not shadowed",
        ),
        pytest.param(
            "  - {name: keep_away, type: obstacle, bodies: [left_hand_link], obstacles: [ball],\n"
            "     threshold: 0.05, priority: 0}\n",
            NEAR_BALL,
            [LevelSummary(0, ["keep_away"], 1, 1, "no")],
            False,
            id="an obstacle barrier inside its threshold is active",
        ),
        pytest.param(
            "  - {name: limits, type: joint_limits, joints: [left_elbow, waist_yaw], priority: 0}\n"
            "  - {name: posture, type: posture, priority: 1}\n",
            "",
            [
                LevelSummary(0, ["limits"], 2, 0, "inactive"),
                LevelSummary(1, ["posture"], 29, 29, "no"),
            ],
            False,
            id="a joint-limit barrier away from the limits is inactive",
        ),
        pytest.param(
            "  - {name: hand_pose, type: pose, frame: left_hand, priority: 0, start: 0.5}\n"
            "  - {name: hand, type: position, frame: left_hand, priority: 1}\n",
            "",
            [LevelSummary(0, ["hand_pose"], 6, 6, "no"), LevelSummary(1, ["hand"], 3, 0, "fully")],
            True,
            id="a behavior entering later is analysed as if started",
        ),
    ],
)
def test_level_summaries(tmp_path, behaviors: str, extra: str, summary: list, warns: bool) -> None:
    """The compiled stack's rank figures at the initial state, and a warning exactly for a
    fully shadowed level."""
    result = compiled(tmp_path, behaviors, extra)
    assert result.summary == summary
    assert bool(result.warnings) == warns, result.warnings


# --- unknown names ------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("behaviors", "extra", "line", "needle", "message"),
    [
        (
            "  - {name: a, type: position, frame: left_hnd, priority: 0}\n",
            "",
            4,
            "left_hnd",
            "behaviors.0.frame: unknown frame 'left_hnd' (did you mean 'left_hand', "
            "'left_hand_link' or 'left_shin_link'?)",
        ),
        (
            "  - {name: a, type: posture, joints: [left_elbow, left_elbo], priority: 0}\n",
            "",
            4,
            "left_elbo]",
            "behaviors.0.joints.1: unknown joint 'left_elbo' (did you mean 'left_elbow', "
            "'left_knee' or 'right_elbow'?)",
        ),
        (
            "  - {name: a, type: posture, priority: 0, target: {keyframe: stnd}}\n",
            "",
            4,
            "stnd",
            "behaviors.0.target.keyframe: unknown keyframe 'stnd' (did you mean 'stand'?)",
        ),
        (
            "  - {name: a, type: posture, priority: 0}\n",
            "initial: {keyframe: sit}\n",
            3,
            "sit",
            "initial.keyframe: unknown keyframe 'sit' (valid: stand)",
        ),
        (
            "  - {name: a, type: posture, priority: 0}\n",
            "initial:\n  joints: {left_elbw: -0.5}\n",
            4,
            "-0.5",
            "initial.joints.left_elbw: unknown joint 'left_elbw' (did you mean 'left_elbow', "
            "'left_knee' or 'right_elbow'?)",
        ),
        (
            "  - {name: a, type: obstacle, bodies: [torso], obstacles: [ball], threshold: 0.1,\n"
            "     priority: 0}\n",
            BALL,
            6,
            "torso",
            "behaviors.0.bodies.0: unknown body 'torso' (did you mean 'torso_link'?)",
        ),
        (
            "  - {name: a, type: posture, joints: [left_elbow], priority: 0,\n"
            "     target: {value: {right_elbow: -0.5}}}\n",
            "",
            5,
            "-0.5",
            "behaviors.0.target.value.right_elbow: unknown joint 'right_elbow' (did you mean "
            "'left_elbow'?)",
        ),
    ],
    ids=[
        "frame",
        "joint",
        "target_keyframe",
        "initial_keyframe",
        "initial_joint",
        "body",
        "joint_not_selected",
    ],
)
def test_unknown_names_list_the_nearest_valid_ones(
    tmp_path, behaviors: str, extra: str, line: int, needle: str, message: str
) -> None:
    path, lines, errors = refused(tmp_path, behaviors, extra)
    assert errors == [f"{at(path, lines, line, needle)}: {message}"]


def test_every_unknown_name_of_a_file_is_reported_at_once(tmp_path) -> None:
    path, lines, errors = refused(
        tmp_path,
        "  - {name: a, type: position, frame: left_hnd, priority: 0}\n"
        "  - {name: b, type: posture, joints: [neck_yw], priority: 1}\n",
        "initial: {keyframe: sit}\n",
    )
    assert [error.split(": ", 2)[1] for error in errors] == [
        "initial.keyframe",
        "behaviors.0.frame",
        "behaviors.1.joints.0",
    ]
    assert errors[0].startswith(at(path, lines, 3, "sit"))


# --- gains and joint limits ---------------------------------------------------------------


def test_gains_too_stiff_for_the_rate_warn_with_the_limits(tmp_path) -> None:
    result = compiled(
        tmp_path, "  - {name: a, type: posture, priority: 0, gains: {frequency: 60}}\n"
    )
    lines = result.path.read_text().splitlines()
    assert [str(warning) for warning in result.warnings] == [
        f"{at(result.path, lines, 4, '{frequency')}: behaviors.0.gains: warning: gains too stiff "
        "for the 1000 Hz control rate: natural frequency 60.0 Hz, damping 754 1/s (keep the "
        "frequency below 50 Hz and the damping below 628 1/s)"
    ]


def test_damping_too_high_for_the_rate_warns(tmp_path) -> None:
    # 5 Hz is fine at 500 Hz, but 400 1/s is above the 314 1/s critical damping at 25 Hz.
    result = compiled(
        tmp_path,
        "  - {name: a, type: posture, priority: 0, gains: {stiffness: 1000, damping: 400}}\n",
        "rate: 500\n",
    )
    (warning,) = result.warnings
    assert warning.message == (
        "gains too stiff for the 500 Hz control rate: natural frequency 5.0 Hz, damping 400 1/s "
        "(keep the frequency below 25 Hz and the damping below 314 1/s)"
    )


def test_gains_within_the_limits_do_not_warn(tmp_path) -> None:
    result = compiled(
        tmp_path, "  - {name: a, type: posture, priority: 0, gains: {frequency: 45}}\n"
    )
    assert result.warnings == []


@pytest.mark.parametrize(
    ("target", "needle", "field", "message"),
    [
        (
            "{value: [-2.7, 0.5]}",
            "-2.7",
            "target.value.0",
            "target -2.700 of joint 'left_elbow' is outside its limits [-2.600, 0.050]",
        ),
        (
            "{value: {left_knee: -0.1}}",
            "-0.1",
            "target.value.left_knee",
            "target -0.100 of joint 'left_knee' is outside its limits [0.000, 2.500]",
        ),
        (
            "{waypoints: [{time: 1, value: [-1.0, 0.5]}, {time: 2, value: {left_knee: 2.6}}]}",
            "2.6",
            "target.waypoints.1.value.left_knee",
            "target 2.600 of joint 'left_knee' is outside its limits [0.000, 2.500]",
        ),
    ],
    ids=["list", "mapping", "waypoint"],
)
def test_posture_targets_outside_joint_limits_are_refused(
    tmp_path, target: str, needle: str, field: str, message: str
) -> None:
    path, lines, errors = refused(
        tmp_path,
        f"  - {{name: a, type: posture, joints: [left_elbow, left_knee], priority: 0,\n"
        f"     target: {target}}}\n",
    )
    assert errors == [f"{at(path, lines, 5, needle)}: behaviors.0.{field}: {message}"]


def test_relative_waypoints_are_not_checked_against_limits(tmp_path) -> None:
    result = compiled(
        tmp_path,
        "  - {name: a, type: posture, joints: [left_knee], priority: 0,\n"
        "     target: {waypoints: [{time: 1, value: [-0.1]}], relative: true}}\n",
    )
    assert result.warnings == []


def test_initial_joint_outside_its_limits_is_refused(tmp_path) -> None:
    path, lines, errors = refused(
        tmp_path,
        "  - {name: a, type: posture, priority: 0}\n",
        "initial:\n  joints: {left_elbow: 0.3}\n",
    )
    assert errors == [
        f"{at(path, lines, 4, '0.3')}: initial.joints.left_elbow: 0.300 is outside the joint's "
        "limits [-2.600, 0.050]"
    ]


def test_every_behavior_type_has_a_builder() -> None:
    """The schema's types are the registry's, each with its builder, spec and task."""
    import typing

    from wbcspec.behavior_file.schema import BEHAVIOR_TYPES

    assert tuple(behavior_types()) == BEHAVIOR_TYPES
    for name, kind in behavior_types().items():
        assert callable(kind.build), name
        assert typing.get_args(kind.spec.model_fields["type"].annotation) == (name,)
        assert kind.task.type_name == name


def test_posture_of_all_joints_checks_its_values_against_the_robot(tmp_path) -> None:
    # joints: all is resolved against the robot: a wrong count or name is located like the
    # schema's errors for listed joints (it used to end in a TypeError).
    path, lines, messages = refused(
        tmp_path,
        "  - {name: few, type: posture, priority: 0, target: {value: [0.3]}}\n"
        "  - {name: typo, type: posture, priority: 1, target: {offset: {left_kne: 0.1}}}\n",
    )
    assert messages == [
        f"{at(path, lines, 4, '[0.3]')}: behaviors.0.target.value: expected 29 values (one per "
        "joint), got 1",
        f"{at(path, lines, 5, '0.1}')}: behaviors.1.target.offset.left_kne: unknown joint "
        "'left_kne' (did you mean 'left_knee', 'left_elbow' or 'left_ankle_roll'?)",
    ]


def compiled_target(tmp_path: Path, behavior: str):
    """The target trajectory of a file's one behavior."""
    return compiled(tmp_path, behavior).build_controller().levels[0].tasks[0].target


def test_sine_frequencies_per_named_joint(tmp_path) -> None:
    # One frequency per amplitude entry, in the mapping's order (it used to fail to broadcast).
    sine = compiled_target(
        tmp_path,
        "  - {name: knees, type: posture, joints: [left_knee, right_knee, waist_yaw],\n"
        "     priority: 0, target: {sine: {amplitude: {right_knee: 0.1, left_knee: 0.2},\n"
        "     frequency: [1.0, 2.0], phase: [0.5, 0.0]}}}\n",
    )
    np.testing.assert_allclose(sine.angular_frequency, 2 * np.pi * np.array([2.0, 1.0, 0.0]))
    np.testing.assert_allclose(sine.phase, [0.0, 0.5, 0.0])


@pytest.mark.parametrize(
    "target",
    [
        "{value: {left_knee: 0.5}}",
        "{waypoints: [{time: 0.5, value: {left_knee: 0.3}}, {time: 1, value: {left_knee: 0.5}}]}",
        "{waypoints: [{time: 1, value: {left_knee: 0.2}}], relative: true}",
    ],
    ids=["value", "waypoints", "relative waypoints"],
)
def test_joints_a_posture_mapping_leaves_out_hold_their_start_value(tmp_path, target) -> None:
    """A mapping names some of the posture's joints: the others keep the value they start
    with, whichever form the target takes."""
    trajectory = compiled_target(
        tmp_path,
        f"  - {{name: legs, type: posture, joints: [left_elbow, left_knee], priority: 0,\n"
        f"     target: {target}}}\n",
    )
    trajectory.bind(np.array([-0.4, 0.3]))
    reached, _, _ = trajectory.sample(2.0)
    assert reached[0] == -0.4
    assert reached[1] == pytest.approx(0.5)


def test_a_joint_a_waypoint_leaves_out_stays_where_the_previous_one_put_it(tmp_path) -> None:
    trajectory = compiled_target(
        tmp_path,
        "  - {name: legs, type: posture, joints: [left_elbow, left_knee], priority: 0,\n"
        "     target: {waypoints: [{time: 1, value: {left_elbow: -0.2}},\n"
        "                          {time: 2, value: {left_knee: 0.6}}]}}\n",
    )
    trajectory.bind(np.array([-0.4, 0.3]))
    np.testing.assert_allclose(trajectory.sample(1.0)[0], [-0.2, 0.3])
    np.testing.assert_allclose(trajectory.sample(2.0)[0], [-0.2, 0.6])


def test_a_robot_file_that_does_not_exist_is_refused_at_its_line(tmp_path) -> None:
    path = tmp_path / "case.yaml"
    path.write_text(
        "name: case\nduration: 1\nrobot: models/missing.xml\nbehaviors:\n"
        "  - {name: hand, type: position, frame: left_hand, priority: 0}\n",
        encoding="utf-8",
    )
    with pytest.raises(SpecError) as caught:
        compile_behavior(path)
    assert str(caught.value).splitlines() == [
        f"{path}:3:8: robot: robot file not found: {tmp_path / 'models' / 'missing.xml'}"
    ]


def test_a_rate_off_the_simulator_steps_is_refused_with_the_other_errors(tmp_path) -> None:
    """300 Hz is 3.33 of the humanoid's 1 ms steps: refused at `rate`, in the same report as
    an unknown frame further down the file."""
    path, lines, errors = refused(
        tmp_path, "  - {name: a, type: position, frame: left_hnd, priority: 0}\n", "rate: 300\n"
    )
    rate_line = lines.index("rate: 300") + 1
    assert errors == [
        f"{at(path, lines, rate_line, '300')}: rate: 300 Hz is 3.333 of the simulator's 1 ms "
        "steps: a control period must be a whole number of them; valid rates near it: 1000, "
        "500, 333.333, 250, 200 Hz",
        f"{at(path, lines, rate_line + 2, 'left_hnd')}: behaviors.0.frame: unknown frame "
        "'left_hnd' (did you mean 'left_hand', 'left_hand_link' or 'left_shin_link'?)",
    ]


def test_every_behavior_type_compiles_to_a_task_in_its_unit() -> None:
    """The unit that metrics, plots and recordings show for each behavior type."""
    shipped = Path(__file__).resolve().parents[2] / "behaviors"
    units = {}
    for path in sorted(shipped.glob("*/*.yaml")):
        for level in compile_behavior(path).build_controller().levels:
            units.update({task.type_name: task.unit for task in level.tasks})
    # Every registered type is in some shipped file, and compiles to its task class's unit.
    assert units == {name: kind.task.unit for name, kind in behavior_types().items()}
    assert {name: units[name] for name in BUILT_IN_UNITS} == BUILT_IN_UNITS


# The units of the package's own types, as the README's tables and the recordings show them.
BUILT_IN_UNITS = {
    "position": "m",
    "orientation": "rad",
    "pose": "m+rad",
    "com": "m",
    "posture": "rad",
    "joint_limits": "rad",
    "obstacle": "m",
    "effort": "N m",
    "look_at": "rad",
    "distance": "m",
}


def test_contacts_name_the_supports_of_a_floating_base(tmp_path) -> None:
    result = compiled(
        tmp_path,
        "  - {name: balance, type: com, priority: 0}\n",
        "base: floating\ncontacts: [right_foot]\n",
    )
    assert result.contacts == ["right_foot"]
    assert [task.name for task in result.build_controller().supports] == ["support/right_foot"]


def test_look_at_and_distance_name_their_second_frame(tmp_path) -> None:
    path, lines, messages = refused(
        tmp_path,
        "  - {name: gaze, type: look_at, priority: 0, frame: head, at: rigth_hand}\n"
        "  - {name: apart, type: distance, priority: 0, frame: left_hand, to: rigth_hand}\n",
    )
    first = len(HEADER.splitlines()) + 2
    assert messages == [
        f"{at(path, lines, first, 'rigth_hand')}: behaviors.0.at: unknown frame 'rigth_hand' "
        "(did you mean 'right_hand', 'right_hand_link' or 'left_hand'?)",
        f"{at(path, lines, first + 1, 'rigth_hand')}: behaviors.1.to: unknown frame "
        "'rigth_hand' (did you mean 'right_hand', 'right_hand_link' or 'left_hand'?)",
    ]


def test_look_at_and_distance_compile_to_their_tasks(tmp_path) -> None:
    from wbcspec.tasks import DistanceTask, LookAtTask

    result = compiled(
        tmp_path,
        "  - {name: gaze, type: look_at, priority: 0, frame: head, axis: [0, 0, 2],\n"
        "     at: right_hand, at_point: [0, 0, 0.1]}\n"
        "  - {name: apart, type: distance, priority: 1, frame: left_hand, to: right_hand,\n"
        "     target: {value: [0.3]}}\n",
    )
    gaze, apart = (level.tasks[0] for level in result.build_controller().levels)
    assert isinstance(gaze, LookAtTask) and isinstance(apart, DistanceTask)
    np.testing.assert_allclose(gaze.axis, [0.0, 0.0, 1.0])
    np.testing.assert_allclose(gaze.goal.point, [0.0, 0.0, 0.1])
    assert gaze.dim == 2 and apart.dim == 1
    np.testing.assert_allclose(apart.target.value, [0.3])


# --- timestep and rate --------------------------------------------------------------------

HAND = "  - {name: hand, type: position, frame: left_hand, priority: 0}\n"


@pytest.mark.parametrize(
    ("extra", "rate", "substeps"),
    [
        ("", 1000.0, 1),  # the humanoid's own 1 ms step
        ("timestep: 0.003\n", 1000.0 / 3.0, 1),  # no whole-step rate between 333 Hz and 1 kHz
        ("timestep: 0.002\n", 500.0, 1),
        ("timestep: 0.0005\n", 1000.0, 2),
        ("timestep: 0.0003\n", 1000.0 / 1.2, 4),  # 3 steps would be 1111 Hz
        ("timestep: 0.003\nrate: 333.33\n", 1000.0 / 3.0, 1),  # 333.33 Hz means one 3 ms step
        ("timestep: 0.003\nrate: 166.6666666\n", 1000.0 / 6.0, 2),
        ("rate: 250\n", 250.0, 4),
    ],
)
def test_the_rate_is_a_whole_number_of_simulator_steps(tmp_path, extra, rate, substeps) -> None:
    result = compiled(tmp_path, HAND, extra)
    assert result.substeps == substeps
    assert result.rate == pytest.approx(rate, rel=1e-12)
    assert result.control_dt == pytest.approx(substeps * result.robot.mj_model.opt.timestep)


def test_the_files_timestep_is_the_simulators(tmp_path) -> None:
    from wbcspec.runner import run_behavior

    result = compiled(tmp_path, HAND, "timestep: 0.0025\nrate: 200\n")
    assert result.robot.mj_model.opt.timestep == 0.0025 and result.substeps == 2
    metrics = run_behavior(result, duration=0.1).metrics
    assert metrics["ticks"] == 20 and metrics["control_dt_s"] == pytest.approx(0.005)


@pytest.mark.parametrize(
    ("extra", "needle", "message"),
    [
        (
            "timestep: 0.003\nrate: 333\n",
            "333",
            "rate: 333 Hz is 1.001 of the simulator's 3 ms steps: a control period must be a whole "
            "number of them; valid rates near it: 333.333, 166.667, 111.111 Hz",
        ),
        (
            "timestep: 0.003\nrate: 1000\n",
            "1000",
            "rate: 1000 Hz is outside the rates the simulator's 3 ms steps allow: from 55.5556 Hz "
            "(6 steps) to 333.333 Hz (one step)",
        ),
        (
            "rate: 20000\n",
            "20000",
            "rate: 20000 Hz is outside the rates the simulator's 1 ms steps allow: from 50 Hz "
            "(20 steps) to 1000 Hz (one step)",
        ),
        ("rate: -1\n", "-1", "rate: -1 Hz is outside the rates"),
        ("timestep: 0.5\n", "0.5", "timestep: must be <= 0.01, got 0.5"),
    ],
)
def test_an_invalid_rate_lists_the_valid_ones(tmp_path, extra, needle, message) -> None:
    path, lines, errors = refused(tmp_path, HAND, extra)
    line = next(number for number, text in enumerate(lines, 1) if needle in text)
    assert len(errors) == 1
    assert errors[0].startswith(f"{at(path, lines, line, needle)}: {message}")


# --- the start state, reach and absurd values (checks that need the robot's geometry) ---------


def warnings_of(result: CompiledBehavior) -> list[str]:
    return [str(warning) for warning in result.warnings]


def test_a_target_out_of_the_arms_reach_warns_at_the_target(tmp_path) -> None:
    behaviors = (
        "  - {name: far, type: position, frame: left_hand, priority: 0,\n"
        "     target: {value: [1.5, 0.2, 1.0]}}\n"
        "  - {name: near, type: position, frame: right_hand, priority: 1,\n"
        "     target: {offset: [0.1, 0.0, 0.0]}}\n"
    )
    path, lines = write(tmp_path, behaviors)
    (warning,) = warnings_of(compile_behavior(path))
    match = re.fullmatch(
        rf"{re.escape(at(path, lines, 5, '[1.5'))}: behaviors\.0\.target\.value: warning: target "
        r"out of reach: (?P<distance>[0-9.]+) m from waist_yaw, but the chain from waist_yaw to "
        r"'left_hand' is (?P<reach>[0-9.]+) m long \(the sum of its links\); the behavior will "
        r"stop at the boundary",
        warning,
    )
    assert match, warning
    # The chain from the waist to the hand is about a metre, the target 1.5 m from the waist.
    assert 0.8 < float(match["reach"]) < 1.2 < 1.4 < float(match["distance"]) < 1.6


def test_reach_bounds_every_pose_the_chain_takes() -> None:
    """The reach is an upper bound: random joint angles never carry the hand beyond it."""
    from wbcspec.behavior_file.checks import _reaches, _start_data

    compiled = compile_behavior(
        Path(__file__).resolve().parents[2] / "behaviors/paper/multitask.yaml"
    )
    robot = compiled.robot
    rng = np.random.default_rng(3)
    hand = robot.mj_body_id("left_hand_link")
    data = _start_data(robot, compiled.initial_q, compiled.initial_v)
    (reach,) = _reaches(robot, data, [], hand, data.xpos[hand])
    distances = []
    for _ in range(200):
        q = compiled.initial_q.copy()
        for joint in robot.joints:
            q[joint.q_index] = rng.uniform(joint.lower, joint.upper)
        moved = _start_data(robot, q, compiled.initial_v)
        distances.append(np.linalg.norm(moved.xpos[hand] - reach.centre))
    assert max(distances) <= reach.radius
    assert max(distances) > 0.6 * reach.radius  # and not a loose one


def test_a_standing_robot_reaches_from_its_feet(tmp_path) -> None:
    behaviors = (
        "  - {name: high, type: position, frame: left_hand, priority: 0,\n"
        "     target: {value: [0.3, 0.2, 2.9]}}\n"
        "  - {name: low, type: position, frame: right_hand, axes: z, priority: 0,\n"
        "     target: {value: [0.1]}}\n"
    )
    (warning,) = warnings_of(compiled(tmp_path, behaviors, "base: floating\n"))
    assert "behaviors.0.target.value: warning: target out of reach" in warning
    assert "from left_foot, but the chain from left_foot to 'left_hand'" in warning


def test_a_joint_at_its_limit_at_the_start_warns(tmp_path) -> None:
    path, lines = write(
        tmp_path,
        "  - {name: p, type: posture, priority: 0}\n",
        "initial:\n  joints: {left_elbow: 0.05}\n",
    )
    (warning,) = warnings_of(compile_behavior(path))
    assert warning == (
        f"{at(path, lines, 4, '0.05')}: initial.joints.left_elbow: warning: joint 'left_elbow' "
        "starts at its upper limit (0.05, range [-2.6, 0.05]): MuJoCo's limit constraint acts "
        "from the first step, a force no behavior knows of"
    )


def test_interpenetrating_bodies_at_the_start_are_listed_with_their_depth(tmp_path) -> None:
    result = compiled(
        tmp_path,
        "  - {name: p, type: posture, priority: 0}\n",
        "initial:\n  joints: {left_shoulder_roll: -0.3, left_elbow: 0.0}\n",
    )
    (warning,) = warnings_of(result)
    assert ": initial: warning: robot bodies interpenetrate at the start: " in warning
    pairs = dict(re.findall(r"(\w+/\w+) ([0-9.]+) mm", warning))
    assert "left_forearm_link/left_thigh_link" in pairs
    assert all(float(depth) > 1.0 for depth in pairs.values())
    # The humanoid's bodies do not collide with each other: they pass through.
    assert "(they collide)" not in warning


def test_a_robot_started_under_the_floor_is_refused_at_its_position(tmp_path) -> None:
    path, lines, errors = refused(
        tmp_path,
        "  - {name: p, type: posture, priority: 0}\n",
        "base: floating\ninitial: {base_position: [0, 0, -5]}\n",
    )
    (error,) = errors
    assert error.startswith(f"{at(path, lines, 4, '[0, 0, -5]')}: initial.base_position: ")
    assert re.search(r"the robot starts 5\.\d+ m inside 'floor'", error)


def test_gains_that_make_the_sampled_loop_diverge_are_refused(tmp_path) -> None:
    from wbcspec.behavior_file.compiler import sampled_loop_unstable

    # Critically damped, the held command diverges from ω T = 1; undamped, it grows slowly at
    # any rate, by more than 1 % a period from ω T = 0.2.
    period = 1e-3
    assert not sampled_loop_unstable((0.99 / period) ** 2, 2 * 0.99 / period, period)
    assert sampled_loop_unstable((1.05 / period) ** 2, 2 * 1.05 / period, period)
    assert not sampled_loop_unstable((0.1 / period) ** 2, 0.0, period)
    assert sampled_loop_unstable((0.3 / period) ** 2, 0.0, period)
    path, lines, errors = refused(
        tmp_path,
        "  - {name: p, type: posture, priority: 0, gains: {frequency: 20}}\n",
        "rate: 50\n",
    )
    (error,) = errors
    assert error.startswith(
        f"{at(path, lines, 5, '{frequency')}: behaviors.0.gains: gains unstable at the 50 Hz "
        "control rate: K_p dt² = 6.32 and K_d dt = 5.03"
    )


@pytest.mark.parametrize(
    ("extra", "behavior", "needle", "field"),
    [
        ("", "target: {value: [1e308, 0, 0]}", "1e308", "behaviors.0.target.value.0"),
        (
            "",
            "gains: {frequency: 2, damping_ratio: 1e308}",
            "1e308",
            "behaviors.0.gains.damping_ratio",
        ),
        (
            "",
            "target: {sine: {amplitude: [0.1, 0, 0], frequency: 1e9}}",
            "1e9",
            "behaviors.0.target.sine.frequency",
        ),
        ("", "point: [0, 0, 1e6]", "1e6", "behaviors.0.point.2"),
        (
            "base: floating\npushes:\n  - {body: torso_link, force: [1e12, 0, 0], start: 0, duration: 0.1}\n",
            "",
            "1e12",
            "pushes.0.force.0",
        ),
        (
            "base: floating\npushes:\n  - {body: torso_link, force: [10, 0, 0], start: 0, duration: 0.1, point: [1e9, 0, 0]}\n",
            "",
            "1e9",
            "pushes.0.point.0",
        ),
        (
            "base: floating\ninitial: {base_position: [0, 0, 1e308]}\n",
            "",
            "1e308",
            "initial.base_position.2",
        ),
    ],
)
def test_absurd_magnitudes_are_refused_at_their_number(tmp_path, extra, behavior, needle, field):
    hand = (
        "{name: h, type: position, frame: left_hand, priority: 0"
        + (f", {behavior}" if behavior else "")
        + "}"
    )
    path, lines, errors = refused(tmp_path, f"  - {hand}\n", extra)
    line = next(number for number, text in enumerate(lines, 1) if needle in text)
    (error,) = errors
    assert error.startswith(f"{at(path, lines, line, needle)}: {field}: must be <= "), error


# --- contacts ---------------------------------------------------------------------------------


def test_no_contacts_on_a_floating_base_is_refused_at_the_key(tmp_path) -> None:
    path, lines, errors = refused(
        tmp_path, "  - {name: p, type: posture, priority: 0}\n", "base: floating\ncontacts: []\n"
    )
    (error,) = errors
    assert error.startswith(
        f"{at(path, lines, 4, '[]')}: contacts: a floating base needs at least one support: "
        "list the frames in flat contact with the floor (sites: pelvis, chest,"
    )
    assert "; bodies: pelvis_link, torso_link," in error


def test_default_contacts_missing_from_the_robot_are_reported_at_the_base(tmp_path) -> None:
    model = Path(__file__).resolve().parents[1] / "models" / "tree.xml"
    path, lines, errors = refused(
        tmp_path, "  - {name: p, type: posture, priority: 0}\n", f"robot: {model}\nbase: floating\n"
    )
    (error,) = errors
    assert error == (
        f"{at(path, lines, 4, 'floating')}: base: a floating base stands on the default contacts "
        "left_foot, right_foot, but tree has no frame 'left_foot': list the frames its feet stand "
        "on under 'contacts' (sites: base_site, tip, thumb_tip, foot; bodies: base_link, "
        "arm_link, forearm_link, slider_link, thumb_link, leg_link)"
    )


def test_an_unknown_contact_lists_sites_apart_from_bodies(tmp_path) -> None:
    path, lines, errors = refused(
        tmp_path, "  - {name: p, type: posture, priority: 0}\n", "base: floating\ncontacts: [zzz]\n"
    )
    (error,) = errors
    assert error.startswith(
        f"{at(path, lines, 4, 'zzz')}: contacts.0: unknown frame 'zzz' (sites: "
    )
    sites, bodies = error.split("(sites: ")[1].split("; bodies: ")
    assert "left_foot" in sites and "left_foot_link" not in sites
    assert "left_foot_link" in bodies


@pytest.mark.parametrize(("target", "warned"), [("[-3, 0, 1.5]", True), ("[3, 0, 1.5]", False)])
def test_a_look_at_target_behind_the_axis_warns(tmp_path, target, warned) -> None:
    """Beyond 90° off the axis a look_at's error is least facing away: wbc check says so."""
    behaviors = f"  - {{name: look, type: look_at, frame: head, at: {target}, priority: 0}}\n"
    path, lines = write(tmp_path, behaviors)
    warnings = warnings_of(compile_behavior(path))
    if not warned:
        assert warnings == []
        return
    (warning,) = warnings
    assert warning.startswith(at(path, lines, lines.index(behaviors.rstrip()) + 1, "[-3"))
    assert "behaviors.0.at: warning: the target is 178° off the axis at the start" in warning


def test_a_look_at_of_a_frame_at_itself_is_refused(tmp_path) -> None:
    behaviors = "  - {name: look, type: look_at, frame: head, at: head, priority: 0}\n"
    path, lines, errors = refused(tmp_path, behaviors)
    (error,) = errors
    assert error.startswith(at(path, lines, len(lines), "head, priority"))
    assert "behaviors.0.at: 'head' cannot look at a point fixed on itself" in error
