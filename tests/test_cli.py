"""The `wbc` command line, driven in-process with Typer's CliRunner on short runs.

Every test runs with its own temporary folder as working directory, so the default outputs
(`runs/…`) land there and never in the repository.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import pytest
import yaml
from rerun.chunk import RrdReader
from typer.testing import CliRunner

from wbcspec import __version__, cli
from wbcspec import recording as recording_module
from wbcspec.cli import viewing
from wbcspec.controller_names import CONTROLLERS

ROOT = Path(__file__).resolve().parent.parent
ELBOW = ROOT / "behaviors" / "paper" / "elbow_oscillation.yaml"
TREE = ROOT / "tests" / "models" / "tree.xml"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
# Short runs: 50 ticks at the files' 1 kHz.
SHORT = "0.05"

METRIC_TYPES = {
    "behavior_file": str,
    "robot": str,
    "base": str,
    "controller": str,
    "duration_s": float,
    "control_dt_s": float,
    "ticks": int,
    "wall_time_s": float,
    "realtime_factor": float,
    "diverged": bool,
    "fell": bool,
    "tick_time_us": dict,
    "saturated_ticks": int,
    "behaviors": list,
}
BEHAVIOR_TYPES = {
    "name": str,
    "type": str,
    "priority": int,
    "unit": str,
    "initial_error": float,
    "final_error": float,
    "rms_error": float,
    "max_error": float,
}


@pytest.fixture(autouse=True)
def in_tmp_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.chdir(tmp_path)
    return tmp_path


def wbc(*args: str | Path):
    """Run `wbc ARGS…` in-process; the result has exit_code, stdout, stderr and output."""
    return CliRunner().invoke(cli.app, [str(arg) for arg in args])


def single_line(result) -> str:
    """The one line a failing command printed (stdout and stderr together), checked to be it."""
    assert result.exit_code != 0, result.output
    # An exception escaping the command would be caught by the runner with exit code 1.
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1, result.output
    assert "Traceback" not in result.output
    return lines[0]


def check_metrics(metrics: dict, behavior_file: Path, controller: str, duration: float) -> None:
    """Every field of the metrics JSON, with its type and a value consistent with the run."""
    for key, kind in METRIC_TYPES.items():
        assert isinstance(metrics[key], kind), (key, metrics[key])
    spec = yaml.safe_load(behavior_file.read_text())
    assert Path(metrics["behavior_file"]).resolve() == behavior_file.resolve()
    assert metrics["robot"] == spec["robot"]
    assert metrics["base"] == spec["base"]
    assert metrics["controller"] == controller
    assert metrics["control_dt_s"] == pytest.approx(1.0 / spec["rate"])
    assert metrics["ticks"] == round(duration * spec["rate"])
    assert metrics["duration_s"] == pytest.approx(metrics["ticks"] * metrics["control_dt_s"])
    assert metrics["wall_time_s"] > 0.0
    assert metrics["realtime_factor"] == pytest.approx(
        metrics["duration_s"] / metrics["wall_time_s"]
    )
    assert metrics["diverged"] is False
    assert metrics["fell"] is False
    ticks = metrics["tick_time_us"]
    assert set(ticks) == {"median", "p99"}
    assert 0.0 < ticks["median"] <= ticks["p99"]
    # A tick is microseconds of work, far below the whole run's wall time.
    assert ticks["median"] * 1e-6 < metrics["wall_time_s"]
    assert 0 <= metrics["saturated_ticks"] <= metrics["ticks"]
    expected = [(entry["name"], entry["type"], entry["priority"]) for entry in spec["behaviors"]]
    assert [(b["name"], b["type"], b["priority"]) for b in metrics["behaviors"]] == expected
    for behavior in metrics["behaviors"]:
        for key, kind in BEHAVIOR_TYPES.items():
            assert isinstance(behavior[key], kind), (behavior["name"], key, behavior[key])
        assert behavior["unit"] in ("m", "rad")
        errors = [behavior[key] for key in ("initial_error", "final_error", "rms_error")]
        assert all(math.isfinite(value) and value >= 0.0 for value in errors)
        assert behavior["max_error"] >= max(errors) - 1e-15


# --- run -----------------------------------------------------------------------------------


@pytest.mark.slow
def test_run_writes_the_recording_and_every_metric(in_tmp_dir: Path) -> None:
    result = wbc("run", ELBOW, "--duration", SHORT, "--metrics", "out/metrics.json")
    assert result.exit_code == 0, result.output
    recording = in_tmp_dir / "runs" / "elbow_oscillation.rrd"
    assert f"recording: {Path('runs') / 'elbow_oscillation.rrd'}" in result.stdout
    entities = {chunk.entity_path for chunk in RrdReader(recording).stream().to_chunks()}
    for behavior in ("left_hand", "left_elbow", "posture"):
        assert f"/behaviors/{behavior}/error" in entities
        assert behavior in result.stdout  # the summary table
    metrics = json.loads((in_tmp_dir / "out" / "metrics.json").read_text())
    check_metrics(metrics, ELBOW, "dynamically_consistent", float(SHORT))
    assert "real time" in result.stderr  # the progress line


def test_default_recording_path_never_overwrites_unless_asked(in_tmp_dir: Path) -> None:
    runs = in_tmp_dir / "runs"
    assert wbc("run", ELBOW, "--duration", "0.01", "--quiet").exit_code == 0
    first = (runs / "elbow_oscillation.rrd").read_bytes()
    second = wbc("run", ELBOW, "--duration", "0.01")
    assert second.exit_code == 0, second.output
    assert "runs/elbow_oscillation-1.rrd" in second.stdout
    assert (runs / "elbow_oscillation.rrd").read_bytes() == first
    assert (runs / "elbow_oscillation-1.rrd").stat().st_size > 0

    assert wbc("run", ELBOW, "--duration", "0.01", "--quiet", "--overwrite").exit_code == 0
    assert sorted(path.name for path in runs.iterdir()) == [
        "elbow_oscillation-1.rrd",
        "elbow_oscillation.rrd",
    ]
    # Every recording has its own random id: a rewritten file differs from the first one.
    assert (runs / "elbow_oscillation.rrd").read_bytes() != first


@pytest.mark.parametrize(
    ("command", "option", "suffix"),
    [
        (["run"], "-o", "rrd"),
        (["run"], "--metrics", "json"),
        (["compare", "controllers"], "-o", "rrd"),
        (["compare", "controllers"], "--json", "json"),
        (["compare", "controllers"], "--plot", "png"),
    ],
)
def test_an_existing_output_file_is_kept(
    in_tmp_dir: Path, command: list[str], option: str, suffix: str
) -> None:
    mine = in_tmp_dir / f"mine.{suffix}"
    mine.write_text("a user's file\n")
    line = single_line(wbc(*command, ELBOW, "--duration", "0.01", option, mine))
    assert f"{mine.name} exists" in line and "--overwrite" in line
    assert mine.read_text() == "a user's file\n"
    assert not (in_tmp_dir / "runs").exists()


def test_no_record_writes_no_recording(in_tmp_dir: Path) -> None:
    result = wbc("run", ELBOW, "--duration", "0.01", "--no-record", "--metrics", "m.json")
    assert result.exit_code == 0, result.output
    assert "recording:" not in result.stdout
    assert sorted(path.name for path in in_tmp_dir.rglob("*")) == ["m.json"]


def test_run_under_the_other_controller(in_tmp_dir: Path) -> None:
    result = wbc(
        "run",
        ELBOW,
        "--duration",
        "0.01",
        "--no-record",
        "--quiet",
        "--controller",
        "non_dynamically_consistent",
        "--metrics",
        "m.json",
    )
    assert result.exit_code == 0, result.output
    assert result.output == ""  # --quiet
    metrics = json.loads((in_tmp_dir / "m.json").read_text())
    check_metrics(metrics, ELBOW, "non_dynamically_consistent", 0.01)


# --- compare controllers -------------------------------------------------------------------


@pytest.mark.slow
def test_compare_writes_json_plot_and_one_recording(in_tmp_dir: Path) -> None:
    result = wbc(
        "compare", "controllers", ELBOW, "--duration", SHORT, "--json", "c.json", "--plot", "c.png"
    )
    assert result.exit_code == 0, result.output
    payload = json.loads((in_tmp_dir / "c.json").read_text())
    assert list(payload) == ["controllers"]
    assert list(payload["controllers"]) == list(CONTROLLERS)
    for name, metrics in payload["controllers"].items():
        check_metrics(metrics, ELBOW, name, float(SHORT))
        assert name in result.stdout
    # The two controllers act differently on the elbow from the first ticks on.
    elbow = [payload["controllers"][name]["behaviors"][1]["rms_error"] for name in CONTROLLERS]
    assert elbow[0] != elbow[1]
    assert (in_tmp_dir / "c.png").read_bytes()[:8] == PNG_MAGIC
    recording = in_tmp_dir / "runs" / "elbow_oscillation-compare.rrd"
    entities = {chunk.entity_path for chunk in RrdReader(recording).stream().to_chunks()}
    for name in CONTROLLERS:
        assert f"/{name}/behaviors/left_elbow/error" in entities


def test_compare_a_chosen_controller(in_tmp_dir: Path) -> None:
    result = wbc(
        "compare",
        "controllers",
        ELBOW,
        "--duration",
        "0.01",
        "--no-record",
        "--controllers",
        "non_dynamically_consistent, non_dynamically_consistent",
        "--json",
        "c.json",
    )
    assert result.exit_code == 0, result.output
    payload = json.loads((in_tmp_dir / "c.json").read_text())
    assert list(payload["controllers"]) == ["non_dynamically_consistent"]


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["run", ELBOW, "--duration", "-1"], ["--duration", "(0, 3600]"]),
        # The option is bounded like the file's own `duration` field.
        (["run", ELBOW, "--duration", "1e12"], ["--duration", "(0, 3600]", "1e+12"]),
        (["compare", "controllers", ELBOW, "--duration", "3601"], ["--duration", "3600"]),
        (["run", ELBOW, "--metrics", ELBOW], ["--metrics", "is the behavior file"]),
        (["run", ELBOW, "-o", ELBOW.with_suffix(".rrd"), "--metrics", ELBOW], ["--metrics"]),
        (
            ["run", ELBOW, "-o", "same.rrd", "--metrics", "same.rrd"],
            ["--metrics", "is the file of -o"],
        ),
        (["compare", "controllers", ELBOW, "--json", ELBOW], ["--json", "the behavior file"]),
        (["compare", "controllers", ELBOW, "--plot", ELBOW], ["--plot", "the behavior file"]),
        (["bench", "--ticks", "1000000000000"], ["--ticks", "1000000"]),
        (["run", ELBOW, "--duration", "nan"], ["--duration"]),
        (["run", ELBOW, "--duration", "long"], ["--duration", "wbc run --help"]),
        (["run", ELBOW, "--controller", "fast"], ["fast", *CONTROLLERS]),
        (["run", ELBOW, "--colour", "red"], ["--colour"]),
        (["run", ELBOW, "-o", "x.rrd", "--no-record"], ["-o", "--no-record"]),
        (["run", ELBOW, "-o", "recording.txt"], ["-o", "recording.txt", ".rrd"]),
        (["run"], ["file"]),
        (["compare", "controllers", ELBOW, "--controllers", "mine"], ["mine", *CONTROLLERS]),
        (["compare", "controllers", ELBOW, "--controllers", ","], ["no controller", *CONTROLLERS]),
        (["compare", "controllers", ELBOW, "--duration", "0"], ["--duration"]),
        (["inspect", "humanoid", "--base", "sideways"], ["sideways", "fixed", "floating"]),
        (["bench", "--base", "sideways"], ["sideways", "fixed", "floating"]),
        (["bench", "--ticks", "5"], ["--ticks"]),
        (["bench", "--controller", "fast"], ["fast", *CONTROLLERS]),
        (["bench", "--run", "missing.yaml"], ["--run", "missing.yaml", "not found"]),
    ],
)
def test_bad_options_fail_on_one_line(in_tmp_dir: Path, args: list, words: list[str]) -> None:
    result = wbc(*args)
    line = single_line(result)
    assert result.exit_code == 2
    for word in words:
        assert word in line
    assert not list(in_tmp_dir.iterdir())  # nothing simulated, nothing written


@pytest.mark.parametrize(
    ("args", "usage", "commands"),
    [
        ([], "Usage: wbc ", ["run", "compare", "check"]),
        (["compare"], "Usage: wbc compare ", ["controllers"]),
    ],
)
def test_a_group_alone_prints_its_help(args: list[str], usage: str, commands: list[str]) -> None:
    """`wbc` or `wbc compare` without a command: the group's help and exit code 2, no error line."""
    result = wbc(*args)
    assert result.exit_code == 2
    assert usage in result.output
    for command in commands:
        assert command in result.output
    assert ": error:" not in result.output
    assert result.exception is None or isinstance(result.exception, SystemExit)


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


BAD_FILES = {
    "missing": (None, "file not found"),
    "not_yaml": ("name: demo\nbehaviors: [unclosed\n", "YAML syntax error"),
    "schema_error": (
        "name: demo\nduration: -2\nbehaviors:\n  - {name: p, type: posture, priority: 0}\n",
        "duration",
    ),
    "unknown_frame": (
        "name: demo\nduration: 1\nbehaviors:\n"
        "  - {name: hand, type: position, frame: left_hnd, priority: 0, target: hold}\n",
        "left_hand",  # the nearest valid name is suggested
    ),
}


@pytest.mark.parametrize("command", [["run"], ["compare", "controllers"], ["check"]])
@pytest.mark.parametrize("case", list(BAD_FILES))
def test_bad_files_fail_on_one_line(in_tmp_dir: Path, command: list[str], case: str) -> None:
    text, words = BAD_FILES[case]
    path = in_tmp_dir / f"{case}.yaml"
    if text is not None:
        path.write_text(text)
    result = wbc(*command, path)
    line = single_line(result)
    assert result.exit_code == 1
    assert f"{case}.yaml" in line and words in line
    assert not (in_tmp_dir / "runs").exists()


# --- inspect, check, schema, robots ----------------------------------------------------------


@pytest.mark.parametrize("base", ["fixed", "floating"])
def test_inspect_a_robot_that_is_not_bundled(base: str) -> None:
    result = wbc("inspect", TREE, "--base", base)
    assert result.exit_code == 0, result.output
    assert f"base {base}" in result.stdout
    for name in ("arm_a", "base_site", "arm_link"):  # a joint, a site, a body of tree.xml
        assert name in result.stdout


def test_inspect_prints_the_timestep_its_rates_and_the_contact_geoms() -> None:
    result = wbc("inspect", "humanoid", "--base", "floating")
    assert result.exit_code == 0, result.output
    assert (
        "timestep 1 ms; control rates (whole steps): 1000, 500, 333.333, 250, 200, 166.667, …, "
        "50 Hz; default 1000 Hz" in result.stdout
    )
    rows = {line.split("│")[1].strip(): line for line in result.stdout.splitlines() if "│" in line}
    assert "world" in rows["floor"] and "plane" in rows["floor"]
    assert (
        "left_foot_link" in rows["left_foot_geom"] and "0.12 0.05 0.025" in rows["left_foot_geom"]
    )


UNSUPPORTED_MJCF = """<mujoco>
  <worldbody>
    <body name="link">
      <joint name="shoulder" type="ball"/>
      <geom type="sphere" size="0.1"/>
    </body>
  </worldbody>
</mujoco>
"""


@pytest.mark.parametrize(
    ("name", "text", "words"),
    [
        ("missing.xml", None, "not found"),
        ("notes.xml", "these are notes, not <xml\n", "not an XML file"),
        ("ball.xml", UNSUPPORTED_MJCF, "ball"),
    ],
)
def test_inspect_bad_robot_files(in_tmp_dir: Path, name: str, text: str | None, words: str):
    path = in_tmp_dir / name
    if text is not None:
        path.write_text(text)
    line = single_line(wbc("inspect", path))
    assert name in line and words in line


def test_check_lists_the_supports_of_a_standing_file() -> None:
    result = wbc("check", ROOT / "behaviors" / "standing" / "balance.yaml")
    assert result.exit_code == 0, result.output
    rows = [line.split("│")[1:-1] for line in result.output.splitlines() if "│" in line]
    assert [cell.strip() for cell in rows[0]] == [
        "supports",
        "left_foot, right_foot",
        "12",
        "-",
        "-",
    ]


@pytest.mark.slow
def test_check_passes_on_every_shipped_behavior() -> None:
    files = sorted((ROOT / "behaviors").glob("**/*.yaml"))
    assert len(files) >= 3
    result = wbc("check", *files)
    assert result.exit_code == 0, result.output
    for path in files:
        assert f"{path}: {yaml.safe_load(path.read_text())['name']} on " in result.stdout


def test_schema_prints_the_json_schema() -> None:
    result = wbc("schema")
    assert result.exit_code == 0
    schema = json.loads(result.stdout)
    assert "behaviors" in schema["properties"]
    assert schema == json.loads((ROOT / "schema" / "behavior.schema.json").read_text())


def test_version_and_robots() -> None:
    version = wbc("--version")
    assert version.exit_code == 0 and version.stdout.startswith("wbcspec ")
    robots = wbc("robots")
    assert robots.exit_code == 0
    humanoid = next(line for line in robots.stdout.splitlines() if "humanoid" in line)
    assert "29" in humanoid and "35" in humanoid  # nv fixed and floating


# --- view and bench ----------------------------------------------------------------------------


@pytest.fixture
def recording_file(in_tmp_dir: Path) -> Path:
    path = in_tmp_dir / "x.rrd"
    path.write_bytes(b"RRF2")
    return path


@pytest.fixture
def no_viewer_spawned(monkeypatch: pytest.MonkeyPatch) -> list:
    """Replaces the viewer process: the calls it would have made are collected."""
    calls: list = []
    monkeypatch.setattr(viewing.subprocess, "call", lambda command: calls.append(command) or 0)
    return calls


def test_view_without_a_display_says_what_to_run(
    recording_file: Path, monkeypatch: pytest.MonkeyPatch, no_viewer_spawned: list
) -> None:
    monkeypatch.setattr(viewing.sys, "platform", "linux")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    line = single_line(wbc("view", recording_file))
    assert "no display" in line and "rerun x.rrd" in line and "--web-viewer" in line
    assert no_viewer_spawned == []


def test_view_without_the_viewer_says_what_to_install(
    recording_file: Path, monkeypatch: pytest.MonkeyPatch, no_viewer_spawned: list
) -> None:
    monkeypatch.setattr(viewing, "_viewer", lambda: None)
    line = single_line(wbc("view", recording_file))
    assert "pip install rerun-sdk" in line
    assert no_viewer_spawned == []


def test_view_opens_the_viewer_on_the_file(
    recording_file: Path, monkeypatch: pytest.MonkeyPatch, no_viewer_spawned: list
) -> None:
    monkeypatch.setattr(viewing.sys, "platform", "linux")
    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.setattr(viewing, "_viewer", lambda: "/opt/rerun")
    result = wbc("view", recording_file)
    assert result.exit_code == 0, result.output
    assert no_viewer_spawned == [["/opt/rerun", str(recording_file)]]


def test_view_of_a_missing_file(no_viewer_spawned: list) -> None:
    assert "not found" in single_line(wbc("view", "missing.rrd"))
    assert no_viewer_spawned == []


def test_bench_refuses_a_bad_file_before_timing(tmp_path) -> None:
    """A behavior file given to `--run` that does not compile: its errors at their lines, exit
    code 1, before any timing (no traceback)."""
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nrobot: humanoid\nbehaviors:\n  - {name: a, type: positon}\n")
    result = wbc("bench", "--run", str(bad))
    assert result.exit_code == 1
    assert f"{bad}:4:" in result.stderr and "did you mean 'position'" in result.stderr
    assert "Traceback" not in result.output and "controller tick" not in result.stdout


@pytest.mark.slow
def test_bench_json(tmp_path) -> None:
    # A short run with a behavior blending in: its ticks are timed, by the stacks they solved.
    source = (ROOT / "behaviors/examples/hand_enters_mid_run.yaml").read_text()
    blending = tmp_path / "blending.yaml"
    blending.write_text(source.replace("duration: 6.0", "duration: 1.3"))
    result = wbc("bench", "--json", "--ticks", "2000", "--run", str(blending))
    assert result.exit_code == 0, result.output
    figures = json.loads(result.stdout)
    (timed,) = figures["runs"].values()
    assert timed["ticks"] == 1300 and timed["real_time_factor"] > 0.0
    by_stacks = timed["by_stacks"]
    # 1 s with the hand absent, then 0.3 s of its blend: two stacks a tick (the blend's first
    # tick, at activation 0, has one).
    assert set(by_stacks) == {"1", "2"}, by_stacks
    assert by_stacks["1"]["ticks"] in (1000, 1001) and by_stacks["2"]["ticks"] >= 299, by_stacks
    assert by_stacks["1"]["ticks"] + by_stacks["2"]["ticks"] == 1300
    assert by_stacks["1"]["cost"] == 1.0
    assert by_stacks["2"]["cost"] == pytest.approx(
        by_stacks["2"]["median_us"] / by_stacks["1"]["median_us"]
    )
    assert set(figures["tick_us"]) == {"median", "p99"}
    assert 0.0 < figures["tick_us"]["median"] <= figures["tick_us"]["p99"]
    assert figures["dynamics_floor_us"] > 0.0
    assert figures["ratio"] == pytest.approx(
        figures["tick_us"]["median"] / figures["dynamics_floor_us"]
    )
    assert figures["ratio_isolated"] == pytest.approx(
        figures["tick_us"]["median"] / figures["dynamics_floor_isolated_us"]
    )
    # The floor's calls are a part of the tick's.
    assert figures["dynamics_floor_us"] < figures["tick_us"]["median"]
    assert figures["dynamics_floor_isolated_us"] < figures["tick_us"]["median"]
    assert figures["nv"] == 29
    assert figures["levels"] == 4
    # Both numeric cores are timed, the default one first.
    assert figures["core"] == "compiled"
    other = figures["other_core"]
    assert other["core"] == "numpy"
    assert other["ratio"] == pytest.approx(other["tick_us"]["median"] / other["dynamics_floor_us"])


# --- live viewer ---------------------------------------------------------------------------


def no_live_viewer(**kwargs):
    raise RuntimeError("no display to open a viewer on")


def test_live_without_a_viewer_records_to_the_file(
    in_tmp_dir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(recording_module.rr, "spawn", no_live_viewer)
    result = wbc("run", ELBOW, "--duration", "0.01", "--live", "-o", "live.rrd")
    assert result.exit_code == 0, result.output
    warnings = [line for line in result.stderr.splitlines() if "warning" in line]
    assert warnings == [
        "warning: no live Rerun viewer (no display to open a viewer on); recording to the file only"
    ]
    assert (in_tmp_dir / "live.rrd").stat().st_size > 0


def test_live_only_without_a_viewer_fails_on_one_line(
    in_tmp_dir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(recording_module.rr, "spawn", no_live_viewer)
    line = single_line(wbc("run", ELBOW, "--duration", "0.01", "--live", "--no-record"))
    assert line == "error: cannot open the recording (live viewer): no display to open a viewer on"


def test_ctrl_c_keeps_what_was_simulated(in_tmp_dir: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from wbcspec.simulator import Simulator

    step = Simulator.step
    steps = []

    def interrupted_step(self, torque):
        if len(steps) == 20:
            raise KeyboardInterrupt
        steps.append(1)
        step(self, torque)

    monkeypatch.setattr(Simulator, "step", interrupted_step)
    result = wbc("run", ELBOW, "--duration", "1", "-o", "cut.rrd", "--metrics", "m.json")
    assert result.exit_code == 130
    assert "interrupted: the recording holds what was simulated" in result.stderr
    metrics = json.loads((in_tmp_dir / "m.json").read_text())
    assert metrics["interrupted"] is True
    assert metrics["ticks"] == 20
    chunks = list(RrdReader(in_tmp_dir / "cut.rrd").stream().to_chunks())
    assert any(chunk.entity_path == "/behaviors/left_elbow/error" for chunk in chunks)


def test_a_diverged_run_exits_non_zero(in_tmp_dir: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from wbcspec.simulator import Simulator

    state = Simulator.state
    calls = []

    def blowing_up(self):
        q, v = state(self)
        calls.append(1)
        return q, (v * math.nan if len(calls) > 10 else v)

    monkeypatch.setattr(Simulator, "state", blowing_up)
    result = wbc("run", ELBOW, "--duration", "1", "-o", "nan.rrd", "--metrics", "m.json")
    assert result.exit_code == 1
    assert "error: dynamically_consistent: the simulation diverged" in result.stderr
    metrics = json.loads((in_tmp_dir / "m.json").read_text())
    assert metrics["diverged"] is True and metrics["ticks"] == 10
    assert (in_tmp_dir / "nan.rrd").stat().st_size > 0


def test_a_standing_run_reports_its_support_wrenches(in_tmp_dir: Path) -> None:
    balance = str(Path(ELBOW).parent.parent / "standing" / "balance.yaml")
    result = wbc("run", balance, "--duration", "0.05", "--no-record", "--metrics", "m.json")
    assert result.exit_code == 0, result.output
    supports = json.loads((in_tmp_dir / "m.json").read_text())["supports"]
    line = next(line for line in result.stdout.splitlines() if "friction-cone ratio" in line)
    assert f"{supports['max_friction_ratio']:.3g}" in line
    assert f"ticks pulling on the floor {supports['unilateral_violation_ticks']}" in line


def test_a_recording_carries_the_file_and_the_versions(in_tmp_dir: Path) -> None:
    result = wbc("run", ELBOW, "--duration", "0.01", "-o", "p.rrd", "--quiet")
    assert result.exit_code == 0, result.output
    (batch,) = [
        chunk.to_record_batch()
        for chunk in RrdReader(in_tmp_dir / "p.rrd").stream().to_chunks()
        if chunk.entity_path == "/__properties/wbcspec"
    ]
    properties = {name: batch.column(name).to_pylist()[0][0] for name in batch.schema.names[1:]}
    text = ELBOW.read_text(encoding="utf-8")
    assert properties["behavior_text"] == text
    assert properties["behavior_sha256"] == hashlib.sha256(text.encode("utf-8")).hexdigest()
    assert properties["controllers"] == "dynamically_consistent"
    assert properties["version.wbcspec"] == __version__
    assert {"version.pin", "version.mujoco", "version.rerun-sdk"} <= set(properties)


def test_compare_controllers_on_a_standing_robot(in_tmp_dir: Path) -> None:
    balance = str(ROOT / "behaviors" / "standing" / "balance.yaml")
    result = wbc(
        "compare", "controllers", balance, "--duration", "0.05", "--no-record", "--json", "c.json"
    )
    assert result.exit_code == 0, result.output
    runs = json.loads((in_tmp_dir / "c.json").read_text())["controllers"]
    assert list(runs) == list(CONTROLLERS)
    for metrics in runs.values():
        assert metrics["base"] == "floating" and not metrics["fell"]
        assert metrics["supports"]["unilateral_violation_ticks"] == 0


@pytest.mark.parametrize("command", [["run"], ["compare", "controllers"]])
def test_help_shows_the_units_of_options(command: list[str]) -> None:
    """Bracketed units survive the help's markup: `--duration` is in seconds."""
    result = wbc(*command, "--help")
    assert result.exit_code == 0, result.output
    assert "Simulated time [s]" in " ".join(result.output.split())


# --- outputs, signals and concurrent runs ---------------------------------------------------


def test_view_of_a_behavior_file_says_how_to_run_it(no_viewer_spawned: list) -> None:
    line = single_line(wbc("view", ELBOW))
    assert "is not a Rerun recording (.rrd)" in line and f"wbc run {ELBOW}" in line
    assert "rerun " not in line
    assert no_viewer_spawned == []


def test_sigterm_stops_a_run_like_ctrl_c(in_tmp_dir: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import os
    import signal

    from wbcspec.simulator import Simulator

    step = Simulator.step
    steps = []

    def terminated_step(self, torque):
        steps.append(1)
        if len(steps) == 20:
            os.kill(os.getpid(), signal.SIGTERM)  # what `timeout` or a job scheduler sends
        step(self, torque)

    monkeypatch.setattr(Simulator, "step", terminated_step)
    previous = signal.getsignal(signal.SIGTERM)
    result = wbc("run", ELBOW, "--duration", "1", "-o", "cut.rrd", "--metrics", "m.json")
    assert result.exit_code == 143, result.output
    assert "terminated (SIGTERM): the recording holds what was simulated" in result.stderr
    metrics = json.loads((in_tmp_dir / "m.json").read_text())
    assert metrics["interrupted"] is True
    # The tick that received the signal is the last one.
    assert metrics["ticks"] == 20
    chunks = list(RrdReader(in_tmp_dir / "cut.rrd").stream().to_chunks())
    assert any(chunk.entity_path == "/behaviors/left_elbow/error" for chunk in chunks)
    # The command gives SIGTERM back as it found it.
    assert signal.getsignal(signal.SIGTERM) == previous
    assert sorted(path.name for path in in_tmp_dir.iterdir()) == ["cut.rrd", "m.json"]


def test_outputs_appear_only_when_complete(in_tmp_dir: Path, monkeypatch: pytest.MonkeyPatch):
    """While a run simulates, neither its recording nor its metrics exist under their names."""
    from wbcspec.simulator import Simulator

    step = Simulator.step
    seen = []

    def watching_step(self, torque):
        seen.append(sorted(path.name for path in in_tmp_dir.iterdir()))
        step(self, torque)

    monkeypatch.setattr(Simulator, "step", watching_step)
    result = wbc("run", ELBOW, "--duration", SHORT, "-o", "r.rrd", "--metrics", "m.json")
    assert result.exit_code == 0, result.output
    assert all("r.rrd" not in names and "m.json" not in names for names in seen)
    # The recording goes to a temporary file beside its final name.
    assert any(name.startswith(".r.") and name.endswith(".partial.rrd") for name in seen[-1])
    assert sorted(path.name for path in in_tmp_dir.iterdir()) == ["m.json", "r.rrd"]


def test_a_name_taken_during_the_run_is_not_replaced(
    in_tmp_dir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Another run finishing first under the same names: neither output of it is replaced."""
    from wbcspec.simulator import Simulator

    step = Simulator.step

    def racing_step(self, torque):
        for name in ("runs/elbow_oscillation.rrd", "m.json"):
            if not Path(name).exists():
                Path(name).parent.mkdir(exist_ok=True)
                Path(name).write_text("the other run's")
        step(self, torque)

    monkeypatch.setattr(Simulator, "step", racing_step)
    result = wbc("run", ELBOW, "--duration", SHORT, "--metrics", "m.json")
    # The default recording takes the next free name; an explicit output refuses.
    assert (in_tmp_dir / "runs" / "elbow_oscillation.rrd").read_text() == "the other run's"
    assert (in_tmp_dir / "runs" / "elbow_oscillation-1.rrd").stat().st_size > 0
    assert result.exit_code == 1
    assert "m.json was created by another process during the run" in result.stderr
    assert (in_tmp_dir / "m.json").read_text() == "the other run's"


@pytest.mark.slow
def test_two_runs_at_once_write_two_valid_recordings(in_tmp_dir: Path) -> None:
    import os
    import subprocess
    import sys

    command = [
        sys.executable,
        "-m",
        "wbcspec.cli",
        "run",
        str(ELBOW),
        "--duration",
        "0.3",
        "--quiet",
    ]
    environment = {**os.environ, "PYTHONPATH": str(ROOT)}
    runs = [subprocess.Popen(command, env=environment, stderr=subprocess.PIPE) for _ in range(2)]
    for process in runs:
        assert process.wait(timeout=300) == 0, process.stderr.read()
    names = sorted(path.name for path in (in_tmp_dir / "runs").iterdir())
    assert names == ["elbow_oscillation-1.rrd", "elbow_oscillation.rrd"]
    for name in names:
        chunks = list(RrdReader(in_tmp_dir / "runs" / name).stream().to_chunks())
        assert any(chunk.entity_path == "/behaviors/left_elbow/error" for chunk in chunks)


def test_ctrl_c_as_a_signal_stops_at_the_next_tick(
    in_tmp_dir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """SIGINT during a run (Ctrl-C in a terminal) ends it at the next tick, outputs whole."""
    import os
    import signal

    from wbcspec.simulator import Simulator

    step = Simulator.step
    steps = []

    def interrupted_step(self, torque):
        steps.append(1)
        if len(steps) == 30:
            os.kill(os.getpid(), signal.SIGINT)
        step(self, torque)

    monkeypatch.setattr(Simulator, "step", interrupted_step)
    result = wbc("run", ELBOW, "--duration", "1", "-o", "cut.rrd", "--metrics", "m.json")
    assert result.exit_code == 130, result.output
    metrics = json.loads((in_tmp_dir / "m.json").read_text())
    assert metrics["interrupted"] is True and metrics["ticks"] == 30
    chunks = list(RrdReader(in_tmp_dir / "cut.rrd").stream().to_chunks())
    assert any(chunk.entity_path == "/behaviors/left_elbow/error" for chunk in chunks)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
