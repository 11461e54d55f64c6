"""The shipped behavior files do what their comments and the issues claim, in MuJoCo at 1 kHz.

The paper's experiments (`behaviors/paper`) are checked through the runner's metrics, the same
numbers `wbc compare controllers --json` prints; a barrier file is checked for the smoothness of
a joint-limit row entering the hierarchy.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from wbcspec.behavior_file.compiler import compile_behavior
from wbcspec.runner import run_behavior

BEHAVIORS = Path(__file__).resolve().parent.parent / "behaviors"


def behavior_metrics(name: str, controller: str, **kwargs) -> dict[str, dict]:
    result = run_behavior(compile_behavior(BEHAVIORS / name), controller, **kwargs)
    assert not result.metrics["diverged"]
    return {entry["name"]: entry for entry in result.metrics["behaviors"]}


@pytest.fixture(scope="module")
def elbow() -> dict[str, dict[str, dict]]:
    return {
        controller: behavior_metrics("paper/elbow_oscillation.yaml", controller)
        for controller in ("dynamically_consistent", "non_dynamically_consistent")
    }


@pytest.mark.slow
def test_elbow_is_tracked_by_the_dynamically_consistent_controller_only(elbow):
    consistent = elbow["dynamically_consistent"]["left_elbow"]["rms_error"]
    eq28 = elbow["non_dynamically_consistent"]["left_elbow"]["rms_error"]
    assert consistent <= 0.25 * eq28, (consistent, eq28)


@pytest.mark.slow
def test_held_hand_stays_within_2_mm_under_the_dynamically_consistent_controller(elbow):
    assert elbow["dynamically_consistent"]["left_hand"]["max_error"] < 2e-3


@pytest.mark.slow
def test_conflicting_posture_is_lowered_only_by_the_dynamically_consistent_controller():
    consistent = behavior_metrics("paper/conflicting_posture.yaml", "dynamically_consistent")
    eq28 = behavior_metrics("paper/conflicting_posture.yaml", "non_dynamically_consistent")
    posture, posture_eq28 = consistent["posture"], eq28["posture"]
    assert posture["final_error"] < posture["initial_error"]
    assert posture["final_error"] <= 2.0 / 3.0 * posture_eq28["final_error"]
    # Without compensation the conflicting posture's error grows (the paper's Figs. 7-8).
    assert posture_eq28["final_error"] > posture_eq28["initial_error"]


@pytest.mark.slow
def test_multitask_holds_both_hands_and_the_obstacle_distance():
    metrics = behavior_metrics("paper/multitask.yaml", "dynamically_consistent")
    assert metrics["left_hand"]["max_error"] < 5e-3
    assert metrics["right_hand"]["max_error"] < 5e-3
    # The barrier's error is how far a body has come inside the threshold.
    assert metrics["keep_away"]["max_error"] < 5e-3


@pytest.mark.slow
@pytest.mark.parametrize("joints", [["left_elbow"], "all"])
def test_joint_limit_row_enters_without_a_torque_step(tmp_path, joints):
    """The elbow is pulled past the edge of its barrier's margin: the barrier row enters the
    hierarchy over its activation ramp, with the levels below blended out of its direction, so
    the torque changes little from tick to tick and the elbow stops near the margin's edge, also
    when the barrier guards every joint and its other rows are idle."""
    text = (BEHAVIORS / "examples/elbow_at_limit.yaml").read_text()
    assert text.count("joints: [left_elbow]") == 1, "the example no longer guards the elbow alone"
    text = text.replace("joints: [left_elbow]", f"joints: {joints}".replace("'", ""))
    path = tmp_path / "elbow_at_limit.yaml"
    path.write_text(text.replace("../../schema", str(BEHAVIORS.parent / "schema")))
    compiled = compile_behavior(path)
    elbow = compiled.robot.joint("left_elbow")
    previous, steps, lowest = None, [], np.inf

    def observe(time, simulator, output):
        nonlocal previous, lowest
        if previous is not None:
            steps.append(float(np.abs(output.torque - previous).max()))
        previous = output.torque.copy()
        q, _ = simulator.state()
        lowest = min(lowest, float(q[elbow.q_index]))

    result = run_behavior(compiled, observer=observe, duration=2.0)
    assert result.metrics["saturated_ticks"] == 0
    # Margin edge at -2.4 rad; the posture's target is -2.55.
    assert lowest > -2.45, lowest
    assert max(steps) < 2.0, max(steps)
