"""`wbc sweep`: one behavior file run many times with some of its values varied."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from wbcspec.cli.app import app, err, fail, say, say_error
from wbcspec.cli.outputs import commit_output, pending_output
from wbcspec.errors import SpecError, WbcError


def is_sweep_file(path: Path) -> bool:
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
        raise fail(str(error)) from None
    except WbcError as error:
        raise fail(f"{path}: {error}") from None
    for warning in sweep.warnings:
        say_error(warning.format(str(path)))
    return sweep


def check_sweep(path: Path) -> bool:
    """`wbc check` of a sweep file: its points, every varied value compiled; False if refused."""
    try:
        sweep = _load_sweep(path, allow_large=True)
    except typer.Exit:
        return False
    spec = sweep.spec
    say(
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
            say_error(line)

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
        raise fail("error: --workers and --ray exclude each other (Ray schedules its own)", 2)
    loaded = _load_sweep(file, allow_large=yes)
    selected = set()
    if record is not None:
        try:
            selected = parse_selection(record, loaded)
        except WbcError as error:
            raise fail(f"error: {error}", 2) from None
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
        raise fail(f"error: {error}") from None
    finally:
        if progress is not None:
            progress.finish()
    summary = json.loads(outcome.files["summary"].read_text())
    say(
        f"{file}: {summary['ok']} ok, {summary['failed']} failed, {summary['lost']} lost, "
        f"{summary['missing']} not run of {summary['points']} points; {outcome.ran} run in "
        f"{outcome.wall_time_s:.1f} s on {engine.description}"
    )
    say(f"results: {outcome.files['parquet']}, {outcome.files['csv']}, {outcome.files['summary']}")
    if plot and outcome.rows:
        described = _plot_rows(outcome.rows, folder / "plot.png", None, None, None, file.stem)
        say(f"plot: {folder / 'plot.png'} ({described})")
    if outcome.interrupted:
        say_error(f"interrupted: finished points kept; `wbc sweep {file} --resume` runs the rest")
        raise typer.Exit(130)
    if summary["lost"] or summary["missing"]:
        say_error(f"some points did not finish; `wbc sweep {file} --resume` runs them")


def plot_results_table(table: Path, output: Path | None, overwrite: bool, metric, x, y) -> None:
    """`wbc plot` of a sweep's results table."""
    from wbcspec.sweep.plot import load_table

    try:
        rows = load_table(table)
    except WbcError as error:
        raise fail(f"error: {error}") from None
    pending = pending_output(
        output or table.with_suffix(".png"), overwrite, numbered=output is None
    )
    try:
        described = _plot_rows(rows, pending.temporary, metric, x, y, table.parent.name)
    except typer.Exit:
        pending.discard()
        raise
    say(f"plot: {commit_output(pending)} ({described})")


def _plot_rows(rows, path: Path, metric, x, y, title: str) -> str:
    """Draws a results table into a PNG; what it drew."""
    from wbcspec.sweep.plot import plot_table

    try:
        described = plot_table(rows, path, metric=metric, x=x, y=y, title=title)
    except WbcError as error:
        raise fail(f"error: {error}") from None
    except OSError as error:
        raise fail(f"error: cannot write {path}: {error.strerror}") from None
    return described
