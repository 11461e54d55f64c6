"""The `wbc` command line: the one place where errors become messages and exit codes."""

from __future__ import annotations

import os

# The controller works on matrices of a few dozen rows, where BLAS threads only add overhead.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import contextlib
import hashlib
import json
import shutil
import signal
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path
from typing import Annotated, overload

import typer
from rich import box
from rich.console import Console
from rich.table import Table
from typer.core import TyperGroup

from wbcspec import __version__
from wbcspec.controller_names import CONTROLLERS
from wbcspec.errors import SpecError, WbcError
from wbcspec.outputs import OutputExistsError, PendingOutput
from wbcspec.units import display_scale, display_unit


class _OneLineErrors(TyperGroup):
    """The `wbc` group, with usage errors (bad option values, unknown options) on one line.

    Typer prints them in a boxed panel over several lines; a user's terminal and a CI log read
    better with ``wbc run: error: …`` alone.
    """

    def parse_args(self, ctx: typer.Context, args: list[str]) -> list[str]:
        # `wbc` or `wbc compare` alone prints the help and exits with 2, as click's
        # `no_args_is_help` does, without its exception (which Typer does not export).
        if not args and self.no_args_is_help and not ctx.resilient_parsing:
            help_text = ctx.get_help()  # Rich prints the help itself and returns ""
            if help_text.strip():
                typer.echo(help_text, err=True)
            ctx.exit(2)
        return super().parse_args(ctx, args)

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode, **extra)
        try:
            # In non-standalone mode typer returns the exit code of a `typer.Exit` (or None).
            code = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except typer.TyperException as error:
            # Typer exports click's exceptions only through their base class; a usage error
            # (an unknown option, a bad value, a missing argument) is the one with exit code 2,
            # and carries the context of the command it was raised in.
            if error.exit_code == 2:
                context = getattr(error, "ctx", None)
                command = context.command_path if context is not None else "wbc"
                _say_error(f"{command}: error: {error.format_message()} (see {command} --help)")
            else:
                _say_error(f"error: {error.format_message()}")
            sys.exit(error.exit_code)
        except typer.Abort:
            _say_error("aborted")
            sys.exit(1)
        finally:
            _termination.disarm()
        sys.exit(code if isinstance(code, int) else 0)


app = typer.Typer(
    cls=_OneLineErrors,
    name="wbc",
    help="Prioritized whole-body behaviors in YAML, run by a dynamically consistent "
    "torque controller on a MuJoCo humanoid.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
compare_app = typer.Typer(
    cls=_OneLineErrors, help="Compare runs of one behavior file.", no_args_is_help=True
)
app.add_typer(compare_app, name="compare")


def _console(stderr: bool) -> Console:
    # Rich wraps at 80 columns when the output is not a terminal; a log or a pipe (`make run`,
    # CI) reads better with the tables whole. A terminal keeps its own width.
    stream = sys.stderr if stderr else sys.stdout
    wide = not stream.isatty() and "COLUMNS" not in os.environ
    return Console(stderr=stderr, width=120 if wide else None)


out = _console(stderr=False)
err = _console(stderr=True)


def _say(message: str) -> None:
    """One line on stdout, printed as is (a path with brackets is not Rich markup)."""
    out.print(message, markup=False, highlight=False, soft_wrap=True)


def _say_error(message: str) -> None:
    err.print(message, markup=False, highlight=False, soft_wrap=True)


def _fail(message: str, code: int = 1) -> typer.Exit:
    """Print the message on stderr and return the `typer.Exit` to raise (1: bad file, 2: usage)."""
    _say_error(message)
    return typer.Exit(code)


def _check_base(base: str) -> None:
    from wbcspec.robot import BASE_TYPES  # the commands that check a base load robots anyway

    if base not in BASE_TYPES:
        raise _fail(f"error: unknown base '{base}' (valid: {', '.join(BASE_TYPES)})", 2)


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
    robot: Annotated[
        str, typer.Argument(help="Bundled robot name or path to an MJCF or URDF file.")
    ],
    base: Annotated[str, typer.Option(help="Base: fixed or floating.")] = "fixed",
) -> None:
    """Print a robot's joints (limits, torque limits, springs, dampers), sites and bodies."""
    from wbcspec.robot import load_robot

    _check_base(base)
    try:
        loaded = load_robot(robot, base)  # type: ignore[arg-type]
    except WbcError as error:
        raise _fail(f"error: {error}") from None
    mass = sum(inertia.mass for inertia in loaded.model.inertias)
    _say(
        f"{loaded.name} ({loaded.path}), base {loaded.base}: nq {loaded.nq}, nv {loaded.nv}, "
        f"{int(loaded.actuated.sum())} actuated, mass {mass:.1f} kg"
    )
    joints = Table(
        "joint",
        "kind",
        "v index",
        "lower",
        "upper",
        "torque limit",
        "armature",
        "spring",
        "damping",
    )
    springs = dict(zip(loaded.spring_v_indices.tolist(), loaded.spring_stiffness, strict=True))
    for joint in loaded.joints:
        stiffness = springs.get(joint.v_index, 0.0)
        damping = loaded.joint_damping[joint.v_index]
        joints.add_row(
            joint.name,
            joint.kind,
            str(joint.v_index),
            f"{joint.lower:.3f}",
            f"{joint.upper:.3f}",
            f"{joint.torque_limit:g}" if joint.torque_limit else "-",
            f"{joint.armature:g}",
            f"{stiffness:g}" if stiffness else "-",
            f"{damping:g}" if damping else "-",
        )
    out.print(joints)
    tendons = loaded.mj_model.ntendon  # a loaded robot's tendons are the force-free ones
    if tendons:
        _say(f"tendons: {tendons}, exerting no force")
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
        _say("keyframes: " + ", ".join(loaded.keyframe_names))
    _say(_rates_line(float(m.opt.timestep)))
    out.print(_contact_geoms_table(loaded))
    out.print(_feet_table(loaded))


def _rates_line(timestep: float) -> str:
    """The simulator step and the control rates it allows (a file's `rate`)."""
    from wbcspec.behavior_file.compiler import allowed_rates, default_rate

    rates = allowed_rates(timestep)
    shown = ", ".join(f"{rate:.6g}" for rate in rates[:6])
    if len(rates) > 6:
        shown += f", …, {rates[-1]:.6g}"
    return (
        f"timestep {timestep * 1e3:g} ms; control rates (whole steps): {shown} Hz; "
        f"default {default_rate(timestep):.6g} Hz"
    )


def _feet_table(loaded) -> Table:
    """Frames that could serve as supports: sites and bodies on a flat sole (box, mesh or plane
    face, the frame on it), and round geoms' bodies for point contacts (`type: point`)."""
    import mujoco

    from wbcspec.supports import SoleError, colliding_geoms, find_sole

    m = loaded.mj_model
    table = Table("possible foot", "contact", "sole [cm]", "friction")
    names = loaded.site_names + [
        name for name in loaded.body_names if name not in loaded.site_names
    ]
    for name in names:
        try:
            sole = find_sole(m, name)
        except SoleError:
            continue
        x, y = sole.half_size
        size = f"{200 * x:.1f} x {200 * y:.1f}"
        if sole.depth:
            size += f", {100 * sole.depth:.1f} below"
        table.add_row(name, "flat", size, f"{sole.friction:g}")
    for body, body_name in enumerate(loaded.body_names, start=1):
        for geom in colliding_geoms(m, body):
            if m.geom_type[geom] == mujoco.mjtGeom.mjGEOM_SPHERE:
                radius = f"sphere r {100 * m.geom_size[geom][0]:.1f}"
                table.add_row(f"a site of {body_name} at its lowest point", "point", radius, "-")
    return table


def _contact_geoms_table(loaded) -> Table:
    """Geoms that can touch something (non-zero contype or conaffinity): the robot's and the
    world's (floor, obstacles)."""
    import mujoco

    m = loaded.mj_model
    table = Table("contact geom", "body", "shape", "size [m]", "contype/conaffinity")
    for geom in range(m.ngeom):
        if not (m.geom_contype[geom] or m.geom_conaffinity[geom]):
            continue
        body = int(m.geom_bodyid[geom])
        table.add_row(
            mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, geom) or f"geom {geom}",
            loaded.body_names[body - 1] if body else "world",
            mujoco.mjtGeom(int(m.geom_type[geom])).name.removeprefix("mjGEOM_").lower(),
            " ".join(f"{x:.3g}" for x in m.geom_size[geom]),
            f"{int(m.geom_contype[geom])}/{int(m.geom_conaffinity[geom])}",
        )
    return table


# --- behavior files ------------------------------------------------------------------------


def _compile(path: Path):
    from wbcspec.behavior_file.compiler import compile_behavior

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
        _say_error(warning.format(str(compiled.path)))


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
    from wbcspec.sequence import describe_exits

    for index, (name, summary) in enumerate(compiled.phase_summaries):
        _say(f"phase {name}: {describe_exits(compiled.spec, index)}")
        out.print(_stack_table(compiled, summary))


@app.command()
def check(
    files: Annotated[list[Path], typer.Argument(help="Behavior files to validate and compile.")],
) -> None:
    """Validate and compile behavior files; print each compiled stack and its warnings."""
    failed = False
    for path in files:
        if _is_sweep_file(path):
            failed = not _check_sweep(path) or failed
            continue
        try:
            compiled = _compile(path)
        except SpecError as error:
            _say_error(str(error))
            failed = True
            continue
        except WbcError as error:
            _say_error(f"{path}: {error}")
            failed = True
            continue
        spec = compiled.spec
        _say(
            f"{path}: {spec.name} on {compiled.robot.name} ({spec.base}), "
            f"{spec.controller}, {spec.duration:g} s at {compiled.rate:.6g} Hz"
        )
        if spec.phases:
            _print_phases(compiled)
        else:
            out.print(_stack_table(compiled, compiled.summary))
        if compiled.robot.floating:
            _say(_capture_line(compiled))
        _print_warnings(compiled)
    if failed:
        raise typer.Exit(1)


@app.command()
def schema() -> None:
    """Print the JSON Schema of behavior files."""
    from wbcspec.behavior_file.schema import behavior_json_schema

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


def _check_outputs(outputs: dict[str, Path | None], overwrite: bool, source: Path) -> None:
    """Check that the output files can be written before minutes of simulation are spent.

    Args:
        outputs: option name -> file (None when the option is not given).
        overwrite: existing files may be replaced.
        source: the behavior file, which no output may be, even with --overwrite.

    Raises:
        typer.Exit: a file is the behavior file or another output, exists (without
            --overwrite), is a directory, or cannot be written.
    """
    given = [(option, path) for option, path in outputs.items() if path is not None]
    # Refusals first, so that a refused command leaves no folder behind.
    taken = {_identity(source): "the behavior file"}
    for option, path in given:
        other = taken.setdefault(_identity(path), f"the file of {option}")
        if other != f"the file of {option}":
            raise _fail(f"error: {option} {path} is {other}; give another file name", 2)
        if path.is_dir():
            raise _fail(f"error: {option} {path} is a directory; give a file name", 2)
        if path.exists() and not overwrite:
            raise _fail(f"error: {path} exists; choose another {option} or pass --overwrite", 2)
    for option, path in given:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            if path.exists():
                # Opening for append is the one test that holds everywhere (a read-only mount,
                # /proc, a permission the process lacks) and leaves an existing file as it was.
                with path.open("ab"):
                    pass
            else:
                # A free name is not touched (another run may be taking it at this moment): a
                # file of our own beside it shows that the folder takes new files.
                handle, probe = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
                os.close(handle)
                os.unlink(probe)
        except OSError as error:
            raise _fail(f"error: cannot write {option} {path}: {error.strerror}") from None


def _identity(path: Path) -> tuple:
    """What tells two paths apart: the file itself where it exists (links, other spellings)."""
    try:
        status = path.stat()
    except OSError:
        return ("path", str(path.resolve()))
    return ("file", status.st_dev, status.st_ino)


@overload
def _pending(path: Path, overwrite: bool, numbered: bool = False) -> PendingOutput: ...
@overload
def _pending(path: None, overwrite: bool, numbered: bool = False) -> None: ...
def _pending(path: Path | None, overwrite: bool, numbered: bool = False) -> PendingOutput | None:
    if path is None:
        return None
    try:
        return PendingOutput(path, overwrite, numbered)
    except OSError as error:
        raise _fail(f"error: cannot write {path}: {error.strerror}") from None


def _commit(pending: PendingOutput | None) -> Path | None:
    """Move a complete output into place; the name it got."""
    if pending is None:
        return None
    try:
        return pending.commit()
    except OutputExistsError as error:
        raise _fail(f"error: {error.strerror}") from None
    except OSError as error:
        pending.discard()
        raise _fail(f"error: cannot write {pending.final}: {error.strerror}") from None


class _Termination:
    """Ctrl-C (SIGINT) and SIGTERM (what `timeout`, a job scheduler or `kill` sends) stop a run
    at its next tick: the outputs are then written whole (a signal landing in the middle of a
    write would cut it), and the command exits 128 + the signal's number (130, 143). A second
    signal stops at once, as Python does by default.

    Attributes:
        received: the signal that asked the run to stop, None while none has.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.received: int | None = None
        self.previous: dict = {}

    @property
    def requested(self) -> bool:
        return self.received is not None

    def __call__(self, signum, frame) -> None:
        if self.received is not None:
            raise KeyboardInterrupt
        self.received = signum

    def arm(self) -> None:
        """Handle the signals from now on (until `disarm`, when the command ends)."""
        self.received = None
        # Outside the main thread (ValueError) signals are not ours to handle.
        if not self.previous:
            with contextlib.suppress(ValueError):
                for number in self.SIGNALS:
                    self.previous[number] = signal.signal(number, self)

    def disarm(self) -> None:
        for number, handler in self.previous.items():
            signal.signal(number, handler)
        self.previous = {}


_termination = _Termination()


def _recording_path(behavior: Path, output: Path | None, overwrite: bool, suffix: str = "") -> Path:
    """-o as given, or runs/<file stem><suffix>.rrd, made unique unless --overwrite."""
    if output is not None:
        if output.suffix != ".rrd":
            raise _fail(f"error: -o {output}: a recording's file name ends in .rrd", 2)
        return output
    default = Path("runs") / f"{behavior.stem}{suffix}.rrd"
    return default if overwrite else _fresh_path(default)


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
            _say_error(self.line)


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
        compiled, built, duration, stop=lambda: _termination.requested, observers=observers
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

    pending_plot = _pending(plot, overwrite)
    try:
        plot_errors(compiled, results, pending_plot.temporary)
    except OSError as error:
        pending_plot.discard()
        raise _fail(f"error: cannot write {plot}: {error.strerror}") from None
    _commit(pending_plot)
    _say(f"plot: {plot}")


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
        raise _fail(
            f"error: cannot open the recording {path or '(live viewer)'}: {error}"
        ) from None
    for warning in caught:
        _say_error(f"warning: {warning.message}")
    return recording


def _write_json(path: Path, payload: dict, overwrite: bool) -> None:
    pending = _pending(path, overwrite)
    try:
        pending.temporary.write_text(json.dumps(payload, indent=2) + "\n")
    except OSError as error:
        pending.discard()
        raise _fail(f"error: cannot write {path}: {error.strerror}") from None
    _commit(pending)


def _report_run(metrics: dict) -> int:
    """Exit code of a finished run: 1 when it diverged, 3 when a phase of its sequence timed
    out, 130 when Ctrl-C stopped it."""
    code = 0
    sequence = metrics.get("sequence")
    if sequence is not None and sequence["outcome"] == "failed":
        from wbcspec.sequence import SEQUENCE_FAILED_EXIT_CODE

        _say_error(
            f"error: {metrics['controller']}: the sequence failed: phase "
            f"'{sequence['timed_out_phase']}' timed out"
        )
        code = SEQUENCE_FAILED_EXIT_CODE
    if metrics["diverged"]:
        _say_error(
            f"error: {metrics['controller']}: the simulation diverged at "
            f"{metrics['diverged_time_s']:.3f} s: {metrics['diverged_reason']}"
        )
        code = 1
    if metrics.get("interrupted"):
        if _termination.received == signal.SIGTERM:
            _say_error("terminated (SIGTERM): the recording holds what was simulated")
            code = 128 + signal.SIGTERM
        else:
            _say_error("interrupted: the recording holds what was simulated")
            code = 128 + signal.SIGINT
    elif _termination.received is not None:
        # The signal came after the last tick: the outputs are complete, the exit code says it.
        code = 128 + _termination.received
    return code


def _say_phases(metrics: dict, label: str = "") -> None:
    """The phases a run went through (nothing for a file without phases)."""
    from wbcspec.sequence import phase_line

    if (line := phase_line(metrics)) is not None:
        _say(f"{label}: {line}" if label else line)


def _check_run_options(duration: float | None, no_record: bool, output: Path | None) -> None:
    """The checks `run` and `compare controllers` share, before anything is loaded."""
    from wbcspec.behavior_file.schema import MAX_DURATION  # the file's own `duration` bound

    if duration is not None and not (0 < duration <= MAX_DURATION):
        raise _fail(
            f"error: --duration must be a number of seconds in (0, {MAX_DURATION:g}], "
            f"got {duration:g}",
            2,
        )
    if no_record and output is not None:
        raise _fail("error: -o and --no-record exclude each other", 2)


def _say_recording(path: Path | None) -> None:
    if path is not None:
        _say(f"recording: {path}  (view it with: wbc view {path})")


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
        raise _fail(
            f"error: unknown controller '{controller}' (valid: {', '.join(CONTROLLERS)})", 2
        )
    _check_run_options(duration, no_record, output)
    compiled = _compile_or_exit(file, quiet)
    name = controller or compiled.spec.controller
    path = None if no_record else _recording_path(file, output, overwrite)
    _check_outputs({"-o": path, "--metrics": metrics, "--plot": plot}, overwrite, file)
    _termination.arm()
    pending = _pending(path, overwrite, numbered=output is None)
    recording = None
    if path is not None or live:
        recording = _open_recording(pending and pending.temporary, live, compiled, [name])
    try:
        result = _simulate(compiled, name, duration, recording, "", quiet)
    except BaseException:
        if pending is not None:
            pending.discard()
        raise
    finally:
        if recording is not None:
            recording.close()
    path = _commit(pending)
    if metrics is not None:
        _write_json(metrics, result.metrics, overwrite)
    if not quiet:
        out.print(_summary_table({name: result}))
        _say(_timing_line(name, result.metrics))
        if line := _limits_line(name, result.metrics):
            _say(line)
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
        raise _fail(f"error: --controllers: {given} (valid: {', '.join(CONTROLLERS)})", 2)
    _check_run_options(duration, no_record, output)
    compiled = _compile_or_exit(file, quiet)
    path = None if no_record else _recording_path(file, output, overwrite, "-compare")
    _check_outputs({"-o": path, "--json": json_path, "--plot": plot}, overwrite, file)
    _termination.arm()
    pending = _pending(path, overwrite, numbered=output is None)
    recording = None
    if pending is not None:
        recording = _open_recording(pending.temporary, False, compiled, names)
    results = {}
    try:
        for name in names:
            results[name] = _simulate(compiled, name, duration, recording, name, quiet)
            if results[name].interrupted:
                break
    except BaseException:
        if pending is not None:
            pending.discard()
        raise
    finally:
        if recording is not None:
            recording.close()
    path = _commit(pending)
    out.print(_summary_table(results))
    if not quiet:
        for name, result in results.items():
            _say(_timing_line(name, result.metrics))
            _say_phases(result.metrics, name)
        for name, result in results.items():
            if line := _limits_line(name, result.metrics):
                _say(line)
    if json_path is not None:
        _write_json(
            json_path,
            {"controllers": {name: result.metrics for name, result in results.items()}},
            overwrite,
        )
        _say(f"metrics: {json_path}")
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
        raise _fail(f"error: recording not found: {file}")
    if output is not None and output.suffix.lower() != ".png":
        raise _fail(f"error: -o {output}: a plot's file name ends in .png", 2)
    _check_outputs({"-o": output}, overwrite, file)
    if file.suffix.lower() in (".parquet", ".csv"):
        _plot_results_table(file, output, overwrite, metric, x, y)
        return
    from wbcspec.plot import plot_recording

    # Without -o: FILE.png, or FILE-1.png, … beside an earlier plot.
    pending = _pending(output or file.with_suffix(".png"), overwrite, numbered=output is None)
    try:
        figure = plot_recording(file, pending.temporary)
    except WbcError as error:
        pending.discard()
        raise _fail(f"error: {error}") from None
    except OSError as error:
        pending.discard()
        raise _fail(f"error: cannot write {pending.final}: {error.strerror}") from None
    target = _commit(pending)
    _say(f"plot: {target} ({len(figure.axes)} behaviors)")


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
        raise _fail(f"error: recording not found: {file}")
    if not _is_recording(file):
        hint = (
            f"; to simulate it: wbc run {file}, then wbc view the .rrd it writes"
            if file.suffix in (".yaml", ".yml")
            else ""
        )
        raise _fail(f"error: {file} is not a Rerun recording (.rrd){hint}")
    viewer = _viewer()
    if viewer is None:
        raise _fail(
            f"error: the Rerun viewer is not installed here: run `pip install rerun-sdk`, then "
            f"`rerun {file}`"
        )
    if not _has_display():
        raise _fail(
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
) -> None:
    """Time the controller tick for a 4-level stack on the bundled humanoid."""
    from wbcspec.bench import benchmark_tick

    _check_base(base)
    if controller not in CONTROLLERS:
        raise _fail(
            f"error: --controller: unknown controller '{controller}' "
            f"(valid: {', '.join(CONTROLLERS)})",
            2,
        )
    figures = benchmark_tick(base, ticks, controller_name=controller)  # type: ignore[arg-type]
    if json_output:
        sys.stdout.write(json.dumps(figures) + "\n")
        return
    lines = [
        f"humanoid, {base} base, nv {figures['nv']}, {figures['levels']} levels, {ticks} ticks, "
        f"{controller}",
        f"controller tick   median {figures['tick_us']['median']:.1f} µs, "
        f"p99 {figures['tick_us']['p99']:.1f} µs",
        f"dynamics floor    median {figures['dynamics_floor_us']:.1f} µs "
        f"(Pinocchio: mass matrix, bias, kinematics, Jacobians, drifts; timed in turn with "
        f"the tick)",
        f"ratio             {figures['ratio']:.2f}",
        f"floor on its own  median {figures['dynamics_floor_isolated_us']:.1f} µs "
        f"(back to back, warm caches), ratio {figures['ratio_isolated']:.2f}",
    ]
    bounds = figures["bounds"]
    if bounds is not None:
        lines += [
            f"without bounds    median {bounds['unchecked_us']['median']:.1f} µs "
            f"(the paper's torque alone; the tick above checks the bounds, none reached)",
            f"bounds active     median {bounds['active_us']['median']:.1f} µs, "
            f"p99 {bounds['active_us']['p99']:.1f} µs (the posture 1000x stiffer: its torque "
            f"breaks the actuators' limits on every tick)",
        ]
    _say("\n".join(lines))


# --- sweeps --------------------------------------------------------------------------------


def _is_sweep_file(path: Path) -> bool:
    from wbcspec.behavior_file.yaml_source import load_yaml_source
    from wbcspec.sweep.schema import is_sweep_document

    if not path.is_file():
        return False  # a pipe is read once, by the behavior file check
    try:
        return is_sweep_document(load_yaml_source(path))
    except SpecError:
        return False  # the behavior file check reports what is wrong with it


def _load_sweep(path: Path, allow_large: bool):
    from wbcspec.sweep.design import load_sweep

    try:
        sweep = load_sweep(path, allow_large=allow_large)
    except SpecError as error:
        raise _fail(str(error)) from None
    except WbcError as error:
        raise _fail(f"{path}: {error}") from None
    for warning in sweep.warnings:
        _say_error(warning.format(str(path)))
    return sweep


def _check_sweep(path: Path) -> bool:
    """`wbc check` of a sweep file: its points, every varied value compiled; False if refused."""
    try:
        sweep = _load_sweep(path, allow_large=True)
    except typer.Exit:
        return False
    spec = sweep.spec
    _say(
        f"{path}: sweep of {sweep.behavior_path}, {len(sweep.points)} points ({spec.design} "
        f"design, {spec.repeats} repeat{'s' if spec.repeats > 1 else ''}); varied: "
        f"{', '.join(sweep.columns)}; metrics: {', '.join(sweep.metrics)}"
    )
    return True


class _SweepProgress:
    """Points done, failed and the time left on stderr: in place on a terminal, a line every
    tenth of the sweep elsewhere."""

    def __init__(self, total: int, already: int) -> None:
        self.total = total
        self.done = already
        self.failed = 0
        self.lost = 0
        self.ran = 0
        self.started = None
        self.live = err.is_terminal
        self.every = max(1, (total - already) // 10)

    def __call__(self, row: dict) -> None:
        import time

        now = time.perf_counter()
        if self.started is None:
            self.started = now - float(row.get("wall_time_s") or 0.0)
        self.ran += 1
        self.done += 1
        self.failed += row["status"] == "failed"
        self.lost += row["status"] == "lost"
        rate = self.ran / max(now - self.started, 1e-9)
        left = (self.total - self.done) / rate if rate > 0 else 0.0
        minutes, seconds = divmod(round(left), 60)
        line = (
            f"sweep: {self.done}/{self.total} points done, {self.failed} failed, "
            f"{self.lost} lost, {minutes}:{seconds:02d} left"
        )
        if self.live:
            err.print("\r" + line, end="", markup=False, highlight=False)
        elif self.ran % self.every == 0 or self.done == self.total:
            _say_error(line)

    def finish(self) -> None:
        if self.live and self.ran:
            err.print("", markup=False)


@app.command()
def sweep(
    file: Annotated[
        Path, typer.Argument(help="Sweep file (its `sweep:` names the behavior file).")
    ],
    output: Annotated[
        Path | None,
        typer.Option("-o", "--output", help="Results folder; default runs/sweeps/<file>."),
    ] = None,
    workers: Annotated[
        int | None, typer.Option(min=1, help="Local worker processes (default: all cores).")
    ] = None,
    ray_address: Annotated[
        str | None,
        typer.Option(
            "--ray",
            help="Run on a Ray cluster: HOST:PORT of its head, auto (the one `ray start` left "
            "running here), or local (a Ray instance started for this sweep).",
        ),
    ] = None,
    resume: Annotated[
        bool, typer.Option(help="Run only the points the results folder is missing.")
    ] = False,
    record: Annotated[
        str | None,
        typer.Option(help="Record these points: all, 0,5,10-12 or column=value."),
    ] = None,
    yes: Annotated[
        bool, typer.Option("--yes", help="Run a sweep of more than 1000 points.")
    ] = False,
    plot: Annotated[bool, typer.Option(help="Also draw the results into plot.png.")] = False,
    quiet: Annotated[bool, typer.Option(help="No progress output.")] = False,
) -> None:
    """Run every point of a sweep file; a table of parameters, metrics and status per point."""
    from wbcspec.sweep.engines import LocalEngine, RayEngine
    from wbcspec.sweep.run import parse_selection, run_sweep

    if workers is not None and ray_address is not None:
        raise _fail("error: --workers and --ray exclude each other (Ray schedules its own)", 2)
    loaded = _load_sweep(file, allow_large=yes)
    selected = set()
    if record is not None:
        try:
            selected = parse_selection(record, loaded)
        except WbcError as error:
            raise _fail(f"error: {error}", 2) from None
    folder = output or Path("runs") / "sweeps" / file.stem
    engine = RayEngine(ray_address) if ray_address is not None else LocalEngine(workers)
    from wbcspec.sweep.results import ResultsFolder

    already = 0
    if resume and (folder / "points.jsonl").is_file():
        already = sum(
            1 for index in ResultsFolder.peek_finished(folder) if index < len(loaded.points)
        )
    progress = None if quiet else _SweepProgress(len(loaded.points), already)
    try:
        outcome = run_sweep(loaded, folder, engine, resume, selected, on_result=progress)
    except WbcError as error:
        raise _fail(f"error: {error}") from None
    finally:
        if progress is not None:
            progress.finish()
    summary = json.loads(outcome.files["summary"].read_text())
    _say(
        f"{file}: {summary['ok']} ok, {summary['failed']} failed, {summary['lost']} lost, "
        f"{summary['missing']} not run of {summary['points']} points; {outcome.ran} run in "
        f"{outcome.wall_time_s:.1f} s on {engine.description}"
    )
    _say(f"results: {outcome.files['parquet']}, {outcome.files['csv']}, {outcome.files['summary']}")
    if plot and outcome.rows:
        described = _plot_rows(outcome.rows, folder / "plot.png", None, None, None, file.stem)
        _say(f"plot: {folder / 'plot.png'} ({described})")
    if outcome.interrupted:
        _say_error(f"interrupted: finished points kept; `wbc sweep {file} --resume` runs the rest")
        raise typer.Exit(130)
    if summary["lost"] or summary["missing"]:
        _say_error(f"some points did not finish; `wbc sweep {file} --resume` runs them")


def _plot_results_table(table: Path, output: Path | None, overwrite: bool, metric, x, y) -> None:
    """`wbc plot` of a sweep's results table."""
    from wbcspec.sweep.plot import load_table

    try:
        rows = load_table(table)
    except WbcError as error:
        raise _fail(f"error: {error}") from None
    pending = _pending(output or table.with_suffix(".png"), overwrite, numbered=output is None)
    try:
        described = _plot_rows(rows, pending.temporary, metric, x, y, table.parent.name)
    except typer.Exit:
        pending.discard()
        raise
    _say(f"plot: {_commit(pending)} ({described})")


def _plot_rows(rows, path: Path, metric, x, y, title: str) -> str:
    """Draws a results table into a PNG; what it drew."""
    from wbcspec.sweep.plot import plot_table

    try:
        described = plot_table(rows, path, metric=metric, x=x, y=y, title=title)
    except WbcError as error:
        raise _fail(f"error: {error}") from None
    except OSError as error:
        raise _fail(f"error: cannot write {path}: {error.strerror}") from None
    return described


if __name__ == "__main__":
    app()
