"""`wbc view` and `wbc bench`: a recording in the Rerun viewer; the controller's tick timed."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Annotated

import typer

from wbcspec.cli.app import app, check_base, fail, say
from wbcspec.cli.checks import compile_or_exit
from wbcspec.controller_names import CONTROLLERS


def _viewer() -> str | None:
    """The `rerun` executable installed with rerun-sdk (next to this Python first)."""
    beside = Path(sys.executable).with_name("rerun")
    if beside.is_file() and os.access(beside, os.X_OK):
        return str(beside)
    return shutil.which("rerun")


def _has_display() -> bool:
    # Only X11/Wayland systems need a display variable; macOS and Windows always have a screen.
    if not sys.platform.startswith("linux"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _is_recording(path: Path) -> bool:
    """Whether the file starts as an .rrd does (Rerun's magic bytes)."""
    try:
        with path.open("rb") as stream:
            return stream.read(3) == b"RRF"
    except OSError:
        return False


@app.command()
def view(
    file: Annotated[Path, typer.Argument(help="Recording (.rrd) to open in the Rerun viewer.")],
) -> None:
    """Open a recording in the Rerun viewer that comes with rerun-sdk."""
    if not file.is_file():
        raise fail(f"error: recording not found: {file}")
    if not _is_recording(file):
        hint = (
            f"; to simulate it: wbc run {file}, then wbc view the .rrd it writes"
            if file.suffix in (".yaml", ".yml")
            else ""
        )
        raise fail(f"error: {file} is not a Rerun recording (.rrd){hint}")
    viewer = _viewer()
    if viewer is None:
        raise fail(
            f"error: the Rerun viewer is not installed here: run `pip install rerun-sdk`, then "
            f"`rerun {file}`"
        )
    if not _has_display():
        raise fail(
            f"no display here: copy {file} to a machine with one and run `rerun {file.name}` "
            f"(pip install rerun-sdk), or serve it to a browser with `rerun --web-viewer {file}`"
        )
    raise typer.Exit(subprocess.call([viewer, str(file)]))


@app.command()
def bench(
    base: Annotated[str, typer.Option(help="Humanoid base: fixed or floating.")] = "fixed",
    ticks: Annotated[
        int,
        typer.Option(
            min=2000, max=1_000_000, help="Timed ticks (the README's figures use the default)."
        ),
    ] = 3000,
    json_output: Annotated[bool, typer.Option("--json", help="Print the figures as JSON.")] = False,
    controller: Annotated[
        str, typer.Option(help=f"The controller timed: {', '.join(CONTROLLERS)}.")
    ] = CONTROLLERS[0],
    run: Annotated[
        list[Path] | None,
        typer.Option(
            help="A behavior file whose run is timed too, under --controller (repeatable; "
            "default: the checkout's paper/multitask.yaml and standing/multitask.yaml)."
        ),
    ] = None,
    runs: Annotated[
        bool, typer.Option(help="Time the runs of behavior files (--no-runs: the tick alone).")
    ] = True,
) -> None:
    """Time the controller tick for a 4-level stack on the bundled humanoid, then whole runs
    of behavior files (their ticks, and what the ticks that blend cost)."""
    from wbcspec.bench import benchmark_tick

    check_base(base)
    if controller not in CONTROLLERS:
        raise fail(
            f"error: --controller: unknown controller '{controller}' "
            f"(valid: {', '.join(CONTROLLERS)})",
            2,
        )
    # The files are compiled first, so that a bad one is an error before the minutes of timing.
    compiled_files = [
        (path, compile_or_exit(path, quiet=True)) for path in (_run_files(run) if runs else [])
    ]
    figures = benchmark_tick(base, ticks, controller_name=controller)  # type: ignore[arg-type]
    figures["runs"] = {
        _shown(path): _benchmark_file(compiled, controller) for path, compiled in compiled_files
    }
    if json_output:
        sys.stdout.write(json.dumps(figures) + "\n")
        return
    core = f", {figures['core']} core" if figures["core"] else ""
    lines = [
        f"humanoid, {base} base, nv {figures['nv']}, {figures['levels']} levels, {ticks} ticks, "
        f"{controller}{core}",
        f"controller tick   median {figures['tick_us']['median']:.1f} µs, "
        f"p99 {figures['tick_us']['p99']:.1f} µs",
        f"dynamics floor    median {figures['dynamics_floor_us']:.1f} µs "
        f"(Pinocchio: mass matrix, bias, kinematics, Jacobians, drifts; timed in turn with "
        f"the tick)",
        f"ratio             {figures['ratio']:.2f}",
        f"floor on its own  median {figures['dynamics_floor_isolated_us']:.1f} µs "
        f"(back to back, warm caches), ratio {figures['ratio_isolated']:.2f}",
    ]
    other = figures["other_core"]
    if other is not None:
        lines.append(
            f"{other['core']} core tick  median {other['tick_us']['median']:.1f} µs, "
            f"p99 {other['tick_us']['p99']:.1f} µs, ratio {other['ratio']:.2f} (the other numeric "
            f"core, in turn with the floor: {other['dynamics_floor_us']:.1f} µs)"
        )
    bounds = figures["bounds"]
    if bounds is not None:
        lines += [
            f"without bounds    median {bounds['unchecked_us']['median']:.1f} µs "
            f"(the paper's torque alone; the tick above checks the bounds, none reached)",
            f"bounds active     median {bounds['active_us']['median']:.1f} µs, "
            f"p99 {bounds['active_us']['p99']:.1f} µs (the posture 1000x stiffer: its torque "
            f"breaks the actuators' limits on every tick)",
        ]
    for path, timed in figures["runs"].items():
        lines.append(
            f"{path}: {timed['ticks']} ticks, {timed['real_time_factor']:.2f}x real time, tick "
            f"median {timed['tick_us']['median']:.1f} µs, p99 {timed['tick_us']['p99']:.1f} µs"
        )
        for count, share in timed["by_stacks"].items():
            cost = "" if share["cost"] is None else f", {share['cost']:.2f}x a one-stack tick"
            lines.append(
                f"  {count} stack{'s' if count != '1' else ''}: {share['ticks']} ticks, "
                f"median {share['median_us']:.1f} µs{cost}"
            )
    say("\n".join(lines))


# The runs `wbc bench` times by default: the files whose barrier rows blend for much of the run.
_BENCH_FILES = ("paper/multitask.yaml", "standing/multitask.yaml")


def _run_files(asked: list[Path] | None) -> list[Path]:
    """The behavior files to time: those asked (each must exist), else the default ones of the
    checkout (none when the package is installed without one)."""
    if asked:
        for path in asked:
            if not path.is_file():
                raise fail(f"error: --run: behavior file not found: {path}", 2)
        return asked
    behaviors = Path(__file__).resolve().parents[2] / "behaviors"
    return [behaviors / name for name in _BENCH_FILES if (behaviors / name).is_file()]


def _shown(path: Path) -> str:
    """The path relative to the working directory when it is below it."""
    try:
        return str(path.resolve().relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def _benchmark_file(compiled, controller: str) -> dict:
    """`benchmark_run` of a compiled file's scenario under the controller timed."""
    from wbcspec.bench import benchmark_run

    return benchmark_run(compiled.scenario, compiled.build_controller(controller))
