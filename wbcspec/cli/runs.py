"""`wbc run`, `wbc compare controllers` and `wbc plot`: simulations, their reports, figures."""

from __future__ import annotations

import hashlib
import json
import signal
import warnings
from pathlib import Path
from typing import Annotated

import typer
from rich import box
from rich.table import Table

from wbcspec.cli.app import app, compare_app, err, fail, out, say, say_error, termination
from wbcspec.cli.checks import compile_or_exit
from wbcspec.cli.outputs import (
    check_outputs,
    commit_output,
    fresh_path,
    pending_output,
    recorded_into,
)
from wbcspec.cli.sweeps import plot_results_table
from wbcspec.controller_names import CONTROLLERS
from wbcspec.errors import WbcError
from wbcspec.units import display_scale, display_unit


def _recording_path(behavior: Path, output: Path | None, overwrite: bool, suffix: str = "") -> Path:
    """-o as given, or runs/<file stem><suffix>.rrd, made unique unless --overwrite."""
    if output is not None:
        if output.suffix != ".rrd":
            raise fail(f"error: -o {output}: a recording's file name ends in .rrd", 2)
        return output
    default = Path("runs") / f"{behavior.stem}{suffix}.rrd"
    return default if overwrite else fresh_path(default)


def _properties(compiled, controllers: list[str]) -> dict[str, str]:
    """The behavior file and the controllers; the `Recording` adds the package versions."""
    return {
        "behavior_file": str(compiled.path),
        "behavior_text": compiled.text,
        "behavior_sha256": hashlib.sha256(compiled.text.encode("utf-8")).hexdigest(),
        "controllers": ", ".join(controllers),
    }


class _Progress:
    """Simulated time and real-time factor on stderr: updated in place on a terminal, one line
    at the end elsewhere (a log keeps no carriage-return redraws)."""

    def __init__(self, label: str) -> None:
        self.label = label
        self.line = ""
        self.live = err.is_terminal

    def __call__(self, simulated: float, wall: float) -> None:
        factor = simulated / wall if wall > 0 else 0.0
        self.line = f"{self.label}: {simulated:6.2f} s simulated, {factor:5.2f}x real time"
        if self.live:
            err.print("\r" + self.line, end="", markup=False, highlight=False)

    def finish(self) -> None:
        if self.live:
            err.print("", markup=False)
        elif self.line:
            say_error(self.line)


def _simulate(compiled, controller: str, duration, recording, prefix: str, quiet: bool):
    from wbcspec.runner import Observer, Progress, StepCallback, run_behavior

    observers: list[Observer] = []
    recorder = None
    # Built once: the recorder is set up for the very behaviors the run evaluates.
    built = compiled.build_controller(controller)
    if recording is not None:
        from wbcspec.recording import controller_metadata

        tasks, levels = controller_metadata(built)
        pushes = [(push.body, push.point) for push in compiled.pushes]
        recorder = recording.run(
            prefix, compiled.robot, tasks, levels, pushes=pushes, controller=controller
        )

        def log_step(now: float, simulator, output) -> None:
            recorder.log_step(now, simulator.data, output)

        observers.append(StepCallback(log_step))
    progress = None if quiet else _Progress(controller)
    if progress is not None:
        observers.append(Progress(progress))
    result = run_behavior(
        compiled, built, duration, stop=lambda: termination.requested, observers=observers
    )
    if recorder is not None:
        recorder.flush()
        recorder.log_phases(result.metrics.get("phases", []))
    if progress is not None:
        progress.finish()
    return result


def _error_text(value: float | None, unit: str) -> str:
    if value is None:
        return "-"
    return f"{value * display_scale(unit):.3g}"


def _summary_table(results: dict) -> Table:
    """Per behavior (and controller) its error: start, RMS, largest and final, in mm or rad."""
    names = list(results)
    several = len(names) > 1
    columns = ["behavior", "priority", "unit"] + (["controller"] if several else [])
    table = Table(
        *columns,
        "initial",
        "rms",
        "max",
        "final",
        box=box.SIMPLE_HEAD,
        show_edge=False,
        pad_edge=False,
    )
    for column in table.columns[len(columns) :]:
        column.justify = "right"
    first = results[names[0]].metrics["behaviors"]
    for index, behavior in enumerate(first):
        unit = display_unit(behavior["unit"])
        for row, name in enumerate(names):
            entry = results[name].metrics["behaviors"][index]
            cells = [
                _error_text(entry[key], behavior["unit"])
                for key in ("initial_error", "rms_error", "max_error", "final_error")
            ]
            label = [behavior["name"], str(behavior["priority"]), unit] if row == 0 else [""] * 3
            table.add_row(*label, *([name] if several else []), *cells)
        if several and index < len(first) - 1:
            table.add_section()
    table.caption = _partly_active_note(results[names[0]].metrics)
    table.caption_justify = "left"
    return table


def _partly_active_note(metrics: dict) -> str | None:
    """Which behaviors the table scores over part of the run: those that start late or stop
    early are scored only while they act."""
    control_dt = metrics["control_dt_s"]
    partial = [
        f"{behavior['name']} {behavior['active_s']:.2f} s"
        for behavior in metrics["behaviors"]
        if behavior["active_s"] < metrics["duration_s"] - control_dt / 2
    ]
    if not partial:
        return None
    return f"scored only while active, of {metrics['duration_s']:.2f} s: " + ", ".join(partial)


def _timing_line(name: str, metrics: dict) -> str:
    line = (
        f"{name}: {metrics['ticks']} ticks in {metrics['wall_time_s']:.2f} s "
        f"({metrics['realtime_factor']:.2f}x real time), tick median "
        f"{metrics['tick_time_us']['median']:.0f} µs, saturated ticks {metrics['saturated_ticks']}"
    )
    bounded = metrics.get("constraint_active_fraction")
    if bounded:
        # The torque, joint or contact bounds shaped the torque on these ticks (wbcspec.bounds).
        line += f", a bound active on {100.0 * bounded:.1f} % of ticks"
    supports = metrics.get("supports")
    if supports:
        # The contact wrenches the controller expects at the supports: feasible or not.
        line += (
            f", largest friction-cone ratio {supports['max_friction_ratio']:.3g}, "
            f"ticks pulling on the floor {supports['unilateral_violation_ticks']}"
        )
    if metrics.get("fell"):
        line += ", fell"
    return line


def _limits_line(name: str, metrics: dict) -> str | None:
    """The joints that reached a limit of their range, when first and for how long."""
    reached = metrics.get("joint_limits_reached") or []
    if not reached:
        return None
    entries = ", ".join(
        f"{entry['joint']} {entry['side']} ({entry['limit']:g}) at {entry['first_s']:.3f} s "
        f"for {entry['time_at_limit_s']:.3f} s"
        for entry in reached
    )
    return f"{name}: joint limits reached: {entries}"


def _write_plot(plot: Path, compiled, results: dict, overwrite: bool) -> None:
    from wbcspec.plot import plot_errors

    pending_plot = pending_output(plot, overwrite)
    try:
        plot_errors(compiled, results, pending_plot.temporary)
    except OSError as error:
        pending_plot.discard()
        raise fail(f"error: cannot write {plot}: {error.strerror}") from None
    commit_output(pending_plot)
    say(f"plot: {plot}")


def _open_recording(path: Path | None, live: bool, compiled, controllers: list[str]):
    """The Recording of a command; its warnings (no live viewer, ...) as one line each."""
    from wbcspec.recording import Recording

    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            recording = Recording(
                path,
                live=live,
                properties=_properties(compiled, controllers),
                blueprint_runs=controllers if len(controllers) > 1 else [""],
            )
    except (OSError, RuntimeError) as error:  # rerun reports an unwritable file as RuntimeError
        raise fail(f"error: cannot open the recording {path or '(live viewer)'}: {error}") from None
    for warning in caught:
        say_error(f"warning: {warning.message}")
    return recording


def _write_json(path: Path, payload: dict, overwrite: bool) -> None:
    pending = pending_output(path, overwrite)
    try:
        pending.temporary.write_text(json.dumps(payload, indent=2) + "\n")
    except OSError as error:
        pending.discard()
        raise fail(f"error: cannot write {path}: {error.strerror}") from None
    commit_output(pending)


def _report_run(metrics: dict) -> int:
    """Exit code of a finished run: 1 when it diverged, 3 when a phase of its sequence timed
    out, 130 when Ctrl-C stopped it."""
    code = 0
    sequence = metrics.get("sequence")
    if sequence is not None and sequence["outcome"] == "failed":
        from wbcspec.sequence import SEQUENCE_FAILED_EXIT_CODE

        say_error(
            f"error: {metrics['controller']}: the sequence failed: phase "
            f"'{sequence['timed_out_phase']}' timed out"
        )
        code = SEQUENCE_FAILED_EXIT_CODE
    if metrics["diverged"]:
        say_error(
            f"error: {metrics['controller']}: the simulation diverged at "
            f"{metrics['diverged_time_s']:.3f} s: {metrics['diverged_reason']}"
        )
        code = 1
    if metrics.get("interrupted"):
        if termination.received == signal.SIGTERM:
            say_error("terminated (SIGTERM): the recording holds what was simulated")
            code = 128 + signal.SIGTERM
        else:
            say_error("interrupted: the recording holds what was simulated")
            code = 128 + signal.SIGINT
    elif termination.received is not None:
        # The signal came after the last tick: the outputs are complete, the exit code says it.
        code = 128 + termination.received
    return code


def _say_phases(metrics: dict, label: str = "") -> None:
    """The phases a run went through (nothing for a file without phases)."""
    from wbcspec.sequence import phase_line

    if (line := phase_line(metrics)) is not None:
        say(f"{label}: {line}" if label else line)


def _check_run_options(duration: float | None, no_record: bool, output: Path | None) -> None:
    """The checks `run` and `compare controllers` share, before anything is loaded."""
    from wbcspec.behavior_file.schema import MAX_DURATION  # the file's own `duration` bound

    if duration is not None and not (0 < duration <= MAX_DURATION):
        raise fail(
            f"error: --duration must be a number of seconds in (0, {MAX_DURATION:g}], "
            f"got {duration:g}",
            2,
        )
    if no_record and output is not None:
        raise fail("error: -o and --no-record exclude each other", 2)


def _say_recording(path: Path | None) -> None:
    if path is not None:
        say(f"recording: {path}  (view it with: wbc view {path})")


# Options of both `run` and `compare controllers`.
OutputOption = Annotated[
    Path | None, typer.Option("-o", "--output", help="Recording (.rrd); default under runs/.")
]
DurationOption = Annotated[
    float | None, typer.Option(help="Simulated time \\[s] (default: file's).")
]
NoRecordOption = Annotated[bool, typer.Option("--no-record", help="Do not write a recording.")]
OverwriteOption = Annotated[bool, typer.Option(help="Allow the outputs to replace existing files.")]
PlotOption = Annotated[
    Path | None, typer.Option(help="Write a PNG of the behaviors' errors over time.")
]


@app.command()
def run(
    file: Annotated[Path, typer.Argument(help="Behavior file to simulate.")],
    output: OutputOption = None,
    controller: Annotated[
        str | None,
        typer.Option(help=f"{', '.join(CONTROLLERS)} (default: the file's)."),
    ] = None,
    duration: DurationOption = None,
    metrics: Annotated[
        Path | None, typer.Option(help="Write metrics as JSON to this file.")
    ] = None,
    no_record: NoRecordOption = False,
    live: Annotated[
        bool, typer.Option(help="Also stream to a Rerun viewer while simulating.")
    ] = False,
    quiet: Annotated[bool, typer.Option(help="No progress or summary output.")] = False,
    overwrite: OverwriteOption = False,
    plot: PlotOption = None,
) -> None:
    """Simulate a behavior file in MuJoCo and record it to Rerun."""
    if controller is not None and controller not in CONTROLLERS:
        raise fail(f"error: unknown controller '{controller}' (valid: {', '.join(CONTROLLERS)})", 2)
    _check_run_options(duration, no_record, output)
    compiled = compile_or_exit(file, quiet)
    name = controller or compiled.spec.controller
    path = None if no_record else _recording_path(file, output, overwrite)
    check_outputs({"-o": path, "--metrics": metrics, "--plot": plot}, overwrite, file)
    termination.arm()
    pending = pending_output(path, overwrite, numbered=output is None)
    recording = None
    if path is not None or live:
        recording = _open_recording(pending and pending.temporary, live, compiled, [name])
    with recorded_into(pending, recording):
        result = _simulate(compiled, name, duration, recording, "", quiet)
    path = commit_output(pending)
    if metrics is not None:
        _write_json(metrics, result.metrics, overwrite)
    if not quiet:
        out.print(_summary_table({name: result}))
        say(_timing_line(name, result.metrics))
        if line := _limits_line(name, result.metrics):
            say(line)
        _say_phases(result.metrics)
    if plot is not None:
        _write_plot(plot, compiled, {name: result}, overwrite)
    if not quiet:
        _say_recording(path)
    code = _report_run(result.metrics)
    if code:
        raise typer.Exit(code)


@compare_app.command("controllers")
def compare_controllers(
    file: Annotated[Path, typer.Argument(help="Behavior file to run under each controller.")],
    controllers: Annotated[str, typer.Option(help="Comma-separated controller names.")] = ",".join(
        CONTROLLERS
    ),
    output: OutputOption = None,
    json_path: Annotated[Path | None, typer.Option("--json", help="Write metrics as JSON.")] = None,
    plot: PlotOption = None,
    duration: DurationOption = None,
    no_record: NoRecordOption = False,
    quiet: Annotated[bool, typer.Option(help="No progress output.")] = False,
    overwrite: OverwriteOption = False,
) -> None:
    """Run one behavior file under several controllers and compare the behaviors' errors."""
    # Order kept, repeats dropped: each run is recorded under its controller's name.
    names = list(dict.fromkeys(name.strip() for name in controllers.split(",") if name.strip()))
    unknown = [name for name in names if name not in CONTROLLERS]
    if unknown or not names:
        given = f"unknown controller '{unknown[0]}'" if unknown else "no controller given"
        raise fail(f"error: --controllers: {given} (valid: {', '.join(CONTROLLERS)})", 2)
    _check_run_options(duration, no_record, output)
    compiled = compile_or_exit(file, quiet)
    path = None if no_record else _recording_path(file, output, overwrite, "-compare")
    check_outputs({"-o": path, "--json": json_path, "--plot": plot}, overwrite, file)
    termination.arm()
    pending = pending_output(path, overwrite, numbered=output is None)
    recording = None
    if pending is not None:
        recording = _open_recording(pending.temporary, False, compiled, names)
    results = {}
    with recorded_into(pending, recording):
        for name in names:
            results[name] = _simulate(compiled, name, duration, recording, name, quiet)
            if results[name].interrupted:
                break
    path = commit_output(pending)
    out.print(_summary_table(results))
    if not quiet:
        for name, result in results.items():
            say(_timing_line(name, result.metrics))
            _say_phases(result.metrics, name)
        for name, result in results.items():
            if line := _limits_line(name, result.metrics):
                say(line)
    if json_path is not None:
        _write_json(
            json_path,
            {"controllers": {name: result.metrics for name, result in results.items()}},
            overwrite,
        )
        say(f"metrics: {json_path}")
    if plot is not None:
        _write_plot(plot, compiled, results, overwrite)
    _say_recording(path)
    codes = [_report_run(result.metrics) for result in results.values()]
    if any(codes):
        raise typer.Exit(max(codes))


@app.command("plot")
def plot_command(
    file: Annotated[Path, typer.Argument(help="Recording (.rrd) of a run or a comparison.")],
    output: Annotated[
        Path | None, typer.Option("-o", "--output", help="PNG to write (default: FILE.png).")
    ] = None,
    overwrite: OverwriteOption = False,
    metric: Annotated[
        str | None, typer.Option(help="A sweep's table: the metric (default: the first).")
    ] = None,
    x: Annotated[str | None, typer.Option(help="A sweep's table: the x column.")] = None,
    y: Annotated[str | None, typer.Option(help="A sweep's table: the y column (heat map).")] = None,
) -> None:
    """Draw a recording's behavior errors over time (one axis per behavior) as a PNG, or a
    sweep's results table (results.parquet or .csv)."""
    if not file.is_file():
        raise fail(f"error: recording not found: {file}")
    if output is not None and output.suffix.lower() != ".png":
        raise fail(f"error: -o {output}: a plot's file name ends in .png", 2)
    check_outputs({"-o": output}, overwrite, file)
    if file.suffix.lower() in (".parquet", ".csv"):
        plot_results_table(file, output, overwrite, metric, x, y)
        return
    from wbcspec.plot import plot_recording

    # Without -o: FILE.png, or FILE-1.png, … beside an earlier plot.
    pending = pending_output(output or file.with_suffix(".png"), overwrite, numbered=output is None)
    try:
        figure = plot_recording(file, pending.temporary)
    except WbcError as error:
        pending.discard()
        raise fail(f"error: {error}") from None
    except OSError as error:
        pending.discard()
        raise fail(f"error: cannot write {pending.final}: {error.strerror}") from None
    target = commit_output(pending)
    say(f"plot: {target} ({len(figure.axes)} behaviors)")
