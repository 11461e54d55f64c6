"""Recording real runs to .rrd files: the file verifies, and reads back with the expected layout."""

from __future__ import annotations

import shutil
import socket
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
from rerun.chunk import RrdReader

from wbcspec.controller import Level, PrioritizedController, Stack
from wbcspec.loop import Hooks, Run, Tick
from wbcspec.loop import simulate as simulate_scenario
from wbcspec.qp_controllers import QP_CONTROLLERS
from wbcspec.recording import (
    CONTROLLER_COLORS,
    FLUSH_EVERY,
    TIMELINE,
    Recording,
    RunRecorder,
    TaskMeta,
    controller_metadata,
)
from wbcspec.robot import Robot, load_robot
from wbcspec.scenario import Scenario
from wbcspec.simulator import Simulator
from wbcspec.tasks import PointTask, PostureTask
from wbcspec.trajectories import Hold, Schedule

STEPS = 200


@pytest.fixture(scope="module")
def robot() -> Robot:
    return load_robot("humanoid", "fixed")


def make_controller(
    robot: Robot, controller: str = "dynamically_consistent", late_start: float | None = None
) -> PrioritizedController:
    hand = PointTask(
        "left_hand", robot.frame_id("left_hand"), stiffness=100.0, damping=20.0, target=Hold()
    )
    joints = robot.joints
    posture = PostureTask(
        "posture",
        [joint.q_index for joint in joints],
        [joint.v_index for joint in joints],
        robot.nv,
        stiffness=50.0,
        damping=14.0,
        target=Hold(),
    )
    first_level = [hand]
    if late_start is not None:
        first_level.append(
            PointTask(
                "right_hand",
                robot.frame_id("right_hand"),
                stiffness=100.0,
                damping=20.0,
                target=Hold(),
                schedule=Schedule(start=late_start),
            )
        )
    levels = [Level(0, first_level), Level(1, [posture])]
    if controller in QP_CONTROLLERS:
        return QP_CONTROLLERS[controller](robot, levels)
    return PrioritizedController(robot, levels, controller=controller)


def simulate(
    recorder: RunRecorder, robot: Robot, controller: PrioritizedController, steps: int = STEPS
) -> tuple[Simulator, list[float], list[int]]:
    """Run the closed loop, recording every tick.

    Returns:
        The simulator, the cost of each log_step [s] and the first level's rank at each step.
    """
    costs, ranks = [], []

    def ticked(run: Run, tick: Tick) -> None:
        start = time.perf_counter()
        recorder.log_step(tick.time, run.simulator.data, tick.output)
        costs.append(time.perf_counter() - start)
        ranks.append(tick.output.levels[0].rank)

    q, v = robot.neutral()
    timestep = robot.mj_model.opt.timestep
    run = simulate_scenario(
        Scenario(robot, q, v, timestep, 1, steps * timestep), controller, [Hooks(ticked)]
    )
    return run.simulator, costs, ranks


def rerun_command() -> list[str]:
    executable = Path(sys.executable).parent / "rerun"
    if executable.exists():
        return [str(executable)]
    found = shutil.which("rerun")
    return [found] if found else [sys.executable, "-m", "rerun"]


def verify(path: Path) -> None:
    result = subprocess.run(
        [*rerun_command(), "rrd", "verify", str(path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stdout + result.stderr


def read_chunks(path: Path) -> dict[tuple[str, bool], list]:
    """Record batches per (entity path, static)."""
    chunks: dict[tuple[str, bool], list] = defaultdict(list)
    for chunk in RrdReader(path).stream().to_chunks():
        chunks[(chunk.entity_path, chunk.is_static)].append(chunk.to_record_batch())
    return chunks


def column(batches: list, name: str) -> list:
    values = []
    for batch in batches:
        values.extend(batch.column(name).to_pylist())
    return values


def scalar_series(chunks: dict, path: str) -> tuple[np.ndarray, np.ndarray]:
    """(sim_time [s], value) of a scalar entity, sorted by time."""
    batches = chunks[(path, False)]
    times = np.array([t.total_seconds() for t in column(batches, TIMELINE)])
    values = np.array([row[0] for row in column(batches, "Scalars:scalars")], dtype=float)
    order = np.argsort(times, kind="stable")
    return times[order], values[order]


def test_single_run_verifies_and_reads_back(robot: Robot, tmp_path: Path) -> None:
    path = tmp_path / "x.rrd"
    controller = make_controller(robot, late_start=0.05)
    tasks, levels = controller_metadata(controller)
    recording = Recording(path, properties={"behavior": "name: test\n", "sha256": "0" * 64})
    try:
        recorder = recording.run("", robot, tasks, levels, flush_every=64)
        simulator, _costs, ranks = simulate(recorder, robot, controller)
    finally:
        recording.close()
    verify(path)
    chunks = read_chunks(path)
    entities = {entity for entity, _ in chunks}

    # Bodies: a transform per step, geometry once (static) under them.
    body = "/world/left_hand_link"
    assert (body, False) in chunks
    assert sum(batch.num_rows for batch in chunks[(body, False)]) == STEPS
    assert "Transform3D:translation" in chunks[(body, False)][0].schema.names
    assert ("/world/left_hand_link/left_hand_geom", True) in chunks
    assert ("/world/world/floor", True) in chunks
    assert ("/world/pelvis_link", True) in chunks  # welded to the world: one static pose
    times = np.array([t.total_seconds() for t in column(chunks[(body, False)], TIMELINE)])
    np.testing.assert_allclose(np.sort(times), np.arange(STEPS) * simulator.timestep, atol=1e-9)

    for entity in (
        "/behaviors/left_hand/error",
        "/behaviors/left_hand/potential",
        "/behaviors/left_hand/reference/0",
        "/behaviors/posture/error",
        "/behaviors/right_hand/error",
        "/levels/0/rank",
        "/levels/1/dropped",
        "/levels/1/min_singular_value",
        "/levels/1/log10_min_singular_value",
        "/saturation",
        f"/joints/{robot.joints[0].name}/torque",
    ):
        assert entity in entities, entity
    assert ("/scene/targets/left_hand", False) in chunks
    assert ("/scene/targets/left_hand/current", False) in chunks
    assert any(entity.startswith("/__properties") for entity in entities)

    times, error = scalar_series(chunks, "/behaviors/left_hand/error")
    assert len(times) == STEPS
    assert np.all(np.isfinite(error)) and error.max() < 50.0  # [mm]
    # A behavior whose schedule has not begun is NaN until it starts.
    times, late = scalar_series(chunks, "/behaviors/right_hand/error")
    assert np.all(np.isnan(late[times < 0.05 - 1e-9]))
    assert np.all(np.isfinite(late[times > 0.05 + 1e-9]))
    _, rank = scalar_series(chunks, "/levels/0/rank")
    np.testing.assert_array_equal(rank, ranks)


def test_sends_keep_every_step(robot: Robot, tmp_path: Path) -> None:
    """A run over two sends reads back whole: every step once in each per-step series, at its
    time. Also prints what recording adds per step (the figures are not asserted: timing
    depends on the machine)."""
    every = 2000  # two sends in a few seconds of steps
    steps = 2 * every
    controller = make_controller(robot)
    tasks, levels = controller_metadata(controller)
    path = tmp_path / "cost.rrd"
    recording = Recording(path)
    recorder = recording.run("", robot, tasks, levels, flush_every=every)
    start = time.perf_counter()
    simulator, costs, _ = simulate(recorder, robot, controller, steps=steps)
    loop = (time.perf_counter() - start) / steps - float(np.mean(costs))
    start = time.perf_counter()
    recording.close()
    close = time.perf_counter() - start
    chunks = read_chunks(path)
    for entity in ("/behaviors/left_hand/error", "/levels/0/rank", "/saturation"):
        times, values = scalar_series(chunks, entity)
        np.testing.assert_allclose(times, np.arange(steps) * simulator.timestep, atol=1e-9)
        assert np.all(np.isfinite(values)), entity
    costs_us = np.array(costs) * 1e6
    flushes = costs_us[recorder_flush_steps(steps, every)]
    amortized = (costs_us.sum() + close * 1e6) / steps
    print(
        f"\nlog_step: median {np.median(costs_us):.1f} µs buffering, "
        f"flush of {every} steps {np.mean(flushes) / 1e3:.1f} ms, "
        f"amortized {amortized:.1f} µs/step with close; simulation+control loop "
        f"{loop * 1e6:.0f} µs/step"
    )


def recorder_flush_steps(steps: int, every: int = FLUSH_EVERY) -> np.ndarray:
    return np.arange(every - 1, steps, every)


def test_transforms_match_mujoco(robot: Robot, tmp_path: Path) -> None:
    """Per-step transforms are MuJoCo's xpos and xquat, the quaternion reordered to x, y, z, w."""
    path = tmp_path / "pose.rrd"
    controller = make_controller(robot)
    tasks, levels = controller_metadata(controller)
    recording = Recording(path)
    recorder = recording.run("", robot, tasks, levels)
    stack = Stack(robot, controller)
    simulator = Simulator(robot)
    simulator.reset(*robot.neutral())
    body_id = robot.mj_body_id("left_hand_link")
    expected = {}
    for _ in range(30):
        q, v = simulator.state()
        output = stack.tick(q, v, simulator.time)
        recorder.log_step(simulator.time, simulator.data, output)
        xpos = simulator.data.xpos[body_id].copy()
        w, x, y, z = simulator.data.xquat[body_id]
        expected[round(simulator.time, 9)] = (xpos, np.array([x, y, z, w]))
        simulator.step(np.ones(robot.nv) * 5.0)  # some motion
    recording.close()
    chunks = read_chunks(path)
    batches = chunks[("/world/left_hand_link", False)]
    times = [t.total_seconds() for t in column(batches, TIMELINE)]
    translations = column(batches, "Transform3D:translation")
    quaternions = column(batches, "Transform3D:quaternion")
    for time_, translation, quaternion in zip(times, translations, quaternions, strict=True):
        xpos, xyzw = expected[round(time_, 9)]
        np.testing.assert_allclose(translation[0], xpos, atol=1e-6)
        np.testing.assert_allclose(quaternion[0], xyzw, atol=1e-6)


def test_two_runs_in_one_file(robot: Robot, tmp_path: Path) -> None:
    path = tmp_path / "compare.rrd"
    runs = ["dynamically_consistent", "non_dynamically_consistent"]
    recording = Recording(path, blueprint_runs=runs, properties={"controllers": ", ".join(runs)})
    try:
        for name in runs:
            controller = make_controller(robot, name)
            tasks, levels = controller_metadata(controller)
            simulate(recording.run(name, robot, tasks, levels), robot, controller, steps=100)
    finally:
        recording.close()
    verify(path)
    entities = {entity for entity, _ in read_chunks(path)}
    for name in runs:
        assert f"/{name}/world/left_hand_link" in entities
        assert f"/{name}/behaviors/left_hand/error" in entities
        assert f"/{name}/behaviors/posture/error" in entities
        assert f"/{name}/levels/0/rank" in entities
    assert not any(entity.startswith("/world") for entity in entities)
    blueprints = RrdReader(path).blueprints()
    assert len(blueprints) == 1


def test_interrupted_run_leaves_a_valid_file(robot: Robot, tmp_path: Path) -> None:
    """Ctrl-C in the loop: close() from the finally block still writes a complete file."""
    path = tmp_path / "interrupted.rrd"
    controller = make_controller(robot)
    tasks, levels = controller_metadata(controller)
    recording = Recording(path)
    recorder = recording.run("", robot, tasks, levels, flush_every=50)
    stack = Stack(robot, controller)
    simulator = Simulator(robot)
    simulator.reset(*robot.neutral())
    with pytest.raises(KeyboardInterrupt):
        try:
            for step in range(1000):
                q, v = simulator.state()
                output = stack.tick(q, v, simulator.time)
                recorder.log_step(simulator.time, simulator.data, output)
                simulator.step(output.torque)
                if step == 76:
                    raise KeyboardInterrupt
        finally:
            recording.close()
    recording.close()  # idempotent
    verify(path)
    times, _ = scalar_series(read_chunks(path), "/behaviors/left_hand/error")
    assert len(times) == 77


def test_markers_and_metadata(robot: Robot, tmp_path: Path) -> None:
    path = tmp_path / "markers.rrd"
    meta = [TaskMeta("left_hand", "position", "m", 3, 0)]
    with Recording(path) as recording:
        recorder = recording.run("run", robot, meta, [0])
        for k in range(5):
            recorder.log_markers(0.01 * k, "support polygon", np.zeros((4, 3)) + k)
    verify(path)
    chunks = read_chunks(path)
    batches = chunks[("/run/world/markers/support_polygon", False)]
    assert sum(batch.num_rows for batch in batches) == 5
    tasks, levels = controller_metadata(make_controller(robot))
    assert [task.name for task in tasks] == ["left_hand", "posture"]
    assert tasks[1].dim == len(robot.joints) and tasks[0].type_name == "position"
    assert levels == [0, 1]


def views(container) -> list:
    """The views of a blueprint container, depth first."""
    found = []
    for item in container.contents:
        found += views(item) if hasattr(item, "kind") else [item]
    return found


def test_arguments() -> None:
    with pytest.raises(ValueError):
        Recording(None)


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def test_live_viewer_and_file(robot: Robot, tmp_path: Path, monkeypatch) -> None:
    """live=True streams to a viewer's gRPC proxy as well as to the file.

    An in-process gRPC server stands in for the viewer; spawning is replaced by a no-op.
    """
    port = free_port()
    server = rr.RecordingStream("viewer_stand_in", send_properties=False)
    server.serve_grpc(grpc_port=port)
    spawned = []
    monkeypatch.setattr(rr, "spawn", lambda **kwargs: spawned.append(kwargs))
    path = tmp_path / "live.rrd"
    controller = make_controller(robot)
    tasks, levels = controller_metadata(controller)
    try:
        recording = Recording(path, live=True, viewer_port=port)
        simulate(recording.run("", robot, tasks, levels), robot, controller, steps=20)
        recording.close()
    finally:
        server.disconnect()
    assert spawned and spawned[0]["port"] == port
    verify(path)
    assert ("/behaviors/left_hand/error", False) in read_chunks(path)


def test_live_fallback_to_file(robot: Robot, tmp_path: Path, monkeypatch) -> None:
    def no_viewer(**kwargs):
        raise RuntimeError("no display")

    monkeypatch.setattr(rr, "spawn", no_viewer)
    path = tmp_path / "fallback.rrd"
    with pytest.warns(UserWarning, match="no live Rerun viewer"):
        recording = Recording(path, live=True)
    recording.run("", robot, [], [])
    recording.close()
    verify(path)
    with pytest.raises(RuntimeError):
        Recording(None, live=True)


# --- what the default layout shows -------------------------------------------------------------

ROOT = Path(__file__).resolve().parents[1]
BEHAVIOR_FILES = sorted((ROOT / "behaviors").glob("*/*.yaml"))
SERIES_KINDS = {
    "error": "behavior error",
    "rank": "levels",
    "dropped": "levels",
    "log10_min_singular_value": "σ_min",
    "normal_force": "N",
    "friction_ratio": "ratio",
    "position": "rad",
    "position_limits": "rad",
    "velocity": "rad/s",
    "torque": "N m",
    "torque_limits": "N m",
    "saturation": "count",
}


def series_kind(expression: str) -> str:
    return SERIES_KINDS[expression.removeprefix("+ ").rsplit("/", 1)[-1]]


def record(robot: Robot, path: Path, runs: list[str], steps: int = 60, **kwargs) -> Recording:
    recording = Recording(path, blueprint_runs=runs)
    try:
        for name in runs:
            controller = make_controller(robot, name or "dynamically_consistent", **kwargs)
            tasks, levels = controller_metadata(controller)
            simulate(recording.run(name, robot, tasks, levels), robot, controller, steps=steps)
    finally:
        recording.close()
    return recording


def test_blueprint_one_unit_per_view_and_the_robot_framed(robot: Robot, tmp_path: Path) -> None:
    recording = record(robot, tmp_path / "one.rrd", [""])
    shown = views(recording.blueprint.root_container)
    scenes = [view for view in shown if view.class_identifier == "3D"]
    series = [view for view in shown if view.class_identifier == "TimeSeries"]
    assert len(scenes) == 1
    # One plot per behavior, titled with its priority and the CLI's unit.
    titles = [view.name for view in series]
    assert titles[:2] == ["P0 left_hand [mm]", "P1 posture [rad]"]
    assert series[0].contents == ["+ /behaviors/left_hand/error"]
    for view in series:
        kinds = {series_kind(expression) for expression in view.contents}
        assert len(kinds) == 1, (view.name, view.contents)
    # Joints by limb, their limits beside them.
    angles = next(view for view in series if view.name == "left arm [rad]")
    assert "+ /joints/left_elbow/position" in angles.contents
    assert "+ /joints/left_elbow/position_limits" in angles.contents
    # The camera looks at the robot from about its size away, not from across a 10 m floor.
    frame = recording.runs[0].frame
    height = frame.upper[2] - frame.lower[2]
    assert 1.0 < height < 2.0
    assert 1.0 < np.linalg.norm(frame.eye - frame.look_target) < 4.0 * height
    assert np.all(frame.floor_half < 2.0)


def test_joints_recorded_with_their_limits(robot: Robot, tmp_path: Path) -> None:
    path = tmp_path / "joints.rrd"
    record(robot, path, [""], steps=120)
    chunks = read_chunks(path)
    joint = robot.joint("left_elbow")
    times, position = scalar_series(chunks, "/joints/left_elbow/position")
    assert len(times) == 120 and np.all(np.isfinite(position))
    assert np.all((joint.lower <= position) & (position <= joint.upper))
    for entity in ("/joints/left_elbow/velocity", "/joints/left_elbow/torque"):
        assert len(scalar_series(chunks, entity)[0]) == 120
    # The limits: lower and upper at the first and the last tick, two points of a line.
    batches = chunks[("/joints/left_elbow/position_limits", False)]
    limits = column(batches, "Scalars:scalars")
    assert limits == [[joint.lower, joint.upper]] * 2
    ends = [t.total_seconds() for t in column(batches, TIMELINE)]
    assert ends == pytest.approx([0.0, times[-1]])
    torque_limits = column(chunks[("/joints/left_elbow/torque_limits", False)], "Scalars:scalars")
    assert torque_limits[0] == [-joint.torque_limit, joint.torque_limit]
    assert not any("\\" in entity for entity, _ in chunks)


def test_a_joint_at_its_limit_is_an_event(robot: Robot, tmp_path: Path) -> None:
    """A torque drives the elbow into its upper limit: one event, with the joint and the side."""
    path = tmp_path / "limit.rrd"
    controller = make_controller(robot)
    tasks, levels = controller_metadata(controller)
    recording = Recording(path)
    recorder = recording.run("", robot, tasks, levels, flush_every=50)
    stack = Stack(robot, controller)
    simulator = Simulator(robot)
    simulator.reset(*robot.neutral())
    elbow = robot.joint("left_elbow")
    push = np.zeros(robot.nv)
    push[elbow.v_index] = elbow.torque_limit
    for _ in range(300):
        q, v = simulator.state()
        recorder.log_step(simulator.time, simulator.data, stack.tick(q, v, simulator.time))
        simulator.step(push)
    recording.close()
    events = [event for event in recorder.limit_events if event[1] == "left_elbow"]
    assert len(events) == 1 and events[0][2:] == ("upper", elbow.upper)
    texts = [row[0] for row in column(read_chunks(path)[("/events", False)], "TextLog:text")]
    assert f"left_elbow reached its upper limit {elbow.upper:g}" in texts


def test_comparison_one_colour_per_controller(robot: Robot, tmp_path: Path) -> None:
    """Every series and the robot of a run in its controller's colour; one 3D view per run."""
    path = tmp_path / "two.rrd"
    runs = list(CONTROLLER_COLORS)
    recording = record(robot, path, runs)
    chunks = read_chunks(path)
    for name, color in CONTROLLER_COLORS.items():
        packed = (color[0] << 24) | (color[1] << 16) | (color[2] << 8) | 255
        styled = [
            entity
            for (entity, static), batches in chunks.items()
            if static
            and entity.startswith(f"/{name}/")
            and "SeriesLines:names" in batches[0].schema.names
            and not entity.endswith("_limits")
            and "/reference/" not in entity
        ]
        assert f"/{name}/behaviors/left_hand/error" in styled
        for entity in styled:
            colors = column(chunks[(entity, True)], "SeriesLines:colors")
            assert colors == [[packed]], entity
    # The two robots differ in colour (each tinted with its controller's).
    chest = [
        column(chunks[(f"/{name}/world/torso_link/chest_geom", True)], "Ellipsoids3D:colors")
        for name in runs
    ]
    assert chest[0] != chest[1]
    shown = views(recording.blueprint.root_container)
    scenes = [view for view in shown if view.class_identifier == "3D"]
    assert [view.origin for view in scenes] == [f"/{name}" for name in runs]
    assert [view.name for view in scenes] == [
        "dynamically consistent (blue)",
        "eq. (28) (orange)",
        "weighted QP (green)",
        "hierarchical QP (magenta)",
    ]
    for view in shown:
        if view.class_identifier == "TimeSeries" and view.name.startswith("P"):
            roots = {expression.split("/")[1] for expression in view.contents}
            assert roots == set(runs), (view.name, view.contents)


# --- wbc plot ----------------------------------------------------------------------------------


def png_size(path: Path) -> tuple[int, int]:
    header = path.read_bytes()[:24]
    assert header[:8] == b"\x89PNG\r\n\x1a\n"
    return int.from_bytes(header[16:20], "big"), int.from_bytes(header[20:24], "big")


def wbc(*args: str):
    from typer.testing import CliRunner

    from wbcspec.cli import app

    return CliRunner().invoke(app, [str(arg) for arg in args])


@pytest.mark.slow
@pytest.mark.parametrize(
    "behavior_file", BEHAVIOR_FILES, ids=lambda path: f"{path.parent.name}/{path.stem}"
)
def test_wbc_plot_of_each_shipped_file(behavior_file: Path, tmp_path: Path) -> None:
    """A short run's recording plots as a wide PNG with one axis per behavior of the file."""
    from wbcspec.behavior_file.compiler import compile_behavior
    from wbcspec.plot import plot_recording

    recording = tmp_path / "run.rrd"
    result = wbc("run", behavior_file, "--duration", "0.03", "-o", recording, "--quiet")
    assert result.exit_code == 0, result.output
    behaviors = [
        task.name
        for level in compile_behavior(behavior_file).build_controller().levels
        for task in level.tasks
    ]
    result = wbc("plot", recording, "-o", tmp_path / "errors.png")
    assert result.exit_code == 0, result.output
    assert f"({len(behaviors)} behaviors)" in result.stdout
    width, height = png_size(tmp_path / "errors.png")
    assert width >= 1600 and height > 100 * len(behaviors)
    figure = plot_recording(recording, tmp_path / "again.png")
    titles = [axis.get_title(loc="left") for axis in figure.axes]
    assert [title.split()[1] for title in titles] == behaviors


@pytest.mark.slow
def test_wbc_plot_of_a_comparison_and_its_inactive_intervals(tmp_path: Path) -> None:
    """Both controllers on every axis, in their colours; a barrier outside its zone is shaded."""
    from wbcspec.plot import plot_recording

    recording = tmp_path / "compare.rrd"
    multitask = ROOT / "behaviors" / "paper" / "multitask.yaml"
    result = wbc("compare", "controllers", multitask, "--duration", "0.03", "-o", recording)
    assert result.exit_code == 0, result.output
    figure = plot_recording(recording, tmp_path / "compare.png")
    assert png_size(tmp_path / "compare.png")[0] >= 1600
    for axis in figure.axes:
        colors = [tuple(np.round(np.array(line.get_color()) * 255)) for line in axis.lines]
        assert colors == [tuple(float(c) for c in color) for color in CONTROLLER_COLORS.values()]
    keep_away = next(axis for axis in figure.axes if "keep_away" in axis.get_title(loc="left"))
    assert keep_away.patches, "the barrier never enters its zone: its whole run is shaded"
    assert any("never acted" in text.get_text() for text in keep_away.texts)
    (legend,) = figure.legends  # one legend, outside the axes
    assert [text.get_text() for text in legend.get_texts()][:2] == [
        "dynamically consistent",
        "eq. (28)",
    ]


def test_wbc_plot_refuses_what_is_not_a_recording(tmp_path: Path) -> None:
    text = tmp_path / "notes.rrd"
    text.write_text("not a recording\n")
    result = wbc("plot", text)
    assert result.exit_code == 1
    assert result.stderr.strip().startswith(f"error: {text}: not a readable Rerun recording")
    assert not (tmp_path / "notes.png").exists()
    mine = tmp_path / "mine.png"
    mine.write_text("a user's file\n")
    result = wbc("plot", text, "-o", mine)
    assert result.exit_code == 2 and "exists" in result.stderr
    assert mine.read_text() == "a user's file\n"


def test_limit_watch_reports_each_joint_and_side_once() -> None:
    from wbcspec.joint_limits import LIMIT_TOLERANCE, LimitWatch

    watch = LimitWatch(["a", "b"], np.array([-1.0, -0.5]), np.array([1.0, 0.5]))
    for tick, positions in enumerate([(0.0, 0.0), (1.0 - LIMIT_TOLERANCE / 2, 0.0), (1.2, -0.5)]):
        watch.update(0.01 * tick, np.array(positions))
    entries = watch.events(0.01)
    assert [(e["joint"], e["side"], e["first_s"]) for e in entries] == [
        ("a", "upper", 0.01),
        ("b", "lower", 0.02),
    ]
    assert entries[0]["time_at_limit_s"] == pytest.approx(0.02)
    assert entries[0]["limit"] == 1.0


def test_run_plot_without_a_recording(tmp_path: Path) -> None:
    """`wbc run --plot` draws from the run itself, so it works with --no-record too."""
    elbow = ROOT / "behaviors" / "paper" / "elbow_oscillation.yaml"
    plot = tmp_path / "elbow.png"
    metrics = tmp_path / "m.json"
    result = wbc(
        "run", elbow, "--duration", "0.03", "--no-record", "--plot", plot, "--metrics", metrics
    )
    assert result.exit_code == 0, result.output
    assert f"plot: {plot}" in result.stdout
    assert png_size(plot)[0] >= 1600
    import json

    assert json.loads(metrics.read_text())["joint_limits_reached"] == []


@pytest.mark.slow
def test_a_floating_run_shows_its_supports_and_the_push_outside_the_body(tmp_path: Path) -> None:
    """push.yaml just past the push's start: the soles' paths are nested, not escaped; the
    expected contact forces carry the weight; the push arrow ends on the pelvis's surface."""
    from wbcspec.recording import PUSH_FORCE_SCALE

    path = tmp_path / "push.rrd"
    push_file = ROOT / "behaviors" / "standing" / "push.yaml"
    result = wbc("run", push_file, "--duration", "1.02", "-o", path, "--quiet")
    assert result.exit_code == 0, result.output
    chunks = read_chunks(path)
    entities = {entity for entity, _ in chunks}
    assert "/behaviors/support/left_foot/error" in entities
    assert not any("\\" in entity for entity in entities)
    for entity in ("/support/capture_point", "/support/polygon", "/support/com"):
        assert (entity, False) in chunks, entity
    # The controller's contact forces, in newtons once unscaled, hold the robot up.
    wrenches = column(chunks[("/support/wrenches", False)], "Arrows3D:vectors")
    last = np.array(wrenches[-1]) / 1e-3
    robot = load_robot(str(ROOT / "robots" / "humanoid" / "scene.xml"), "floating")
    weight = float(robot.mj_model.body_subtreemass[0]) * 9.81
    assert len(last) == 2 and last[:, 2].sum() == pytest.approx(weight, rel=0.1)
    # The push (+y at the pelvis's origin) ends where its line enters the robot, before the
    # point of application and outside the pelvis.
    batches = chunks[("/pushes", False)]
    times = [t.total_seconds() for t in column(batches, TIMELINE)]
    shown = [
        (time_, origin[0], vector[0])
        for time_, origin, vector in zip(
            times,
            column(batches, "Arrows3D:origins"),
            column(batches, "Arrows3D:vectors"),
            strict=True,
        )
        if vector
    ]
    assert shown
    time_, origin, vector = shown[-1]
    np.testing.assert_allclose(vector, [0.0, 100.0 * PUSH_FORCE_SCALE, 0.0], atol=1e-9)
    pelvis = chunks[("/world/pelvis_link", False)]
    pelvis_times = np.array([t.total_seconds() for t in column(pelvis, TIMELINE)])
    centre = np.array(
        column(pelvis, "Transform3D:translation")[int(np.argmin(abs(pelvis_times - time_)))][0]
    )
    tip = np.array(origin) + np.array(vector)
    np.testing.assert_allclose(tip[[0, 2]], centre[[0, 2]], atol=1e-6)
    assert 0.03 < centre[1] - tip[1] < 0.3


def test_a_barrier_plot_says_what_its_zero_means() -> None:
    from wbcspec.recording import behavior_title

    assert behavior_title(TaskMeta("keep_away", "obstacle", "m", 3, 0)).startswith(
        "P0 keep_away [mm] (0: outside"
    )
    assert behavior_title(TaskMeta("turn", "posture", "rad", 2, 4)) == "P4 turn [rad]"


def test_wbc_plot_marks_a_sequence_s_phases(tmp_path: Path) -> None:
    """The phases a recording holds come back with the errors and are named on the figure."""
    from wbcspec.plot import plot_recording
    from wbcspec.recording.reader import read_errors

    recording = tmp_path / "sequence.rrd"
    sequence = ROOT / "behaviors" / "examples" / "reach_then_retreat.yaml"
    result = wbc("run", sequence, "--duration", "0.05", "-o", recording, "--quiet")
    assert result.exit_code == 0, result.output
    (run,) = read_errors(recording)[1]
    assert [phase["name"] for phase in run.phases] == ["reach"]
    assert run.phases[0]["end_s"] == pytest.approx(0.05, abs=2e-3)
    figure = plot_recording(recording, tmp_path / "sequence.png")
    assert "reach" in [text.get_text() for text in figure.axes[0].texts]
