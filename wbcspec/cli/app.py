"""The `wbc` application: its group, its output streams, and how errors become messages and exit
codes (the commands are in the modules beside this one)."""

from __future__ import annotations

import os

# The controller works on matrices of a few dozen rows, where BLAS threads only add overhead.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import contextlib
import signal
import sys
from typing import Annotated

import typer
from rich.console import Console
from typer.core import TyperGroup

from wbcspec import __version__

# `wbc --help` lists the commands in this order.
COMMAND_ORDER = (
    "robots",
    "inspect",
    "check",
    "schema",
    "run",
    "compare",
    "controllers",
    "plot",
    "view",
    "bench",
    "sweep",
)


class _OneLineErrors(TyperGroup):
    """The `wbc` group, with usage errors (bad option values, unknown options) on one line.

    Typer prints them in a boxed panel over several lines; a user's terminal and a CI log read
    better with ``wbc run: error: …`` alone.
    """

    def list_commands(self, ctx: typer.Context) -> list[str]:
        # The help lists the commands in the order of a user's work, not in the order the
        # command modules happen to be imported in.
        rank = {name: index for index, name in enumerate(COMMAND_ORDER)}
        return sorted(super().list_commands(ctx), key=lambda name: rank.get(name, len(rank)))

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
                say_error(f"{command}: error: {error.format_message()} (see {command} --help)")
            else:
                say_error(f"error: {error.format_message()}")
            sys.exit(error.exit_code)
        except typer.Abort:
            say_error("aborted")
            sys.exit(1)
        finally:
            termination.disarm()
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


def say(message: str) -> None:
    """One line on stdout, printed as is (a path with brackets is not Rich markup)."""
    out.print(message, markup=False, highlight=False, soft_wrap=True)


def say_error(message: str) -> None:
    err.print(message, markup=False, highlight=False, soft_wrap=True)


def fail(message: str, code: int = 1) -> typer.Exit:
    """Print the message on stderr and return the `typer.Exit` to raise (1: bad file, 2: usage)."""
    say_error(message)
    return typer.Exit(code)


def check_base(base: str) -> None:
    from wbcspec.robot import BASE_TYPES  # the commands that check a base load robots anyway

    if base not in BASE_TYPES:
        raise fail(f"error: unknown base '{base}' (valid: {', '.join(BASE_TYPES)})", 2)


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
    from wbcspec.core import CORE_ERROR

    if CORE_ERROR:  # WBCSPEC_CORE names a numeric core that cannot be used
        raise fail(f"error: {CORE_ERROR}", 2)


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


termination = _Termination()
