"""Sweeps on local workers: points from a sweep file, refusals before any run, failed and lost
points as rows, Ctrl-C and --resume, recordings of selected points, the table and its picture.

The runs are 0.1 s of the elbow file (a few hundredths of a second each): the machine is shared.
"""

from __future__ import annotations

import math
import os
import re
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from wbcspec.behavior_file.compiler import compile_behavior
from wbcspec.behavior_file.yaml_source import YamlDocument
from wbcspec.errors import SpecError, WbcError
from wbcspec.runner import run_behavior
from wbcspec.sweep.design import MAX_POINTS_WITHOUT_YES, load_sweep, metric_value
from wbcspec.sweep.engines import LocalEngine, PointTask, run_point
from wbcspec.sweep.fields import known_metrics
from wbcspec.sweep.plot import plot_table
from wbcspec.sweep.run import parse_selection, run_sweep

ROOT = Path(__file__).resolve().parent.parent
ELBOW = ROOT / "behaviors" / "paper" / "elbow_oscillation.yaml"
PUSH = ROOT / "behaviors" / "standing" / "push.yaml"
TIMING = {"wall_time_s"}

SMALL = f"""\
sweep: {ELBOW}
parameters:
  - path: controller
    values: [dynamically_consistent, non_dynamically_consistent]
  - path: behaviors.left_elbow.gains.frequency
    values: [2.0, 4.0]
  - path: duration
    values: [0.1]
metrics: [behaviors.left_elbow.rms_error, behaviors.left_hand.max_error, diverged]
"""


def write(tmp_path: Path, text: str, name: str = "sweep.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def without_timing(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in row.items() if k not in TIMING} for row in rows]


def wbc(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    environment = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run(
        [sys.executable, "-m", "wbcspec.cli", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        env=environment,
        timeout=300,
    )


# --- points ---------------------------------------------------------------------------------


def test_a_grid_is_every_combination_the_last_parameter_fastest(tmp_path):
    sweep = load_sweep(write(tmp_path, SMALL))
    combinations = [
        (p.values["controller"], p.values["behaviors.left_elbow.gains.frequency"])
        for p in sweep.points
    ]
    assert combinations == [
        ("dynamically_consistent", 2.0),
        ("dynamically_consistent", 4.0),
        ("non_dynamically_consistent", 2.0),
        ("non_dynamically_consistent", 4.0),
    ]
    data = sweep.point_data(sweep.points[3])
    # The behavior named in the path is the file's second entry; the file itself is untouched.
    assert data["behaviors"][1]["gains"]["frequency"] == 4.0
    assert data["controller"] == "non_dynamically_consistent"
    assert sweep.behavior.data["behaviors"][1]["gains"]["frequency"] == 3.0


def test_zip_log_range_derived_polar_and_seeded_repeats(tmp_path):
    text = f"""\
sweep: {PUSH}
design: zip
repeats: 3
seed: 7
parameters:
  - name: direction
    range: {{start: 0, stop: 90, count: 3}}
  - name: magnitude
    range: {{start: 10, stop: 1000, count: 3, scale: log}}
  - path: initial.joints.left_elbow
    random: {{distribution: normal, mean: -0.3, std: 0.01}}
derived:
  - path: pushes.0.force
    polar: {{angle_deg: direction, magnitude: magnitude}}
"""
    sweep = load_sweep(write(tmp_path, text))
    assert len(sweep.points) == 9
    forces = [sweep.point_data(p)["pushes"][0]["force"] for p in sweep.points if p.repeat == 0]
    assert forces[0] == pytest.approx([10.0, 0.0, 0.0])
    assert forces[1] == pytest.approx([100 * math.cos(math.pi / 4)] * 2 + [0.0])
    assert forces[2] == [0.0, 1000.0, 0.0]  # no 6e-14 N left along x at 90°
    elbows = [p.values["initial.joints.left_elbow"] for p in sweep.points]
    assert len(set(elbows)) == 9  # redrawn for every point and repeat
    again = load_sweep(write(tmp_path, text, "again.yaml"))
    assert [p.values for p in again.points] == [p.values for p in sweep.points]
    reseeded = load_sweep(write(tmp_path, text.replace("seed: 7", "seed: 8"), "other.yaml"))
    assert [p.values for p in reseeded.points] != [p.values for p in sweep.points]


def test_a_sweep_adds_a_list_entry_the_behavior_file_does_not_have(tmp_path):
    balance = ROOT / "behaviors" / "standing" / "balance.yaml"
    text = f"""\
sweep: {balance}
parameters:
  - path: pushes.0.body
    values: [pelvis_link]
  - path: pushes.0.start
    values: [0.5]
  - path: pushes.0.duration
    values: [0.1]
  - name: force
    values: [80.0]
derived:
  - path: pushes.0.force
    polar: {{angle_deg: force, magnitude: force}}
metrics: [pushes.0.max_body_displacement_m]
"""
    sweep = load_sweep(write(tmp_path, text))
    [push] = sweep.point_data(sweep.points[0])["pushes"]
    assert push["body"] == "pelvis_link" and push["duration"] == 0.1
    assert push["force"] == pytest.approx(
        [80 * math.cos(math.radians(80)), 80 * math.sin(math.radians(80)), 0]
    )
    incomplete = text.replace("  - path: pushes.0.duration\n    values: [0.1]\n", "")
    with pytest.raises(SpecError) as caught:
        load_sweep(write(tmp_path, incomplete, "incomplete.yaml"))
    # The push the sweep adds lacks its duration: reported where the sweep starts the entry.
    assert str(caught.value).endswith("pushes.0.duration: required field is missing")
    assert str(caught.value).startswith(f"{tmp_path / 'incomplete.yaml'}:3:11:")


def test_a_random_design_draws_its_samples_within_the_options(tmp_path):
    text = f"""\
sweep: {ELBOW}
design: random
samples: 20
parameters:
  - path: behaviors.left_hand.gains.frequency
    range: {{start: 1, stop: 10, count: 2, scale: log}}
  - path: controller
    values: [dynamically_consistent, non_dynamically_consistent]
"""
    sweep = load_sweep(write(tmp_path, text))
    frequencies = [p.values["behaviors.left_hand.gains.frequency"] for p in sweep.points]
    assert len(sweep.points) == 20
    assert all(1 <= f <= 10 for f in frequencies)
    assert len(set(frequencies)) == 20
    assert {p.values["controller"] for p in sweep.points} == {
        "dynamically_consistent",
        "non_dynamically_consistent",
    }


def test_every_known_metric_is_in_a_runs_metrics():
    data = compile_behavior(PUSH).document.data
    data["duration"] = 0.03
    data["pushes"][0].update(start=0.0, duration=0.01)
    compiled = compile_behavior(PUSH, YamlDocument(path=PUSH, data=data))
    metrics = run_behavior(compiled).metrics
    missing = [name for name in known_metrics(data) if metric_value(metrics, name) is None]
    # fell_at_s is null while the robot stands.
    assert missing == ["fell_at_s"]


# --- refusals before any run -----------------------------------------------------------------


BAD_FILES = {
    "unknown behavior": (
        "  - path: behaviors.left_elbw.gains.frequency\n    values: [1.0]\n",
        (3, 11),
        "parameters.0.path: unknown path: unknown entry of behaviors 'left_elbw' "
        "(did you mean 'left_elbow'?)",
    ),
    "unknown field": (
        "  - path: behaviors.left_elbow.gains.frequncy\n    values: [1.0]\n",
        (3, 11),
        "behaviors.left_elbow.gains.frequncy: unknown field 'frequncy' (did you mean 'frequency'?)",
    ),
    "wrong type": (
        "  - path: behaviors.left_elbow.gains.frequency\n    values: [1.0, fast]\n",
        (4, 19),
        "behaviors.left_elbow.gains.frequency: expected a number, got the string 'fast'",
    ),
    "out of bounds": (
        "  - path: duration\n    values: [0.1, -1]\n",
        (4, 19),
        "duration: must be > 0, got -1",
    ),
    "unknown keyframe": (
        "  - path: initial.keyframe\n    values: [stand, sit]\n",
        (4, 21),
        "initial.keyframe: unknown keyframe 'sit' (valid: stand)",
    ),
    "empty range": (
        "  - path: duration\n    range: {start: 0.1, stop: 0.2, count: 0}\n",
        (4, 43),
        "parameters.0.range.count: the range is empty (count 0); give a count of at least 1",
    ),
    "empty values": (
        "  - path: duration\n    values: []\n",
        (4, 13),
        "parameters.0.values: the list of values is empty; give at least one value",
    ),
    "index out of range": (
        "  - path: behaviors.7.priority\n    values: [1]\n",
        (3, 11),
        "parameters.0.path: unknown path: behaviors has 3 entries, so no index 7 (index 3 adds an entry)",
    ),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_a_bad_sweep_file_is_refused_with_its_line_and_column_before_any_run(tmp_path, case):
    parameters, (line, column), message = BAD_FILES[case]
    path = write(tmp_path, f"sweep: {ELBOW}\nparameters:\n{parameters}")
    result = wbc("sweep", str(path), "-o", "out", cwd=tmp_path)
    assert result.returncode == 1, result.stderr
    assert result.stderr.strip().splitlines() == [f"{path}:{line}:{column}: {message}"]
    assert not (tmp_path / "out").exists()  # nothing ran
    check = wbc("check", str(path), cwd=tmp_path)
    assert check.returncode == 1
    assert check.stderr.strip().splitlines() == [f"{path}:{line}:{column}: {message}"]


def test_a_grid_above_the_bound_needs_yes(tmp_path):
    count = MAX_POINTS_WITHOUT_YES // 10 + 1
    text = (
        f"sweep: {ELBOW}\ndesign: grid\nparameters:\n"
        f"  - path: duration\n    range: {{start: 0.1, stop: 0.2, count: {count}}}\n"
        "  - path: behaviors.left_hand.gains.frequency\n"
        "    range: {start: 1, stop: 2, count: 10}\n"
    )
    path = write(tmp_path, text)
    result = wbc("sweep", str(path), "-o", "out", cwd=tmp_path)
    assert result.returncode == 1
    assert result.stderr.strip() == (
        f"{path}:2:1: design: the sweep has {count * 10} points, more than "
        f"{MAX_POINTS_WITHOUT_YES}: `wbc sweep` runs it only with --yes"
    )
    assert not (tmp_path / "out").exists()
    sweep = load_sweep(path, allow_large=True, check_values=False)
    assert len(sweep.points) == count * 10
    assert [w.severity for w in sweep.warnings if "--yes" in w.message] == ["warning"]


def test_wbc_check_describes_a_good_sweep_file(tmp_path):
    path = write(tmp_path, SMALL)
    result = wbc("check", str(path), cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith(f"{path}: sweep of {ELBOW}, 4 points (grid design, 1 repeat)")


def test_the_shipped_sweep_files_check():
    for path in sorted((ROOT / "sweeps").glob("*.yaml")):
        assert load_sweep(path, allow_large=True).points, path


# --- running ----------------------------------------------------------------------------------


@pytest.mark.slow
def test_a_sweep_gives_one_row_per_point_with_the_runs_metrics(tmp_path):
    sweep = load_sweep(write(tmp_path, SMALL))
    outcome = run_sweep(sweep, tmp_path / "out", LocalEngine(2))
    table = pq.read_table(outcome.files["parquet"]).to_pylist()
    assert [row["point"] for row in table] == [0, 1, 2, 3]
    assert {row["status"] for row in table} == {"ok"}
    # The row's metric is the one a run of the same point gives by itself.
    point = sweep.points[2]
    alone = run_behavior(
        compile_behavior(ELBOW, YamlDocument(path=ELBOW, data=sweep.point_data(point)))
    )
    assert table[2]["behaviors.left_elbow.rms_error"] == metric_value(
        alone.metrics, "behaviors.left_elbow.rms_error"
    )
    csv_lines = outcome.files["csv"].read_text().splitlines()
    assert csv_lines[0].split(",")[:3] == ["point", "repeat", "controller"]
    assert len(csv_lines) == 5


@pytest.mark.slow
def test_a_failing_point_is_a_row_with_its_reason(tmp_path):
    text = SMALL.replace("values: [2.0, 4.0]", "values: [2.0, 500.0]")
    # Unchecked, the bad value reaches a worker: the point fails there, the others run.
    sweep = load_sweep(write(tmp_path, text), check_values=False)
    outcome = run_sweep(sweep, tmp_path / "out", LocalEngine(2))
    statuses = {row["point"]: (row["status"], row["reason"]) for row in outcome.rows}
    assert statuses[0] == statuses[2] == ("ok", "")
    for index in (1, 3):
        assert statuses[index] == (
            "failed",
            "behaviors.1.gains.frequency: must be <= 200, got 500",
        )
    assert outcome.rows[1]["behaviors.left_elbow.rms_error"] is None


def test_run_point_reports_an_exception_of_the_run_as_its_reason(monkeypatch):
    data = compile_behavior(ELBOW).document.data

    def broken(*args, **kwargs):
        raise FloatingPointError("singular mass matrix")

    monkeypatch.setattr("wbcspec.runner.run_behavior", broken)
    row = run_point(PointTask(0, 0, {}, str(ELBOW), data, ("diverged",)))
    assert (row["status"], row["reason"]) == ("failed", "FloatingPointError: singular mass matrix")


@pytest.mark.slow
def test_ctrl_c_keeps_the_finished_points_and_resume_runs_the_rest(tmp_path):
    sweep = load_sweep(write(tmp_path, SMALL))
    folder = tmp_path / "out"
    seen = []

    def interrupt_after_two(row):
        seen.append(row["point"])
        if len(seen) == 2:
            raise KeyboardInterrupt

    first = run_sweep(sweep, folder, LocalEngine(1), on_result=interrupt_after_two)
    assert first.interrupted
    assert [row["point"] for row in first.rows] == seen == [0, 1]
    assert len(pq.read_table(first.files["parquet"])) == 2
    resumed = run_sweep(sweep, folder, LocalEngine(2), resume=True)
    assert (resumed.ran, resumed.skipped) == (2, 2)
    whole = run_sweep(sweep, tmp_path / "whole", LocalEngine(2))
    assert without_timing(resumed.rows) == without_timing(whole.rows)


@pytest.mark.slow
def test_a_killed_worker_loses_only_its_point_which_resume_reruns(tmp_path):
    sweep = load_sweep(write(tmp_path, SMALL))
    folder = tmp_path / "out"
    killed = []

    def kill_the_second(task, pid):
        if task.index == 1:
            killed.append(pid)
            threading.Timer(0.02, os.kill, (pid, signal.SIGKILL)).start()

    outcome = run_sweep(sweep, folder, LocalEngine(2), on_start=kill_the_second)
    statuses = {row["point"]: row["status"] for row in outcome.rows}
    assert killed and statuses == {0: "ok", 1: "lost", 2: "ok", 3: "ok"}
    assert "SIGKILL" in outcome.rows[1]["reason"]
    resumed = run_sweep(sweep, folder, LocalEngine(2), resume=True)
    assert (resumed.ran, resumed.skipped) == (1, 3)
    assert {row["status"] for row in resumed.rows} == {"ok"}


@pytest.mark.slow
def test_a_folder_holding_a_sweep_is_not_overwritten(tmp_path):
    sweep = load_sweep(write(tmp_path, SMALL))
    folder = tmp_path / "out"
    run_sweep(sweep, folder, LocalEngine(2))
    before = (folder / "points.jsonl").read_text()
    with pytest.raises(WbcError, match="already holds a sweep; pass --resume"):
        run_sweep(sweep, folder, LocalEngine(2))
    other = load_sweep(write(tmp_path, SMALL.replace("4.0]", "5.0]"), "other.yaml"))
    with pytest.raises(WbcError, match="holds a different sweep"):
        run_sweep(other, folder, LocalEngine(2), resume=True)
    assert (folder / "points.jsonl").read_text() == before


@pytest.mark.slow
def test_record_records_only_the_selected_points(tmp_path):
    sweep = load_sweep(write(tmp_path, SMALL))
    assert parse_selection("controller=non_dynamically_consistent", sweep) == {2, 3}
    assert parse_selection("0,2-3", sweep) == {0, 2, 3}
    with pytest.raises(WbcError, match="outside the points 0-3"):
        parse_selection("4", sweep)
    with pytest.raises(WbcError, match="no column 'gains'"):
        parse_selection("gains=2", sweep)
    run_sweep(sweep, tmp_path / "out", LocalEngine(2), record={2})
    recordings = sorted(p.name for p in (tmp_path / "out" / "recordings").iterdir())
    assert recordings == ["point-2.rrd"]
    assert (tmp_path / "out" / "recordings" / "point-2.rrd").stat().st_size > 1000


@pytest.mark.slow
def test_wbc_sweep_end_to_end_with_the_plot(tmp_path):
    path = write(tmp_path, SMALL)
    result = wbc("sweep", str(path), "-o", "out", "--workers", "2", "--plot", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "4 ok, 0 failed, 0 lost, 0 not run of 4 points" in result.stdout
    assert re.search(r"sweep: 4/4 points done, 0 failed, 0 lost, 0:00 left", result.stderr)
    assert (tmp_path / "out" / "plot.png").stat().st_size > 10_000
    again = wbc("sweep", str(path), "-o", "out", cwd=tmp_path)
    assert again.returncode == 1 and "--resume" in again.stderr
    resumed = wbc("sweep", str(path), "-o", "out", "--resume", cwd=tmp_path)
    assert resumed.returncode == 0 and "0 run in" in resumed.stdout
    drawn = wbc("plot", "out/results.parquet", "--x", "controller", cwd=tmp_path)
    assert drawn.returncode == 1
    assert "cannot put 'controller' on an axis" in drawn.stderr
    assert not (tmp_path / "out" / "results.png").exists()
    drawn = wbc("plot", "out/results.parquet", cwd=tmp_path)
    assert drawn.returncode == 0, drawn.stderr
    assert drawn.stdout.startswith("plot: out/results.png (behaviors.left_elbow.rms_error against")
    assert (tmp_path / "out" / "results.png").stat().st_size > 10_000


def test_a_heat_map_for_two_varied_numbers(tmp_path):
    rows = [
        {
            "point": index,
            "repeat": 0,
            "direction": direction,
            "magnitude": magnitude,
            "status": "ok",
            "reason": "",
            "fell": magnitude > 100 + direction,
            "wall_time_s": 1.0,
        }
        for index, (direction, magnitude) in enumerate(
            (d, m) for d in (0.0, 45.0, 90.0) for m in (50.0, 100.0, 150.0, 200.0)
        )
    ]
    described = plot_table(rows, tmp_path / "map.png")
    assert described.startswith("fell over direction x magnitude")
    assert (tmp_path / "map.png").stat().st_size > 10_000


def test_the_sweep_files_structure_is_checked_first_then_its_values(tmp_path):
    path = write(tmp_path, f"sweep: {ELBOW}\ndesign: diagonal\nparameters:\n  - path: duration\n")
    with pytest.raises(SpecError) as caught:
        load_sweep(path)
    assert str(caught.value).splitlines() == [
        f"{path}:2:9: design: must be one of 'grid', 'zip', 'random'; got the string 'diagonal'"
    ]
    path.write_text(f"sweep: {ELBOW}\nparameters:\n  - path: duration\n")
    with pytest.raises(SpecError) as caught:
        load_sweep(path)
    assert str(caught.value).splitlines() == [
        f"{path}:3:5: parameters.0: give exactly one of 'values', 'range' or 'random'"
    ]
