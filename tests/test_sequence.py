"""Sequences of phases: transitions on the tick their condition first holds, torques continuous
across them, timeouts and their exit code, the recording's phase log, and `wbc check`'s
diagnostics of a sequence (each at its FILE:LINE:COL)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from rerun.chunk import RrdReader
from typer.testing import CliRunner

from wbcspec import cli
from wbcspec.behavior_file.compiler import compile_behavior
from wbcspec.errors import SpecError
from wbcspec.runner import run_behavior
from wbcspec.sequence import SEQUENCE_FAILED_EXIT_CODE, PhaseSchedule, capture_point_margin
from wbcspec.state import RobotState

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "behaviors" / "examples"

HAND_AND_POSTURE = """name: sequence
duration: 2.0
behaviors:
  - {name: hand, type: position, frame: right_hand, priority: 0, gains: {frequency: 3.0}}
  - {name: posture, type: posture, priority: 1, gains: {frequency: 1.0}}
"""


def write(tmp_path: Path, phases: str, behaviors: str = HAND_AND_POSTURE) -> Path:
    path = tmp_path / "sequence.yaml"
    path.write_text(behaviors + "phases:\n" + phases, encoding="utf-8")
    return path


def run_recorded(path: Path):
    """Run a file; per tick its time, torque and each behavior's error norm."""
    compiled = compile_behavior(path)
    ticks: list[tuple[float, np.ndarray, dict[str, float]]] = []

    def observer(now, simulator, output) -> None:
        errors = {name: float(np.linalg.norm(e.error)) for name, e in output.evaluations.items()}
        ticks.append((now, output.torque.copy(), errors))

    result = run_behavior(compiled, observer=observer)
    return result, ticks


def wbc(*args):
    return CliRunner().invoke(cli.app, [str(arg) for arg in args])


# --- transitions ---------------------------------------------------------------------------


def test_a_phase_ends_on_the_tick_its_condition_first_holds(tmp_path) -> None:
    # A waypoint target: its error counts only from the last waypoint's time (0.3 s) on.
    path = write(
        tmp_path,
        "  - name: reach\n"
        "    change:\n"
        "      - {name: hand, target: {waypoints: [{time: 0.3, value: [0.3, -0.25, 0.9]}]}}\n"
        "    until: [{error_below: {behavior: hand, tolerance: 0.0001}}]\n"
        "  - name: settle\n"
        "    until: [{error_below: {behavior: hand, tolerance: 0.00002, dwell: 0.05}}]\n"
        "  - name: pause\n"
        "    until: [{elapsed: 0.25}]\n",
    )
    result, ticks = run_recorded(path)
    reach, settle, pause = result.metrics["phases"]
    times = np.array([tick[0] for tick in ticks])
    hand = np.array([tick[2]["hand"] for tick in ticks])
    first = int(np.flatnonzero((times >= 0.3 - 1e-9) & (hand < 0.0001))[0])
    assert reach["end_s"] == pytest.approx(times[first], abs=1e-12)
    assert reach["ended_by"] == "error_below:hand"
    # Below the bound before 0.3 s too: the waypoint's tracking error is not the distance.
    assert np.any(hand[times < 0.3] < 0.0001)
    assert settle["start_s"] == reach["end_s"]
    # Held for 50 ms at every tick: the first tick 50 ms after the start of the last run of
    # ticks below the bound.
    below = (hand < 0.00002) & (times >= settle["start_s"] - 1e-12)
    expected = None
    for index in np.flatnonzero(below):
        start = index
        while start > 0 and below[start - 1]:
            start -= 1
        if times[index] - times[start] >= 0.05 - 1e-9:
            expected = times[index]
            break
    assert expected is not None
    assert settle["end_s"] == pytest.approx(expected, abs=1e-12)
    assert pause["end_s"] == pytest.approx(pause["start_s"] + 0.25, abs=1e-9)
    assert pause["ended_by"] == "elapsed"
    # The sequence ended with its last phase, and the run with it.
    assert result.metrics["sequence"] == {"outcome": "completed", "timed_out_phase": None}
    assert result.metrics["duration_s"] == pytest.approx(pause["end_s"] + 0.001, abs=1e-9)
    # Per-phase errors: the reach phase's largest hand error is its start's distance, 0 here
    # (the waypoint starts where the hand is); the settle phase starts below 0.1 mm.
    errors = {entry["name"]: entry for entry in settle["behaviors"]}
    assert errors["hand"]["initial_error"] < 0.0001
    assert errors["hand"]["unit"] == "m"


def test_torque_is_continuous_across_a_transition(tmp_path) -> None:
    """A 5 cm step of the hand's target at 3 Hz: switched at once, the torque steps by
    K_p Δx = (2π 3)² · 0.05 m/s² through the stack; blended over T, it changes per tick by at
    most the smoothstep's largest slope (15/8) dt / T times that step, plus what the torque
    changes anyway in a tick."""
    phases = (
        "  - name: hold\n"
        "    until: [{elapsed: 0.3}]\n"
        "  - name: step\n"
        "    blend: BLEND\n"
        "    change: [{name: hand, target: {offset: [0.05, 0.0, 0.0]}}]\n"
        "    until: [{elapsed: 0.4}]\n"
    )
    changes = {}
    for blend in (0.0, 0.2):
        folder = tmp_path / str(blend)
        folder.mkdir()
        result, ticks = run_recorded(write(folder, phases.replace("BLEND", str(blend))))
        times = np.array([tick[0] for tick in ticks])
        torques = np.array([tick[1] for tick in ticks])
        changes[blend] = (times, np.linalg.norm(np.diff(torques, axis=0), axis=1))
        assert result.metrics["phases"][0]["end_s"] == pytest.approx(0.3, abs=1e-9)
    times, instant = changes[0.0]
    transition = int(np.argmin(np.abs(times - 0.3)))
    step = float(instant[transition])
    # The unblended step follows from the gains: K_p Δx [m/s²] through an arm of a few kg.
    stiffness = (2.0 * np.pi * 3.0) ** 2
    assert step > 0.5 * stiffness * 0.05
    _, blended = changes[0.2]
    steady = float(np.max(blended[: transition - 1]))
    bound = 15.0 / 8.0 * 0.001 / 0.2 * step + 2.0 * steady
    assert np.max(blended) <= bound
    assert step > 50.0 * bound  # the bound tells a switch from a blend


def test_a_change_of_target_keeps_the_behavior_in_the_hierarchy(tmp_path) -> None:
    """Held where it is, the hand does not move while its version changes (two versions
    blended as separate behaviors would leave part of the torque to a stack without it)."""
    path = write(
        tmp_path,
        "  - name: first\n"
        "    until: [{elapsed: 0.2}]\n"
        "  - name: second\n"
        "    change: [{name: hand, gains: {frequency: 2.0}, target: hold}]\n"
        "    until: [{elapsed: 0.4}]\n",
    )
    result, _ = run_recorded(path)
    second = result.metrics["phases"][1]
    hand = next(entry for entry in second["behaviors"] if entry["name"] == "hand")
    assert hand["max_error"] < 1e-5


def test_phase_schedule_is_continuous_when_changed_mid_blend() -> None:
    schedule = PhaseSchedule(False)
    schedule.set(1.0, True, 0.2)
    assert schedule.activation(1.0) == 0.0
    middle = schedule.activation(1.1)
    assert 0.0 < middle < 1.0
    schedule.set(1.1, False, 0.4)
    assert schedule.activation(1.1) == pytest.approx(middle)
    assert schedule.activation(1.1 + 1e-6) == pytest.approx(middle, abs=1e-6)
    assert schedule.activation(1.5) == 0.0


# --- failure branch ------------------------------------------------------------------------

NEVER = (
    "  - name: touch\n"
    "    until: [{contact: {body: right_hand_link, event: made}, then: done}]\n"
    "    timeout: {after: 0.3, then: give_up}\n"
    "  - name: give_up\n"
    "    change: [{name: hand, target: {offset: [0.0, 0.0, -0.02]}}]\n"
    "    until: [{elapsed: 0.1, then: end}]\n"
    "  - name: done\n"
    "    until: [{elapsed: 0.1}]\n"
)


def test_a_condition_that_never_holds_ends_on_the_timeout_branch(tmp_path) -> None:
    result, _ = run_recorded(write(tmp_path, NEVER))
    touch, give_up = result.metrics["phases"]
    assert (touch["name"], touch["ended_by"]) == ("touch", "timeout")
    assert touch["end_s"] == pytest.approx(0.3, abs=1e-9)
    assert (give_up["name"], give_up["ended_by"]) == ("give_up", "elapsed")
    assert result.metrics["sequence"] == {"outcome": "failed", "timed_out_phase": "touch"}


def test_wbc_run_exits_with_the_failure_code_and_says_why(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    path = write(tmp_path, NEVER)
    result = wbc("run", path, "--metrics", "m.json", "-o", "run.rrd")
    assert result.exit_code == SEQUENCE_FAILED_EXIT_CODE == 3, result.output
    assert "the sequence failed: phase 'touch' timed out" in result.output
    assert "phases: touch 0.000-0.300 s (timeout), give_up 0.300-0.400 s (elapsed)" in (
        result.output
    )
    metrics = json.loads((tmp_path / "m.json").read_text())
    assert [phase["name"] for phase in metrics["phases"]] == ["touch", "give_up"]
    # The recording's text log: where each phase begins and how the last one ended.
    logs = []
    for chunk in RrdReader(tmp_path / "run.rrd").stream().to_chunks():
        if str(chunk.entity_path) == "/phases":
            logs += [text[0] for text in chunk.to_record_batch().to_pydict()["TextLog:text"]]
    assert logs == [
        "phase touch begins",
        "phase give_up begins (touch ended by timeout)",
        "phase give_up ended by elapsed",
    ]


def test_a_contact_made_ends_a_phase(tmp_path) -> None:
    # The hand pushed into a box in front of it.
    behaviors = HAND_AND_POSTURE + (
        "obstacles:\n  - {name: wall, shape: box, position: [0.28, -0.25, 0.8], "
        "size: [0.02, 0.1, 0.1]}\n"
    )
    path = write(
        tmp_path,
        "  - name: push\n"
        "    change: [{name: hand, target: {offset: [0.2, 0.0, 0.0]}}]\n"
        "    until: [{contact: {body: right_hand_link, event: made}}]\n"
        "    timeout: {after: 1.0}\n",
        behaviors,
    )
    result, _ = run_recorded(path)
    (push,) = result.metrics["phases"]
    assert push["ended_by"] == "contact_made:right_hand_link"
    assert 0.0 < push["end_s"] < 1.0
    assert result.metrics["sequence"]["outcome"] == "completed"


# --- the capture point ---------------------------------------------------------------------


def test_capture_point_margin_of_a_standing_robot() -> None:
    compiled = compile_behavior(ROOT / "behaviors" / "standing" / "balance.yaml")
    robot = compiled.robot
    state = RobotState(robot)
    margins = []

    def observer(now, simulator, output) -> None:
        q, v = simulator.state()
        state.update(q, v, now)
        at_rest = capture_point_margin(state, simulator.data, robot.static_geoms, 9.81)
        # Moving sideways at 0.5 m/s puts the capture point 0.5 / ω₀ further out.
        v = v.copy()
        v[1] += 0.5
        state.update(q, v, now)
        moving = capture_point_margin(state, simulator.data, robot.static_geoms, 9.81)
        margins.append((at_rest, moving, 0.5 / np.sqrt(9.81 / state.com[2])))

    run_behavior(compiled, duration=0.05, observer=observer)
    at_rest, moving, shift = margins[-1]
    # Inside the soles' hull, by less than half the stance's width.
    assert 0.0 < at_rest < 0.15
    # Out past the outer sole edge; the point moved by the shift, the margin by at most that.
    assert moving < 0.0
    assert moving >= at_rest - shift - 0.005


# --- wbc check -----------------------------------------------------------------------------


def located(path: Path, line: int, needle: str) -> str:
    text = path.read_text(encoding="utf-8").splitlines()[line - 1]
    return f"{path}:{line}:{text.index(needle) + 1}"


BASE_LINES = len(HAND_AND_POSTURE.splitlines()) + 1  # the behaviors and `phases:`

DEFECTS = [
    (
        "unknown behavior",
        "  - name: a\n    until: [{error_below: {behavior: hnd, tolerance: 0.01}}]\n",
        (2, "hnd"),
        "phases.0.until.0.error_below.behavior: unknown behavior 'hnd' (did you mean 'hand'?)",
    ),
    (
        "unknown phase",
        "  - name: a\n    until: [{elapsed: 1, then: b}]\n",
        (2, "b}"),
        "phases.0.until.0.then: unknown phase 'b' (valid: a)",
    ),
    (
        "condition on a removed behavior",
        "  - name: a\n    remove: [hand]\n"
        "    until: [{error_below: {behavior: hand, tolerance: 0.01}}]\n",
        (3, "hand, tol"),
        "phases.0.until.0.error_below.behavior: behavior 'hand' is removed in phase 'a': "
        "this condition can never hold",
    ),
    (
        "unreachable phase",
        "  - name: a\n    until: [{elapsed: 1, then: end}]\n  - name: b\n",
        (3, "b"),
        "phases.1.name: phase 'b' is unreachable: no exit of the phases before it leads to it "
        "(the first phase starts the sequence)",
    ),
    (
        "cycle without a time bound",
        "  - name: a\n    until: [{speed_below: {behavior: hand, bound: 1}}]\n"
        "  - name: b\n    until: [{error_below: {behavior: hand, tolerance: 1}, then: a}]\n",
        (2, "[{"),
        "phases.0.until: phases a → b → a form a cycle that can go round without time passing "
        "(no exit along it waits): give one of them an 'elapsed' exit or a 'dwell'",
    ),
    (
        "tolerance below what the priority allows",
        "  - name: a\n    add: [{name: palm, type: pose, frame: right_hand, priority: 0}]\n"
        "    change: [{name: hand, priority: 2}]\n"
        "    until: [{error_below: {behavior: hand, tolerance: 0.001}}]\n",
        (4, "0.001"),
        "phases.0.until.0.error_below.tolerance: can never hold: in phase 'a' priority 2 "
        "(hand@priority2) is fully shadowed by higher levels at the initial state (rank 0 of "
        "3), so the error of 'hand' stays where they leave it",
    ),
    (
        "unknown contact body",
        "  - name: a\n    until: [{contact: {body: right_hnd, event: made}}]\n",
        (2, "right_hnd"),
        "phases.0.until.0.contact.body: unknown body 'right_hnd' (did you mean 'right_hand_link'",
    ),
    (
        "push on a fixed base",
        "  - name: a\n    until: [{push_absorbed: {margin: 0.02}}]\n",
        (2, "{margin"),
        "phases.0.until.0.push_absorbed: a push is absorbed by a floating base only "
        "(base: floating)",
    ),
    (
        "a changed target that does not fit",
        "  - name: a\n    change: [{name: hand, target: {value: [0.1, 0.2]}}]\n",
        (2, "[0.1"),
        "phases.0.change.0.target.value: expected 3 values (one per axis in 'xyz'), got 2",
    ),
    (
        "an added behavior already there",
        "  - name: a\n    add: [{name: hand, type: com, priority: 2}]\n",
        (2, "hand, type"),
        "phases.0.add.0.name: behavior 'hand' is already in the stack; change it under "
        "'change', or remove it first",
    ),
]


@pytest.mark.parametrize(
    ("phases", "where", "message"),
    [defect[1:] for defect in DEFECTS],
    ids=[defect[0] for defect in DEFECTS],
)
def test_wbc_check_catches_each_sequence_defect(tmp_path, phases, where, message) -> None:
    path = write(tmp_path, phases)
    with pytest.raises(SpecError) as caught:
        compile_behavior(path)
    line, needle = where
    (first, *_) = str(caught.value).splitlines()
    assert first.startswith(f"{located(path, BASE_LINES + line, needle)}: {message}"), first
    result = wbc("check", path)
    assert result.exit_code == 1
    assert first in result.output


def test_schedule_fields_do_not_apply_in_a_sequence(tmp_path) -> None:
    behaviors = HAND_AND_POSTURE.replace("gains: {frequency: 1.0}}", "start: 0.5}")
    path = write(tmp_path, "  - name: a\n", behaviors)
    with pytest.raises(SpecError) as caught:
        compile_behavior(path)
    assert str(caught.value) == (
        f"{located(path, 5, '0.5')}: behaviors.1.start: 'start' does not apply in a file with "
        "phases: the phases decide when each behavior acts"
    )


def test_wbc_check_prints_each_phase_with_its_stack(monkeypatch, tmp_path) -> None:
    monkeypatch.chdir(tmp_path)
    result = wbc("check", EXAMPLES / "reach_then_retreat.yaml")
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    assert "phase reach: hand error < 0.005 for 0.1 s → hold; timeout 3 s → retreat (failed)" in (
        lines
    )
    assert "phase hold: after 0.5 s → retreat" in lines
    # One table per phase: the hand and the posture, with their ranks.
    assert sum("│ 0        │ hand      │ 3   │ 3    │ no       │" in line for line in lines) == 3


@pytest.mark.slow
def test_readme_gives_the_reach_then_retreat_phases_as_run() -> None:
    result = run_behavior(compile_behavior(EXAMPLES / "reach_then_retreat.yaml"))
    assert result.metrics["sequence"]["outcome"] == "completed"
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    for index, phase in enumerate(result.metrics["phases"]):
        hand = next(entry for entry in phase["behaviors"] if entry["name"] == "hand")
        label = "`examples/reach_then_retreat.yaml`" if index == 0 else ""
        row = (
            f"| {label} | {phase['name']} | {phase['start_s']:.3f}-{phase['end_s']:.3f} | "
            f"`{phase['ended_by']}` | hand {hand['max_error'] * 1e3:.3g} / "
            f"{hand['final_error'] * 1e3:.3g} mm |"
        )
        assert row in readme, row


def test_a_transition_blending_many_behaviors_at_once_is_a_warning(tmp_path) -> None:
    adds = "".join(
        f"      - {{name: {name}, type: position, frame: {name}, priority: 2}}\n"
        for name in ("left_hand", "head", "chest", "left_foot")
    )
    path = write(
        tmp_path, f"  - name: a\n    until: [{{elapsed: 0.1}}]\n  - name: b\n    add:\n{adds}"
    )
    # (The posture at priority 1 also shadows them: a warning of its own.)
    (warning,) = [w for w in compile_behavior(path).warnings if "blends" in w.message]
    assert str(warning) == (
        f"{located(path, BASE_LINES + 3, 'b')}: phases.1.name: warning: entering phase 'b' from "
        "'a' blends 4 behaviors in or out at once; the controller interpolates 3 at a time and "
        "lets the others in or out by soft removal, whose torque can step at the blend's end "
        "(split the change over two phases)"
    )


def test_torque_is_continuous_when_a_behavior_enters_and_leaves(tmp_path) -> None:
    """Added with a target 3 cm away, a behavior blends in with the controller's schedule
    blend: the same bound as for a change, from the torque step of an unblended entry."""
    phases = (
        "  - name: still\n"
        "    until: [{elapsed: 0.2}]\n"
        "  - name: reach\n"
        "    blend: BLEND\n"
        "    add: [{name: left, type: position, frame: left_hand, priority: 0,\n"
        "           gains: {frequency: 3.0}, target: {offset: [0.03, 0.0, 0.0]}}]\n"
        "    until: [{elapsed: 0.3}]\n"
        "  - name: rest\n"
        "    blend: BLEND\n"
        "    remove: [left]\n"
        "    until: [{elapsed: 0.3}]\n"
    )
    changes = {}
    for blend in (0.0, 0.2):
        folder = tmp_path / str(blend)
        folder.mkdir()
        result, ticks = run_recorded(write(folder, phases.replace("BLEND", str(blend))))
        assert [phase["ended_by"] for phase in result.metrics["phases"]] == ["elapsed"] * 3
        times = np.array([tick[0] for tick in ticks])
        torques = np.array([tick[1] for tick in ticks])
        changes[blend] = (times, np.linalg.norm(np.diff(torques, axis=0), axis=1))
    times, instant = changes[0.0]
    entry = int(np.argmin(np.abs(times - 0.2)))
    step = float(instant[entry])
    assert step > 0.5 * (2.0 * np.pi * 3.0) ** 2 * 0.03
    _, blended = changes[0.2]
    steady = float(np.max(blended[: entry - 1]))
    assert np.max(blended) <= 15.0 / 8.0 * 0.001 / 0.2 * step + 2.0 * steady + 1e-9


@pytest.mark.slow
def test_a_push_absorbed_ends_the_wait(tmp_path) -> None:
    compiled = compile_behavior(EXAMPLES / "push_recovery.yaml")
    result = run_behavior(compiled)
    brace, recover = result.metrics["phases"]
    push = compiled.pushes[0]
    # Not before the push is over and the capture point has been back inside for the dwell.
    assert brace["ended_by"] == "push_absorbed"
    assert brace["end_s"] >= push.start + push.duration + 0.3 - 1e-9
    assert recover["ended_by"] == "error_below:posture"
    assert result.metrics["fell"] is False
    assert result.metrics["sequence"]["outcome"] == "completed"


def test_a_tolerance_the_levels_above_leave_out_of_reach_is_a_warning(tmp_path) -> None:
    """The hand's x and y are held at priority 0: of a 5 cm forward, 5 cm up offset at
    priority 1, the forward 5 cm cannot be reached, more than the 1 cm tolerance."""
    behaviors = (
        "name: sequence\nduration: 2.0\nbehaviors:\n"
        "  - {name: hand, type: position, frame: right_hand, priority: 0, axes: xy}\n"
        "  - {name: reach, type: position, frame: right_hand, priority: 1}\n"
        "  - {name: posture, type: posture, priority: 2}\n"
    )
    path = write(
        tmp_path,
        "  - name: a\n"
        "    change: [{name: reach, target: {offset: [0.05, 0.0, 0.05]}}]\n"
        "    until: [{error_below: {behavior: reach, tolerance: 0.01}}]\n",
        behaviors,
    )
    (warning,) = compile_behavior(path).warnings
    assert str(warning) == (
        f"{located(path, 10, '0.01')}: phases.0.until.0.error_below.tolerance: warning: may "
        "never hold: in phase 'a', 50 mm of the goal error of 'reach' (70.7 mm at the initial "
        "state) lies in directions the levels above take, more than the tolerance 10 mm (to "
        "first order)"
    )
    # Within reach: the same offset upwards only gives no warning.
    path.write_text(path.read_text().replace("[0.05, 0.0, 0.05]", "[0.0, 0.0, 0.05]"))
    assert compile_behavior(path).warnings == []


def test_the_plot_marks_the_phases(tmp_path) -> None:
    from wbcspec.plot import plot_errors

    compiled = compile_behavior(EXAMPLES / "reach_then_retreat.yaml")
    result = run_behavior(compiled, duration=0.2)
    phases = [
        {"name": "reach", "start_s": 0.0, "end_s": 0.1},
        {"name": "hold", "start_s": 0.1, "end_s": 0.2},
    ]
    result.metrics["phases"] = phases
    figure = plot_errors(compiled, {"dynamically_consistent": result}, tmp_path / "plot.png")
    top = figure.axes[0]
    assert [text.get_text() for text in top.texts] == ["reach", "hold"]
    # A dashed line at the transition on every axis.
    for axis in figure.axes:
        dashed = [line for line in axis.lines if line.get_linestyle() == "--"]
        assert [line.get_xdata()[0] for line in dashed] == [0.1]
    assert (tmp_path / "plot.png").stat().st_size > 0


def test_the_json_schema_offers_the_target_forms_to_a_change() -> None:
    import jsonschema

    from wbcspec.behavior_file.schema import behavior_json_schema
    from wbcspec.behavior_file.yaml_source import load_yaml_source

    schema = behavior_json_schema()
    data = load_yaml_source(EXAMPLES / "reach_then_retreat.yaml").data
    jsonschema.validate(data, schema)
    data["phases"][0]["change"][0]["target"] = {"valu": [0.3, -0.2, 1.0]}
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(data, schema)
