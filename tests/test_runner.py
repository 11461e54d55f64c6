"""Honest runs: what makes a run `diverged`, and the joint and constraint figures of its metrics.

Each test drives one short run of a shipped file through `run_behavior` (or `wbc run`), with one
piece of the loop made to fail the way a real failure would.
"""

from __future__ import annotations

import dataclasses
import gc
import json
import math
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from wbcspec import cli
from wbcspec.behavior_file.compiler import compile_behavior
from wbcspec.controller import PrioritizedController
from wbcspec.joint_limits import LimitWatch
from wbcspec.loop import Hooks, Run, Tick, simulate, vector_norm
from wbcspec.runner import DEFAULT_JOINT_SPEED_LIMIT, run_behavior
from wbcspec.simulator import Simulator

ROOT = Path(__file__).resolve().parent.parent
ELBOW = ROOT / "behaviors" / "paper" / "elbow_oscillation.yaml"
MID_RUN = ROOT / "behaviors" / "examples" / "hand_enters_mid_run.yaml"


@pytest.fixture(scope="module")
def elbow():
    return compile_behavior(ELBOW)


def nan_from(time: float, monkeypatch: pytest.MonkeyPatch) -> None:
    """Make the controller's torque NaN from ``time`` [s] on (as a 1e308 gain would)."""
    compute = PrioritizedController.compute

    def poisoned(self, state):
        output = compute(self, state)
        if state.time > time - 1e-9:
            nan = np.full_like(output.torque, math.nan)
            output = dataclasses.replace(output, torque=nan, commanded=nan)
        return output

    monkeypatch.setattr(PrioritizedController, "compute", poisoned)


def test_a_nan_torque_diverges_the_run_with_exit_code_1(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    nan_from(0.015, monkeypatch)
    metrics_path = tmp_path / "m.json"
    result = CliRunner().invoke(
        cli.app,
        ["run", str(ELBOW), "--duration", "0.1", "--no-record", "--metrics", str(metrics_path)],
    )
    assert result.exit_code == 1, result.output
    assert "diverged at 0.015 s: the controller's torque is not finite" in result.stderr
    metrics = json.loads(metrics_path.read_text())
    assert metrics["diverged"] is True
    assert metrics["diverged_time_s"] == pytest.approx(0.015)
    assert "torque is not finite" in metrics["diverged_reason"]
    # The NaN torque was never handed to MuJoCo: it raised no warning.
    assert metrics["simulator_warnings"] == {}
    assert metrics["ticks"] == 15


def test_a_bad_value_in_mujoco_diverges_the_run(
    elbow, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    """A step that leaves a huge velocity makes MuJoCo warn (and reset): the run diverges."""
    monkeypatch.chdir(tmp_path)  # MuJoCo logs its warnings to MUJOCO_LOG.TXT here
    step = Simulator.step
    steps = []

    def exploding_step(self, torque):
        steps.append(1)
        if len(steps) == 8:
            self.data.qvel[3] = 1e12  # what a 1e12 N push does
        step(self, torque)

    monkeypatch.setattr(Simulator, "step", exploding_step)
    metrics = run_behavior(elbow, duration=0.05).metrics
    assert metrics["diverged"] is True
    assert "mjWARN_BADQVEL" in metrics["diverged_reason"]
    assert metrics["simulator_warnings"] == {"mjWARN_BADQVEL": 1}
    assert metrics["diverged_time_s"] == pytest.approx(0.007)


def test_a_joint_faster_than_its_bound_diverges_the_run(elbow) -> None:
    fast = dataclasses.replace(elbow, initial_v=elbow.initial_v.copy())
    joint = elbow.robot.joint("left_elbow")
    fast.initial_v[joint.v_index] = 1.5 * DEFAULT_JOINT_SPEED_LIMIT
    metrics = run_behavior(fast, duration=0.05).metrics
    assert metrics["diverged"] is True and metrics["ticks"] == 0
    assert metrics["diverged_reason"].startswith("joint 'left_elbow' moves at 45")
    assert metrics["joint_speed_max"] == pytest.approx(1.5 * DEFAULT_JOINT_SPEED_LIMIT)


def test_a_calm_run_reports_its_joint_and_constraint_figures(elbow) -> None:
    metrics = run_behavior(elbow, duration=0.2).metrics
    assert metrics["diverged"] is False
    assert metrics["diverged_reason"] is None and metrics["diverged_time_s"] is None
    assert metrics["saturated_fraction"] == metrics["saturated_ticks"] / metrics["ticks"]
    assert 0.0 <= metrics["constraint_active_fraction"] <= 1.0
    assert metrics["constraint_active_fraction"] >= metrics["saturated_fraction"]
    assert metrics["joint_limit_violation_max"] == 0.0
    # The elbow oscillates: its joints move, well below the bound.
    assert 0.01 < metrics["joint_speed_max"] < DEFAULT_JOINT_SPEED_LIMIT
    assert metrics["simulator_warnings"] == {}


def test_joint_limit_violation_is_the_largest_excursion_past_a_range(elbow) -> None:
    """A start 0.05 rad past the elbow's upper limit is an excursion of 0.05 rad at once."""
    joint = elbow.robot.joint("left_elbow")
    past = dataclasses.replace(elbow, initial_q=elbow.initial_q.copy())
    past.initial_q[joint.q_index] = joint.upper + 0.05
    metrics = run_behavior(past, duration=0.002).metrics
    assert metrics["joint_limit_violation_max"] == pytest.approx(0.05, abs=1e-6)


def test_a_behavior_that_starts_late_is_scored_only_while_active() -> None:
    compiled = compile_behavior(MID_RUN)
    result = run_behavior(compiled, duration=1.5)
    lift = next(entry for entry in result.metrics["behaviors"] if entry["name"] == "lift")
    # `lift` starts at 1 s: half a second of the run.
    assert lift["active_s"] == pytest.approx(0.5, abs=2e-3)
    series = next(series for series in result.behaviors if series.name == "lift")
    active = [error for error in series.errors if math.isfinite(error)]
    assert lift["initial_error"] == active[0]
    assert lift["rms_error"] == pytest.approx(math.sqrt(np.mean(np.square(active))))
    balance = next(entry for entry in result.metrics["behaviors"] if entry["name"] == "balance")
    assert balance["active_s"] == pytest.approx(1.5)
    table = cli.runs._summary_table({"dynamically_consistent": result})
    assert table.caption == "scored only while active, of 1.50 s: lift 0.50 s"


def test_the_cyclic_collector_is_off_during_the_loop_and_restored_after_an_error(elbow) -> None:
    """No collection lands inside a tick; the collector is on again after the run, even one
    ended by an exception."""
    seen: list[bool] = []

    def ticked(run: Run, tick: Tick) -> None:
        seen.append(gc.isenabled())
        if tick.index == 3:
            raise RuntimeError("an observer failed")

    assert gc.isenabled()
    with pytest.raises(RuntimeError, match="an observer failed"):
        simulate(elbow.scenario.with_duration(0.01), elbow.build_controller(), [Hooks(ticked)])
    assert seen == [False] * 4
    assert gc.isenabled() and gc.get_freeze_count() == 0


def test_the_limit_watch_skipped_far_from_the_limits_reports_what_the_full_check_does() -> None:
    """`LimitWatch.update` with the caller's excursion counts the same ticks at the same limits
    as without it, joints moving through the tolerance band of both limits."""
    lower, upper = np.array([-1.0, 0.0, -np.inf]), np.array([1.0, 0.5, np.inf])
    with_hint = LimitWatch(["a", "b", "c"], lower, upper)
    without = LimitWatch(["a", "b", "c"], lower, upper)
    rng = np.random.default_rng(3)
    for tick in range(2000):
        positions = np.array(
            [rng.uniform(-1.01, 1.01), rng.uniform(-0.01, 0.51), rng.uniform(-5.0, 5.0)]
        )
        excursion = float(np.maximum(lower - positions, positions - upper).max())
        with_hint.update(tick * 1e-3, positions, excursion)
        without.update(tick * 1e-3, positions)
    assert with_hint.events(1e-3) == without.events(1e-3)
    assert {entry["joint"] for entry in without.events(1e-3)} == {"a", "b"}


def test_the_loop_s_vector_norm_is_numpy_s_to_the_last_bit() -> None:
    """The metrics' error norms come from `vector_norm`: the same floats as np.linalg.norm on
    contiguous and strided vectors, and np.linalg.norm itself for anything else."""
    rng = np.random.default_rng(5)
    for size in (1, 3, 6, 29, 35):
        vector = rng.normal(scale=10.0 ** rng.uniform(-9, 3), size=2 * size)
        for sample in (vector[:size], vector[::2], vector[1:4]):
            assert vector_norm(sample) == float(np.linalg.norm(sample))
    small = np.array([3.0, 4.0], dtype=np.float32)
    assert vector_norm(small) == float(np.linalg.norm(small)) == 5.0
    assert vector_norm(np.ones((2, 2))) == 2.0
