"""`wbc check` and `wbc schema`: a behavior file compiled against its robot, and the format."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table

from wbcspec.cli.app import app, fail, out, say, say_error
from wbcspec.cli.sweeps import check_sweep, is_sweep_file
from wbcspec.errors import SpecError, WbcError


def _compile(path: Path):
    from wbcspec.behavior_file.compiler import compile_behavior

    return compile_behavior(path)


def compile_or_exit(path: Path, quiet: bool):
    """Compile a behavior file for a run; a bad file ends the command with exit code 1."""
    try:
        compiled = _compile(path)
    except SpecError as error:
        raise fail(str(error)) from None
    except WbcError as error:
        raise fail(f"{path}: {error}") from None
    if not quiet:
        _print_warnings(compiled)
    return compiled


def _capture_line(compiled) -> str:
    """The capture-point bound of a standing file: the largest push impulse per direction."""
    from wbcspec.behavior_file.compiler import capture_bounds_at_start

    bounds, omega, height = capture_bounds_at_start(compiled)
    listed = ", ".join(f"{bound.angle:g}° {bound.impulse:.1f}" for bound in bounds)
    return (
        f"capture-point bound, the largest push without stepping [N s] (0° forwards, 90° "
        f"left): {listed} (CoM {height:.3f} m high, ω0 {omega:.2f} 1/s)"
    )


def _print_warnings(compiled) -> None:
    for warning in compiled.warnings:
        say_error(warning.format(str(compiled.path)))


def _stack_table(compiled, summary) -> Table:
    """A compiled stack's levels: priority, behaviors, dimension, rank and shadowing."""
    table = Table("priority", "behaviors", "dim", "rank", "shadowed")
    if supports := compiled.contacts:
        # A flat support holds its frame's position and orientation, a point its position.
        table.add_row("supports", ", ".join(supports), str(compiled.support_rows), "-", "-")
    for row in summary:
        table.add_row(
            str(row.priority), ", ".join(row.behaviors), str(row.dim), str(row.rank), row.shadowed
        )
    return table


def _print_phases(compiled) -> None:
    """A sequence's phases: how each ends and its stack at the initial state."""
    from wbcspec.behavior_file.sequence_checks import describe_exits

    for index, (name, summary) in enumerate(compiled.phase_summaries):
        say(f"phase {name}: {describe_exits(compiled.spec, index)}")
        out.print(_stack_table(compiled, summary))


@app.command()
def check(
    files: Annotated[list[Path], typer.Argument(help="Behavior files to validate and compile.")],
) -> None:
    """Validate and compile behavior files; print each compiled stack and its warnings."""
    failed = False
    for path in files:
        if is_sweep_file(path):
            failed = not check_sweep(path) or failed
            continue
        try:
            compiled = _compile(path)
        except SpecError as error:
            say_error(str(error))
            failed = True
            continue
        except WbcError as error:
            say_error(f"{path}: {error}")
            failed = True
            continue
        spec = compiled.spec
        say(
            f"{path}: {spec.name} on {compiled.robot.name} ({spec.base}), "
            f"{spec.controller}, {spec.duration:g} s at {compiled.rate:.6g} Hz"
        )
        if spec.phases:
            _print_phases(compiled)
        else:
            out.print(_stack_table(compiled, compiled.summary))
        if compiled.robot.floating:
            say(_capture_line(compiled))
        _print_warnings(compiled)
    if failed:
        raise typer.Exit(1)


@app.command()
def schema() -> None:
    """Print the JSON Schema of behavior files."""
    from wbcspec.behavior_file.schema import behavior_json_schema

    sys.stdout.write(json.dumps(behavior_json_schema(), indent=2) + "\n")
