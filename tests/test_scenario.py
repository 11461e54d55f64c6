"""The scenario between a behavior file and the run loop, and the loop's observers.

The loop (`wbcspec.loop.simulate`) runs a `Scenario` under a controller; the compiler makes
the scenario of a file (`CompiledBehavior.scenario`); the runner and the bench depend on the
scenario, never on the file layer (`wbcspec.behavior_file`).
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from wbcspec.behavior_file import compiler
from wbcspec.behavior_file.compiler import compile_behavior
from wbcspec.controller import Level, PrioritizedController
from wbcspec.loop import Observer, Run, Tick, simulate
from wbcspec.runner import RunMetrics, run_behavior
from wbcspec.scenario import DEFAULT_CONTACTS, Push, Scenario
from wbcspec.tasks import PostureTask
from wbcspec.trajectories import Hold

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "wbcspec"
# The modules of the loop's side: what runs a scenario, and what the bench times.
LOOP_SIDE = ("runner", "bench", "loop", "scenario")
FILE_LAYER = "wbcspec.behavior_file"


def imported_modules(path: Path) -> set[str]:
    """Every module a source file imports, at its top or inside a function (absolute names)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module is not None and node.level == 0:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
    return names


@pytest.mark.parametrize("module", LOOP_SIDE)
def test_the_loop_side_never_names_the_file_layer(module: str) -> None:
    imports = imported_modules(PACKAGE / f"{module}.py")
    assert imports, f"wbcspec/{module}.py imports nothing: the check reads the wrong file"
    named = sorted(name for name in imports if name.startswith(FILE_LAYER))
    assert not named, f"wbcspec/{module}.py imports the file layer: {named}"


def test_the_runner_and_the_bench_import_without_the_file_layer() -> None:
    """With `wbcspec.behavior_file` made unimportable, the runner and the bench still import
    (nothing they import reaches the file layer either), and a scenario runs."""
    script = f"""
import sys
sys.modules[{FILE_LAYER!r}] = None  # any import of it, or of a module in it, fails
import wbcspec.bench
import wbcspec.runner
from wbcspec.controller import Level, PrioritizedController
from wbcspec.loop import simulate
from wbcspec.robot import load_robot
from wbcspec.scenario import Scenario
from wbcspec.tasks import PostureTask
from wbcspec.trajectories import Hold

robot = load_robot("humanoid", "fixed")
joints = list(robot.joints)
posture = PostureTask(
    "posture", [j.q_index for j in joints], [j.v_index for j in joints], robot.nv,
    target=Hold(), stiffness=100.0, damping=20.0,
)
controller = PrioritizedController(robot, [Level(0, [posture])])
run = simulate(Scenario.at_keyframe(robot, "stand", 0.005), controller)
assert run.done == 5, run.done
print(sorted(name for name, module in sys.modules.items() if module and "wbcspec." in name))
"""
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, cwd=ROOT, timeout=120
    )
    assert done.returncode == 0, done.stderr
    assert "wbcspec.runner" in done.stdout and FILE_LAYER not in done.stdout


def test_push_and_the_default_contacts_are_the_scenarios() -> None:
    """The compiler re-exports the scenario's names: one class, one tuple."""
    assert compiler.Push is Push
    assert compiler.DEFAULT_CONTACTS is DEFAULT_CONTACTS


def posture_controller(robot) -> PrioritizedController:
    joints = list(robot.joints)
    posture = PostureTask(
        "posture",
        [joint.q_index for joint in joints],
        [joint.v_index for joint in joints],
        robot.nv,
        target=Hold(),
        stiffness=100.0,
        damping=20.0,
    )
    return PrioritizedController(robot, [Level(0, [posture])])


class Journal(Observer):
    """Writes down every hook the loop calls, with the simulator's time."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, float]] = []
        self.ticks: list[Tick] = []

    def on_start(self, run: Run) -> None:
        self.calls.append(("start", run.simulator.time))

    def on_tick(self, run: Run, tick: Tick) -> None:
        self.calls.append(("tick", run.simulator.time))
        self.ticks.append(tick)

    def on_step(self, run: Run) -> None:
        self.calls.append(("step", run.simulator.time))

    def on_end(self, run: Run) -> None:
        self.calls.append(("end", run.simulator.time))


def test_the_loop_tells_its_observers_of_every_tick_and_step_in_order(humanoid_fixed) -> None:
    scenario = Scenario.at_keyframe(humanoid_fixed, "stand", 0.01, substeps=2)
    assert scenario.control_dt == pytest.approx(2 * humanoid_fixed.mj_model.opt.timestep)
    assert scenario.ticks == 5
    first, second = Journal(), Journal()
    run = simulate(scenario, posture_controller(humanoid_fixed), [first, second])
    assert run.done == 5 and not run.interrupted and run.health.diverged_reason is None
    kinds = [kind for kind, _ in first.calls]
    assert kinds == ["start"] + ["tick", "step"] * 5 + ["end"]
    assert first.calls == second.calls
    # A tick is seen at its own time, its step ends one control period later.
    times = [time for kind, time in first.calls if kind == "tick"]
    np.testing.assert_allclose(times, np.arange(5) * scenario.control_dt, atol=1e-12)
    steps = [time for kind, time in first.calls if kind == "step"]
    np.testing.assert_allclose(steps, np.arange(1, 6) * scenario.control_dt, atol=1e-12)
    assert [tick.index for tick in first.ticks] == list(range(5))
    np.testing.assert_array_equal(first.ticks[0].q, scenario.initial_q)
    assert all(tick.compute_time > 0.0 for tick in first.ticks)
    assert run.simulated == pytest.approx(5 * scenario.control_dt)


def test_stop_ends_the_run_as_interrupted_and_the_observers_see_the_end(humanoid_fixed) -> None:
    scenario = Scenario.at_keyframe(humanoid_fixed, "stand", 1.0)
    journal = Journal()
    asked = []

    def stop() -> bool:
        asked.append(1)
        return len(asked) > 3

    run = simulate(scenario, posture_controller(humanoid_fixed), [journal], stop=stop)
    assert run.interrupted and run.done == 3
    assert [kind for kind, _ in journal.calls][-1] == "end"
    assert sum(kind == "tick" for kind, _ in journal.calls) == 3


def test_a_files_scenario_is_its_compiled_state_and_follows_its_pushes() -> None:
    compiled = compile_behavior(ROOT / "behaviors" / "standing" / "push.yaml")
    scenario = compiled.scenario
    assert scenario.robot is compiled.robot
    np.testing.assert_array_equal(scenario.initial_q, compiled.initial_q)
    assert scenario.control_dt == compiled.control_dt and scenario.substeps == compiled.substeps
    assert scenario.duration == compiled.duration and scenario.source == str(compiled.path)
    assert scenario.supports == tuple(compiled.contacts) == DEFAULT_CONTACTS
    assert len(scenario.pushes) == 1 and scenario.pushes[0] is compiled.pushes[0]
    assert scenario.sequence is None
    # The scenario is made from the compiled fields as they are: a push set later is in it.
    late = Push("pelvis_link", np.array([0.0, 30.0, 0.0]), 0.01, 0.005, np.zeros(3))
    compiled.pushes = [late]
    run_metrics = RunMetrics()
    run = simulate(
        compiled.scenario.with_duration(0.03), compiled.build_controller(), [run_metrics]
    )
    assert run.done == 30
    (pushed,) = run_metrics.result.metrics["pushes"]
    assert pushed["force_N"] == [0.0, 30.0, 0.0] and pushed["applied_ticks"] == 5


def test_a_sequence_files_scenario_drives_its_phases() -> None:
    compiled = compile_behavior(ROOT / "behaviors" / "examples" / "reach_then_retreat.yaml")
    assert compiled.scenario.sequence is not None
    metrics = run_behavior(compiled, duration=0.05).metrics
    assert metrics["phases"] and metrics["sequence"]["outcome"] == "unfinished"


def untimed(metrics: dict) -> dict:
    """The metrics without the wall-clock figures (which differ from run to run)."""
    timing = {"wall_time_s", "realtime_factor", "tick_time_us"}
    return {key: value for key, value in metrics.items() if key not in timing}


def test_run_behavior_is_simulate_with_the_metrics_observer() -> None:
    """The convenience and the loop called directly give the same figures."""
    compiled = compile_behavior(ROOT / "behaviors" / "paper" / "elbow_oscillation.yaml")
    convenient = run_behavior(compiled, duration=0.05).metrics
    direct = RunMetrics()
    simulate(compiled.scenario.with_duration(0.05), compiled.build_controller(), [direct])
    assert untimed(direct.result.metrics) == untimed(convenient)
    assert convenient["ticks"] == 50 and convenient["behaviors"][0]["rms_error"] is not None
