"""The `wbc` command line: the one place where errors become messages and exit codes."""

from __future__ import annotations

import os

# The controller works on matrices of a few dozen rows, where BLAS threads only add overhead.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import hashlib
import json
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from wbcspec import __version__
from wbcspec.errors import SpecError, WbcError

app = typer.Typer(
    name="wbc",
    help="Prioritized whole-body behaviors in YAML, run by a dynamically consistent "
    "torque controller on a MuJoCo humanoid.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
compare_app = typer.Typer(help="Compare runs of one behavior file.", no_args_is_help=True)
app.add_typer(compare_app, name="compare")

out = Console()
err = Console(stderr=True)

CONTROLLER_NAMES = ("dynamically_consistent", "non_dynamically_consistent")


def _fail(message: str, code: int = 1) -> typer.Exit:
    err.print(message, markup=False, highlight=False, soft_wrap=True)
    return typer.Exit(code)


def _version(value: bool) -> None:
    if value:
        out.print(f"wbcspec {__version__}")
        raise typer.Exit()


@app.callback()
def main(
    version: Annotated[
        bool,
        typer.Option("--version", callback=_version, is_eager=True, help="Print the version."),
    ] = False,
) -> None:
    """wbcspec: whole-body behaviors as prioritized potentials."""


# --- robots --------------------------------------------------------------------------------


@app.command()
def robots() -> None:
    """List the bundled robots with their degrees of freedom."""
    from wbcspec.robot import bundled_robots, load_robot

    table = Table("robot", "actuated joints", "nv fixed", "nv floating", "file")
    for name, path in bundled_robots().items():
        fixed = load_robot(name, "fixed")
        floating = load_robot(name, "floating")
        table.add_row(
            name, str(int(fixed.actuated.sum())), str(fixed.nv), str(floating.nv), str(path)
        )
    out.print(table)


@app.command()
def inspect(
    robot: Annotated[str, typer.Argument(help="Bundled robot name or path to an MJCF file.")],
    base: Annotated[str, typer.Option(help="Base: fixed or floating.")] = "fixed",
) -> None:
    """Print a robot's joints (limits, torque limits), sites and bodies."""
    from wbcspec.robot import load_robot

    try:
        loaded = load_robot(robot, base)  # type: ignore[arg-type]
    except WbcError as error:
        raise _fail(f"error: {error}") from None
    mass = sum(inertia.mass for inertia in loaded.model.inertias)
    out.print(
        f"{loaded.name} ({loaded.path}), base {loaded.base}: nq {loaded.nq}, nv {loaded.nv}, "
        f"{int(loaded.actuated.sum())} actuated, mass {mass:.1f} kg"
    )
    joints = Table("joint", "kind", "v index", "lower", "upper", "torque limit", "armature")
    for joint in loaded.joints:
        joints.add_row(
            joint.name,
            joint.kind,
            str(joint.v_index),
            f"{joint.lower:.3f}",
            f"{joint.upper:.3f}",
            f"{joint.torque_limit:g}" if joint.torque_limit else "-",
            f"{joint.armature:g}",
        )
    out.print(joints)
    sites = Table("site", "body", "position in body [m]")
    m = loaded.mj_model
    for index, name in enumerate(loaded.site_names):
        body = loaded.body_names[int(m.site_bodyid[index]) - 1] if m.site_bodyid[index] else "world"
        sites.add_row(name, body, " ".join(f"{x:+.3f}" for x in m.site_pos[index]))
    out.print(sites)
    bodies = Table("body", "parent", "mass [kg]")
    for index, name in enumerate(loaded.body_names, start=1):
        parent = int(m.body_parentid[index])
        bodies.add_row(
            name, loaded.body_names[parent - 1] if parent else "world", f"{m.body_mass[index]:.2f}"
        )
    out.print(bodies)
    if loaded.keyframe_names:
        out.print("keyframes: " + ", ".join(loaded.keyframe_names))


# --- behavior files ------------------------------------------------------------------------


def _compile(path: Path):
    from wbcspec.spec.compiler import compile_behavior

    return compile_behavior(path)


def _compile_or_exit(path: Path, quiet: bool):
    """Compile a behavior file for a run; a bad file ends the command with exit code 1."""
    try:
        compiled = _compile(path)
    except SpecError as error:
        raise _fail(str(error)) from None
    except WbcError as error:
        raise _fail(f"{path}: {error}") from None
    if not quiet:
        _print_warnings(compiled)
    return compiled


def _print_warnings(compiled) -> None:
    for warning in compiled.warnings:
        err.print(f"{_where(compiled.path, warning)}warning: {warning.message}", markup=False)


def _where(path: Path, diagnostic) -> str:
    location = diagnostic.location
    prefix = f"{location}: " if location else f"{path}: "
    return f"{prefix}{diagnostic.field}: " if diagnostic.field else prefix


@app.command()
def check(
    files: Annotated[list[Path], typer.Argument(help="Behavior files to validate and compile.")],
) -> None:
    """Validate and compile behavior files; print each compiled stack and its warnings."""
    failed = False
    for path in files:
        try:
            compiled = _compile(path)
        except SpecError as error:
            err.print(str(error), markup=False, highlight=False, soft_wrap=True)
            failed = True
            continue
        except WbcError as error:
            err.print(f"{path}: {error}", markup=False, soft_wrap=True)
            failed = True
            continue
        spec = compiled.spec
        table = Table(
            "priority",
            "behaviors",
            "dim",
            "rank",
            "shadowed",
            title=f"{path}: {spec.name} on {compiled.robot.name} ({spec.base}), "
            f"{spec.controller}, {spec.duration:g} s at {spec.rate:g} Hz",
        )
        if compiled.robot.floating:
            supports = spec.contacts if spec.contacts is not None else ["left_foot", "right_foot"]
            table.add_row("supports", ", ".join(supports), str(6 * len(supports)), "-", "-")
        for row in compiled.summary:
            table.add_row(
                str(row.priority),
                ", ".join(row.behaviors),
                str(row.dim),
                str(row.rank),
                row.shadowed,
            )
        out.print(table)
        _print_warnings(compiled)
    if failed:
        raise typer.Exit(1)


@app.command()
def schema() -> None:
    """Print the JSON Schema of behavior files."""
    from wbcspec.spec.schema import behavior_json_schema

    sys.stdout.write(json.dumps(behavior_json_schema(), indent=2) + "\n")


# --- running -------------------------------------------------------------------------------


def _fresh_path(path: Path) -> Path:
    """The path, or path-1, path-2, … so that no earlier run's file is overwritten."""
    if not path.exists():
        return path
    counter = 1
    while True:
        candidate = path.with_name(f"{path.stem}-{counter}{path.suffix}")
        if not candidate.exists():
            return candidate
        counter += 1


def _output_path(behavior: Path, output: Path | None, overwrite: bool, suffix: str = "") -> Path:
    if output is None:
        return _fresh_path(Path("runs") / f"{behavior.stem}{suffix}.rrd")
    if output.exists() and not overwrite:
        raise _fail(f"error: {output} exists; choose another -o or pass --overwrite")
    return output


def _properties(compiled, controllers: list[str]) -> dict[str, str]:
    from importlib.metadata import version

    packages = {}
    for package in ("pin", "mujoco", "rerun-sdk", "numpy"):
        try:
            packages[package] = version(package)
        except Exception:
            packages[package] = "unknown"
    return {
        "behavior_file": str(compiled.path),
        "behavior_text": compiled.text,
        "behavior_sha256": hashlib.sha256(compiled.text.encode("utf-8")).hexdigest(),
        "controllers": ", ".join(controllers),
        "wbcspec": __version__,
        **{f"version_{name}": value for name, value in packages.items()},
    }


def _progress(quiet: bool, label: str):
    if quiet:
        return None

    def report(simulated: float, wall: float) -> None:
        factor = simulated / wall if wall > 0 else 0.0
        err.print(
            f"\r{label}: {simulated:6.2f} s simulated, {factor:5.2f}x real time",
            end="",
            markup=False,
            highlight=False,
        )

    return report


def _simulate(compiled, controller: str, duration, recording, prefix: str, quiet: bool):
    from wbcspec.runner import run_behavior

    observer = None
    recorder = None
    if recording is not None:
        from wbcspec.recording import controller_metadata

        tasks, levels = controller_metadata(compiled.build_controller(controller))
        recorder = recording.run(prefix, compiled.robot, tasks, levels)

        def observer(now: float, simulator, output) -> None:
            recorder.log_step(now, simulator.data, output)

    result = run_behavior(
        compiled, controller, duration, observer=observer, progress=_progress(quiet, controller)
    )
    if recorder is not None:
        recorder.flush()
    if not quiet:
        err.print("", markup=False)
    return result


def _summary_table(results: dict) -> Table:
    names = list(results)
    table = Table(
        "behavior", "type", "priority", "unit", *[f"{name}\nrms / max / final" for name in names]
    )
    first = results[names[0]].metrics["behaviors"]
    for index, behavior in enumerate(first):
        cells = []
        for name in names:
            entry = results[name].metrics["behaviors"][index]
            if entry["rms_error"] is None:
                cells.append("inactive")
            else:
                cells.append(
                    f"{entry['rms_error']:.4g} / {entry['max_error']:.4g} / "
                    f"{entry['final_error']:.4g}"
                )
        table.add_row(
            behavior["name"], behavior["type"], str(behavior["priority"]), behavior["unit"], *cells
        )
    return table


def _open_recording(path: Path | None, live: bool, compiled, controllers: list[str]):
    from wbcspec.recording import Recording

    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
    return Recording(
        path,
        live=live,
        properties=_properties(compiled, controllers),
        blueprint_runs=controllers if len(controllers) > 1 else [""],
    )


def _report_run(metrics: dict, quiet: bool) -> int:
    code = 0
    if metrics["diverged"]:
        err.print(
            "error: the simulation diverged (non-finite state or joint speeds above the bound)"
        )
        code = 1
    if metrics.get("interrupted"):
        err.print("interrupted: the recording holds what was simulated")
        code = 130
    return code


@app.command()
def run(
    file: Annotated[Path, typer.Argument(help="Behavior file to simulate.")],
    output: Annotated[
        Path | None, typer.Option("-o", "--output", help="Recording (.rrd); default under runs/.")
    ] = None,
    controller: Annotated[
        str | None,
        typer.Option(
            help="dynamically_consistent or non_dynamically_consistent (default: file's)."
        ),
    ] = None,
    duration: Annotated[
        float | None, typer.Option(help="Simulated time [s] (default: file's).")
    ] = None,
    metrics: Annotated[
        Path | None, typer.Option(help="Write metrics as JSON to this file.")
    ] = None,
    no_record: Annotated[
        bool, typer.Option("--no-record", help="Do not write a recording.")
    ] = False,
    live: Annotated[
        bool, typer.Option(help="Also stream to a Rerun viewer while simulating.")
    ] = False,
    quiet: Annotated[bool, typer.Option(help="No progress or summary output.")] = False,
    overwrite: Annotated[bool, typer.Option(help="Allow -o to replace an existing file.")] = False,
) -> None:
    """Simulate a behavior file in MuJoCo and record it to Rerun."""
    if controller is not None and controller not in CONTROLLER_NAMES:
        raise _fail(
            f"error: unknown controller '{controller}' (valid: {', '.join(CONTROLLER_NAMES)})", 2
        )
    if duration is not None and not duration > 0:
        raise _fail("error: --duration must be positive", 2)
    compiled = _compile_or_exit(file, quiet)
    name = controller or compiled.spec.controller
    path = None if no_record else _output_path(file, output, overwrite)
    recording = None
    if path is not None or live:
        recording = _open_recording(path, live, compiled, [name])
    try:
        result = _simulate(compiled, name, duration, recording, "", quiet)
    finally:
        if recording is not None:
            recording.close()
    if metrics is not None:
        metrics.parent.mkdir(parents=True, exist_ok=True)
        metrics.write_text(json.dumps(result.metrics, indent=2) + "\n")
    if not quiet:
        out.print(_summary_table({name: result}))
        measured = result.metrics
        out.print(
            f"{measured['ticks']} ticks in {measured['wall_time_s']:.2f} s "
            f"({measured['realtime_factor']:.2f}x real time), tick median "
            f"{measured['tick_time_us']['median']:.0f} µs, saturated ticks "
            f"{measured['saturated_ticks']}"
        )
        if path is not None:
            out.print(f"recording: {path}  (view it with: wbc view {path})")
    code = _report_run(result.metrics, quiet)
    if code:
        raise typer.Exit(code)


@compare_app.command("controllers")
def compare_controllers(
    file: Annotated[Path, typer.Argument(help="Behavior file to run under each controller.")],
    controllers: Annotated[str, typer.Option(help="Comma-separated controller names.")] = ",".join(
        CONTROLLER_NAMES
    ),
    output: Annotated[
        Path | None, typer.Option("-o", "--output", help="Recording (.rrd); default under runs/.")
    ] = None,
    json_path: Annotated[Path | None, typer.Option("--json", help="Write metrics as JSON.")] = None,
    plot: Annotated[Path | None, typer.Option(help="Write a PNG of the errors over time.")] = None,
    duration: Annotated[
        float | None, typer.Option(help="Simulated time [s] (default: file's).")
    ] = None,
    no_record: Annotated[
        bool, typer.Option("--no-record", help="Do not write a recording.")
    ] = False,
    quiet: Annotated[bool, typer.Option(help="No progress output.")] = False,
    overwrite: Annotated[bool, typer.Option(help="Allow -o to replace an existing file.")] = False,
) -> None:
    """Run one behavior file under several controllers and compare the behaviors' errors."""
    names = [name.strip() for name in controllers.split(",") if name.strip()]
    unknown = [name for name in names if name not in CONTROLLER_NAMES]
    if unknown or not names:
        raise _fail(
            f"error: unknown controller '{unknown[0] if unknown else ''}' "
            f"(valid: {', '.join(CONTROLLER_NAMES)})",
            2,
        )
    compiled = _compile_or_exit(file, quiet)
    path = None if no_record else _output_path(file, output, overwrite, "-compare")
    recording = _open_recording(path, False, compiled, names) if path is not None else None
    results = {}
    try:
        for name in names:
            results[name] = _simulate(compiled, name, duration, recording, name, quiet)
            if results[name].interrupted:
                break
    finally:
        if recording is not None:
            recording.close()
    out.print(_summary_table(results))
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        payload = {"controllers": {name: result.metrics for name, result in results.items()}}
        json_path.write_text(json.dumps(payload, indent=2) + "\n")
    if plot is not None:
        from wbcspec.plot import plot_errors

        plot_errors(compiled, results, plot)
        out.print(f"plot: {plot}")
    if path is not None:
        out.print(f"recording: {path}  (view it with: wbc view {path})")
    codes = [_report_run(result.metrics, quiet) for result in results.values()]
    if any(codes):
        raise typer.Exit(max(codes))


@app.command()
def view(
    file: Annotated[Path, typer.Argument(help="Recording (.rrd) to open in the Rerun viewer.")],
) -> None:
    """Open a recording in the Rerun viewer that comes with rerun-sdk."""
    if not file.is_file():
        raise _fail(f"error: recording not found: {file}")
    viewer = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    if (
        not os.environ.get("DISPLAY")
        and not os.environ.get("WAYLAND_DISPLAY")
        and sys.platform.startswith("linux")
    ):
        raise _fail(
            f"no display here: copy {file} to a machine with one and run `rerun {file.name}` "
            f"(pip install rerun-sdk), or serve it with `rerun --web-viewer {file}`"
        )
    raise typer.Exit(subprocess.call([viewer, str(file)]))


@app.command()
def bench(
    base: Annotated[str, typer.Option(help="Humanoid base: fixed or floating.")] = "fixed",
    ticks: Annotated[int, typer.Option(min=2000, help="Timed ticks.")] = 3000,
    json_output: Annotated[bool, typer.Option("--json", help="Print the figures as JSON.")] = False,
) -> None:
    """Time the controller tick for a 4-level stack on the bundled humanoid."""
    from wbcspec.bench import benchmark_tick

    if base not in ("fixed", "floating"):
        raise _fail(f"error: unknown base '{base}' (valid: fixed, floating)", 2)
    figures = benchmark_tick(base, ticks)  # type: ignore[arg-type]
    if json_output:
        sys.stdout.write(json.dumps(figures) + "\n")
        return
    out.print(
        f"humanoid, {base} base, nv {figures['nv']}, {figures['levels']} levels, {ticks} ticks\n"
        f"controller tick   median {figures['tick_us']['median']:.1f} µs, "
        f"p99 {figures['tick_us']['p99']:.1f} µs\n"
        f"dynamics floor    median {figures['dynamics_floor_us']:.1f} µs "
        f"(Pinocchio: mass matrix, bias, kinematics, Jacobians, drifts)\n"
        f"ratio             {figures['ratio']:.2f}"
    )


if __name__ == "__main__":
    app()
